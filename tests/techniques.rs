//! Playing techniques on the same strings (issue 11): pizzicato (a finger pluck, the bow lifted)
//! and natural harmonics (a finger lightly touching a node), `src/pluck.rs` and `src/touch.rs`.
//!
//! Pitch, decay, the pluck's missing partials, the finger's width, the same sound at every
//! internal rate, re-plucks; harmonics plucked and bowed at ½ and ⅓ of the length, and the
//! fundamental back once the finger lifts; real-time safety (no allocation, finite output, no
//! subnormals, host block size irrelevant); and bit-identical output for voices that never pluck
//! or touch.

mod common;

use common::{cents, dtft_magnitude, peak_frequency};
use rosin::{
    BowedString, CalibrationContact, Controls, FrictionModel, Pluck, Quality, StringConduction,
    Touch, Voice, VoiceConfig,
};
use std::f64::consts::PI;

/// Host rate of most tests (Hz).
const HOST_RATE_HZ: f64 = 48_000.0;
/// The cello D's open pitch (Hz).
const F0_HZ: f64 = 146.8;

/// A voice at `rate_hz` and `quality` with the bow lifted at β = `beta`.
fn lifted_voice(quality: Quality, rate_hz: f64, beta: f64) -> Voice {
    let config = VoiceConfig {
        quality: Some(quality),
        ..VoiceConfig::default()
    };
    let mut v = Voice::new(&config, rate_hz).expect("valid config");
    v.set_controls(&lifted(beta));
    v
}

/// The controls of a pizzicato: the bow off the string at `beta`.
fn lifted(beta: f64) -> Controls {
    Controls {
        f0_hz: F0_HZ,
        beta,
        ..Controls::default()
    }
}

/// A light bow, as for a harmonic (0.15 N at 0.15 m/s, β = 0.1). Lighter and faster (0.1 N at
/// 0.2 m/s) the octave harmonic breaks up into the next one (the 4th partial strongest).
fn light_bow() -> Controls {
    Controls {
        bow_force_n: 0.15,
        bow_velocity_m_per_s: 0.15,
        beta: 0.1,
        f0_hz: F0_HZ,
        bow_on: true,
    }
}

/// The default pizzicato with its position changed.
fn pluck_at(position: f64) -> Pluck {
    Pluck {
        position,
        ..Pluck::default()
    }
}

fn render(v: &mut Voice, seconds: f64) -> Vec<f64> {
    let mut out = vec![0.0f32; (seconds * v.host_rate_hz()).round() as usize];
    v.process(&mut out);
    out.iter().map(|&x| x as f64).collect()
}

/// `x[t0 .. t0 + len]` (seconds at `rate`).
fn window(x: &[f64], rate: f64, t0: f64, len: f64) -> &[f64] {
    &x[(t0 * rate) as usize..][..(len * rate) as usize]
}

fn db(x: f64) -> f64 {
    20.0 * x.log10()
}

/// Inharmonicity B = π²·EI/(T·L²) of the default string.
fn inharmonicity() -> f64 {
    let s = VoiceConfig::default().string;
    PI * PI * s.bending_stiffness_n_m2 / (s.tension_n() * s.length_m * s.length_m)
}

/// Levels (dB) of partials 1..=n of `x`, each the peak near the stiff string's frequency.
fn partial_levels(x: &[f64], rate: f64, f1: f64, n: usize) -> Vec<f64> {
    let b = inharmonicity();
    (1..=n)
        .map(|k| {
            let k = k as f64;
            let f = k * f1 * ((1.0 + b * k * k) / (1.0 + b)).sqrt();
            db(dtft_magnitude(
                x,
                rate,
                peak_frequency(x, rate, f, 0.002 * f + 1.0),
            ))
        })
        .collect()
}

/// The strongest of partials 1..=n of `x` (numbered from 1) and its frequency (Hz).
fn strongest_partial(x: &[f64], rate: f64, n: usize) -> (usize, f64) {
    let levels = partial_levels(x, rate, F0_HZ, n);
    let k = (0..n)
        .max_by(|&i, &j| levels[i].total_cmp(&levels[j]))
        .unwrap()
        + 1;
    let f = k as f64 * F0_HZ;
    (k, peak_frequency(x, rate, f, 0.01 * f))
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|y| y * y).sum::<f64>() / x.len() as f64).sqrt()
}

