//! Rosin beside a peer, in one run on one machine: the cost per voice-sample of N voices at
//! N = 1, 4, 16 and 64, for both friction models at their default quality (thermal: 48 kHz
//! internal; friction curve: 192 kHz internal), and of N voices of STK's `Bowed` (Debian's
//! `libstk-dev`), rendered the same way: 64-sample host blocks at 48 kHz, every voice in turn on
//! each block, summed into one mix, as the plugin renders its voices.
//!
//! The peer is `benches/peers/stk_bowed.cpp`, built here with g++ into `<target>/peers/` (twice:
//! `-O3 -march=native`, and the same with `-ffast-math`, which turns STK's bow table's
//! `pow(x, -4.0)` into multiplications) and run as a child process. Where the package or g++ is
//! missing the peer is skipped with a message; the bench never fails for it.
//!
//! Each voice count: the voices start at once on a D-major scale from the cello D (146.8 Hz,
//! the paper's bow force, velocity and β), are bowed for [`WARM_UP_S`], then [`REPS`] times
//! [`VOICE_SECONDS`] of audio shared among the voices (64 s of one voice, 1 s of each of 64)
//! are timed; the median (least–most) is reported. Every repetition thus lasts about as long
//! whatever the voice count (0.3 s of the thermal model here), so that a burst of load from
//! another process on this shared machine spoils one repetition rather than all of one count.
//!
//! Run with `cargo bench --bench peers` (`-- --quick`: a quarter of the duration). Under
//! `cargo test --benches` (no `--bench` flag) it only renders a few blocks of each model.

use rosin::{Controls, FrictionModel, Voice, VoiceConfig};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Host rate (Hz).
const HOST_RATE_HZ: f64 = 48_000.0;
/// Host block length (samples).
const BLOCK: usize = 64;
/// Bowing before measurement, so the notes are in their steady motion (s).
const WARM_UP_S: f64 = 0.5;
/// Audio in each timed repetition, summed over the voices (s): `VOICE_SECONDS / n` per voice.
const VOICE_SECONDS: f64 = 64.0;
/// Timed repetitions per voice count.
const REPS: usize = 5;
/// The voice counts.
const VOICES: [usize; 4] = [1, 4, 16, 64];
/// D major from the cello D string, one octave (Hz); voice `v` plays `SCALE_HZ[v % 8]`
/// (the same pitches as the peer).
const SCALE_HZ: [f64; 8] = [
    146.83, 164.81, 185.00, 196.00, 220.00, 246.94, 277.18, 293.66,
];
/// The STK header whose presence means `libstk-dev` is installed.
const STK_HEADER: &str = "/usr/include/stk/Bowed.h";

/// Median, least and most cost over the repetitions (ns per voice-sample).
#[derive(Clone, Copy, Debug)]
struct Cost {
    median: f64,
    min: f64,
    max: f64,
}

impl Cost {
    fn of(mut ns: Vec<f64>) -> Self {
        ns.sort_by(f64::total_cmp);
        Cost {
            median: ns[ns.len() / 2],
            min: ns[0],
            max: ns[ns.len() - 1],
        }
    }
}

/// `n` voices of `model` at its default quality, sounding on the scale.
fn voices(model: FrictionModel, n: usize) -> Vec<Voice> {
    let config = VoiceConfig {
        model,
        ..VoiceConfig::default()
    };
    (0..n)
        .map(|v| {
            let mut voice = Voice::new(&config, HOST_RATE_HZ).expect("default config is valid");
            voice.set_controls(&Controls {
                bow_force_n: 0.3,
                bow_velocity_m_per_s: 0.05,
                beta: 0.1,
                f0_hz: SCALE_HZ[v % SCALE_HZ.len()],
                bow_on: true,
            });
            voice
        })
        .collect()
}

/// Renders `blocks` host blocks of every voice, summed into `mix`; returns the mix's sum.
fn render(voices: &mut [Voice], mix: &mut [f32; BLOCK], blocks: usize) -> f32 {
    let mut out = [0.0f32; BLOCK];
    let mut sum = 0.0f32;
    for _ in 0..blocks {
        mix.fill(0.0);
        for voice in voices.iter_mut() {
            voice.process(black_box(&mut out));
            for (m, x) in mix.iter_mut().zip(&out) {
                *m += x;
            }
        }
        sum += black_box(&*mix).iter().sum::<f32>();
    }
    sum
}

/// Cost of `n` voices of `model` (ns per voice-sample), [`REPS`] times `seconds` of audio per
/// voice.
fn rosin_cost(model: FrictionModel, n: usize, seconds: f64) -> Cost {
    let mut voices = voices(model, n);
    let mut mix = [0.0f32; BLOCK];
    black_box(render(
        &mut voices,
        &mut mix,
        (WARM_UP_S * HOST_RATE_HZ) as usize / BLOCK,
    ));
    assert!(
        mix.iter().any(|x| x.abs() > 1e-3),
        "{}: the notes do not sound",
        model.name()
    );
    let blocks = (seconds * HOST_RATE_HZ) as usize / BLOCK;
    let ns = (0..REPS)
        .map(|_| {
            let start = Instant::now();
            black_box(render(&mut voices, &mut mix, blocks));
            start.elapsed().as_nanos() as f64 / (blocks * BLOCK * n) as f64
        })
        .collect();
    for voice in &voices {
        assert_eq!(voice.fault_count(), 0, "{}: a voice blew up", model.name());
    }
    Cost::of(ns)
}

/// `<target>/peers`: the bench executable is `<target>/<profile>/deps/peers-<hash>`.
fn peers_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the bench's own path");
    exe.ancestors()
        .nth(3)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("target"))
        .join("peers")
}

