//! Cost of the engine per voice-sample at a 48 kHz host rate (`design.md`: benchmarks are
//! criterion benchmarks, not timed assertions).
//!
//! Each benchmark renders one host block of [`BLOCK`] samples of a sounding bowed note (the
//! paper's operating point on the cello D string, after [`WARM_UP_S`] of bowing) with each
//! friction model at its default quality; the throughput is set to the block length, so
//! criterion reports the time per host sample of one voice (internal oversampling and
//! decimation included).
//!
//! - `steady/<model>`: fixed controls.
//! - `glide/<model>`: f0 changes every block (a portamento over an octave and back), which
//!   exercises the per-sample delay updates and the periodic filter redesigns.
//! - `bowing/<model>`: bow force, speed and position change every block, as a player's do.
//!
//! - `body/stereo/<body>`: the instrument body on a 48 kHz stereo output (one body on the voices'
//!   sum, copied to both channels), to set beside one voice.
//!
//! - `design/{retune,refit,refit_beta}/<rate>`: one redesign of the string's reflection filters
//!   (`Waveguide::design`, on the audio thread whenever f0 or β moves): a retune (f0 moved by
//!   0.1 %: delays and dispersion only), a refit (f0 moved by 5 %: the constant-Q losses fitted
//!   again) and a refit for β alone (moved by 15 % at the same f0), at 48, 96 and 192 kHz
//!   internal.
//!
//! - `heat/{one_by_one,lanes_4,lanes_8}`: the heat model alone (contact step and μ(θ)) for eight
//!   voices on a D-major octave bowed at the paper's operating point, fed what their strings fed
//!   their contacts: eight single contacts in turn, as eight voices run them, against two
//!   contacts of four lanes and one of eight (`ThermalContact<N>`, the form a group of voices
//!   runs). The throughput is counted in voice-samples, so each reports the time per
//!   voice-sample.
//!
//! Run with `cargo bench --bench voice` (add `-- --quick` for a short run). Criterion prints the
//! time per block and the throughput in elements per second; the time per voice-sample is
//! `1e9 / thrpt` ns (the block time divided by 64).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rosin::{Controls, FrictionModel, Voice, VoiceConfig};
use std::hint::black_box;
use std::time::Duration;

/// Host rate (Hz).
const HOST_RATE_HZ: f64 = 48_000.0;
/// Host block length (samples).
const BLOCK: usize = 64;
/// Bowing before measurement, so the note is in its steady (Helmholtz) motion (s).
const WARM_UP_S: f64 = 0.5;
/// Open-string pitch of the glide (Hz): the cello D.
const GLIDE_LOW_HZ: f64 = 146.8;
/// Duration of the glide up one octave, and of the way back (s).
const GLIDE_HALF_PERIOD_S: f64 = 1.0;
/// Samples of the heat model's inputs per voice in the `heat` benches (a tenth of a second).
const HEAT_SAMPLES: usize = 4800;

/// The paper's operating point: F = 0.3 N, v = 0.05 m/s, β = 0.1, f0 = 146.8 Hz.
fn note() -> Controls {
    Controls {
        bow_force_n: 0.3,
        bow_velocity_m_per_s: 0.05,
        beta: 0.1,
        f0_hz: GLIDE_LOW_HZ,
        bow_on: true,
    }
}

/// A voice of `model` at its default quality, bowed for [`WARM_UP_S`].
fn sounding_voice(model: FrictionModel) -> Voice {
    let config = VoiceConfig {
        model,
        ..VoiceConfig::default()
    };
    let mut voice = Voice::new(&config, HOST_RATE_HZ).expect("default config is valid");
    voice.set_controls(&note());
    let mut warm_up = vec![0.0f32; (WARM_UP_S * HOST_RATE_HZ) as usize];
    voice.process(&mut warm_up);
    assert!(
        warm_up.iter().any(|x| x.abs() > 1e-2),
        "{}: the note does not sound",
        model.name()
    );
    voice
}

/// f0 (Hz) of the glide at host block `block`: up one octave and back, linear in pitch.
fn glide_f0_hz(block: u64) -> f64 {
    let blocks_per_half = (GLIDE_HALF_PERIOD_S * HOST_RATE_HZ / BLOCK as f64) as u64;
    let phase = block % (2 * blocks_per_half);
    let up = if phase < blocks_per_half {
        phase
    } else {
        2 * blocks_per_half - phase
    };
    GLIDE_LOW_HZ * (up as f64 / blocks_per_half as f64).exp2()
}

fn steady(c: &mut Criterion) {
    let mut group = c.benchmark_group("steady");
    group.throughput(Throughput::Elements(BLOCK as u64));
    for model in FrictionModel::ALL {
        let mut voice = sounding_voice(model);
        let mut out = [0.0f32; BLOCK];
        group.bench_function(BenchmarkId::from_parameter(model.name()), |b| {
            b.iter(|| {
                voice.process(black_box(&mut out));
                black_box(&out);
            })
        });
        assert_eq!(
            voice.fault_count(),
            0,
            "{}: the voice blew up",
            model.name()
        );
    }
    group.finish();
}