fn shown(levels: &[f64]) -> String {
    let l: Vec<String> = levels
        .iter()
        .map(|z| format!("{:.1}", z - levels[0]))
        .collect();
    l.join(" ")
}

// ---------------------------------------------------------------------------------------------
// Pizzicato
// ---------------------------------------------------------------------------------------------

#[test]
fn a_pluck_at_a_fifth_sounds_f0_and_rings_down_with_the_strings_q() {
    let mut v = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
    v.pluck(&pluck_at(0.2));
    let x = render(&mut v, 1.6);
    let f = peak_frequency(
        window(&x, HOST_RATE_HZ, 0.05, 1.0),
        HOST_RATE_HZ,
        F0_HZ,
        3.0,
    );
    let c = cents(f, F0_HZ);
    eprintln!("pluck at 1/5: {f:.4} Hz ({c:+.3} cents)");
    assert!(c.abs() < 3.0, "plucked {f:.3} Hz, {c:+.2} cents from f0");

    // The level falls in every 0.1 s window.
    let levels: Vec<f64> = (0..14)
        .map(|k| db(rms(window(&x, HOST_RATE_HZ, 0.1 * k as f64, 0.1))))
        .collect();
    eprintln!("window levels (dB re 1 N): {levels:.2?}");
    for k in 1..levels.len() {
        assert!(
            levels[k] < levels[k - 1],
            "window {k}: {:.2} dB after {:.2} dB",
            levels[k],
            levels[k - 1]
        );
    }
    // Each low partial decays at the string's rate π·f/Q (within the loss filter's ×0.6–×1.7).
    let q_set = VoiceConfig::default().string.q_transverse;
    for n in 1..=3 {
        let f_n = n as f64 * f;
        let a1 = dtft_magnitude(window(&x, HOST_RATE_HZ, 0.1, 0.5), HOST_RATE_HZ, f_n);
        let a2 = dtft_magnitude(window(&x, HOST_RATE_HZ, 1.0, 0.5), HOST_RATE_HZ, f_n);
        let q = PI * f_n / ((a1 / a2).ln() / 0.9);
        eprintln!("partial {n}: Q {q:.0} (string {q_set})");
        assert!(
            q > 0.6 * q_set && q < 1.7 * q_set,
            "partial {n}: Q {q:.0} vs the string's {q_set}"
        );
    }
    // The overall level falls faster than the fundamental (the upper partials go first), but
    // not faster than three times.
    let fundamental_db_per_s = 20.0 * PI * F0_HZ / q_set / std::f64::consts::LN_10;
    let slope = (levels[2] - levels[12]) / 1.0;
    eprintln!(
        "level falls {slope:.1} dB/s; the fundamental at Q {q_set}: {fundamental_db_per_s:.1} dB/s"
    );
    assert!(slope > 0.8 * fundamental_db_per_s && slope < 3.0 * fundamental_db_per_s);
}

#[test]
fn a_pluck_at_a_node_of_partial_5_lacks_the_5th_and_10th_partials() {
    // Whatever the bow position that splits the waveguide (the bow is lifted), and at two rates.
    for &(quality, beta) in &[
        (Quality::Draft, 0.1),
        (Quality::Draft, 0.19),
        (Quality::Normal, 0.13),
    ] {
        let mut v = lifted_voice(quality, HOST_RATE_HZ, beta);
        v.pluck(&pluck_at(0.2));
        let x = render(&mut v, 0.25);
        let levels = partial_levels(window(&x, HOST_RATE_HZ, 0.02, 0.2), HOST_RATE_HZ, F0_HZ, 11);
        eprintln!(
            "{quality:?}, split at β = {beta}: partials 1–11 (dB re 1st) {}",
            shown(&levels)
        );
        for n in [5usize, 10] {
            let (below, above) = (levels[n - 2], levels[n]);
            let depth = below.min(above) - levels[n - 1];
            eprintln!("  partial {n}: {depth:.1} dB below its weaker neighbour");
            assert!(
                depth >= 20.0,
                "{quality:?}, β {beta}: partial {n} only {depth:.1} dB below its neighbours"
            );
        }
    }
}

