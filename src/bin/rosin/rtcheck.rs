//! `rosin rt-check`: the headless real-time harness.
//!
//! An audio thread, pinned to one core at real-time priority where the system allows it, renders
//! N voices block by block, paced at the block period. A control thread on the other core drives
//! it the way a host and a player would: parameter automation through atomics every block, note
//! on/off and legato glides through a wait-free queue, instrument swaps (a whole voice pool built
//! off the audio thread, handed over through a wait-free queue, the old pool handed back to be
//! dropped by the control thread), and a reader draining the audio thread's meter data. The audio
//! thread measures each block's processing time; the report gives percentiles, the deadline and
//! the blocks that missed it.
//!
//! With the `rtsan` feature, every block's processing runs inside RealtimeSanitizer's real-time
//! context, so any allocation, lock or blocking system call aborts the run with a report.
//!
//! With `--through-plugin [PATH]` the audio thread drives the bundled CLAP plugin instead of the
//! engine's voices ([`crate::rtcheck_plugin`]).

use crate::common::{check_option, default_preset_dir, load_preset};
use crate::CliError;
use atomic_float::AtomicF64;
use rosin::{Controls, FrictionModel, Voice, VoiceConfig};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Arguments of `rosin rt-check`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Host sample rate (Hz).
    #[arg(long, default_value_t = 48_000.0)]
    sample_rate: f64,
    /// Block size (samples).
    #[arg(long, default_value_t = 64)]
    block: usize,
    /// Number of voices sounding at once.
    #[arg(long, default_value_t = 16)]
    voices: usize,
    /// Friction model.
    #[arg(long, value_enum, default_value = "thermal")]
    model: ModelArg,
    /// Length of the run (s); with --find-max, of each trial.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Search for the largest voice count whose p99.9 block time stays under half the deadline
    /// (the median over --trials runs at each count).
    #[arg(long)]
    find_max: bool,
    /// With --find-max: runs per voice count; the median of their p99.9 block times decides, so
    /// that one run that caught a host stall does not end the search.
    #[arg(long, default_value_t = 3)]
    trials: usize,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Instrument preset (name in the presets directory, or a path).
    #[arg(long, default_value = "cello-d")]
    preset: String,
    /// Wait for the next block by spinning instead of sleeping: keeps the core awake, which on a
    /// virtual machine removes the wake-up latency of an idle virtual CPU from the figures.
    #[arg(long)]
    spin: bool,
    /// Seconds between instrument swaps through the wait-free hand-over (0: none).
    #[arg(long, default_value_t = 2.0)]
    swap_every: f64,
    /// With --through-plugin: seconds between flood blocks (0: none). A flood block carries
    /// 4096 parameter values and 4096 note events (2048 notes started and ended in the block),
    /// as a DAW re-sending every parameter or a dense MIDI file does; under RealtimeSanitizer it
    /// shows that nothing in the plugin allocates to take them.
    #[arg(long, default_value_t = 0.0)]
    flood_every: f64,
    /// Allocate once inside the real-time section on purpose, to prove that a RealtimeSanitizer
    /// build catches it (the run must then abort). For CI.
    #[arg(long, hide = true)]
    rtsan_self_test: bool,
    /// Drive the CLAP plugin bundle at PATH (default: target/bundled/rosin.clap, built by
    /// `cargo xtask bundle rosin-plugin --release`) through a CLAP host instead of the engine's
    /// voices; instrument swaps then change its friction-model parameter.
    #[arg(long, value_name = "PATH", num_args = 0..=1,
          default_missing_value = crate::rtcheck_plugin::DEFAULT_BUNDLE)]
    through_plugin: Option<std::path::PathBuf>,
}

/// `--model thermal|curve`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelArg {
    /// Thermal friction.
    Thermal,
    /// Friction curve.
    Curve,
}

impl ModelArg {
    fn model(self) -> FrictionModel {
        match self {
            ModelArg::Thermal => FrictionModel::Thermal,
            ModelArg::Curve => FrictionModel::Curve,
        }
    }
}

