//! `rosin rt-check --through-plugin [PATH]`: the real-time harness driving the Rosin CLAP plugin
//! instead of the engine's voices, so that the figures cover the real adapter (nice-plug's CLAP
//! wrapper, the plugin's event handling, control grid, voice pool and gain stage).
//!
//! The bundle (`cargo xtask bundle rosin-plugin --release` writes `target/bundled/rosin.clap`) is
//! loaded with clack-host and instantiated and activated on this thread, which is the plugin's
//! main thread and the control thread. The audio processor returned by the activation is moved
//! to the audio thread (pinned to a core at `SCHED_FIFO`, paced at the block period, as in the
//! engine path), started there, and stopped there at the end of the run. Each block the audio
//! thread turns the control thread's state into CLAP events at time 0 and calls the plugin's
//! `process` once for `--block` samples, into preallocated stereo output buffers (no input):
//!
//! - automation: "Bow force", "Bow velocity" and "Bow position" parameter values, every block;
//!   the control thread maps its SI values to the plugin's controller positions with the same
//!   functions the plugin uses ([`rosin::expression`]);
//! - notes: `--voices` notes held at different pitches (chromatic from the open D, D3; beyond
//!   49 notes on further MIDI channels), one note replaced by another every 50 blocks;
//! - glides: every 20 blocks a per-note tuning expression moves one held note to another pitch
//!   without re-bowing it (the plugin's pitch change without a new stroke);
//! - instrument swaps, every `--swap-every` seconds, three kinds in turn: a change of the
//!   "Friction model" parameter (thermal ↔ friction curve, no new strings); a change of the
//!   "Instrument" parameter (cello D ↔ cello G: the plugin builds new strings on its builder
//!   thread and its audio thread takes them over from a wait-free queue, fading out and handing
//!   the old ones back); and a state load on the main thread while the audio thread plays (two
//!   states saved before the run, differing in the instrument, so a load is also a hand-over).
//!
//! The plugin's pool is fixed ([`Report::plugin_voice_capacity`], from CLAP's voice-info): more
//! notes than that steal the oldest, so the cost stops growing there. A "fault" is a block whose
//! `process` call failed or whose output holds a NaN, infinite or subnormal sample. `--preset`
//! does not apply: the plugin builds its own strings.
//!
//! The host implements CLAP's thread-check extension, as real hosts do. Without it nice-plug
//! 0.4.2 decides whether a parameter change comes from the main thread with
//! `std::thread::current()` (wrapper.rs, `is_main_thread`, marked FIXME there), which allocates
//! the first time it runs on a thread the plugin's own copy of `std` did not start: on the first
//! parameter event of the first `process` call RealtimeSanitizer then reports a `malloc` inside
//! nice-plug.
//!
//! With the `rtsan` feature, the whole block (event building, `process`, output check) runs inside
//! RealtimeSanitizer's real-time context, exactly as the engine path's block does. The plugin is
//! loaded with `dlopen` into the sanitized executable, whose interceptors (`malloc`,
//! `pthread_mutex_lock`, ...) are exported, so the plugin's calls bind to them too.

use crate::rtcheck::{
    become_audio_thread, AudioRun, BlockClock, BlockLog, BlockStats, Meter, Pacer, Pinning, Report,
    RunOptions, SpeedReference,
};
use crate::CliError;
use atomic_float::AtomicF64;
use clack_extensions::params::{ParamInfoBuffer, PluginParams};
use clack_extensions::state::PluginState;
use clack_extensions::thread_check::{HostThreadCheck, HostThreadCheckImpl};
use clack_extensions::voice_info::PluginVoiceInfo;
use clack_host::events::event_types::{
    NoteExpressionEvent, NoteExpressionType, NoteOffEvent, NoteOnEvent, ParamValueEvent,
};
use clack_host::events::Match;
use clack_host::prelude::*;
use rosin::{expression, FrictionModel, VoiceConfig};
use std::cell::Cell;
use std::ffi::{CStr, CString};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Where `cargo xtask bundle rosin-plugin --release` writes the CLAP bundle, relative to the
/// workspace root.
pub const DEFAULT_BUNDLE: &str = "target/bundled/rosin.clap";