#[test]
fn a_wider_finger_gives_a_darker_pluck() {
    // Partial levels (dB) of a pluck at 0.13 with a finger `width_m` wide, first 100 ms.
    let spectrum = |width_m: f64| {
        let mut v = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
        v.pluck(&Pluck {
            position: 0.13,
            displacement_m: 0.002,
            finger_width_m: width_m,
        });
        let x = render(&mut v, 0.12);
        let w = window(&x, HOST_RATE_HZ, 0.01, 0.1);
        let b = inharmonicity();
        (1..=60)
            .map(|k| {
                let k = k as f64;
                let f = k * F0_HZ * ((1.0 + b * k * k) / (1.0 + b)).sqrt();
                (f, dtft_magnitude(w, HOST_RATE_HZ, f))
            })
            .collect::<Vec<_>>()
    };
    let centroid = |s: &[(f64, f64)]| {
        let power: f64 = s.iter().map(|(_, a)| a * a).sum();
        s.iter().map(|(f, a)| f * a * a).sum::<f64>() / power
    };
    // Partials 30–60 (4.4–8.9 kHz) against 1–5.
    let upper_band_db = |s: &[(f64, f64)]| {
        let band = |r: std::ops::RangeInclusive<usize>| {
            s[r.start() - 1..*r.end()]
                .iter()
                .map(|(_, a)| a * a)
                .sum::<f64>()
        };
        10.0 * (band(30..=60) / band(1..=5)).log10()
    };
    let widths = [0.002, 0.01, 0.02, 0.04];
    let spectra: Vec<_> = widths.iter().map(|&w| spectrum(w)).collect();
    let centroids: Vec<f64> = spectra.iter().map(|s| centroid(s)).collect();
    let upper: Vec<f64> = spectra.iter().map(|s| upper_band_db(s)).collect();
    eprintln!("finger widths {widths:?} m: spectral centroids {centroids:.1?} Hz");
    eprintln!("  partials 30–60 against 1–5: {upper:.1?} dB");
    for k in 1..widths.len() {
        assert!(
            centroids[k] < centroids[k - 1] && upper[k] < upper[k - 1],
            "a {} m finger is not darker than a {} m one",
            widths[k],
            widths[k - 1]
        );
    }
    // The raised cosine's roll-off, −6 dB at c/w (5 kHz for 40 mm on the cello D).
    assert!(upper[0] - upper[3] > 3.0, "the width barely matters");
}

#[test]
fn a_pluck_sounds_the_same_at_every_internal_rate() {
    // Internal rates 44.1, 48, 96 and 192 kHz.
    let runs = [
        (Quality::Draft, 44_100.0),
        (Quality::Draft, 48_000.0),
        (Quality::Normal, 48_000.0),
        (Quality::High, 48_000.0),
    ];
    let mut reference: Option<(f64, Vec<f64>)> = None;
    let (mut worst_cents, mut worst_db) = (0.0f64, 0.0f64);
    for &(quality, rate) in &runs {
        let mut v = lifted_voice(quality, rate, 0.1);
        v.pluck(&pluck_at(0.3));
        let x = render(&mut v, 0.52);
        let w = window(&x, rate, 0.02, 0.5);
        let f = peak_frequency(w, rate, F0_HZ, 2.0);
        // The pluck's spectral envelope: the first 40 ms, before the partials' decays (whose
        // loss filters differ slightly between rates) tilt it.
        let levels = partial_levels(window(&x, rate, 0.003, 0.04), rate, f, 24);
        eprintln!(
            "internal {} Hz: f0 {:+.3} cents, partials {}",
            v.internal_rate_hz(),
            cents(f, F0_HZ),
            shown(&levels)
        );
        match &reference {
            None => reference = Some((f, levels)),
            Some((f_ref, l_ref)) => {
                worst_cents = worst_cents.max(cents(f, *f_ref).abs());
                for (n, (a, b)) in levels.iter().zip(l_ref).enumerate() {
                    // Partials within 50 dB of the fundamental (the rest is below audibility).
                    if b - l_ref[0] > -50.0 {
                        let d = (a - levels[0]) - (b - l_ref[0]);
                        worst_db = worst_db.max(d.abs());
                        assert!(
                            d.abs() < 1.0,
                            "internal {} Hz: partial {} differs by {d:+.2} dB",
                            v.internal_rate_hz(),
                            n + 1
                        );
                    }
                }
            }
        }
    }
    eprintln!(
        "across rates: pitch within {worst_cents:.3} cents, partials within {worst_db:.2} dB"
    );
    assert!(
        worst_cents < 0.1,
        "pitch differs by {worst_cents:.3} cents across rates"
    );
}