/// The report (`--json` prints exactly this).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Host sample rate (Hz).
    pub sample_rate: f64,
    /// Block size (samples).
    pub block: usize,
    /// Voices rendered.
    pub voices: usize,
    /// Friction model.
    pub model: &'static str,
    /// Block times: deadline, percentiles, misses, CPU load (their fields appear in the JSON
    /// at this level).
    #[serde(flatten)]
    pub stats: BlockStats,
    /// Whether the audio thread got real-time (SCHED_FIFO) priority.
    pub realtime_priority: bool,
    /// With --find-max: the largest voice count meeting the criterion; else null.
    pub max_voices: Option<usize>,
    /// Whether the audio and control threads were pinned to separate cores.
    pub pinned: bool,
    /// How the threads were pinned, or why not.
    pub pinning: String,
    /// How late the audio thread woke for its blocks (the host's tail, not the engine's work).
    pub wakeup: WakeStats,
    /// The audio thread's own CPU time per block (the block times without the time it did not
    /// run).
    pub cpu_time: CpuTimeStats,
    /// The machine's speed just before and after the run, from the same reference work.
    pub speed: SpeedStats,
    /// With --find-max: trials per voice count, whose median p99.9 decides; else null.
    pub trials_per_step: Option<usize>,
    /// Instrument swaps completed through the wait-free hand-over.
    pub swaps: u64,
    /// Flood blocks delivered (`--flood-every`, through the plugin only).
    pub floods: u64,
    /// Note and glide commands delivered.
    pub commands: u64,
    /// Meter records drained from the audio thread.
    pub meters: u64,
    /// Voices reset by the engine's blow-up guard (should be 0); through the plugin, blocks
    /// whose processing failed or gave a NaN, infinite or subnormal sample.
    pub faults: u64,
    /// Loudest output sample (absolute value) over the run; a silent run is an error.
    pub peak: f32,
    /// With --through-plugin: the plugin bundle driven; else null.
    pub through_plugin: Option<String>,
    /// With --through-plugin: the plugin's voice capacity (CLAP voice-info), beyond which
    /// notes steal voices; else null.
    pub plugin_voice_capacity: Option<u32>,
}

/// A message from the control thread to the audio thread.
enum Command {
    /// Start (or stop) the bow on `voice` at `f0_hz`.
    Note { voice: usize, f0_hz: f64, on: bool },
    /// Glide `voice` to `f0_hz` without re-bowing (legato).
    Glide { voice: usize, f0_hz: f64 },
    /// Replace the whole voice pool (a new instrument), built off the audio thread.
    Swap(Vec<Voice>),
}

/// What the audio thread reports after each block (both paths).
#[derive(Clone, Copy)]
pub(crate) struct Meter {
    /// Largest output magnitude of the block.
    pub(crate) peak: f32,
}

/// The real-time section of one block, as both audio loops (engine and plugin) measure it:
/// timed, and inside RealtimeSanitizer's real-time context with the `rtsan` feature.
pub(crate) struct BlockClock {
    wall: Instant,
    cpu_ns: u64,
}

/// One block's times (ns).
#[derive(Clone, Copy)]
pub(crate) struct BlockTime {
    /// Wall-clock time from the block's start to its end: what the deadline is about.
    pub(crate) wall: u32,
    /// The audio thread's own CPU time over the block: the work, without the time the thread
    /// did not run.
    pub(crate) cpu: u32,
}

/// The calling thread's CPU time (ns), `CLOCK_THREAD_CPUTIME_ID` (a system call, not an
/// allocation or a lock; made outside the real-time context).
fn thread_cpu_ns() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    (t.tv_sec as u64).saturating_mul(1_000_000_000) + t.tv_nsec as u64
}

impl BlockClock {
    /// Starts the clocks and enters the real-time context.
    pub(crate) fn start() -> Self {
        let cpu_ns = thread_cpu_ns();
        let wall = Instant::now();
        #[cfg(feature = "rtsan")]
        rtsan_standalone::realtime_enter();
        Self { wall, cpu_ns }
    }

    /// Ends the block: makes the RTSan self-test's deliberate allocation if `self_test`, leaves
    /// the real-time context and returns the block's times.
    pub(crate) fn stop(self, self_test: bool) -> BlockTime {
        if self_test {
            // A deliberate violation: RealtimeSanitizer must abort here.
            std::hint::black_box(Vec::<u8>::with_capacity(64));
        }
        #[cfg(feature = "rtsan")]
        rtsan_standalone::realtime_exit();
        let wall = self.wall.elapsed().as_nanos().min(u32::MAX as u128) as u32;
        let cpu = thread_cpu_ns().saturating_sub(self.cpu_ns);
        BlockTime {
            wall,
            cpu: cpu.min(u32::MAX as u64) as u32,
        }
    }
}

/// Audio the speed reference renders untimed first (s), to bring its voice into the caches.
const REFERENCE_WARM_S: f64 = 0.05;
/// Audio the speed reference then renders timed (s): about 3–6 ms of work.
const REFERENCE_TIMED_S: f64 = 0.25;

/// The machine's speed at the time of a run: the same work before and after it.
pub(crate) struct SpeedReference {
    voice: Voice,
    scratch: Vec<f32>,
    warm: usize,
    timed: usize,
}

impl SpeedReference {
    /// One voice of `config` at `rate`, to be bowed alone at the paper's operating point
    /// (0.3 N, 0.05 m/s, β = 0.1, the open string). Allocates: build it off the audio thread.
    pub(crate) fn new(config: &VoiceConfig, rate: f64, block: usize) -> Result<Self, CliError> {
        let voice = Voice::new(config, rate).map_err(|e| CliError::input(e.to_string()))?;
        Ok(Self {
            voice,
            scratch: vec![0.0; block],
            warm: ((REFERENCE_WARM_S * rate) as usize).div_ceil(block),
            timed: ((REFERENCE_TIMED_S * rate) as usize).div_ceil(block).max(1),
        })
    }

