//! The editor's view of the playing voice: what the audio thread publishes and the editor reads.
//!
//! The audio thread ([`Tap`]) records, per host sample, the frame ([`rosin::bow::Frame`]) of
//! the most recently played voice into a ring, and a few times a second per screen refresh
//! ([`PUBLISH_HZ`]) copies the last two periods of it, the contact temperature history and every
//! sounding voice's operating point into a [`ViewFrame`], published through a triple buffer
//! (`triple_buffer`): wait-free on both sides, no allocation and no lock on the audio side (the
//! three frames are allocated in [`view_channel`], on the main thread), and the editor's
//! [`Viewer`] always reads the newest *complete* frame.
//!
//! The tap works only while an editor is open ([`Tap::watching`]: the editor window's open flag,
//! or [`Viewer::set_watching`]), so that a closed editor costs the audio thread two atomic loads
//! per block.

use super::shown::Shown;
use rosin::bow::Frame;
use rosin::FrictionModel;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Points of each published trace (two periods of the watched voice, or less of it when the
/// ring is shorter than that).
pub const WAVE_POINTS: usize = 1024;
/// Host samples the ring keeps: two periods of the lowest note (30 Hz) at up to 245 kHz; at
/// higher host rates the traces show the last [`RING_LEN`] samples, under two periods.
pub const RING_LEN: usize = 16_384;
/// Points of the contact-temperature history, one per [`HISTORY_STEP`] host samples.
pub const HISTORY_POINTS: usize = 512;
/// Host samples per temperature-history point (the engine's control block).
pub const HISTORY_STEP: usize = crate::voices::BLOCK_LEN;
/// With this environment variable set (to anything), a new instance records and publishes its
/// views from the start, as if its editor window were open: for the real-time checks, which host
/// the plugin without a display (`.ci/run` runs RealtimeSanitizer through the plugin with it).
pub const WATCH_ENV: &str = "ROSIN_WATCH_VIEWS";
/// Frames published per second while watching: a screen's refresh rate.
pub const PUBLISH_HZ: f64 = 60.0;
/// Periods shown in the traces.
pub const PERIODS: f64 = 2.0;
/// Sliding speeds below this (m/s) count as sticking for the trigger that starts the traces at
/// a slip.
const STICK_M_PER_S: f64 = 1e-6;
/// Frames of one rendered block (the engine's control block).
const SCRATCH_LEN: usize = crate::voices::BLOCK_LEN;
/// Voices whose operating point a frame carries.
pub const MAX_POINTS: usize = crate::voices::MAX_VOICES;

/// Where a sounding voice is bowed: what the Schelleng map shows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OperatingPoint {
    /// Bow force (N).
    pub force_n: f32,
    /// Bow position, fraction of the string length from the bridge, in (0, 0.5).
    pub beta: f32,
    /// Bow speed (m/s).
    pub bow_velocity_m_per_s: f32,
    /// Fundamental (Hz).
    pub f0_hz: f32,
    /// The string it sounds on (0 = the lowest).
    pub string: u8,
    /// Whether this is the watched voice (the most recently played).
    pub watched: bool,
}