#[test]
fn a_re_pluck_adds_to_the_ringing_string() {
    let second_at = (0.3 * HOST_RATE_HZ) as usize;
    let len = (0.8 * HOST_RATE_HZ) as usize;
    let first = Pluck::default();
    let second = Pluck {
        position: 0.31,
        displacement_m: 0.0015,
        finger_width_m: 0.015,
    };
    // Both plucks on one voice.
    let mut v = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
    v.pluck(&first);
    let mut both = vec![0.0f32; len];
    v.process(&mut both[..second_at]);
    v.pluck(&second);
    v.process(&mut both[second_at..]);
    // Each alone.
    let mut v = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
    v.pluck(&first);
    let mut a = vec![0.0f32; len];
    v.process(&mut a);
    let mut v = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
    let mut b = vec![0.0f32; len];
    v.process(&mut b[..second_at]);
    v.pluck(&second);
    v.process(&mut b[second_at..]);
    // The string without the bow is linear: the re-pluck adds its motion to the ringing one.
    let peak = both.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    let worst = (0..len)
        .map(|i| (both[i] - (a[i] + b[i])).abs())
        .fold(0.0f32, f32::max);
    eprintln!("re-pluck: largest deviation from the sum {worst:.2e} N (peak {peak:.3} N)");
    assert!(
        worst < 1e-4 * peak,
        "re-pluck deviates from the sum by {worst} N"
    );
    // And it is heard: the second pluck's motion is as strong as the first one's was.
    let level = |x: &[f32]| rms(&x.iter().map(|&y| y as f64).collect::<Vec<_>>());
    let (first_start, second_start) = (0..4800, second_at..second_at + 4800);
    let (l_first, l_second) = (level(&a[first_start]), level(&b[second_start.clone()]));
    eprintln!("first pluck {l_first:.3} N rms, second {l_second:.3} N rms over their first 0.1 s");
    assert!(l_second > 0.5 * l_first && level(&both[second_start]) > 0.01);
    // Plucks faster than the pending slots (five within one period) still add, all in the lines.
    let mut v = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
    for _ in 0..6 {
        v.pluck(&first);
        v.process(&mut [0.0f32; 16]);
    }
    let x = render(&mut v, 0.5);
    let f = peak_frequency(
        window(&x, HOST_RATE_HZ, 0.05, 0.4),
        HOST_RATE_HZ,
        F0_HZ,
        3.0,
    );
    assert!(cents(f, F0_HZ).abs() < 3.0 && x.iter().all(|y| y.is_finite()));
}

// ---------------------------------------------------------------------------------------------
// Natural harmonics
// ---------------------------------------------------------------------------------------------

/// The matched finger (R = 2·Z0) of the default string at `position`.
fn finger(position: f64) -> Touch {
    Touch::matched(position, &VoiceConfig::default().string)
}

