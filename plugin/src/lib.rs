//! Rosin as a CLAP/VST3 instrument: a thin adapter from nice-plug to the [`rosin`] engine.
//!
//! - [`params`]: parameters, ids, display units; [`format`](mod@format): value ↔ text.
//! - [`controllers`]: MIDI channel state and the default controller map (documented there).
//! - [`voices`]: the fixed pool of 16 voices, note allocation, legato; [`slot`]: one voice and
//!   its note (stroke, glide, vibrato, per-note expression → engine controls); [`notes`]: note ids,
//!   wildcard patterns, the legato note stack.
//! - [`factory`]: the factory presets (instrument plus bowing) as plugin states and VST3 preset
//!   files.
//! - `clap_export`: the CLAP entry ([`clap_entry`]) built on nice-plug's public wrapper API, with
//!   Rosin's plugin factory and the plugin's `clap.preset-load` extension; `preset_discovery`:
//!   CLAP's preset-discovery factory, which lists the factory presets to CLAP hosts;
//!   [`remote_controls`]: the remote-control pages of a controller's eight knobs.
//! - [`envelope`]: the automatic bow stroke; [`strings`]: building the voices from the
//!   instrument presets; [`handover`]: the builder thread and the hand-over of new voices.
//! - `runtime`: the running instrument (pool, channels, control grid, gain ramp); [`body`]: the
//!   instrument body on the sum of the voices, and its mix.
//! - [`tuning`]: where a key's pitch comes from (12-TET, a Scala scale, MTS-ESP) and the
//!   lock-free hand-over of a key table to the audio thread; [`scala`]: `.scl`/`.kbm` files
//!   into key tables; [`mts`]: the MTS-ESP client, `libMTS.so` opened at run time.
//! - [`editor`]: the editor (egui): controls, live views of the bow and the string
//!   ([`editor::view`], published by the audio thread while an editor is open), an on-screen
//!   keyboard and bowing pad ([`editor::play`], whose notes take the host's note path).
//! - [`standalone`]: the hook of the `rosin-standalone` binary (drone note, `--scala` tuning,
//!   sample count); unused in a plugin loaded by a host.
//!
//! Processing follows NIH-plug's `poly_mod_synth`: the host buffer is split at note events and
//! on a grid of [`BLOCK_LEN`] samples counted from activation, and the controls of every voice
//! are set with [`rosin::Voice::set_controls`] at each split that is an event or a grid point.
//! Because control updates never happen at the host's own buffer boundaries, the output does not
//! depend on how the host cuts its buffers. Nothing is allocated in `process` or `reset`.
//!
//! Changing the instrument, the quality or an "Advanced" parameter needs new voices. They are
//! built on the plugin's builder thread and handed to the audio thread through a wait-free queue
//! ([`handover`]); the old voices go back the same way to be dropped there. If the new voices
//! have another latency (another quality), the plugin asks the host to restart it so that it can
//! report the new latency (CLAP and VST3 allow latency changes only on activation).

pub mod body;
mod clap_export;
pub mod controllers;
pub mod editor;
pub mod envelope;
pub mod factory;
pub mod format;
pub mod handover;
pub mod keyswitch;
pub mod mts;
pub mod note_names;
pub mod notes;
pub mod params;
mod preset_discovery;
pub mod remote_controls;
mod runtime;
pub mod scala;
pub mod slot;
pub mod standalone;
pub mod strings;
pub mod sympathetic;
pub mod tuning;
pub mod voices;
pub mod vst3_entry;

use handover::{AudioEnds, Builder};
use nice_plug::midi::{Channel, Key, VoiceID};
use nice_plug::prelude::*;
use params::{RosinParams, VoiceMode};
use runtime::Runtime;
use std::sync::Arc;
use strings::BuildKey;
use voices::{NoteId, MAX_STACK, MAX_VOICES};

pub use voices::BLOCK_LEN;
/// Notes whose end is reported at the start of the next `process` call (after a `reset`).
const PENDING_CAPACITY: usize = MAX_VOICES + MAX_STACK;

