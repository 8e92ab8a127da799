//! The editor: every parameter, grouped as a player thinks of them ([`controls`]), live views of
//! the bow and the string at work ([`plots`], fed by [`view`]), an on-screen keyboard and a
//! bowing pad ([`keys`], whose notes take the host's note path through [`play`]).
//!
//! Built with `nice-plug-egui` (egui on baseview, drawn with OpenGL). The audio thread records
//! and publishes only while the window is open ([`view::Tap::watching`]).

pub mod controls;
pub mod keys;
pub mod play;
pub mod plots;
pub mod schelleng;
pub mod shown;
pub mod view;

use crate::params::{InstrumentChoice, ModelChoice, RosinParams};
use nice_plug::context::gui::GuiContext;
use nice_plug::editor::dpi::LogicalSize;
use nice_plug::prelude::*;
use nice_plug_egui::{
    create_egui_editor, resizable_window::ResizableWindow, EguiEditor, EguiEditorState,
    EguiNiceSettings, Frame, NiceEguiApp, RepaintNotifier,
};
use rosin::friction_curve::FrictionCurve;
use shown::{Shown, Watched};
use std::sync::Arc;

/// The window's first size (logical points).
pub const DEFAULT_SIZE: (f32, f32) = (1120.0, 760.0);
/// The smallest size the window can be resized to (logical points).
pub const MIN_SIZE: (f32, f32) = (860.0, 600.0);
/// Width of the controls column (points).
const CONTROLS_WIDTH: f32 = 390.0;
/// Height of the keyboard (points).
const KEYBOARD_HEIGHT: f32 = 80.0;

/// The editor's ends of the plugin's channels, made with the plugin.
pub struct Parts {
    params: Arc<RosinParams>,
    viewer: view::Viewer,
    notes: play::NoteSender,
    state: Arc<EguiEditorState>,
    repaint: RepaintNotifier,
    shown: Shown,
}

/// The plugin's editor: the egui editor, watched for being shown.
pub type RosinEditor = Watched<EguiEditor<App>>;

/// The audio thread's ends (the view's tap, the notes' receiver) and the editor's. Allocates;
/// main thread (in `Rosin::default`).
pub fn parts(params: &Arc<RosinParams>) -> (view::Tap, play::NoteReceiver, Parts) {
    let (mut tap, viewer) = view::view_channel();
    let (notes, receiver) = play::note_queue();
    let state = EguiEditorState::from_size(LogicalSize::new(DEFAULT_SIZE.0, DEFAULT_SIZE.1), 1.0);
    let repaint = RepaintNotifier::new();
    let shown = Shown::default();
    tap.watch_editor(state.clone(), shown.clone());
    let notifier = repaint.clone();
    tap.on_publish(move || notifier.request_repaint());
    let parts = Parts {
        params: params.clone(),
        viewer,
        notes,
        state,
        repaint,
        shown,
    };
    (tap, receiver, parts)
}

/// The editor of `parts`.
pub fn create(parts: Parts) -> Option<RosinEditor> {
    let settings = EguiNiceSettings::new().with_tile("Rosin").with_resize_hint(
        ResizeHint::resizable().with_min_logical_size(LogicalSize::new(MIN_SIZE.0, MIN_SIZE.1)),
    );
    let app = App {
        params: parts.params,
        viewer: parts.viewer,
        notes: parts.notes,
        context: None,
        playing: keys::Playing::default(),
        curves: Vec::new(),
        state: parts.state.clone(),
        repaint: parts.repaint.clone(),
        shown: parts.shown.clone(),
        worker: None,
    };
    create_egui_editor(parts.state, parts.repaint, settings, app)
        .map(|editor| Watched::new(editor, parts.shown))
}

/// The editor's state on the GUI thread.
pub struct App {
    params: Arc<RosinParams>,
    viewer: view::Viewer,
    notes: play::NoteSender,
    context: Option<GuiContext>,
    playing: keys::Playing,
    /// Friction curves of the strings of the instruments seen.
    curves: Vec<(InstrumentChoice, Vec<FrictionCurve>)>,
    /// The window's state (whether it is open).
    state: Arc<EguiEditorState>,
    repaint: RepaintNotifier,
    /// Whether the window is shown (the host may hide it and keep it).
    shown: Shown,
    /// The Schelleng map worker, started when the window first opens.
    worker: Option<schelleng::Worker>,
}

/// Colour of a regime of the Schelleng map, by the classifier's name for it.
pub fn regime_colour(name: &str) -> egui::Color32 {
    use egui::Color32;
    match name {
        "helmholtz" => Color32::from_rgb(60, 170, 90),
        "multiple_slip" => Color32::from_rgb(70, 110, 200),
        "decaying" => Color32::from_rgb(130, 130, 140),
        "raucous" => Color32::from_rgb(200, 70, 60),
        "alf" => Color32::from_rgb(150, 80, 190),
        "higher_type" => Color32::from_rgb(210, 170, 50),
        "stuck" => Color32::from_rgb(60, 170, 180),
        _ => Color32::from_gray(120),
    }
}