    /// Renders the reference note from silence and returns the cost of its timed part (ns per
    /// voice-sample). Every call does the same work (the voice is reset, bit-identical), so
    /// its changes are the machine's. No allocation.
    pub(crate) fn measure(&mut self) -> f64 {
        self.voice.reset();
        let f0_hz = self.voice.string().string_config().f0_hz;
        self.voice.set_controls(&Controls {
            bow_force_n: 0.3,
            bow_velocity_m_per_s: 0.05,
            beta: 0.1,
            f0_hz,
            bow_on: true,
        });
        for _ in 0..self.warm {
            self.voice.process(&mut self.scratch);
        }
        let t0 = Instant::now();
        for _ in 0..self.timed {
            self.voice.process(&mut self.scratch);
        }
        std::hint::black_box(&self.scratch);
        t0.elapsed().as_nanos() as f64 / (self.timed * self.scratch.len()) as f64
    }
}

/// Player controls shared through atomics.
struct Shared {
    force_n: AtomicF64,
    velocity_m_per_s: AtomicF64,
    beta: AtomicF64,
    stop: AtomicBool,
    swaps: AtomicU64,
    commands: AtomicU64,
}

/// Pitches the voices play: a two-octave D-major scale from the open cello D.
fn pitch(k: usize) -> f64 {
    const STEPS: [f64; 7] = [0.0, 2.0, 4.0, 5.0, 7.0, 9.0, 11.0];
    let octave = (k / 7) % 2;
    146.8 * 2f64.powf((STEPS[k % 7] + 12.0 * octave as f64) / 12.0)
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    let rate = check_option("--sample-rate", args.sample_rate, 8_000.0, 768_000.0)?;
    if args.block == 0 || args.block > 16_384 {
        return Err(CliError::input(format!(
            "--block {} is outside [1, 16384]",
            args.block
        )));
    }
    if args.voices == 0 || args.voices > 4096 {
        return Err(CliError::input(format!(
            "--voices {} is outside [1, 4096]",
            args.voices
        )));
    }
    let seconds = check_option("--seconds", args.seconds, 0.1, 3600.0)?;
    if args.trials == 0 || args.trials > 15 {
        return Err(CliError::input(format!(
            "--trials {} is outside [1, 15]",
            args.trials
        )));
    }
    let swap_every_s = check_option("--swap-every", args.swap_every, 0.0, 3600.0)?;
    let flood_every_s = check_option("--flood-every", args.flood_every, 0.0, 3600.0)?;
    if flood_every_s > 0.0 && args.through_plugin.is_none() {
        return Err(CliError::input(
            "--flood-every applies with --through-plugin only: floods are host events",
        ));
    }
    let options = RunOptions {
        rate,
        block: args.block,
        voices: args.voices,
        seconds,
        swap_every_s,
        flood_every_s,
        spin: args.spin,
        self_test: args.rtsan_self_test,
    };
    let mut report = if let Some(path) = &args.through_plugin {
        if args.find_max {
            return Err(CliError::input(
                "--find-max does not apply with --through-plugin: the plugin's voice pool is fixed",
            ));
        }
        crate::rtcheck_plugin::measure(path, args.model.model(), &options)?
    } else {
        let preset = load_preset(&args.preset, &default_preset_dir())?;
        let config = VoiceConfig {
            model: args.model.model(),
            ..preset.voice_config()
        };
        if args.find_max {
            find_max(&config, options, args.trials, args.json)?
        } else {
            measure(&config, &options)?
        }
    };
    if !args.find_max {
        report.max_voices = None;
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("report serialises")
        );
    } else {
        print_report(&report);
    }
    Ok(())
}