#[test]
fn a_plucked_harmonic_sounds_the_nth_partial_and_the_fundamental_returns_without_the_finger() {
    // ¼ and ⅕ are within the lumped filters' reach of the bow: the finger acts at ¾ and ⅘, which
    // leave the same harmonics.
    for &(position, n) in &[
        (0.5, 2usize),
        (1.0 / 3.0, 3),
        (2.0 / 3.0, 3),
        (0.25, 4),
        (0.2, 5),
    ] {
        let mut v = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
        v.set_touch(Some(finger(position)));
        v.process(&mut [0.0f32; 128]);
        v.pluck(&pluck_at(0.15));
        let x = render(&mut v, 0.6);
        let (k, f) = strongest_partial(window(&x, HOST_RATE_HZ, 0.2, 0.4), HOST_RATE_HZ, 8);
        let c = cents(f, n as f64 * F0_HZ);
        eprintln!(
            "plucked, finger at {position:.3} (acting at {:.3}): strongest partial {k}, {c:+.2} cents",
            v.touch_position_effective().unwrap()
        );
        assert_eq!(k, n, "finger at {position}: partial {k} is the strongest");
        assert!(
            c.abs() < 5.0,
            "finger at {position}: {c:+.2} cents from {n}·f0"
        );
        // Lift the finger and pluck again: the fundamental is back, as loud and as long-lived as
        // on a string never touched (the harmonic rings on beside it).
        v.set_touch(None);
        v.process(&mut [0.0f32; 128]);
        assert_eq!(v.touch(), None);
        assert_eq!(v.touch_position_effective(), None);
        v.pluck(&pluck_at(0.15));
        let x = render(&mut v, 1.0);
        let mut fresh = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
        fresh.pluck(&pluck_at(0.15));
        let y = render(&mut fresh, 1.0);
        let fundamental = |x: &[f64], t0: f64| {
            dtft_magnitude(window(x, HOST_RATE_HZ, t0, 0.4), HOST_RATE_HZ, F0_HZ)
        };
        let (early, late) = (fundamental(&x, 0.05), fundamental(&x, 0.55));
        let difference = db(early / fundamental(&y, 0.05));
        let q = PI * F0_HZ / ((early / late).ln() / 0.5);
        eprintln!(
            "  lifted and plucked again: fundamental {difference:+.2} dB against an untouched string, Q {q:.0}"
        );
        assert!(difference.abs() < 0.5, "fundamental {difference:+.2} dB");
        let q_set = VoiceConfig::default().string.q_transverse;
        assert!(q > 0.6 * q_set && q < 1.7 * q_set, "fundamental Q {q:.0}");
    }
}

#[test]
fn a_bowed_harmonic_sounds_the_nth_partial_and_the_fundamental_returns_once_the_finger_lifts() {
    // After the harmonic the bow presses on (0.5 N at 0.05 m/s). With the finger kept on the
    // string that still plays the harmonic; with it lifted the fundamental takes over. (The
    // harmonic's motion is a stable regime of the free string too: with the same light bow it
    // goes on for seconds after the finger lifts, as a flautando harmonic can, and at 0.3 N it
    // gives way after 0.2–0.4 s or not, depending on the history.)
    let pressed = Controls {
        bow_force_n: 0.5,
        bow_velocity_m_per_s: 0.05,
        ..light_bow()
    };
    for quality in [Quality::Draft, Quality::Normal] {
        for &(position, n) in &[(0.5, 2usize), (1.0 / 3.0, 3)] {
            for lift in [false, true] {
                let mut v = lifted_voice(quality, HOST_RATE_HZ, 0.1);
                v.set_touch(Some(finger(position)));
                v.process(&mut [0.0f32; 480]);
                v.set_controls(&light_bow());
                let x = render(&mut v, 0.8);
                let (k, f) = strongest_partial(window(&x, HOST_RATE_HZ, 0.3, 0.5), HOST_RATE_HZ, 8);
                let c = cents(f, n as f64 * F0_HZ);
                if !lift {
                    eprintln!(
                        "{quality:?}, bowed, finger at {position:.3}: strongest partial {k}, {c:+.2} cents"
                    );
                }
                assert_eq!(k, n, "finger at {position}: partial {k} is the strongest");
                assert!(
                    c.abs() < 5.0,
                    "finger at {position}: {c:+.2} cents from {n}·f0"
                );
                if lift {
                    v.set_touch(None);
                }
                v.set_controls(&pressed);
                let x = render(&mut v, 1.0);
                let (k, _) = strongest_partial(window(&x, HOST_RATE_HZ, 0.5, 0.5), HOST_RATE_HZ, 8);
                eprintln!("  pressed on, finger lifted: {lift}: strongest partial {k}");
                assert_eq!(
                    k,
                    if lift { 1 } else { n },
                    "finger at {position}, lifted: {lift}"
                );
            }
        }
    }
}