/// One published view.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewFrame {
    /// Counts published frames (0: nothing published yet).
    pub serial: u64,
    /// Host rate (Hz).
    pub sample_rate_hz: f32,
    /// Whether a voice was sounding when the frame was taken (else the traces are stale).
    pub sounding: bool,
    /// Fundamental of the watched voice (Hz).
    pub f0_hz: f32,
    /// Friction law of the voices.
    pub model: FrictionModel,
    /// Valid points in each trace, at most [`WAVE_POINTS`].
    pub points: usize,
    /// Time spanned by the traces (s).
    pub window_s: f32,
    /// String velocity at the bow (m/s), oldest first.
    pub v_string_m_per_s: Vec<f32>,
    /// Force on the bridge (N).
    pub bridge_force_n: Vec<f32>,
    /// Sliding speed `v_string − v_bow` (m/s), for the friction loop.
    pub v_rel_m_per_s: Vec<f32>,
    /// Friction coefficient |f|/F.
    pub friction_coefficient: Vec<f32>,
    /// Bow speed of the watched voice (m/s).
    pub bow_velocity_m_per_s: f32,
    /// Bow force of the watched voice (N).
    pub bow_force_n: f32,
    /// Contact temperature rise (K), oldest first; `temperature_len` points are valid.
    pub temperature_k: Vec<f32>,
    /// Valid points of `temperature_k`.
    pub temperature_len: usize,
    /// Time between temperature points (s).
    pub temperature_step_s: f32,
    /// Operating points of the sounding voices; `point_count` are valid.
    pub points_of_voices: [OperatingPoint; MAX_POINTS],
    /// Valid entries of `points_of_voices`.
    pub point_count: usize,
}

impl ViewFrame {
    /// An empty frame with its buffers allocated. Allocates.
    fn empty() -> Self {
        Self {
            serial: 0,
            sample_rate_hz: 0.0,
            sounding: false,
            f0_hz: 0.0,
            model: FrictionModel::Thermal,
            points: 0,
            window_s: 0.0,
            v_string_m_per_s: vec![0.0; WAVE_POINTS],
            bridge_force_n: vec![0.0; WAVE_POINTS],
            v_rel_m_per_s: vec![0.0; WAVE_POINTS],
            friction_coefficient: vec![0.0; WAVE_POINTS],
            bow_velocity_m_per_s: 0.0,
            bow_force_n: 0.0,
            temperature_k: vec![0.0; HISTORY_POINTS],
            temperature_len: 0,
            temperature_step_s: 0.0,
            points_of_voices: [OperatingPoint::default(); MAX_POINTS],
            point_count: 0,
        }
    }

    /// The operating points of the sounding voices.
    pub fn operating_points(&self) -> &[OperatingPoint] {
        &self.points_of_voices[..self.point_count.min(MAX_POINTS)]
    }
}

/// One recorded host sample.
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    v_string: f32,
    force: f32,
    v_rel: f32,
    mu: f32,
}

impl Sample {
    fn of(frame: &Frame) -> Self {
        Self {
            v_string: frame.v_string_m_per_s as f32,
            force: frame.bridge_force_n as f32,
            v_rel: frame.v_rel_m_per_s as f32,
            mu: frame.friction_coefficient as f32,
        }
    }
}

/// What the watched voice is doing, given to [`Tap::publish`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Watched {
    /// Its fundamental (Hz).
    pub f0_hz: f64,
    /// Bow speed (m/s).
    pub bow_velocity_m_per_s: f64,
    /// Bow force (N).
    pub bow_force_n: f64,
}

/// The audio thread's end: the recording ring and the triple buffer's input. Nothing here
/// allocates after [`view_channel`].
pub struct Tap {
    watching: Arc<AtomicBool>,
    /// The editor whose window, while open, watches.
    editor: Option<(Arc<nice_plug_egui::EguiEditorState>, Shown)>,
    input: triple_buffer::Input<ViewFrame>,
    ring: Box<[Sample]>,
    /// The watched voice's frames of the block being rendered.
    scratch: Box<[Frame]>,
    /// Next write position in `ring`.
    write: usize,
    /// Samples recorded since the last clear, up to [`RING_LEN`].
    filled: usize,
    history: Box<[f32]>,
    history_write: usize,
    history_filled: usize,
    /// Sum and count of the temperatures of the history point being gathered.
    history_sum: f64,
    history_count: usize,
    /// Host samples since the last publication.
    since_publish: usize,
    serial: u64,
    /// Whether the last frame showed a sounding voice (a silent one is published once).
    was_sounding: bool,
    /// Called after each publication (the editor's repaint request: an atomic store).
    notify: Option<Box<dyn Fn() + Send>>,
}