/// The key of the lowest note: D3, the open string of the plugin's cello D.
const LOWEST_KEY: u16 = 50;
/// Keys used on each channel (D3 to D7).
const KEYS: usize = 49;
/// MIDI channels used once every key is held.
const CHANNELS: usize = 16;
/// Most notes that can be held at once at distinct (channel, key) pairs.
pub const MAX_NOTES: usize = KEYS * CHANNELS;
/// Note-on velocity: the plugin's reference velocity for its automatic bow (100 of 127).
const VELOCITY: f64 = 100.0 / 127.0;
/// Commands turned into events per block at most: well under nice-plug's preallocated input
/// event queue (1024 note events), so the wrapper never grows it; the rest wait a block.
const MAX_COMMANDS_PER_BLOCK: usize = 512;
/// Parameter events per block besides the commands (force, velocity, position).
const AUTOMATION_EVENTS: usize = 3;
/// The host's name, as the plugin sees it.
const HOST_NAME: &str = "rosin rt-check";

/// The host side of the instance: clack-host's handler types.
struct RtHost;

/// Host callbacks callable from any thread: only flags, so they are real-time safe.
struct HostShared {
    /// The plugin asked for `on_main_thread` to be called.
    callback_requested: AtomicBool,
}

impl SharedHandler<'_> for HostShared {
    /// Ignored: the harness changes no parameter that changes the plugin's latency (the
    /// instrument swaps keep the quality), and the plugin needs no restart for anything else.
    fn request_restart(&self) {}
    fn request_process(&self) {}
    fn request_callback(&self) {
        self.callback_requested.store(true, Ordering::Release);
    }
}

/// What the current thread is to the plugin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Neither of the two below.
    Other,
    /// The thread that instantiated the plugin (the control thread).
    Main,
    /// The thread that processes.
    Audio,
}

thread_local! {
    /// This thread's [`Role`]. Const-initialised and without a destructor, in the executable's
    /// static TLS: reading it never allocates, so the audio thread may ask.
    static ROLE: Cell<Role> = const { Cell::new(Role::Other) };
}

impl HostThreadCheckImpl for HostShared {
    fn is_main_thread(&self) -> bool {
        ROLE.with(Cell::get) == Role::Main
    }
    fn is_audio_thread(&self) -> bool {
        ROLE.with(Cell::get) == Role::Audio
    }
}

impl HostHandlers for RtHost {
    type Shared<'a> = HostShared;
    type MainThread<'a> = ();
    type AudioProcessor<'a> = ();

    fn declare_extensions(builder: &mut HostExtensions<Self>, _shared: &Self::Shared<'_>) {
        builder.register::<HostThreadCheck>();
    }
}

/// A message from the control thread to the audio thread (each becomes one CLAP event).
#[derive(Debug, Clone, Copy)]
enum Command {
    /// Note on or off.
    Note { note: Note, on: bool },
    /// Per-note tuning (semitones) of a held note: a pitch change without a new stroke.
    Tuning { note: Note, semitones: f64 },
    /// The friction-model parameter's new value; `swap`: an instrument swap (not the setting
    /// at the start).
    Model { value: f64, swap: bool },
    /// The instrument parameter's new value (an instrument swap).
    Instrument { value: f64 },
}

/// A note as CLAP addresses it.
#[derive(Debug, Clone, Copy)]
struct Note {
    /// Note id (unique in the run).
    id: u32,
    /// MIDI channel.
    channel: u16,
    /// MIDI key.
    key: u16,
}

impl Note {
    /// The note's CLAP address (port 0).
    fn pckn(self) -> Pckn {
        Pckn::new(0u16, self.channel, self.key, self.id)
    }
}

/// The notes the control thread holds: distinct pitches while there are free keys, then the
/// same keys on further channels.
struct Notes {
    /// Which (channel, key) pairs are held, `channel * KEYS + key index`.
    taken: Vec<bool>,
    /// Key index to start the next search from.
    cursor: usize,
    /// Next note id.
    next_id: u32,
}

impl Notes {
    /// No note held.
    fn new() -> Self {
        Self {
            taken: vec![false; MAX_NOTES],
            cursor: 0,
            next_id: 1,
        }
    }