#[test]
fn a_finger_too_close_to_the_bow_acts_at_its_mirror_image_and_lifts_after_its_ramp() {
    for &rate in &[48_000.0, 96_000.0, 192_000.0] {
        let mut s = BowedString::new(&VoiceConfig::default(), rate).unwrap();
        s.set_controls(&lifted(0.1));
        s.set_touch(Some(finger(0.5)));
        s.tick();
        assert!((s.touch_position_effective().unwrap() - 0.5).abs() < 1.0 / (rate / F0_HZ));
        // A finger next to the bow, or between it and the bridge, acts at its mirror image.
        for position in [0.12, 0.05] {
            s.set_touch(Some(finger(position)));
            let acts = s.touch_position_effective().unwrap();
            eprintln!("{rate} Hz: a finger at {position} (β = 0.1) acts at {acts:.4}");
            assert!((acts - (1.0 - position)).abs() < 1.0 / (rate / F0_HZ));
        }
        // Non-finite touches are ignored.
        s.set_touch(Some(Touch {
            position: f64::NAN,
            resistance_kg_per_s: 1.0,
        }));
        assert_eq!(s.touch().unwrap().position, 0.05);
        // Lifted: gone after the ramp (1.33 ms).
        s.set_touch(None);
        assert_eq!(s.touch(), None);
        for _ in 0..(0.002 * rate) as usize {
            s.tick();
        }
        assert_eq!(s.touch_position_effective(), None);
    }
}

// ---------------------------------------------------------------------------------------------
// Real-time safety and unchanged behaviour
// ---------------------------------------------------------------------------------------------

/// The scripted host's events for 64-sample block number `b`: plucks, touches, lifts, NaN and
/// extreme values, with f0 and β gliding and the bow coming and going.
fn events_at(v: &mut Voice, b: usize) {
    let string = VoiceConfig::default().string;
    let weird = [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e300, -1e-300];
    let t = (b * 64) as f64 / v.host_rate_hz();
    v.set_controls(&Controls {
        f0_hz: F0_HZ * (1.0 + 0.05 * (9.0 * t).sin()),
        beta: 0.1 + 0.05 * (5.0 * t).sin(),
        bow_on: (b / 40) % 3 == 1,
        ..light_bow()
    });
    match b % 23 {
        0 => v.pluck(&Pluck {
            position: 0.1 + 0.8 * ((b * 7 % 13) as f64 / 13.0),
            displacement_m: 0.003 * (t * 3.0).cos(),
            finger_width_m: 0.001 * (b % 30) as f64,
        }),
        5 => v.set_touch(Some(Touch::matched(
            [0.5, 1.0 / 3.0, 0.25, 0.9, 0.05][b % 5],
            &string,
        ))),
        9 => {
            let w = weird[b % weird.len()];
            v.pluck(&Pluck {
                position: w,
                displacement_m: w,
                finger_width_m: w,
            });
            v.pluck(&Pluck {
                displacement_m: w,
                ..Pluck::default()
            });
            v.set_touch(Some(Touch {
                position: w,
                resistance_kg_per_s: w,
            }));
            v.set_touch(Some(Touch {
                position: 0.4,
                resistance_kg_per_s: w,
            }));
        }
        15 => v.set_touch(None),
        _ => {}
    }
}

/// Renders `out` in host blocks of `block` samples, with the scripted host's events at every
/// multiple of 64 samples (so that any block size meets them at the same samples).
fn play_techniques(v: &mut Voice, out: &mut [f32], block: usize) {
    let mut pos = 0;
    while pos < out.len() {
        let end = (pos + block).min(out.len());
        let mut p = pos;
        while p < end {
            if p % 64 == 0 {
                events_at(v, p / 64);
            }
            let n = (64 - p % 64).min(end - p);
            v.process(&mut out[p..p + n]);
            p += n;
        }
        pos = end;
    }
}

fn first_bad(x: &[f32]) -> Option<usize> {
    x.iter().position(|y| !y.is_finite() || y.is_subnormal())
}