fn print_report(r: &Report) {
    println!(
        "{} voices, {} model, {} Hz, {}-sample blocks: deadline {:.1} µs",
        r.voices, r.model, r.sample_rate, r.block, r.stats.deadline_us
    );
    println!(
        "block time p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; {} of {} blocks over the deadline; CPU load {:.1} %",
        r.stats.p50_us,
        r.stats.p99_us,
        r.stats.p999_us,
        r.stats.max_us,
        r.stats.misses,
        r.stats.blocks,
        r.stats.cpu_load_percent
    );
    println!(
        "block CPU time (the audio thread's own, without the time it did not run): p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        r.cpu_time.p50_us, r.cpu_time.p99_us, r.cpu_time.p999_us, r.cpu_time.max_us
    );
    println!(
        "wake-up lateness (the host's share, apart from the block times): p50 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        r.wakeup.p50_us, r.wakeup.p999_us, r.wakeup.max_us
    );
    println!(
        "machine speed: one {} voice alone cost {:.1} ns per voice-sample just before the run, {:.1} ns just after (the same work each time)",
        r.model, r.speed.before_ns_per_voice_sample, r.speed.after_ns_per_voice_sample
    );
    println!(
        "real-time priority: {}; threads pinned: {}; {} instrument swaps, {} note/glide commands, {} meter records; {} voice faults",
        if r.realtime_priority { "yes (SCHED_FIFO)" } else { "no (not permitted here; ran at normal priority)" },
        r.pinning,
        r.swaps,
        r.commands,
        r.meters,
        r.faults
    );
    if let Some(m) = r.max_voices {
        println!(
            "largest voice count with p99.9 under half the deadline (median of {} runs at each count): {m}",
            r.trials_per_step.unwrap_or(1)
        );
    }
    if let Some(path) = &r.through_plugin {
        let capacity = r
            .plugin_voice_capacity
            .map_or("an unknown number of".to_string(), |c| c.to_string());
        println!(
            "through the plugin {path}: {} notes held, {capacity} voices in its pool (more notes steal the oldest); instrument swaps are friction-model changes, instrument changes and state loads in turn (the last two hand new strings over inside the plugin); peak {:.3}",
            r.voices, r.peak
        );
        if r.floods > 0 {
            println!(
                "{} flood blocks of 4096 parameter values and 4096 note events each",
                r.floods
            );
        }
    }
}

/// Pins the calling thread to `core` and asks for SCHED_FIFO at the highest priority; returns
/// (pinned, real-time priority granted).
pub(crate) fn become_audio_thread(core: Option<core_affinity::CoreId>) -> (bool, bool) {
    let pinned = core.is_some_and(core_affinity::set_for_current);
    let realtime = thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        thread_priority::ThreadPriority::Max,
        thread_priority::ThreadSchedulePolicy::Realtime(
            thread_priority::RealtimeThreadSchedulePolicy::Fifo,
        ),
    )
    .is_ok();
    (pinned, realtime)
}

/// Paces a loop at a fixed period, as an audio driver's callbacks are, and records how late
/// each wake-up came (the host's share of a block's latency: the virtual CPU's or the
/// scheduler's wake-up, not the engine's work).
pub(crate) struct Pacer {
    next: Instant,
    period: Duration,
    spin: bool,
    /// Lateness of each wake-up (ns), room for every block allocated up front.
    late: Vec<u32>,
}

impl Pacer {
    /// Starts pacing now for up to `blocks` periods; `spin` busy-waits instead of sleeping.
    /// Allocates: call before the real-time section.
    pub(crate) fn new(period: Duration, spin: bool, blocks: usize) -> Self {
        Self {
            next: Instant::now(),
            period,
            spin,
            late: Vec::with_capacity(blocks),
        }
    }

    /// Waits for the next period (outside the timed, real-time section). No allocation.
    pub(crate) fn wait(&mut self) {
        self.next += self.period;
        let now = Instant::now();
        if self.next > now {
            if self.spin {
                while Instant::now() < self.next {
                    std::hint::spin_loop();
                }
            } else {
                std::thread::sleep(self.next - now);
            }
            let late = Instant::now().saturating_duration_since(self.next);
            if self.late.len() < self.late.capacity() {
                self.late.push(late.as_nanos().min(u32::MAX as u128) as u32);
            }
        } else if now - self.next > 10 * self.period {
            self.next = now; // hopelessly behind: do not try to catch up
        }
    }

    /// The wake-up lateness statistics of the run.
    pub(crate) fn wakeups(mut self) -> WakeStats {
        WakeStats::of(&mut self.late)
    }
}

/// Percentile `p` of sorted `nanos`, in µs (0 if empty).
fn percentile_us(nanos: &[u32], p: f64) -> f64 {
    let i = ((p * nanos.len() as f64).ceil() as usize).clamp(1, nanos.len().max(1)) - 1;
    nanos.get(i).map_or(0.0, |&n| n as f64 / 1e3)
}

/// How late the audio thread woke for its blocks (the host's tail, apart from the engine's
/// block time): after a sleep, the time from when the block was due to when the thread ran.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct WakeStats {
    /// Median lateness (µs).
    pub p50_us: f64,
    /// 99.9th percentile (µs).
    pub p999_us: f64,
    /// Latest wake-up (µs).
    pub max_us: f64,
    /// Wake-ups measured (blocks that had to wait).
    pub count: u64,
}

impl WakeStats {
    fn of(nanos: &mut [u32]) -> Self {
        nanos.sort_unstable();
        Self {
            p50_us: percentile_us(nanos, 0.5),
            p999_us: percentile_us(nanos, 0.999),
            max_us: nanos.last().map_or(0.0, |&n| n as f64 / 1e3),
            count: nanos.len() as u64,
        }
    }
}