/// The editor's end: the newest complete frame.
pub struct Viewer {
    watching: Arc<AtomicBool>,
    output: triple_buffer::Output<ViewFrame>,
}

/// A tap and its viewer. Allocates (the ring and three frames); main thread.
pub fn view_channel() -> (Tap, Viewer) {
    let (input, output) = triple_buffer::triple_buffer(&ViewFrame::empty());
    let watching = Arc::new(AtomicBool::new(std::env::var_os(WATCH_ENV).is_some()));
    let tap = Tap {
        watching: watching.clone(),
        editor: None,
        input,
        ring: vec![Sample::default(); RING_LEN].into_boxed_slice(),
        scratch: vec![Frame::default(); SCRATCH_LEN].into_boxed_slice(),
        write: 0,
        filled: 0,
        history: vec![0.0; HISTORY_POINTS].into_boxed_slice(),
        history_write: 0,
        history_filled: 0,
        history_sum: 0.0,
        history_count: 0,
        since_publish: 0,
        serial: 0,
        was_sounding: false,
        notify: None,
    };
    (tap, Viewer { watching, output })
}

impl Viewer {
    /// Starts or stops the audio thread's recording (the editor opened or closed).
    pub fn set_watching(&self, on: bool) {
        self.watching.store(on, Ordering::Relaxed);
    }

    /// Whether the audio thread records.
    pub fn watching(&self) -> bool {
        self.watching.load(Ordering::Relaxed)
    }

    /// The newest complete frame (the same one again if none was published since).
    pub fn latest(&mut self) -> &ViewFrame {
        self.output.read()
    }
}

impl Tap {
    /// Sets what to call after each publication (a repaint request). Main thread; allocates.
    pub fn on_publish(&mut self, notify: impl Fn() + Send + 'static) {
        self.notify = Some(Box::new(notify));
    }

    /// Watches while `editor`'s window is open and `shown` (besides [`Viewer::set_watching`]).
    /// Main thread.
    pub fn watch_editor(&mut self, editor: Arc<nice_plug_egui::EguiEditorState>, shown: Shown) {
        self.editor = Some((editor, shown));
    }

    /// Whether an editor watches: at most three atomic loads.
    #[inline]
    pub fn watching(&self) -> bool {
        self.watching.load(Ordering::Relaxed)
            || self
                .editor
                .as_ref()
                .is_some_and(|(e, shown)| e.is_open() && shown.get())
    }

    /// Forgets what was recorded (a new note is watched, or the plugin was reset).
    pub fn clear(&mut self) {
        self.filled = 0;
        self.history_filled = 0;
        self.history_sum = 0.0;
        self.history_count = 0;
    }

    /// Lets `render` write the frames of `n` samples (at most a control block) of the watched
    /// voice into the tap's scratch, then records them.
    pub fn record_with(&mut self, n: usize, render: impl FnOnce(&mut [Frame])) {
        let n = n.min(SCRATCH_LEN);
        render(&mut self.scratch[..n]);
        for i in 0..n {
            let frame = self.scratch[i];
            self.push(&frame);
        }
    }

    /// Records the frames of one block of the watched voice.
    pub fn record(&mut self, frames: &[Frame]) {
        for frame in frames {
            self.push(frame);
        }
    }

    /// Records one frame.
    fn push(&mut self, frame: &Frame) {
        self.ring[self.write] = Sample::of(frame);
        self.write = (self.write + 1) % RING_LEN;
        self.filled = (self.filled + 1).min(RING_LEN);
        self.history_sum += frame.temperature_rise_k;
        self.history_count += 1;
        if self.history_count == HISTORY_STEP {
            self.history[self.history_write] = (self.history_sum / HISTORY_STEP as f64) as f32;
            self.history_write = (self.history_write + 1) % HISTORY_POINTS;
            self.history_filled = (self.history_filled + 1).min(HISTORY_POINTS);
            self.history_sum = 0.0;
            self.history_count = 0;
        }
    }