#[test]
fn techniques_keep_the_output_finite_and_normal_and_the_block_size_irrelevant() {
    for model in FrictionModel::ALL {
        let config = VoiceConfig {
            model,
            ..VoiceConfig::default()
        };
        let len = (3.0 * HOST_RATE_HZ) as usize;
        let mut outputs = Vec::new();
        for block in [64usize, 100] {
            let mut v = Voice::new(&config, HOST_RATE_HZ).unwrap();
            let mut out = vec![0.0f32; len];
            play_techniques(&mut v, &mut out, block);
            if let Some(i) = first_bad(&out) {
                panic!("{}: sample {i} is {}", model.name(), out[i]);
            }
            assert_eq!(v.fault_count(), 0, "{}: the voice blew up", model.name());
            assert!(
                out.iter().any(|y| y.abs() > 0.01),
                "{}: silent",
                model.name()
            );
            outputs.push(out);
        }
        let same = outputs[0]
            .iter()
            .zip(&outputs[1])
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(
            same,
            "{}: the output depends on the host block size",
            model.name()
        );
        // A long silent tail after it all, a finger resting on the string, stays normal and
        // dies away.
        let mut v = Voice::new(&config, HOST_RATE_HZ).unwrap();
        let mut out = vec![0.0f32; len];
        play_techniques(&mut v, &mut out, 64);
        v.set_controls(&lifted(0.1));
        v.set_touch(Some(finger(0.5)));
        let mut tail = vec![0.0f32; (20.0 * HOST_RATE_HZ) as usize];
        v.process(&mut tail);
        if let Some(i) = first_bad(&tail) {
            panic!("{}: tail sample {i} is {}", model.name(), tail[i]);
        }
        let last = &tail[tail.len() - 4800..];
        assert!(
            last.iter().all(|y| y.abs() < 1e-6),
            "{}: no decay",
            model.name()
        );
    }
}

#[cfg(not(debug_assertions))]
mod alloc_count {
    //! A counting allocator (release builds, as CI runs the tests; see `tests/invariants.rs`).
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static ARMED: Cell<bool> = const { Cell::new(false) };
        static CALLS: Cell<u64> = const { Cell::new(0) };
    }

    struct CountingAllocator;

    fn note_call() {
        let _ = ARMED.try_with(|armed| {
            if armed.get() {
                let _ = CALLS.try_with(|c| c.set(c.get() + 1));
            }
        });
    }

    // SAFETY: every call is forwarded unchanged to the system allocator.
    unsafe impl GlobalAlloc for CountingAllocator {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            note_call();
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            note_call();
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            note_call();
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    #[global_allocator]
    static ALLOCATOR: CountingAllocator = CountingAllocator;

    /// Runs `f` and returns the number of allocator calls it made on this thread.
    pub fn count(f: impl FnOnce()) -> u64 {
        CALLS.with(|c| c.set(0));
        ARMED.with(|a| a.set(true));
        f();
        ARMED.with(|a| a.set(false));
        CALLS.with(|c| c.get())
    }
}

#[cfg(not(debug_assertions))]
#[test]
fn plucking_and_touching_do_not_allocate() {
    for &rate in &[44_100.0, HOST_RATE_HZ, 96_000.0] {
        for quality in [Quality::Draft, Quality::High] {
            let config = VoiceConfig {
                quality: Some(quality),
                ..VoiceConfig::default()
            };
            let mut v = Voice::new(&config, rate).unwrap();
            let mut out = vec![0.0f32; 64 * 400];
            let calls = alloc_count::count(|| {
                play_techniques(&mut v, &mut out, 64);
                v.reset();
            });
            assert_eq!(
                calls, 0,
                "{quality:?} at {rate} Hz: {calls} allocator calls"
            );
            // The guard sees allocations.
            assert!(alloc_count::count(|| drop(std::hint::black_box(vec![0u8; 8]))) > 0);
        }
    }
}