/// The plugin.
pub struct Rosin {
    params: Arc<RosinParams>,
    runtime: Option<Runtime>,
    pending_ended: [Option<NoteId>; PENDING_CAPACITY],
    restart_requested: bool,
    /// The latency last reported to the host (host samples).
    latency_samples: u32,
    /// The builder thread (started on the first activation) and the audio thread's queue ends;
    /// `None` if the thread could not be started (changes then wait for a restart).
    builder: Option<Builder>,
    handover: Option<AudioEnds>,
    voice_mode: VoiceMode,
    /// The standalone binary's session (drone, counters); `None` in a plugin loaded by a host.
    session: Option<&'static standalone::Session>,
    /// Whether the standalone's drone note has started since the last reset.
    drone_started: bool,
    /// The audio thread's end of the editor's view (records only while an editor is open).
    tap: editor::view::Tap,
    /// Notes played in the editor.
    editor_notes: editor::play::NoteReceiver,
    /// The editor's ends (view, notes), taken by [`Plugin::editor`].
    editor_parts: Option<editor::Parts>,
}

impl Default for Rosin {
    fn default() -> Self {
        let params = Arc::new(RosinParams::default());
        vst3_entry::made(&params);
        // The standalone's `--scala` tuning (none in a plugin loaded by a host).
        if let Some(session) = standalone::session() {
            session.tune(&params);
        }
        let (tap, editor_notes, editor_parts) = editor::parts(&params);
        Self {
            params,
            tap,
            editor_notes,
            editor_parts: Some(editor_parts),
            runtime: None,
            pending_ended: [None; PENDING_CAPACITY],
            restart_requested: false,
            latency_samples: 0,
            builder: None,
            handover: None,
            voice_mode: VoiceMode::Poly,
            session: standalone::session(),
            drone_started: false,
        }
    }
}

/// Tells the host that `note` ended, `timing` samples into the buffer. A full host queue loses
/// the message (the host then learns it at its next voice-info query).
fn send_ended(context: &mut impl ProcessContext<Rosin>, timing: u32, note: NoteId) {
    let _ = context.try_send_event(NoteEvent::VoiceTerminated {
        timing,
        voice_id: note.voice_id.map_or(VoiceID::Wildcard, VoiceID::ID),
        channel: Channel::Number(note.channel),
        key: Key::Number(note.key),
    });
}

impl Rosin {
    /// Queues `note` to be reported as ended at the next `process` call.
    fn defer_ended(pending: &mut [Option<NoteId>; PENDING_CAPACITY], note: NoteId) {
        if let Some(slot) = pending.iter_mut().find(|p| p.is_none()) {
            *slot = Some(note);
        }
    }
}

impl Plugin for Rosin {
    const NAME: &'static str = "Rosin";
    const VENDOR: &'static str = "Rosin";
    const URL: &'static str = "";
    const EMAIL: &'static str = "";
    const VERSION: &'static str = env!("CARGO_PKG_VERSION");