/// Each model's voice with its controls set to `controls(block)` before every block.
fn automated(c: &mut Criterion, name: &str, controls: fn(u64) -> Controls) {
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(BLOCK as u64));
    for model in FrictionModel::ALL {
        let mut voice = sounding_voice(model);
        let mut out = [0.0f32; BLOCK];
        let mut block = 0u64;
        group.bench_function(BenchmarkId::from_parameter(model.name()), |b| {
            b.iter(|| {
                block += 1;
                voice.set_controls(&controls(block));
                voice.process(black_box(&mut out));
                black_box(&out);
            })
        });
        assert_eq!(
            voice.fault_count(),
            0,
            "{}: the voice blew up",
            model.name()
        );
    }
    group.finish();
}

fn glide(c: &mut Criterion) {
    automated(c, "glide", |block| Controls {
        f0_hz: glide_f0_hz(block),
        ..note()
    });
}

/// A player's bowing: force, speed and position automated every block (slow sinusoids around
/// the operating point, as `rosin rt-check` plays them), so that every control ramps all the
/// time and the contact's size follows the force.
fn bowing(c: &mut Criterion) {
    automated(c, "bowing", |block| {
        let t = block as f64 * BLOCK as f64 / HOST_RATE_HZ;
        let sine = |hz: f64| (2.0 * std::f64::consts::PI * hz * t).sin();
        Controls {
            bow_force_n: 0.3 * (1.0 + 0.5 * sine(0.7)),
            bow_velocity_m_per_s: 0.05 * (1.0 + 0.4 * sine(0.3)),
            beta: 0.1 + 0.03 * sine(0.2),
            ..note()
        }
    });
}

/// The instrument body on a 48 kHz stereo output: one body per plugin instance, on the mono sum
/// of the voices, its output written to both channels (the plugin's output is that mono signal
/// on each channel). Same units as the voice benchmarks: the throughput is the block length, so
/// `1e9 / thrpt` ns is the cost per host sample of output (both channels), beside a voice's.
fn body(c: &mut Criterion) {
    let mut group = c.benchmark_group("body");
    group.throughput(Throughput::Elements(BLOCK as u64));
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bodies");
    let mut voice = sounding_voice(FrictionModel::Thermal);
    let mut input = vec![0.0f32; 4096 * BLOCK];
    voice.process(&mut input);
    for name in rosin::body_preset::BODY_NAMES {
        let config = rosin::body_preset::load_body(&dir.join(format!("{name}.toml")))
            .expect("a shipped body");
        let mut body = rosin::body::Body::new(&config, HOST_RATE_HZ).expect("a valid body");
        let mut mono = [0.0f32; BLOCK];
        let mut stereo = [[0.0f32; BLOCK]; 2];
        let mut block = 0usize;
        group.bench_function(BenchmarkId::new("stereo", name), |b| {
            b.iter(|| {
                let at = (block % 4096) * BLOCK;
                block += 1;
                body.process(black_box(&input[at..at + BLOCK]), &mut mono);
                for channel in &mut stereo {
                    channel.copy_from_slice(&mono);
                }
                black_box(&stereo);
            })
        });
    }
    group.finish();
}

fn design(c: &mut Criterion) {
    use rosin::config::StringConfig;
    use rosin::waveguide::Waveguide;
    let mut group = c.benchmark_group("design");
    // (f0, β) of call `i`: each case walks over ten steps and jumps back, so every call moves
    // by at least one step.
    type At = fn(u32) -> (f64, f64);
    let cases: [(&str, At); 3] = [
        ("retune", |i| {
            (GLIDE_LOW_HZ * (1.0 + 0.001 * f64::from(i)), 0.1)
        }),
        ("refit", |i| {
            (GLIDE_LOW_HZ * (1.0 + 0.05 * f64::from(i)), 0.1)
        }),
        // β by 15 % a step, past every string's refit threshold (at most 10 %).
        ("refit_beta", |i| {
            (GLIDE_LOW_HZ, 0.1 * 1.15f64.powi(i as i32))
        }),
    ];
    for (what, at) in cases {
        for fs in [48_000.0, 96_000.0, 192_000.0] {
            let mut wg = Waveguide::new(&StringConfig::default(), fs);
            let mut i = 0u32;
            group.bench_function(BenchmarkId::new(what, fs as u32), |b| {
                b.iter(|| {
                    i = (i + 1) % 10;
                    let (f0, beta) = at(i);
                    wg.design(black_box(f0), black_box(beta));
                })
            });
        }
    }
    group.finish();
}

/// Voices in the `heat` benches: D major from the cello D, one octave (Hz).
const HEAT_PITCHES_HZ: [f64; 8] = [
    146.83, 164.81, 185.00, 196.00, 220.00, 246.94, 277.18, 293.66,
];