    /// A new note at a free (channel, key): a key no channel holds if there is one. `None` if
    /// every pair is held.
    fn fresh(&mut self) -> Option<Note> {
        let key_free = |taken: &[bool], k: usize| (0..CHANNELS).all(|c| !taken[c * KEYS + k]);
        let slot = (0..KEYS)
            .map(|j| (self.cursor + j) % KEYS)
            .find(|&k| key_free(&self.taken, k))
            .or_else(|| {
                (0..MAX_NOTES)
                    .map(|j| (self.cursor + j) % MAX_NOTES)
                    .find(|&i| !self.taken[i])
            })?;
        self.taken[slot] = true;
        let (channel, k) = (slot / KEYS, slot % KEYS);
        self.cursor = (k + 1) % KEYS;
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1) & (i32::MAX as u32);
        Some(Note {
            id,
            channel: channel as u16,
            key: LOWEST_KEY + k as u16,
        })
    }

    /// Frees `note`'s (channel, key).
    fn release(&mut self, note: Note) {
        self.taken[note.channel as usize * KEYS + (note.key - LOWEST_KEY) as usize] = false;
    }
}

/// A parameter the harness automates: its CLAP id and range (nice-plug exposes continuous
/// parameters normalised, so this is [0, 1] for the three bow controls).
#[derive(Debug, Clone, Copy)]
struct Mapped {
    /// CLAP id.
    id: ClapId,
    /// The value at position 0.
    min: f64,
    /// The value at position 1.
    max: f64,
}

impl Mapped {
    /// The parameter value for controller position `x` ∈ [0, 1].
    fn value(&self, x: f64) -> f64 {
        self.min + x.clamp(0.0, 1.0) * (self.max - self.min)
    }
}

/// The plugin's parameters the harness drives.
#[derive(Debug, Clone, Copy)]
struct Params {
    /// "Bow force" (controller position, [`expression::bow_force_n`]).
    force: Mapped,
    /// "Bow velocity" (controller position, [`expression::bow_velocity_m_per_s`]).
    velocity: Mapped,
    /// "Bow position" (controller position, [`expression::beta`]).
    beta: Mapped,
    /// "Friction model".
    model: ClapId,
    /// Its values for the thermal model and the friction curve.
    model_values: [f64; 2],
    /// "Instrument".
    instrument: ClapId,
    /// Its values for the cello D and the cello G.
    instrument_values: [f64; 2],
}

/// Controls shared between the control and audio threads.
struct Shared {
    /// Bow force parameter value (already mapped for the plugin).
    force: AtomicF64,
    /// Bow velocity parameter value.
    velocity: AtomicF64,
    /// Bow position parameter value.
    beta: AtomicF64,
    /// Set by the audio thread when the run is over.
    stop: AtomicBool,
    /// Friction-model changes delivered to the plugin.
    swaps: AtomicU64,
    /// Note and tuning commands queued.
    commands: AtomicU64,
    /// Flood blocks delivered.
    floods: AtomicU64,
}

/// What the audio thread hands back at the end.
struct AudioResult {
    /// Block times, the speed reference and the wake-ups.
    run: AudioRun,
    /// Whether SCHED_FIFO was granted.
    realtime: bool,
    /// Whether the thread was pinned.
    pinned: bool,
    /// Blocks that failed or produced a non-finite or subnormal sample.
    faults: u64,
    /// The stopped processor, to be deactivated on the main thread.
    processor: StoppedPluginAudioProcessor<RtHost>,
}

/// The SI automation of the engine path at time `t` (s): force (N), speed (m/s), β.
fn automation(t: f64) -> (f64, f64, f64) {
    use std::f64::consts::PI;
    (
        0.3 * (1.0 + 0.5 * (2.0 * PI * 0.7 * t).sin()),
        0.08 + 0.04 * (2.0 * PI * 0.3 * t).sin(),
        0.1 + 0.03 * (2.0 * PI * 0.2 * t).sin(),
    )
}

/// Loads the bundle at `path` (input error if it is missing or not a CLAP plugin).
fn load_entry(path: &Path) -> Result<PluginEntry, CliError> {
    if !path.is_file() {
        return Err(CliError::input(format!(
            "{}: no such plugin bundle; build it with `cargo xtask bundle rosin-plugin --release`",
            path.display()
        )));
    }
    // SAFETY: loading a CLAP bundle runs its initialisers; the file is the user's plugin, which
    // is trusted as any host trusts the plugins it loads.
    unsafe { PluginEntry::load(path) }.map_err(|e| {
        CliError::input(format!(
            "{}: cannot load it as a CLAP plugin ({e}); rebuild it with `cargo xtask bundle rosin-plugin --release`",
            path.display()
        ))
    })
}