    const AUDIO_IO_LAYOUTS: &'static [AudioIOLayout] = &[
        AudioIOLayout {
            main_input_channels: None,
            main_output_channels: NonZeroU32::new(2),
            ..AudioIOLayout::const_default()
        },
        AudioIOLayout {
            main_input_channels: None,
            main_output_channels: NonZeroU32::new(1),
            ..AudioIOLayout::const_default()
        },
    ];

    const MIDI_INPUT: MidiConfig = MidiConfig::MidiCCs;
    /// Room for the events of one host buffer before nice-plug's wrapper has to allocate on the
    /// audio thread (default 1024). A VST3 host that sets every parameter at once sends 2080
    /// MIDI pseudo-parameter changes plus Rosin's own; CLAP and VST3 hosts may send thousands of
    /// note events. 16384 takes 4096 parameter changes and 4096 note events in one block with
    /// room to spare (tested in `tests/flood.rs`); the buffers count in the measured instance
    /// memory (`tests/memory.rs`).
    const INPUT_EVENT_CAPACITY: usize = 16384;
    const SAMPLE_ACCURATE_AUTOMATION: bool = true;

    type Editor = editor::RosinEditor;
    type SysExMessage = ();
    type BackgroundTask = ();

    fn params(&self) -> Arc<dyn Params> {
        self.params.clone()
    }

    fn editor(&mut self, _async_executor: AsyncExecutor<Self>) -> Option<Self::Editor> {
        // The standalone opens its window only when asked (`--editor`).
        if self.session.is_some_and(|s| !s.editor_wanted()) {
            return None;
        }
        self.editor_parts.take().and_then(editor::create)
    }

    fn activate(
        &mut self,
        _audio_io_layout: &AudioIOLayout,
        buffer_config: &BufferConfig,
        context: &mut impl ActivateContext<Self>,
    ) -> bool {
        if let Some(session) = self.session {
            session.record_activation();
        }
        if self.builder.is_none() {
            if let Ok((builder, ends)) = Builder::spawn(self.params.clone()) {
                self.builder = Some(builder);
                self.handover = Some(ends);
            }
        }
        // Strings in flight were built for the previous activation.
        if let Some(ends) = self.handover.as_mut() {
            ends.discard_incoming();
        }
        let rate = f64::from(buffer_config.sample_rate);
        let key = BuildKey::from_params(&self.params, rate);
        if self.runtime.as_ref().is_none_or(|r| r.built != key) {
            match strings::build_pool(&key) {
                Ok(pool) => {
                    if let Some(old) = self.runtime.as_mut() {
                        old.pool
                            .reset(&mut |n| Self::defer_ended(&mut self.pending_ended, n));
                    }
                    self.runtime = Some(Runtime::new(pool, key, &self.params));
                }
                Err(_) => return false,
            }
        }
        self.restart_requested = false;
        if let Some(rt) = &self.runtime {
            self.latency_samples = rt.pool.latency_samples().round() as u32;
            context.set_latency_samples(self.latency_samples);
            if let Some(builder) = &self.builder {
                builder.activated(rt.built);
            }
        }
        context.set_current_voice_capacity(MAX_VOICES as u32);
        true
    }

    fn deactivate(&mut self) {
        if let Some(builder) = &self.builder {
            builder.deactivated();
        }
    }

    fn reset(&mut self) {
        self.drone_started = false;
        for p in [
            &self.params.force,
            &self.params.velocity,
            &self.params.beta,
            &self.params.vibrato_rate_hz,
            &self.params.vibrato_depth_cents,
            &self.params.attack_ms,
            &self.params.release_ms,
            &self.params.glide_ms,
            &self.params.gain_db,
            &self.params.sympathetic,
        ] {
            p.smoothed.reset(p.value());
        }
        let pending = &mut self.pending_ended;
        if let Some(rt) = self.runtime.as_mut() {
            rt.reset(&self.params, &mut |n| Self::defer_ended(pending, n));
        }
    }

    fn process(
        &mut self,
        buffer: &mut Buffer,
        _aux: &mut AuxiliaryBuffers,
        context: &mut impl ProcessContext<Self>,
    ) -> ProcessStatus {
        if let Some(session) = self.session {
            session.record_samples(buffer.samples());
        }
        for note in self.pending_ended.iter_mut().filter_map(Option::take) {
            send_ended(context, 0, note);
        }
        let params = self.params.clone();
        let Some(rt) = self.runtime.as_mut() else {
            for channel in buffer.as_slice() {
                channel.fill(0.0);
            }
            return ProcessStatus::Normal;
        };
        // Without the builder thread, new strings wait for the next activation.
        if self.handover.is_none()
            && !self.restart_requested
            && rt.built.differs_from_params(&params)
        {
            self.restart_requested = true;
            context.request_restart();
        }
        let mode = params.voice_mode.value();
        if mode != self.voice_mode {
            self.voice_mode = mode;
            let capacity = match mode {
                VoiceMode::Poly => MAX_VOICES as u32,
                VoiceMode::MonoLegato => 1,
            };
            context.set_current_voice_capacity(capacity);
        }

        let num_samples = buffer.samples();
        let outputs = buffer.as_slice();
        let mut next_event = context.next_event();
        let mut block_start = 0;
        let mut mix = [0.0f32; BLOCK_LEN];
        while block_start < num_samples {
            let grid_offset = (rt.position % BLOCK_LEN as u64) as usize;
            let to_grid = BLOCK_LEN - grid_offset;
            let mut block_end = (block_start + to_grid).min(num_samples);
            let event_now = next_event
                .as_ref()
                .is_some_and(|e| e.timing() as usize <= block_start);
            // Notes from the editor are taken at the start of the buffer.
            let editor_now = block_start == 0 && self.editor_notes.pending();
            let update = grid_offset == 0 || event_now || editor_now;
            let timing = block_start as u32;
            if update {
                rt.advance(&params, &mut |n| send_ended(context, timing, n));
                let swapped = self.handover.as_mut().is_some_and(|ends| rt.exchange(ends));
                if swapped
                    && rt.pool.latency_samples().round() as u32 != self.latency_samples
                    && !self.restart_requested
                {
                    // Reported on the restart's activation (the strings are kept).
                    self.restart_requested = true;
                    context.request_restart();
                }
                // Standalone hook: the drone note (see `standalone`).
                if let Some(drone) = self.session.and_then(standalone::Session::drone) {
                    let start = !self.drone_started;
                    self.drone_started = true;
                    standalone::hold_drone(rt, drone, start, &mut |n| {
                        send_ended(context, timing, n)
                    });
                }
            }
            while let Some(event) = next_event {
                let t = event.timing() as usize;
                if t <= block_start {
                    rt.handle(event, &mut |n| send_ended(context, timing, n));
                    next_event = context.next_event();
                } else {
                    if t < block_end {
                        block_end = t;
                    }
                    break;
                }
            }
            if editor_now {
                while let Some(note) = self.editor_notes.pop() {
                    rt.handle(note.event(), &mut |n| send_ended(context, timing, n));
                }
            }
            if update {
                rt.apply(to_grid);
            }

            let len = block_end - block_start;
            let block = &mut mix[..len];
            rt.render(block, Some(&mut self.tap));
            for channel in outputs.iter_mut() {
                channel[block_start..block_end].copy_from_slice(block);
            }
            block_start = block_end;
        }
        // Events past the end of the buffer (a misbehaving host) are applied now.
        while let Some(event) = next_event {
            let end = num_samples.saturating_sub(1) as u32;
            rt.handle(event, &mut |n| send_ended(context, end, n));
            next_event = context.next_event();
        }

        // While the editor is open its keyboard and pad may send notes at any time: the host
        // is asked to keep processing.
        if rt.pool.active_count() > 0 || rt.body_ringing() || self.tap.watching() {
            ProcessStatus::KeepAlive
        } else {
            ProcessStatus::Normal
        }
    }
}