/// Builds the STK peer with `flags` into `<target>/peers/<name>` unless it is newer than its
/// source; `Err` says why it cannot be built.
fn build_stk_peer(name: &str, flags: &[&str]) -> Result<PathBuf, String> {
    if !Path::new(STK_HEADER).exists() {
        return Err(format!("{STK_HEADER} not found"));
    }
    if Command::new("g++").arg("--version").output().is_err() {
        return Err("g++ not on PATH".into());
    }
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/peers/stk_bowed.cpp");
    let dir = peers_dir();
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let binary = dir.join(name);
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    if let (Some(built), Some(written)) = (modified(&binary), modified(&source)) {
        if built > written {
            return Ok(binary);
        }
    }
    let output = Command::new("g++")
        .args(flags)
        .args(["-std=c++17", "-I/usr/include/stk"])
        .arg(&source)
        .arg("-o")
        .arg(&binary)
        .arg("-lstk")
        .output()
        .map_err(|e| format!("g++ did not start: {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "g++ failed: {}",
            String::from_utf8_lossy(&output.stderr).trim()
        ));
    }
    Ok(binary)
}

/// Runs the peer for `n` voices; its cost.
fn run_stk_peer(binary: &Path, n: usize, seconds: f64) -> Result<Cost, String> {
    let output = Command::new(binary)
        .arg(seconds.to_string())
        .arg(REPS.to_string())
        .arg(n.to_string())
        .output()
        .map_err(|e| format!("{} did not start: {e}", binary.display()))?;
    if !output.status.success() {
        return Err(format!(
            "{} failed: {}",
            binary.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        ));
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    let field = |line: &str, key: &str| -> Option<f64> {
        line.split_whitespace()
            .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('=')?.parse().ok())
    };
    let line = stdout
        .lines()
        .find(|l| field(l, "voices") == Some(n as f64))
        .ok_or_else(|| format!("no line for voices={n} in: {stdout}"))?;
    match (
        field(line, "ns_per_voice_sample"),
        field(line, "min"),
        field(line, "max"),
    ) {
        (Some(median), Some(min), Some(max)) => Ok(Cost { median, min, max }),
        _ => Err(format!("unreadable line: {line}")),
    }
}

/// A build of the peer: its name and g++ flags, and the binary or why there is none.
struct Peer {
    name: &'static str,
    binary: Option<PathBuf>,
}

impl Peer {
    fn build(name: &'static str, flags: &[&str]) -> Self {
        let binary = build_stk_peer(name, flags)
            .map_err(|reason| {
                println!("STK peer ({name}) skipped: {reason} (apt-get install libstk-dev g++)")
            })
            .ok();
        Peer { name, binary }
    }

    /// The cost of `n` voices, or `None` (after saying why) where the peer cannot run.
    fn cost(&mut self, n: usize, seconds: f64) -> Option<Cost> {
        let binary = self.binary.as_ref()?;
        match run_stk_peer(binary, n, seconds) {
            Ok(cost) => Some(cost),
            Err(reason) => {
                println!("STK peer ({}) skipped: {reason}", self.name);
                self.binary = None;
                None
            }
        }
    }
}

fn cell(cost: Option<&Cost>) -> String {
    match cost {
        Some(c) => format!("{:.1} ({:.1}–{:.1})", c.median, c.min, c.max),
        None => "—".into(),
    }
}

fn ratio(a: &Cost, b: Option<&Cost>) -> String {
    b.map_or("—".into(), |b| format!("{:.2}", a.median / b.median))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if !args.iter().any(|a| a == "--bench") {
        // `cargo test --benches`: a smoke run, not a measurement.
        for model in FrictionModel::ALL {
            let mut voices = voices(model, 2);
            black_box(render(&mut voices, &mut [0.0; BLOCK], 16));
        }
        println!("peers: test mode; measure with `cargo bench --bench peers`");
        return;
    }
    let voice_seconds = if args.iter().any(|a| a == "--quick") {
        VOICE_SECONDS / 4.0
    } else {
        VOICE_SECONDS
    };
    println!(
        "cost per voice-sample (ns), 48 kHz host, {BLOCK}-sample blocks, {voice_seconds} s of audio \
         shared among the voices, median of {REPS} (least–most), after {WARM_UP_S} s of bowing"
    );
    let mut stk = Peer::build("stk_bowed", &["-O3", "-march=native"]);
    let mut stk_fast = Peer::build(
        "stk_bowed_fastmath",
        &["-O3", "-march=native", "-ffast-math"],
    );
    // One voice count at a time, each engine in turn, so that a change of the machine's load
    // during the run falls on all of them alike.
    let rows: Vec<_> = VOICES
        .iter()
        .map(|&n| {
            let seconds = voice_seconds / n as f64;
            (
                rosin_cost(FrictionModel::Thermal, n, seconds),
                rosin_cost(FrictionModel::Curve, n, seconds),
                stk.cost(n, seconds),
                stk_fast.cost(n, seconds),
            )
        })
        .collect();
    println!(
        "| voices | Rosin thermal | Rosin curve | STK Bowed | STK Bowed -ffast-math \
         | thermal/STK | curve/STK | thermal/STK fast-math |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (n, (thermal, curve, s, f)) in VOICES.iter().zip(&rows) {
        println!(
            "| {n} | {} | {} | {} | {} | {} | {} | {} |",
            cell(Some(thermal)),
            cell(Some(curve)),
            cell(s.as_ref()),
            cell(f.as_ref()),
            ratio(thermal, s.as_ref()),
            ratio(curve, s.as_ref()),
            ratio(thermal, f.as_ref()),
        );
    }
}