/// The id of the bundle's first plugin.
fn plugin_id(entry: &PluginEntry, path: &Path) -> Result<CString, CliError> {
    entry
        .get_plugin_factory()
        .and_then(|f| f.plugin_descriptors().next())
        .and_then(|d| d.id().map(CStr::to_owned))
        .ok_or_else(|| CliError::input(format!("{}: the bundle has no plugin", path.display())))
}

/// Finds the parameters the harness drives, by name. Asks only for indices below the count
/// (nice-plug 0.4.2 panics for index == count).
fn find_params(instance: &mut PluginInstance<RtHost>, path: &Path) -> Result<Params, CliError> {
    let ext = instance
        .plugin_shared_handle()
        .get_extension::<PluginParams>()
        .ok_or_else(|| {
            CliError::input(format!("{}: the plugin has no parameters", path.display()))
        })?;
    let handle = instance.plugin_handle();
    let mut found: [Option<Mapped>; 5] = [None; 5];
    const NAMES: [&str; 5] = [
        "Bow force",
        "Bow velocity",
        "Bow position",
        "Friction model",
        "Instrument",
    ];
    for i in 0..ext.count(&handle) {
        let mut buf = ParamInfoBuffer::new();
        let Some(info) = ext.get_info(&handle, i, &mut buf) else {
            continue;
        };
        if let Some(k) = NAMES.iter().position(|n| n.as_bytes() == info.name) {
            found[k] = Some(Mapped {
                id: info.id,
                min: info.min_value,
                max: info.max_value,
            });
        }
    }
    let get = |k: usize| {
        found[k].ok_or_else(|| {
            CliError::input(format!(
                "{}: the plugin has no parameter {:?}; is it Rosin?",
                path.display(),
                NAMES[k]
            ))
        })
    };
    let (force, velocity, beta, model, instrument) = (get(0)?, get(1)?, get(2)?, get(3)?, get(4)?);
    let value = |param: Mapped, text: &CStr| {
        ext.text_to_value(&handle, param.id, text).ok_or_else(|| {
            CliError::input(format!(
                "{}: a parameter does not know {text:?}; is it this version of Rosin?",
                path.display()
            ))
        })
    };
    let model_values = [value(model, c"Thermal")?, value(model, c"Friction curve")?];
    let instrument_values = [
        value(instrument, c"Cello D (Dominant)")?,
        value(instrument, c"Cello G")?,
    ];
    Ok(Params {
        force,
        velocity,
        beta,
        model: model.id,
        model_values,
        instrument: instrument.id,
        instrument_values,
    })
}

/// The plugin's state with friction model `model` (index in [`Params::model_values`]) and each
/// instrument of [`Params::instrument_values`], made on the inactive plugin's main thread by
/// setting the two parameters (`flush`) and saving. Leaves the plugin at the first instrument.
fn saved_states(
    instance: &mut PluginInstance<RtHost>,
    params: &Params,
    model: usize,
    path: &Path,
) -> Result<[Vec<u8>; 2], CliError> {
    let fail = |what: &str| CliError::other(format!("{}: {what}", path.display()));
    let shared = instance.plugin_shared_handle();
    let params_ext = shared
        .get_extension::<PluginParams>()
        .ok_or_else(|| fail("no parameter extension"))?;
    let state_ext = shared
        .get_extension::<PluginState>()
        .ok_or_else(|| fail("no state extension"))?;
    let set_instrument = |instance: &mut PluginInstance<RtHost>, i: usize| {
        let mut events = EventBuffer::with_capacity(2);
        events.push(&ParamValueEvent::new(
            0,
            params.model,
            Pckn::match_all(),
            params.model_values[model],
        ));
        events.push(&ParamValueEvent::new(
            0,
            params.instrument,
            Pckn::match_all(),
            params.instrument_values[i],
        ));
        let mut handle = instance
            .inactive_plugin_handle()
            .ok_or_else(|| fail("not inactive"))?;
        params_ext.flush(&mut handle, &events.as_input(), &mut OutputEvents::void());
        Ok::<_, CliError>(())
    };
    let mut states = [Vec::new(), Vec::new()];
    for (i, state) in states.iter_mut().enumerate() {
        set_instrument(instance, i)?;
        state_ext
            .save(&instance.plugin_handle(), state)
            .map_err(|_| fail("cannot save its state"))?;
    }
    set_instrument(instance, 0)?;
    Ok(states)
}