impl ClapPlugin for Rosin {
    const CLAP_ID: &'static str = "org.rosin.bowed-string";
    const CLAP_DESCRIPTION: Option<&'static str> =
        Some("A physically modelled bowed string with Woodhouse's thermal friction model");
    const CLAP_MANUAL_URL: Option<&'static str> = None;
    const CLAP_SUPPORT_URL: Option<&'static str> = None;
    const CLAP_FEATURES: &'static [ClapFeature] = &[
        ClapFeature::Instrument,
        ClapFeature::Synthesizer,
        ClapFeature::Stereo,
    ];
    const CLAP_POLY_MODULATION_CONFIG: Option<PolyModulationConfig> = Some(PolyModulationConfig {
        max_voice_capacity: MAX_VOICES as u32,
        // A key played again on its channel re-bows the same string (its old note ends).
        supports_overlapping_voices: false,
    });

    fn remote_controls(&self, context: &mut impl RemoteControlsContext) {
        remote_controls::define_pages(&self.params, context);
    }
}

impl Vst3Plugin for Rosin {
    const VST3_CLASS_ID: [u8; 16] = *b"RosinBowedString";
    const VST3_SUBCATEGORIES: &'static [Vst3SubCategory] =
        &[Vst3SubCategory::Instrument, Vst3SubCategory::Synth];
}

/// The CLAP entry point, for hosts and for the in-process tests: nice-plug's CLAP wrapper behind
/// Rosin's own plugin factory, plus the preset-discovery factory (module `preset_discovery`) and
/// the `clap.preset-load` extension (module `clap_export`).
#[no_mangle]
#[used]
#[allow(non_upper_case_globals)]
pub static clap_entry: nice_plug::wrapper::clap::clap_plugin_entry = clap_export::ENTRY;