/// The audio thread's own CPU time per block (`CLOCK_THREAD_CPUTIME_ID`): the block time
/// without the time the thread was preempted or waited for a page. Where it matches the block
/// time, a long block was long work: the engine's, or a core that ran slower for a while (on a
/// virtual machine, a busy neighbour on the same physical core slows the work without stopping
/// the thread).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct CpuTimeStats {
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// 99.9th percentile (µs).
    pub p999_us: f64,
    /// Longest (µs).
    pub max_us: f64,
}

impl CpuTimeStats {
    /// Statistics of `nanos` (sorted in place).
    pub(crate) fn of(nanos: &mut [u32]) -> Self {
        nanos.sort_unstable();
        Self {
            p50_us: percentile_us(nanos, 0.5),
            p99_us: percentile_us(nanos, 0.99),
            p999_us: percentile_us(nanos, 0.999),
            max_us: nanos.last().map_or(0.0, |&n| n as f64 / 1e3),
        }
    }
}

/// The machine's speed at the time of a run: one engine voice, bowed alone at the paper's
/// operating point from silence, rendered on the audio thread just before the run and just
/// after it (`SpeedReference`). The work is the same every time, so a change between runs
/// is the machine's, not the engine's; on a quiet machine it is about the cost that
/// `cargo bench --bench voice` reports for `steady/<model>`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct SpeedStats {
    /// Before the run (ns per voice-sample).
    pub before_ns_per_voice_sample: f64,
    /// After the run (ns per voice-sample).
    pub after_ns_per_voice_sample: f64,
}

/// Pins the audio thread to the last core and the control thread to the first, as the system
/// allows; says what happened.
pub(crate) struct Pinning {
    /// Core for the audio thread.
    pub(crate) audio: Option<core_affinity::CoreId>,
    /// Core for the control thread.
    pub(crate) control: Option<core_affinity::CoreId>,
    /// Cores this process may run on.
    cores: usize,
}

impl Pinning {
    /// The cores the process may use (its affinity mask as it was at the first call: once the
    /// control thread, which is the main thread, has been pinned, the mask it reports is its
    /// own single core, and a second run would put both threads there).
    pub(crate) fn plan() -> Self {
        static CORES: std::sync::OnceLock<Vec<core_affinity::CoreId>> = std::sync::OnceLock::new();
        let cores = CORES.get_or_init(|| core_affinity::get_core_ids().unwrap_or_default());
        let (audio, control) = match cores.len() {
            0 => (None, None),
            1 => (Some(cores[0]), None),
            n => (Some(cores[n - 1]), Some(cores[0])),
        };
        Self {
            audio,
            control,
            cores: cores.len(),
        }
    }

    /// What was achieved, in words, given whether each thread's `sched_setaffinity` worked.
    pub(crate) fn describe(&self, audio_pinned: bool, control_pinned: bool) -> String {
        let core = |c: Option<core_affinity::CoreId>| c.map_or(0, |c| c.id);
        match (self.cores, audio_pinned, control_pinned) {
            (0, _, _) => "no: the process's CPU affinity could not be read (sched_getaffinity failed)".into(),
            (1, true, _) => format!(
                "audio thread on core {}; the process may use one core only, so the control thread shares it",
                core(self.audio)
            ),
            (_, true, true) => format!(
                "audio thread on core {}, control thread on core {}",
                core(self.audio),
                core(self.control)
            ),
            (_, a, c) => format!(
                "no: sched_setaffinity refused for the {} (the cores are {} of the process's mask)",
                match (a, c) {
                    (false, false) => "audio and control threads",
                    (false, true) => "audio thread",
                    _ => "control thread",
                },
                self.cores
            ),
        }
    }
}

/// Each block's times as an audio loop records them, and the speed reference taken just before
/// the run. Allocated, and every page written, before the run: recording a block is two stores.
pub(crate) struct BlockLog {
    wall: Vec<u32>,
    cpu: Vec<u32>,
    speed_before: f64,
}

impl BlockLog {
    /// Room for `blocks` blocks, and the speed reference's first measure (call on the audio
    /// thread just before its first block).
    pub(crate) fn start(blocks: usize, reference: &mut SpeedReference) -> Self {
        // Non-zero fill: every page is written (mapped) now, not by a page fault mid-run.
        let wall = vec![u32::MAX; blocks];
        let cpu = vec![u32::MAX; blocks];
        Self {
            wall,
            cpu,
            speed_before: reference.measure(),
        }
    }

    /// Records block `k`'s times.
    pub(crate) fn record(&mut self, k: usize, time: BlockTime) {
        self.wall[k] = time.wall;
        self.cpu[k] = time.cpu;
    }

    /// Ends the run: the speed reference's second measure (call just after the last block), with
    /// the pacer's wake-ups.
    pub(crate) fn finish(mut self, reference: &mut SpeedReference, wakeup: WakeStats) -> AudioRun {
        let speed = SpeedStats {
            before_ns_per_voice_sample: self.speed_before,
            after_ns_per_voice_sample: reference.measure(),
        };
        AudioRun {
            cpu: CpuTimeStats::of(&mut self.cpu),
            nanos: self.wall,
            speed,
            wakeup,
        }
    }
}