/// The friction model's index in [`Params::model_values`].
fn model_index(model: FrictionModel) -> usize {
    match model {
        FrictionModel::Thermal => 0,
        FrictionModel::Curve => 1,
    }
}

/// The real-time run through the plugin at `path`, starting with friction model `model`.
pub fn measure(
    path: &Path,
    model: FrictionModel,
    options: &RunOptions,
) -> Result<Report, CliError> {
    if options.voices > MAX_NOTES {
        return Err(CliError::input(format!(
            "--voices {}: at most {MAX_NOTES} notes can be held through the plugin",
            options.voices
        )));
    }
    ROLE.with(|r| r.set(Role::Main));
    let entry = load_entry(path)?;
    let id = plugin_id(&entry, path)?;
    let host = HostInfo::new(HOST_NAME, "Rosin", "", env!("CARGO_PKG_VERSION"))
        .map_err(|e| CliError::other(format!("host info: {e}")))?;
    let mut instance = PluginInstance::<RtHost>::new(
        |_| HostShared {
            callback_requested: AtomicBool::new(false),
        },
        |_| (),
        &entry,
        &id,
        &host,
    )
    .map_err(|e| CliError::other(format!("{}: cannot instantiate: {e}", path.display())))?;
    let result = run_instance(&mut instance, path, model, options);
    drop(instance); // before the entry (the library) goes
    drop(entry);
    result
}