/// What the `heat` benches feed the contacts, sample by sample: heat (W), sliding speed (m/s)
/// and force (N), each as one value per voice.
type HeatInputs = Vec<[[f64; 8]; 3]>;

/// Eight voices' contact inputs for [`HEAT_SAMPLES`] samples of steady bowing at
/// [`HEAT_PITCHES_HZ`], and the coefficients they share.
fn heat_inputs() -> (HeatInputs, rosin::thermal::ThermalCoefficients) {
    let config = VoiceConfig {
        quality: Some(rosin::config::Quality::Draft),
        ..VoiceConfig::default()
    };
    let mut inputs = vec![[[0.0; 8]; 3]; HEAT_SAMPLES];
    let mut coeffs = None;
    for (lane, f0_hz) in HEAT_PITCHES_HZ.into_iter().enumerate() {
        let mut voice = Voice::new(&config, HOST_RATE_HZ).expect("default config is valid");
        assert_eq!(
            voice.oversampling(),
            1,
            "the frames must be internal samples"
        );
        voice.set_controls(&Controls { f0_hz, ..note() });
        let mut warm_up = vec![0.0f32; (WARM_UP_S * HOST_RATE_HZ) as usize];
        voice.process(&mut warm_up);
        let mut out = vec![0.0f32; HEAT_SAMPLES];
        let mut frames = vec![rosin::Frame::default(); HEAT_SAMPLES];
        voice.process_frames(&mut out, &mut frames);
        for (input, f) in inputs.iter_mut().zip(&frames) {
            input[0][lane] = (f.friction_force_n * f.v_rel_m_per_s).abs();
            input[1][lane] = f.v_rel_m_per_s.abs();
            input[2][lane] = f.bow_force_n;
        }
        coeffs = Some(voice.string().thermal_coefficients().clone());
    }
    (inputs, coeffs.expect("eight voices"))
}

/// Eight single contacts stepped in turn over the inputs, as eight voices step them; returns
/// the sum of their μ, so that nothing is optimised away. Compiled like the voice's loop.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn heat_one_by_one(
    contacts: &mut [rosin::thermal::ThermalContact; 8],
    coeffs: &rosin::thermal::ThermalCoefficients,
    inputs: &[[[f64; 8]; 3]],
) -> f64 {
    let mut sum = 0.0;
    for (lane, contact) in contacts.iter_mut().enumerate() {
        for [heat, sliding, force] in inputs {
            contact.step(coeffs, heat[lane], sliding[lane], force[lane]);
            sum += contact.mu(coeffs);
        }
    }
    sum
}

/// Two contacts of four lanes, the voices 0–3 and 4–7, stepped over the same inputs.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn heat_lanes_4(
    groups: &mut [rosin::thermal::ThermalContact<4>; 2],
    coeffs: &rosin::thermal::ThermalCoefficients,
    inputs: &[[[f64; 8]; 3]],
) -> f64 {
    let mut sum = 0.0;
    for (g, contact) in groups.iter_mut().enumerate() {
        for [heat, sliding, force] in inputs {
            let of = |x: &[f64; 8]| -> [f64; 4] { std::array::from_fn(|l| x[4 * g + l]) };
            contact.step_lanes(coeffs, of(heat), of(sliding), of(force));
            sum += contact.mu_lanes(coeffs).iter().sum::<f64>();
        }
    }
    sum
}

/// One contact of eight lanes stepped over the same inputs.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn heat_lanes_8(
    contact: &mut rosin::thermal::ThermalContact<8>,
    coeffs: &rosin::thermal::ThermalCoefficients,
    inputs: &[[[f64; 8]; 3]],
) -> f64 {
    let mut sum = 0.0;
    for &[heat, sliding, force] in inputs {
        contact.step_lanes(coeffs, heat, sliding, force);
        sum += contact.mu_lanes(coeffs).iter().sum::<f64>();
    }
    sum
}

fn heat(c: &mut Criterion) {
    use rosin::thermal::ThermalContact;
    let (inputs, coeffs) = heat_inputs();
    let mut group = c.benchmark_group("heat");
    group.throughput(Throughput::Elements(8 * HEAT_SAMPLES as u64));
    let mut single: [ThermalContact; 8] = std::array::from_fn(|_| ThermalContact::new(&coeffs));
    group.bench_function("one_by_one", |b| {
        b.iter(|| black_box(heat_one_by_one(&mut single, &coeffs, black_box(&inputs))))
    });
    let mut fours = [(); 2].map(|_| ThermalContact::<4>::new_lanes(&coeffs));
    group.bench_function("lanes_4", |b| {
        b.iter(|| black_box(heat_lanes_4(&mut fours, &coeffs, black_box(&inputs))))
    });
    let mut eight = ThermalContact::<8>::new_lanes(&coeffs);
    group.bench_function("lanes_8", |b| {
        b.iter(|| black_box(heat_lanes_8(&mut eight, &coeffs, black_box(&inputs))))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = steady, glide, bowing, body, design, heat
}
criterion_main!(benches);
