//! Shared helpers of the integration tests: running a bowed note, spectral measurements.
#![allow(dead_code)]

use rosin::{BowedString, Controls, Frame, FrictionModel, VoiceConfig};
use std::f64::consts::PI;
use std::process::{Command, Output};

/// Runs the `rosin` binary with `args`.
pub fn rosin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rosin"))
        .args(args)
        .output()
        .expect("rosin runs")
}

/// A command's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The paper's operating point: cello D, v_b = 0.05 m/s (physics.md §10.5).
pub fn bowed(force_n: f64, beta: f64) -> Controls {
    Controls {
        bow_force_n: force_n,
        bow_velocity_m_per_s: 0.05,
        beta,
        f0_hz: 146.8,
        bow_on: true,
    }
}

/// Runs a string from rest for `seconds` at `rate_hz` with fixed controls; returns every frame.
pub fn run(model: FrictionModel, rate_hz: f64, controls: &Controls, seconds: f64) -> Vec<Frame> {
    let config = VoiceConfig {
        model,
        ..VoiceConfig::default()
    };
    let mut s = BowedString::new(&config, rate_hz).expect("valid config");
    s.set_controls(controls);
    (0..(seconds * rate_hz) as usize)
        .map(|_| s.tick())
        .collect()
}

/// Magnitude of the DTFT of the Hann-windowed `x` at `f_hz`.
pub fn dtft_magnitude(x: &[f64], fs: f64, f_hz: f64) -> f64 {
    let n = x.len();
    let w = 2.0 * PI * f_hz / fs;
    let (mut re, mut im) = (0.0, 0.0);
    // Recursive phasor to keep this O(n) with few trig calls.
    let (c, s) = (w.cos(), w.sin());
    let (mut pr, mut pi) = (1.0, 0.0);
    for (i, &v) in x.iter().enumerate() {
        let hann = 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos();
        re += v * hann * pr;
        im -= v * hann * pi;
        let npr = pr * c - pi * s;
        pi = pr * s + pi * c;
        pr = npr;
    }
    (re * re + im * im).sqrt()
}

/// Frequency of the largest spectral peak within `f_guess ± halfwidth` Hz, refined to 1e-4 Hz
/// by golden-section search on the windowed DTFT.
pub fn peak_frequency(x: &[f64], fs: f64, f_guess: f64, halfwidth: f64) -> f64 {
    // Coarse scan, then golden section around the best bin.
    let steps = 200;
    let mut best = (f_guess, 0.0);
    for i in 0..=steps {
        let f = f_guess - halfwidth + 2.0 * halfwidth * i as f64 / steps as f64;
        let m = dtft_magnitude(x, fs, f);
        if m > best.1 {
            best = (f, m);
        }
    }
    let d = 2.0 * halfwidth / steps as f64;
    let (mut a, mut b) = (best.0 - d, best.0 + d);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    while b - a > 1e-4 {
        let c1 = b - g * (b - a);
        let c2 = a + g * (b - a);
        if dtft_magnitude(x, fs, c1) > dtft_magnitude(x, fs, c2) {
            b = c2;
        } else {
            a = c1;
        }
    }
    0.5 * (a + b)
}

/// Pitch difference in cents.
pub fn cents(f: f64, reference: f64) -> f64 {
    1200.0 * (f / reference).log2()
}

/// The classification of each run of `specs` with `config`, in order, on two threads (the
/// machine's two cores), as a Schelleng grid is run.
pub fn classify_runs(
    config: &VoiceConfig,
    specs: &[rosin::research::RunSpec],
) -> Vec<rosin::classify::Classification> {
    std::thread::scope(|s| {
        let halves: Vec<_> = specs
            .chunks(specs.len().div_ceil(2).max(1))
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|spec| {
                            rosin::research::run(config, spec, false)
                                .unwrap()
                                .classification
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        halves.into_iter().flat_map(|h| h.join().unwrap()).collect()
    })
}