/// The render of `tests/invariants.rs`-style automation (f0, β and force gliding, the bow lifted
/// after 400 blocks, an impulse at block 450) as an FNV-1a hash of its bits.
fn automation_hash(
    model: FrictionModel,
    quality: Quality,
    calls: impl Fn(&mut Voice, usize),
) -> u64 {
    let mut config = VoiceConfig {
        model,
        quality: Some(quality),
        ..VoiceConfig::default()
    };
    // The hashes were recorded with 1-D conduction into the string and the rig calibration;
    // both are still selectable and reproduce that engine bit for bit, which is what this
    // comparison needs (the default heat model has changed the sound since; tests/thermal3d.rs).
    config.contact.string_conduction = StringConduction::OneDimensional;
    config.contact.calibration = CalibrationContact::Rig;
    let mut v = Voice::new(&config, HOST_RATE_HZ).unwrap();
    let mut out = [0.0f32; 64];
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in 0..600 {
        let t = b as f64 / 600.0;
        v.set_controls(&Controls {
            bow_force_n: 0.3 + 0.1 * (7.0 * t).sin(),
            bow_velocity_m_per_s: 0.05,
            beta: 0.1 + 0.04 * (13.0 * t).sin(),
            f0_hz: F0_HZ * (1.0 + 0.03 * (40.0 * t).sin()),
            bow_on: b < 400,
        });
        if b == 450 {
            v.excite(0.01);
        }
        calls(&mut v, b);
        v.process(&mut out);
        for y in out {
            h ^= y.to_bits() as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

#[test]
fn voices_that_never_pluck_or_touch_are_bit_identical_to_before() {
    // Hashes first recorded with the engine before plucks and touches existed (commit 6f52fc1),
    // and recorded again when the string became constant-Q (its loss filters changed the
    // sound; tests/string.rs) and when each string's β refit threshold was spread over the
    // pitches (`rosin::waveguide::beta_refit_threshold`; the β automation here refits at other
    // moments), and again when each string began to check that threshold at every redesign
    // check and got a retune threshold of its own (`rosin::string::redesign_beta_threshold`;
    // the same automation refits and retunes at other moments again): what this guards is that
    // calls which do nothing change nothing.
    let before = [
        (
            FrictionModel::Thermal,
            Quality::Draft,
            0x9a1c_3ae0_a024_acfau64,
        ),
        (
            FrictionModel::Thermal,
            Quality::Normal,
            0x4684_3c09_7409_00b9,
        ),
        (FrictionModel::Curve, Quality::High, 0x5559_ced6_fe97_8306),
    ];
    for (model, quality, hash) in before {
        let plain = automation_hash(model, quality, |_, _| {});
        eprintln!("{} {quality:?}: {plain:#018x}", model.name());
        assert_eq!(
            plain,
            hash,
            "{} {quality:?}: the output changed ({plain:#018x})",
            model.name()
        );
        // Calls that do nothing (a pluck of zero depth or with NaN, lifting a finger that is not
        // there) change nothing either.
        let no_ops = automation_hash(model, quality, |v, b| {
            if b % 50 == 7 {
                v.pluck(&Pluck {
                    displacement_m: 0.0,
                    ..Pluck::default()
                });
                v.pluck(&Pluck {
                    position: f64::NAN,
                    ..Pluck::default()
                });
                v.set_touch(None);
                v.set_touch(Some(Touch {
                    position: f64::INFINITY,
                    resistance_kg_per_s: 1.0,
                }));
            }
        });
        assert_eq!(
            no_ops,
            hash,
            "{} {quality:?}: no-op calls changed the output",
            model.name()
        );
    }
}

#[test]
fn reset_after_plucks_and_touches_equals_a_fresh_voice() {
    let mut used = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
    let mut out = vec![0.0f32; 64 * 300];
    play_techniques(&mut used, &mut out, 64);
    // Mid-pluck and mid-touch.
    used.set_touch(Some(finger(0.5)));
    used.pluck(&Pluck::default());
    used.process(&mut out[..10]);
    used.reset();
    let mut fresh = lifted_voice(Quality::Draft, HOST_RATE_HZ, 0.1);
    fresh.reset();
    for v in [&mut used, &mut fresh] {
        v.set_controls(&light_bow());
    }
    let a = render(&mut used, 0.5);
    let b = render(&mut fresh, 0.5);
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(used.touch(), None);
}