    /// Counts `samples` host samples; `true` when a frame is due (at [`PUBLISH_HZ`]).
    pub fn due(&mut self, samples: usize, sample_rate_hz: f64) -> bool {
        self.since_publish += samples;
        let every = (sample_rate_hz / PUBLISH_HZ).max(1.0) as usize;
        self.since_publish >= every
    }

    /// Publishes a frame: the last two periods of the watched voice (`None`: no voice sounds),
    /// started at a slip where one is found, and the operating points `points` of the sounding
    /// voices. No allocation.
    pub fn publish(
        &mut self,
        sample_rate_hz: f64,
        model: FrictionModel,
        watched: Option<Watched>,
        points: impl Iterator<Item = OperatingPoint>,
    ) {
        self.since_publish = 0;
        let sounding = watched.is_some();
        if !sounding && !self.was_sounding && self.serial > 0 {
            return;
        }
        self.was_sounding = sounding;
        self.serial += 1;
        let f0_hz = watched.map_or(0.0, |w| w.f0_hz);
        let period = if f0_hz > 0.0 {
            sample_rate_hz / f0_hz
        } else {
            0.0
        };
        let window = ((PERIODS * period).ceil() as usize).min(self.filled);
        // The ring's sample `back` samples before the newest (0 = the newest).
        let (ring, write) = (&self.ring, self.write);
        let at = |back: usize| ring[(write + RING_LEN - 1 - back) % RING_LEN];
        // Start at the latest stick → slip transition that leaves a whole window after it,
        // searched over one period (else the traces start where they fall).
        let mut start_back = window.saturating_sub(1);
        let search = (period.ceil() as usize).min(self.filled.saturating_sub(window + 1));
        for extra in 0..search {
            let back = window - 1 + extra;
            let now = at(back);
            let before = at(back + 1);
            if f64::from(before.v_rel.abs()) < STICK_M_PER_S
                && f64::from(now.v_rel.abs()) >= STICK_M_PER_S
            {
                start_back = back;
                break;
            }
        }
        let points_n = window.min(WAVE_POINTS);
        // The back buffer may hold an older frame: every field is written.
        let frame = self.input.input_buffer_mut();
        frame.serial = self.serial;
        frame.sample_rate_hz = sample_rate_hz as f32;
        frame.sounding = sounding;
        frame.f0_hz = f0_hz as f32;
        frame.model = model;
        frame.points = points_n;
        frame.window_s = (window as f64 / sample_rate_hz) as f32;
        frame.bow_velocity_m_per_s = watched.map_or(0.0, |w| w.bow_velocity_m_per_s) as f32;
        frame.bow_force_n = watched.map_or(0.0, |w| w.bow_force_n) as f32;
        for i in 0..points_n {
            // Point i of points_n, evenly over the window, oldest first.
            let offset = i * window / points_n.max(1);
            let s = at(start_back - offset.min(start_back));
            frame.v_string_m_per_s[i] = s.v_string;
            frame.bridge_force_n[i] = s.force;
            frame.v_rel_m_per_s[i] = s.v_rel;
            frame.friction_coefficient[i] = s.mu;
        }
        let h = self.history_filled;
        for i in 0..h {
            let k = (self.history_write + HISTORY_POINTS - h + i) % HISTORY_POINTS;
            frame.temperature_k[i] = self.history[k];
        }
        frame.temperature_len = h;
        frame.temperature_step_s = (HISTORY_STEP as f64 / sample_rate_hz) as f32;
        let mut n = 0;
        for (slot, p) in frame.points_of_voices.iter_mut().zip(points) {
            *slot = p;
            n += 1;
        }
        frame.point_count = n;
        self.input.publish();
        if let Some(notify) = &self.notify {
            notify();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: usize, period: usize) -> Frame {
        // A sawtooth-like record: sticking for 3/4 of the period, slipping for the rest.
        let phase = t % period;
        let slipping = phase >= 3 * period / 4;
        Frame {
            v_string_m_per_s: if slipping { -0.15 } else { 0.05 },
            v_rel_m_per_s: if slipping { -0.2 } else { 0.0 },
            bridge_force_n: phase as f64 / period as f64,
            friction_coefficient: if slipping { 0.3 } else { 0.5 },
            temperature_rise_k: t as f64,
            ..Frame::default()
        }
    }

    fn watched(f0_hz: f64) -> Option<Watched> {
        Some(Watched {
            f0_hz,
            bow_velocity_m_per_s: 0.05,
            bow_force_n: 0.3,
        })
    }

    #[test]
    fn the_viewer_sees_the_latest_complete_frame() {
        let (mut tap, mut viewer) = view_channel();
        assert_eq!(viewer.latest().serial, 0);
        assert!(!tap.watching());
        viewer.set_watching(true);
        assert!(tap.watching());
        let rate = 48_000.0;
        let period = 480; // 100 Hz
        let frames: Vec<Frame> = (0..4800).map(|t| frame(t, period)).collect();
        let point = OperatingPoint {
            force_n: 0.3,
            beta: 0.1,
            ..OperatingPoint::default()
        };
        nice_assert_no_alloc::assert_no_alloc(|| {
            tap.record(&frames[..2400]);
            tap.publish(
                rate,
                FrictionModel::Thermal,
                watched(100.0),
                [point].into_iter(),
            );
            tap.record(&frames[2400..]);
            tap.publish(
                rate,
                FrictionModel::Curve,
                watched(100.0),
                [point, point].into_iter(),
            );
        });
        // Two frames published: the viewer reads the second, whole.
        let f = viewer.latest().clone();
        assert_eq!(f.serial, 2);
        assert_eq!(f.model, FrictionModel::Curve);
        assert_eq!(f.point_count, 2);
        assert_eq!(f.points, 2 * period);
        assert!((f.window_s - 0.02).abs() < 1e-6);
        // The traces start at a slip.
        assert!(f.v_rel_m_per_s[0] < 0.0, "{}", f.v_rel_m_per_s[0]);
        // Each period slips a quarter of the time.
        let slipping = f.v_rel_m_per_s[..f.points]
            .iter()
            .filter(|&&v| v < 0.0)
            .count();
        assert_eq!(slipping, 2 * period / 4);
        // The temperature history: one mean per 64 samples, the newest last.
        assert_eq!(f.temperature_len, 4800 / HISTORY_STEP);
        let last = f.temperature_k[f.temperature_len - 1];
        assert!((f64::from(last) - (4800.0 - 32.5)).abs() < 1e-3, "{last}");
        // Nothing new: the same frame again.
        assert_eq!(viewer.latest().serial, 2);
    }

    #[test]
    fn a_long_period_shows_what_the_ring_holds_and_silence_is_published_once() {
        let (mut tap, mut viewer) = view_channel();
        let frames: Vec<Frame> = (0..1000).map(|t| frame(t, 400)).collect();
        tap.record(&frames);
        // 30 Hz at 768 kHz: two periods are 51 200 samples, only 1000 recorded.
        tap.publish(
            768_000.0,
            FrictionModel::Thermal,
            watched(30.0),
            std::iter::empty(),
        );
        let f = viewer.latest();
        assert_eq!(f.points, 1000);
        assert!(f.sounding);
        tap.publish(768_000.0, FrictionModel::Thermal, None, std::iter::empty());
        tap.publish(768_000.0, FrictionModel::Thermal, None, std::iter::empty());
        let f = viewer.latest();
        assert_eq!(f.serial, 2, "a silent frame once, then nothing");
        assert!(!f.sounding);
    }

    #[test]
    fn frames_are_due_at_the_refresh_rate() {
        let (mut tap, _viewer) = view_channel();
        let rate = 48_000.0;
        let mut blocks = 0;
        while !tap.due(64, rate) {
            blocks += 1;
        }
        // 48 000 / 60 = 800 samples: the 13th block of 64.
        assert_eq!(blocks, 12);
    }
}