/// Activates `instance`, runs the audio and control threads, deactivates it.
fn run_instance(
    instance: &mut PluginInstance<RtHost>,
    path: &Path,
    model: FrictionModel,
    options: &RunOptions,
) -> Result<Report, CliError> {
    let RunOptions {
        rate,
        block,
        voices,
        seconds,
        swap_every_s,
        flood_every_s,
        spin,
        self_test,
    } = *options;
    let params = find_params(instance, path)?;
    let states = saved_states(instance, &params, model_index(model), path)?;
    let state_ext = instance
        .plugin_shared_handle()
        .get_extension::<PluginState>()
        .expect("checked by saved_states");
    let stopped = instance
        .activate(
            |_, _| (),
            PluginAudioConfiguration {
                sample_rate: rate,
                min_frames_count: block as u32,
                max_frames_count: block as u32,
            },
        )
        .map_err(|e| CliError::other(format!("{}: cannot activate: {e}", path.display())))?;
    let capacity = instance
        .plugin_shared_handle()
        .get_extension::<PluginVoiceInfo>()
        .and_then(|ext| ext.get(&instance.plugin_handle()))
        .map(|info| info.voice_capacity);

    let period = Duration::from_secs_f64(block as f64 / rate);
    let blocks = ((seconds * rate) / block as f64).ceil() as usize;
    let (force, velocity, beta) = automation(0.0);
    let shared = Arc::new(Shared {
        force: AtomicF64::new(params.force.value(expression::unit_from_bow_force_n(force))),
        velocity: AtomicF64::new(
            params
                .velocity
                .value(expression::unit_from_bow_velocity(velocity)),
        ),
        beta: AtomicF64::new(params.beta.value(expression::unit_from_beta(beta))),
        stop: AtomicBool::new(false),
        swaps: AtomicU64::new(0),
        commands: AtomicU64::new(0),
        floods: AtomicU64::new(0),
    });
    let queue = 2 * voices + 256;
    let (mut cmd_tx, cmd_rx) = rtrb::RingBuffer::<Command>::new(queue);
    let (meter_tx, mut meter_rx) = rtrb::RingBuffer::<Meter>::new(4096);
    // The starting model and every held note, delivered in the first blocks.
    let mut model_now = model_index(model);
    let _ = cmd_tx.push(Command::Model {
        value: params.model_values[model_now],
        swap: false,
    });
    let mut notes = Notes::new();
    let mut held: Vec<Note> = Vec::with_capacity(voices);
    for _ in 0..voices {
        let note = notes.fresh().expect("voices ≤ MAX_NOTES");
        held.push(note);
        if cmd_tx.push(Command::Note { note, on: true }).is_ok() {
            shared.commands.fetch_add(1, Ordering::Relaxed);
        }
    }
    let pinning = Pinning::plan();
    let audio_core = pinning.audio;

    let reference = SpeedReference::new(
        &VoiceConfig {
            model,
            ..VoiceConfig::default()
        },
        rate,
        block,
    )?;
    let audio_thread = AudioThread {
        stopped,
        reference,
        params,
        shared: Arc::clone(&shared),
        commands: cmd_rx,
        meters: meter_tx,
        core: audio_core,
        block,
        blocks,
        period,
        flood_blocks: (flood_every_s / period.as_secs_f64()).round() as usize,
        spin,
        self_test,
    };
    let audio = std::thread::Builder::new()
        .name("rosin-audio".into())
        .spawn(move || audio_thread.run())
        .map_err(|e| CliError::other(format!("cannot start the audio thread: {e}")))?;

    // The control thread is this one, also the plugin's main thread.
    let control_pinned = pinning.control.is_some_and(core_affinity::set_for_current);
    let mut meters = 0u64;
    let mut loudest = 0.0f32;
    let mut k = 0u64;
    let started = Instant::now();
    let swap_blocks = (swap_every_s / period.as_secs_f64()).round() as u64;
    let mut swap_count = 0u64;
    let mut instrument_now = 0;
    const TUNINGS: [f64; 3] = [2.0, -1.0, 0.0];
    while !shared.stop.load(Ordering::Acquire) && !audio.is_finished() {
        k += 1;
        let (force, velocity, beta) = automation(started.elapsed().as_secs_f64());
        let s = &shared;
        s.force.store(
            params.force.value(expression::unit_from_bow_force_n(force)),
            Ordering::Relaxed,
        );
        s.velocity.store(
            params
                .velocity
                .value(expression::unit_from_bow_velocity(velocity)),
            Ordering::Relaxed,
        );
        s.beta.store(
            params.beta.value(expression::unit_from_beta(beta)),
            Ordering::Relaxed,
        );
        // Every 50 blocks one note stops and another, at a pitch not held, starts.
        if k % 50 == 0 && cmd_tx.slots() >= 2 {
            let i = (k / 50) as usize % voices;
            if let Some(note) = notes.fresh() {
                let old = std::mem::replace(&mut held[i], note);
                notes.release(old);
                let _ = cmd_tx.push(Command::Note {
                    note: old,
                    on: false,
                });
                let _ = cmd_tx.push(Command::Note { note, on: true });
                s.commands.fetch_add(2, Ordering::Relaxed);
            }
        }
        // Glides in between: a held note retuned without a new stroke.
        if k % 20 == 0 {
            let note = held[(k / 20) as usize % voices];
            let semitones = TUNINGS[(k / 20) as usize % TUNINGS.len()];
            if cmd_tx.push(Command::Tuning { note, semitones }).is_ok() {
                s.commands.fetch_add(1, Ordering::Relaxed);
            }
        }
        // Instrument swaps (the first one half an interval in), three kinds in turn.
        if swap_blocks > 0 && k % swap_blocks == swap_blocks / 2 {
            match swap_count % 3 {
                // The other friction model.
                0 => {
                    let other = 1 - model_now;
                    let cmd = Command::Model {
                        value: params.model_values[other],
                        swap: true,
                    };
                    if cmd_tx.push(cmd).is_ok() {
                        model_now = other;
                        swap_count += 1;
                    }
                }
                // The other instrument: new strings, handed over inside the plugin.
                1 => {
                    let other = 1 - instrument_now;
                    let cmd = Command::Instrument {
                        value: params.instrument_values[other],
                    };
                    if cmd_tx.push(cmd).is_ok() {
                        instrument_now = other;
                        swap_count += 1;
                    }
                }
                // A state load on this (the main) thread while the audio thread plays: the
                // other instrument, and the starting friction model.
                _ => {
                    let other = 1 - instrument_now;
                    let mut reader = &states[other][..];
                    state_ext
                        .load(&instance.plugin_handle(), &mut reader)
                        .map_err(|_| {
                            CliError::other(format!(
                                "{}: a saved state did not load",
                                path.display()
                            ))
                        })?;
                    instrument_now = other;
                    model_now = model_index(model);
                    swap_count += 1;
                    s.swaps.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        if instance.access_shared_handler(|h| h.callback_requested.swap(false, Ordering::AcqRel)) {
            instance.call_on_main_thread_callback();
        }
        while let Ok(m) = meter_rx.pop() {
            meters += 1;
            loudest = loudest.max(m.peak);
        }
        std::thread::sleep(period);
    }
    let audio = audio
        .join()
        .map_err(|_| CliError::other("the audio thread panicked"))?;
    let AudioResult {
        mut run,
        realtime,
        pinned,
        faults,
        processor,
    } = match audio {
        Ok(r) => r,
        Err((msg, processor)) => {
            instance.deactivate(processor);
            return Err(CliError::other(format!("{}: {msg}", path.display())));
        }
    };
    instance.deactivate(processor);
    while let Ok(m) = meter_rx.pop() {
        meters += 1;
        loudest = loudest.max(m.peak);
    }
    if !(loudest > 0.0) || !loudest.is_finite() {
        return Err(CliError::other(format!(
            "{}: the plugin produced no sound (peak {loudest})",
            path.display()
        )));
    }
    let stats = BlockStats::of(&mut run.nanos, period);
    Ok(Report {
        sample_rate: rate,
        block,
        voices,
        model: model.name(),
        stats,
        realtime_priority: realtime,
        max_voices: None,
        pinned: pinned && (control_pinned || pinning.control.is_none()),
        pinning: pinning.describe(pinned, control_pinned),
        wakeup: run.wakeup,
        cpu_time: run.cpu,
        speed: run.speed,
        trials_per_step: None,
        swaps: shared.swaps.load(Ordering::Relaxed),
        floods: shared.floods.load(Ordering::Relaxed),
        commands: shared.commands.load(Ordering::Relaxed),
        meters,
        faults,
        peak: loudest,
        through_plugin: Some(path.display().to_string()),
        plugin_voice_capacity: capacity,
    })
}

/// Parameter values, and separately note events, in one flood block.
const FLOOD_EVENTS: usize = 4096;
/// The MIDI channel of the flood's notes (the held notes start on channel 0).
const FLOOD_CHANNEL: u16 = 15;

/// Appends a flood to `events` (in time order, no allocation: the buffer has room for it):
/// [`FLOOD_EVENTS`] parameter values at time 0, the automated parameters at their current
/// values over and over, then 2048 notes on channel 15 (keys 36–95), each started and ended
/// within the block.
fn push_flood(events: &mut EventBuffer, params: &Params, s: &Shared, block: usize) {
    let automated = [
        (params.force.id, &s.force),
        (params.velocity.id, &s.velocity),
        (params.beta.id, &s.beta),
    ];
    for i in 0..FLOOD_EVENTS {
        let (id, v) = automated[i % automated.len()];
        let value = v.load(Ordering::Relaxed);
        events.push(&ParamValueEvent::new(0, id, Pckn::match_all(), value));
    }
    let pairs = FLOOD_EVENTS / 2;
    for i in 0..pairs {
        let on = (i * block / pairs) as u32;
        let off = (on + 1).min(block as u32 - 1);
        let key = 36 + (i % 60) as u16;
        let pckn = Pckn::new(0u16, FLOOD_CHANNEL, key, Match::All);
        events.push(&NoteOnEvent::new(on, pckn, VELOCITY));
        events.push(&NoteOffEvent::new(off, pckn, 0.0));
    }
}

/// What the audio thread ends with: its results, or an error and the processor to deactivate.
type AudioOutcome = Result<AudioResult, (String, StoppedPluginAudioProcessor<RtHost>)>;

/// Everything the audio thread owns.
struct AudioThread {
    /// The activated plugin's processor, started on the audio thread.
    stopped: StoppedPluginAudioProcessor<RtHost>,
    /// The parameters it drives.
    params: Params,
    /// Controls from the control thread.
    shared: Arc<Shared>,
    /// Commands from the control thread.
    commands: rtrb::Consumer<Command>,
    /// Meter records to the control thread.
    meters: rtrb::Producer<Meter>,
    /// The core to pin to.
    core: Option<core_affinity::CoreId>,
    /// Block size (samples).
    block: usize,
    /// Blocks to process.
    blocks: usize,
    /// Block period.
    period: Duration,
    /// Blocks between flood blocks (0: none).
    flood_blocks: usize,
    /// Spin instead of sleeping between blocks.
    spin: bool,
    /// Deliberately allocate in the real-time section (RTSan self-test).
    self_test: bool,
    /// One engine voice timed alone before and after the run (the machine's speed).
    reference: SpeedReference,
}

impl AudioThread {
    /// The audio thread: pinned, at SCHED_FIFO where permitted, paced at the block period, one
    /// `process` call per block, timed as the engine path times its blocks.
    fn run(self) -> AudioOutcome {
        let AudioThread {
            stopped,
            params,
            shared: s,
            commands: mut cmd_rx,
            meters: mut meter_tx,
            core,
            block,
            blocks,
            period,
            flood_blocks,
            spin,
            self_test,
            mut reference,
        } = self;
        ROLE.with(|r| r.set(Role::Audio));
        let (pinned, realtime) = become_audio_thread(core);
        // Started here: the audio thread is the one that processes.
        let mut processor = match stopped.start_processing() {
            Ok(p) => p,
            Err(e) => {
                s.stop.store(true, Ordering::Release);
                let msg = format!("the plugin did not start processing: {e}");
                return Err((msg, e.into_stopped_processor()));
            }
        };
        let event_capacity = MAX_COMMANDS_PER_BLOCK + AUTOMATION_EVENTS + 2 * FLOOD_EVENTS;
        let mut channels = [vec![0.0f32; block], vec![0.0f32; block]];
        let mut ports = AudioPorts::with_capacity(2, 1);
        let mut events = EventBuffer::with_capacity(event_capacity);
        // Room for a note end per event, plus the ends the plugin deferred.
        let mut out_events = EventBuffer::with_capacity(event_capacity + 256);
        let mut faults = 0u64;
        let mut steady_time = 0u64;
        let mut log = BlockLog::start(blocks, &mut reference);
        let mut pacer = Pacer::new(period, spin, blocks);
        for k in 0..blocks {
            let clock = BlockClock::start();
            events.clear();
            out_events.clear();
            // A flood block (the first half an interval in, away from the swaps' phase).
            if flood_blocks > 0 && k % flood_blocks == flood_blocks / 4 {
                push_flood(&mut events, &params, &s, block);
                s.floods.fetch_add(1, Ordering::Relaxed);
            }
            for (id, v) in [
                (params.force.id, &s.force),
                (params.velocity.id, &s.velocity),
                (params.beta.id, &s.beta),
            ] {
                let value = v.load(Ordering::Relaxed);
                events.push(&ParamValueEvent::new(0, id, Pckn::match_all(), value));
            }
            for _ in 0..MAX_COMMANDS_PER_BLOCK {
                let Ok(cmd) = cmd_rx.pop() else { break };
                match cmd {
                    Command::Note { note, on: true } => {
                        events.push(&NoteOnEvent::new(0, note.pckn(), VELOCITY));
                    }
                    Command::Note { note, on: false } => {
                        events.push(&NoteOffEvent::new(0, note.pckn(), 0.0));
                    }
                    Command::Tuning { note, semitones } => {
                        events.push(&NoteExpressionEvent::new(
                            0,
                            note.pckn(),
                            NoteExpressionType::Tuning,
                            semitones,
                        ));
                    }
                    Command::Model { value, swap } => {
                        let id = params.model;
                        events.push(&ParamValueEvent::new(0, id, Pckn::match_all(), value));
                        s.swaps.fetch_add(u64::from(swap), Ordering::Relaxed);
                    }
                    Command::Instrument { value } => {
                        let id = params.instrument;
                        events.push(&ParamValueEvent::new(0, id, Pckn::match_all(), value));
                        s.swaps.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            let status = {
                let [left, right] = &mut channels;
                let mut outputs = ports.with_output_buffers([AudioPortBuffer {
                    latency: 0,
                    channels: AudioPortBufferType::f32_output_only([
                        left.as_mut_slice(),
                        right.as_mut_slice(),
                    ]),
                }]);
                processor.process(
                    &InputAudioBuffers::empty(),
                    &mut outputs,
                    &events.as_input(),
                    &mut out_events.as_output(),
                    Some(steady_time),
                    None,
                )
            };
            steady_time += block as u64;
            let mut peak = 0.0f32;
            let mut bad = status.is_err();
            for x in channels.iter().flatten() {
                let a = x.abs();
                bad |= !a.is_finite() || (a != 0.0 && a < f32::MIN_POSITIVE);
                peak = peak.max(a);
            }
            faults += u64::from(bad);
            log.record(k, clock.stop(self_test));
            let _ = meter_tx.push(Meter { peak });
            pacer.wait();
        }
        let run = log.finish(&mut reference, pacer.wakeups());
        s.stop.store(true, Ordering::Release);
        Ok(AudioResult {
            run,
            realtime,
            pinned,
            faults,
            processor: processor.stop_processing(),
        })
    }
}