/// What an audio thread measured over a run.
pub(crate) struct AudioRun {
    /// Each block's wall-clock time (ns).
    pub(crate) nanos: Vec<u32>,
    /// The blocks' CPU times.
    pub(crate) cpu: CpuTimeStats,
    /// The speed reference before and after.
    pub(crate) speed: SpeedStats,
    /// The pacer's wake-ups.
    pub(crate) wakeup: WakeStats,
}

/// Block-time statistics of a run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BlockStats {
    /// Block period (µs).
    pub deadline_us: f64,
    /// Median block processing time (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// 99.9th percentile (µs).
    pub p999_us: f64,
    /// Longest block (µs).
    pub max_us: f64,
    /// Blocks whose processing took longer than the deadline.
    pub misses: u64,
    /// Blocks measured.
    pub blocks: u64,
    /// Mean processing time as a percentage of the block period (one core).
    pub cpu_load_percent: f64,
}

impl BlockStats {
    /// Statistics of the block times `nanos` (sorted in place) for blocks of `period`.
    pub(crate) fn of(nanos: &mut [u32], period: Duration) -> Self {
        let deadline_ns = period.as_nanos() as f64;
        let misses = nanos.iter().filter(|&&n| n as f64 > deadline_ns).count() as u64;
        let mean = nanos.iter().map(|&n| n as f64).sum::<f64>() / nanos.len().max(1) as f64;
        nanos.sort_unstable();
        let pct = |p: f64| percentile_us(nanos, p);
        Self {
            deadline_us: deadline_ns / 1e3,
            p50_us: pct(0.5),
            p99_us: pct(0.99),
            p999_us: pct(0.999),
            max_us: nanos.last().map_or(0.0, |&n| n as f64 / 1e3),
            misses,
            blocks: nanos.len() as u64,
            cpu_load_percent: 100.0 * mean / deadline_ns,
        }
    }
}

/// Builds `n` voices (one constructed, the rest cloned). Allocates: never on the audio thread.
fn build_pool(config: &VoiceConfig, rate: f64, n: usize) -> Result<Vec<Voice>, CliError> {
    let first = Voice::new(config, rate).map_err(|e| CliError::input(e.to_string()))?;
    Ok(vec![first; n])
}

/// What one run does.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunOptions {
    /// Host rate (Hz).
    pub(crate) rate: f64,
    /// Block size (samples).
    pub(crate) block: usize,
    /// Voices.
    pub(crate) voices: usize,
    /// Length (s).
    pub(crate) seconds: f64,
    /// Time between instrument swaps (s), 0 = none.
    pub(crate) swap_every_s: f64,
    /// Time between flood blocks (s), 0 = none; through the plugin only.
    pub(crate) flood_every_s: f64,
    /// Spin instead of sleeping between blocks.
    pub(crate) spin: bool,
    /// Deliberately allocate in the real-time section (RTSan self-test).
    pub(crate) self_test: bool,
}