/// Draws `map` into the pad's axes, with a legend.
fn draw_map(
    painter: &egui::Painter,
    axes: &plots::Axes,
    map: &schelleng::Map,
    ui_font: egui::FontId,
) {
    let side = map.side as f32;
    for (index, cell) in map.cells.iter().enumerate() {
        let Some(name) = cell else { continue };
        let (i, j) = ((index % map.side) as f32, (index / map.side) as f32);
        let rect = egui::Rect::from_two_pos(
            axes.at(i / side, j / side),
            axes.at((i + 1.0) / side, (j + 1.0) / side),
        );
        painter.rect_filled(rect, 0.0, regime_colour(name).gamma_multiply(0.55));
    }
    let mut at = axes.rect.left_top() + egui::vec2(4.0, 2.0);
    for name in rosin::classify::Regime::ALL.map(rosin::classify::Regime::name) {
        let r = painter.text(
            at,
            egui::Align2::LEFT_TOP,
            name.replace('_', " "),
            ui_font.clone(),
            regime_colour(name),
        );
        at.x = r.right() + 8.0;
    }
}

impl App {
    /// The friction curve of string `string` of `choice` (loaded once per instrument).
    fn curve(&mut self, choice: InstrumentChoice, string: usize) -> FrictionCurve {
        if !self.curves.iter().any(|(c, _)| *c == choice) {
            let curves = crate::strings::instrument(choice)
                .map(|i| {
                    i.strings
                        .iter()
                        .map(|s| s.preset.voice_config().curve)
                        .collect()
                })
                .unwrap_or_default();
            self.curves.push((choice, curves));
        }
        self.curves
            .iter()
            .find(|(c, _)| *c == choice)
            .and_then(|(_, curves)| curves.get(string).or(curves.first()).copied())
            .unwrap_or_default()
    }
}

impl NiceEguiApp for App {
    fn build(
        &mut self,
        _egui_ctx: egui::Context,
        gui_ctx: GuiContext,
        _frame: &mut Frame,
    ) -> Result<(), nice_plug_egui::baseview::HandlerError> {
        self.context = Some(gui_ctx);
        if self.worker.is_none() {
            let state = self.state.clone();
            let shown = self.shown.clone();
            let repaint = self.repaint.clone();
            self.worker = schelleng::Worker::spawn(
                move || state.is_open() && shown.get(),
                move || repaint.request_repaint(),
            );
        }
        Ok(())
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut Frame) {
        let Some(context) = self.context.clone() else {
            return;
        };
        let setter = context.param_setter();
        let params = self.params.clone();
        let frame = self.viewer.latest().clone();
        let watched_string = frame
            .operating_points()
            .iter()
            .find(|p| p.watched)
            .map_or(0, |p| usize::from(p.string));
        let curve = self.curve(params.instrument.value(), watched_string);
        let mu_scale = match params.model.value() {
            ModelChoice::Thermal => f64::from(params.advanced.mu_scale.value()),
            ModelChoice::Curve => 1.0,
        };
        let steady = move |v: f64| mu_scale * curve.mu(v);
        let map_key = schelleng::MapKey::from_params(&params, watched_string);
        let map = self.worker.as_mut().and_then(|w| {
            w.want(map_key);
            w.map(&map_key)
        });
        let small = egui::TextStyle::Small.resolve(ui.style());
        let min = egui::vec2(MIN_SIZE.0, MIN_SIZE.1);
        ResizableWindow::new("rosin-editor")
            .min_size(min)
            .show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.heading("Rosin");
                    ui.label(format!(
                        "{} voice(s) sounding{}",
                        frame.point_count,
                        if frame.sounding {
                            format!(", watching {:.1} Hz", frame.f0_hz)
                        } else {
                            String::new()
                        }
                    ));
                });
                ui.separator();
                let full = ui.available_size();
                // Controls and views above, the keyboard below.
                let top = egui::vec2(full.x, (full.y - KEYBOARD_HEIGHT - 12.0).max(200.0));
                let row = egui::Layout::left_to_right(egui::Align::Min);
                ui.allocate_ui_with_layout(top, row, |ui| {
                    ui.set_height(top.y);
                    ui.vertical(|ui| {
                        ui.set_width(CONTROLS_WIDTH);
                        egui::ScrollArea::vertical()
                            .max_height(top.y)
                            .show(ui, |ui| controls::groups(ui, &setter, &params));
                    });
                    ui.separator();
                    ui.vertical(|ui| {
                        let w = ui.available_width();
                        let h = top.y;
                        let cell = egui::vec2((w - 8.0) / 2.0, (h - 8.0) / 2.0);
                        ui.horizontal(|ui| {
                            plots::waveforms(ui, cell, &frame);
                            plots::friction_loop(ui, cell, &frame, &steady);
                        });
                        ui.horizontal(|ui| {
                            plots::temperature(ui, cell, &frame);
                            let _ = keys::pad(
                                ui,
                                cell,
                                &mut self.playing,
                                &mut self.notes,
                                frame.operating_points(),
                                &mut |painter, axes| {
                                    if let Some(map) = &map {
                                        draw_map(painter, axes, map, small.clone());
                                    }
                                },
                            );
                        });
                    });
                });
                let w = ui.available_width();
                let _ = keys::keyboard(
                    ui,
                    egui::vec2(w, KEYBOARD_HEIGHT),
                    &mut self.playing,
                    &mut self.notes,
                );
            });
    }
}

#[cfg(test)]
mod tests {
    use super::regime_colour;
    use rosin::classify::Regime;

    /// Every class the classifier gives has a colour of its own on the map.
    #[test]
    fn every_regime_has_its_own_colour() {
        let colours: Vec<_> = Regime::ALL.map(|r| regime_colour(r.name())).into();
        for (i, c) in colours.iter().enumerate() {
            assert_ne!(*c, regime_colour("not a regime"), "{:?}", Regime::ALL[i]);
            assert!(
                !colours[..i].contains(c),
                "{:?} shares a colour",
                Regime::ALL[i]
            );
        }
    }
}