/// The real-time run.
fn measure(config: &VoiceConfig, options: &RunOptions) -> Result<Report, CliError> {
    let RunOptions {
        rate,
        block,
        voices,
        seconds,
        swap_every_s,
        spin,
        self_test,
        ..
    } = *options;
    let period = Duration::from_secs_f64(block as f64 / rate);
    let blocks = ((seconds * rate) / block as f64).ceil() as usize;
    let pool = build_pool(config, rate, voices)?;
    let mut reference = SpeedReference::new(config, rate, block)?;
    // A second instrument for the swaps: the same string with a different contact.
    let mut alternate = config.clone();
    alternate.contact.mu_scale = 1.05;
    let shared = Arc::new(Shared {
        force_n: AtomicF64::new(0.3),
        velocity_m_per_s: AtomicF64::new(0.08),
        beta: AtomicF64::new(0.1),
        stop: AtomicBool::new(false),
        swaps: AtomicU64::new(0),
        commands: AtomicU64::new(0),
    });
    let (mut cmd_tx, mut cmd_rx) = rtrb::RingBuffer::<Command>::new(256);
    let (mut ret_tx, mut ret_rx) = rtrb::RingBuffer::<Vec<Voice>>::new(4);
    let (mut meter_tx, mut meter_rx) = rtrb::RingBuffer::<Meter>::new(4096);
    let pinning = Pinning::plan();
    let audio_core = pinning.audio;

    let audio_shared = Arc::clone(&shared);
    let audio = std::thread::Builder::new()
        .name("rosin-audio".into())
        .spawn(move || {
            let (pinned, realtime) = become_audio_thread(audio_core);
            let mut pool = pool;
            let n = pool.len();
            let mut f0: Vec<f64> = (0..n).map(pitch).collect();
            let mut on = vec![true; n];
            let mut mix = vec![0.0f32; block];
            let mut scratch = vec![0.0f32; block];
            let s = &audio_shared;
            let mut log = BlockLog::start(blocks, &mut reference);
            let mut pacer = Pacer::new(period, spin, blocks);
            for k in 0..blocks {
                let clock = BlockClock::start();
                while let Ok(cmd) = cmd_rx.pop() {
                    match cmd {
                        Command::Note {
                            voice,
                            f0_hz,
                            on: o,
                        } => {
                            f0[voice % n] = f0_hz;
                            on[voice % n] = o;
                        }
                        Command::Glide { voice, f0_hz } => f0[voice % n] = f0_hz,
                        Command::Swap(new) => {
                            let old = std::mem::replace(&mut pool, new);
                            // Capacity 4 with one swap in flight: this never fails, so the old
                            // pool is never dropped here.
                            if let Err(rtrb::PushError::Full(old)) = ret_tx.push(old) {
                                std::mem::forget(old);
                            }
                        }
                    }
                }
                let force = s.force_n.load(Ordering::Relaxed);
                let velocity = s.velocity_m_per_s.load(Ordering::Relaxed);
                let beta = s.beta.load(Ordering::Relaxed);
                mix.fill(0.0);
                for (i, voice) in pool.iter_mut().enumerate() {
                    voice.set_controls(&Controls {
                        bow_force_n: force,
                        bow_velocity_m_per_s: if i % 2 == 0 { velocity } else { -velocity },
                        beta,
                        f0_hz: f0[i],
                        bow_on: on[i],
                    });
                    voice.process(&mut scratch);
                    for (m, x) in mix.iter_mut().zip(&scratch) {
                        *m += *x;
                    }
                }
                let peak = mix.iter().fold(0.0f32, |p, x| p.max(x.abs()));
                log.record(k, clock.stop(self_test));
                let _ = meter_tx.push(Meter { peak });
                pacer.wait();
            }
            let run = log.finish(&mut reference, pacer.wakeups());
            s.stop.store(true, Ordering::Release);
            let faults: u64 = pool.iter().map(|v| v.fault_count()).sum();
            (run, realtime, pinned, faults)
        })
        .map_err(|e| CliError::other(format!("cannot start the audio thread: {e}")))?;

    // The control thread is this one.
    let control_pinned = pinning.control.is_some_and(core_affinity::set_for_current);
    let mut meters = 0u64;
    let mut loudest = 0.0f32;
    let mut k = 0u64;
    let mut swap_in_flight = false;
    let mut use_alternate = true;
    let started = Instant::now();
    let mut swap_failed = None;
    while !shared.stop.load(Ordering::Acquire) {
        k += 1;
        let t = started.elapsed().as_secs_f64();
        // Automation of the three bow controls, every block.
        shared.force_n.store(
            0.3 * (1.0 + 0.5 * (2.0 * std::f64::consts::PI * 0.7 * t).sin()),
            Ordering::Relaxed,
        );
        shared.velocity_m_per_s.store(
            0.08 + 0.04 * (2.0 * std::f64::consts::PI * 0.3 * t).sin(),
            Ordering::Relaxed,
        );
        shared.beta.store(
            0.1 + 0.03 * (2.0 * std::f64::consts::PI * 0.2 * t).sin(),
            Ordering::Relaxed,
        );
        // Notes: every 50 blocks one voice stops and another starts; legato glides in between.
        if k % 50 == 0 {
            let v = (k / 50) as usize;
            let ok = cmd_tx
                .push(Command::Note {
                    voice: v,
                    f0_hz: pitch(v),
                    on: false,
                })
                .is_ok()
                && cmd_tx
                    .push(Command::Note {
                        voice: v + 1,
                        f0_hz: pitch(v + 3),
                        on: true,
                    })
                    .is_ok();
            if ok {
                shared.commands.fetch_add(2, Ordering::Relaxed);
            }
        }
        if k % 20 == 0
            && cmd_tx
                .push(Command::Glide {
                    voice: (k / 20) as usize,
                    f0_hz: pitch((k / 20) as usize + 2),
                })
                .is_ok()
        {
            shared.commands.fetch_add(1, Ordering::Relaxed);
        }
        // Instrument swap every `swap_every_s`, one in flight at a time.
        let swap_blocks = (swap_every_s / period.as_secs_f64()).round() as u64;
        // (The first one half an interval in, so that short runs swap too.)
        if swap_blocks > 0 && !swap_in_flight && k % swap_blocks == swap_blocks / 2 {
            let cfg = if use_alternate { &alternate } else { config };
            match build_pool(cfg, rate, voices) {
                Ok(p) => {
                    if cmd_tx.push(Command::Swap(p)).is_ok() {
                        swap_in_flight = true;
                        use_alternate = !use_alternate;
                    }
                }
                Err(e) => swap_failed = Some(e),
            }
        }
        if let Ok(old) = ret_rx.pop() {
            drop(old); // deallocated here, off the audio thread
            swap_in_flight = false;
            shared.swaps.fetch_add(1, Ordering::Relaxed);
        }
        while let Ok(m) = meter_rx.pop() {
            meters += 1;
            loudest = loudest.max(m.peak);
        }
        std::thread::sleep(period);
    }
    let (mut run, realtime, pinned, faults) = audio
        .join()
        .map_err(|_| CliError::other("the audio thread panicked"))?;
    if let Some(e) = swap_failed {
        return Err(e);
    }
    while let Ok(m) = meter_rx.pop() {
        meters += 1;
        loudest = loudest.max(m.peak);
    }
    if !(loudest > 0.0) || !loudest.is_finite() {
        return Err(CliError::other(format!(
            "the engine produced no sound (peak {loudest})"
        )));
    }
    let stats = BlockStats::of(&mut run.nanos, period);
    Ok(Report {
        sample_rate: rate,
        block,
        voices,
        model: config.model.name(),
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
        floods: 0,
        commands: shared.commands.load(Ordering::Relaxed),
        meters,
        faults,
        peak: loudest,
        through_plugin: None,
        plugin_voice_capacity: None,
    })
}

/// The median of `values` (sorted in place; not empty).
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// Doubles the voice count until the criterion fails, then bisects to within 1/16. Each count is
/// run `trials` times and judged by the median of the runs' p99.9 block times (and of their
/// misses): a block time is the engine's work, but one run may catch a host stall (a virtual
/// CPU's wake-up, another process) in its few worst blocks, and a search that believed it would
/// never look back. The report is the median run of the largest passing count.
fn find_max(
    config: &VoiceConfig,
    options: RunOptions,
    trials: usize,
    quiet: bool,
) -> Result<Report, CliError> {
    // (passes, the median run).
    let step = |n: usize| -> Result<(bool, Report), CliError> {
        let mut runs = Vec::with_capacity(trials);
        for _ in 0..trials {
            runs.push(measure(
                config,
                &RunOptions {
                    voices: n,
                    self_test: false,
                    ..options
                },
            )?);
        }
        let p999 = median(&mut runs.iter().map(|r| r.stats.p999_us).collect::<Vec<_>>());
        let misses = median(
            &mut runs
                .iter()
                .map(|r| r.stats.misses as f64)
                .collect::<Vec<_>>(),
        );
        let deadline = runs[0].stats.deadline_us;
        let pass = p999 < 0.5 * deadline && misses == 0.0;
        if !quiet {
            let each: Vec<String> = runs
                .iter()
                .map(|r| format!("{:.0}", r.stats.p999_us))
                .collect();
            let speeds: Vec<String> = runs
                .iter()
                .map(|r| {
                    format!(
                        "{:.0}-{:.0}",
                        r.speed.before_ns_per_voice_sample, r.speed.after_ns_per_voice_sample
                    )
                })
                .collect();
            eprintln!(
                "  {n:4} voices: p99.9 {} µs (median {p999:.1}; half the deadline {:.1}), p50 {:.1} µs, max {:.1} µs, CPU-time p99.9 {:.1} µs, wake-up p99.9 {:.1} µs, one voice {} ns -> {}",
                each.join(" / "),
                0.5 * deadline,
                runs[0].stats.p50_us,
                runs.iter().map(|r| r.stats.max_us).fold(0.0, f64::max),
                runs.iter().map(|r| r.cpu_time.p999_us).fold(0.0, f64::max),
                runs.iter().map(|r| r.wakeup.p999_us).fold(0.0, f64::max),
                speeds.join(" / "),
                if pass { "pass" } else { "fail" }
            );
        }
        runs.sort_by(|a, b| a.stats.p999_us.total_cmp(&b.stats.p999_us));
        let middle = runs.swap_remove(runs.len() / 2);
        Ok((pass, middle))
    };
    let mut best: Option<Report> = None;
    let mut lo = 0usize;
    let mut hi = 0usize;
    let mut n = 8usize;
    loop {
        let (pass, r) = step(n)?;
        if pass {
            lo = n;
            best = Some(r);
            n *= 2;
            if n > 4096 {
                break;
            }
        } else {
            hi = n;
            break;
        }
    }
    if hi > 0 {
        while hi - lo > (lo / 16).max(1) {
            let mid = (lo + hi) / 2;
            if mid == 0 {
                break;
            }
            let (pass, r) = step(mid)?;
            if pass {
                lo = mid;
                best = Some(r);
            } else {
                hi = mid;
            }
        }
    }
    let mut report = match best {
        Some(r) => r,
        None => step(1)?.1,
    };
    report.max_voices = Some(lo);
    report.trials_per_step = Some(trials);
    Ok(report)
}
