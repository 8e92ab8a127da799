//! The string alone (bow lifted): tuning across rates, constant-Q decay, passive reflection
//! filters, stiffness dispersion (physics.md §3.3–3.4, §4).

mod common;

use common::{cents, dtft_magnitude, peak_frequency};
use rosin::reflection::{design_loss, BandLimit};
use rosin::{BowedString, Controls, Quality, Voice, VoiceConfig};
use std::f64::consts::PI;

/// A plucked (impulse-excited), unbowed string at the host rate.
fn pluck_voice(host_rate: f64, f0_hz: f64, beta: f64, seconds: f64) -> Vec<f64> {
    let mut v = Voice::new(&VoiceConfig::default(), host_rate).unwrap();
    v.set_controls(&Controls {
        f0_hz,
        beta,
        ..Controls::default()
    });
    v.excite(0.01);
    let mut out = vec![0.0f32; (seconds * host_rate) as usize];
    v.process(&mut out);
    out.iter().map(|&x| x as f64).collect()
}

#[test]
fn tuning_within_3_cents_across_rates_and_pitches() {
    let mut worst: f64 = 0.0;
    for &rate in &[44_100.0, 48_000.0, 96_000.0, 192_000.0] {
        for &f0 in &[65.4, 146.8, 220.0, 440.0, 880.0, 1300.0] {
            for &beta in &[0.06, 0.13] {
                let x = pluck_voice(rate, f0, beta, 1.0);
                let skip = (0.05 * rate) as usize;
                let f = peak_frequency(&x[skip..], rate, f0, 0.03 * f0);
                let c = cents(f, f0);
                worst = worst.max(c.abs());
                assert!(
                    c.abs() < 3.0,
                    "{rate} Hz host, f0 {f0} Hz, beta {beta}: measured {f:.3} Hz ({c:+.2} cents)"
                );
            }
        }
    }
    eprintln!("worst tuning error {worst:.3} cents");
}

#[test]
fn tuning_holds_at_the_extremes_of_f0_and_beta() {
    for &(f0, beta) in &[(30.0, 0.02), (30.0, 0.45), (2000.0, 0.02), (2000.0, 0.3)] {
        let rate = 48_000.0;
        let x = pluck_voice(rate, f0, beta, 2.0);
        let f = peak_frequency(&x[4800..], rate, f0, 0.03 * f0);
        assert!(cents(f, f0).abs() < 3.0, "f0 {f0} beta {beta}: {f:.3} Hz");
    }
}

/// Amplitude of partial `n` in two windows → its decay rate → its Q.
fn measured_q(x: &[f64], fs: f64, f_n: f64, t1: f64, t2: f64, len: f64) -> f64 {
    let w = (len * fs) as usize;
    let a1 = dtft_magnitude(&x[(t1 * fs) as usize..][..w], fs, f_n);
    let a2 = dtft_magnitude(&x[(t2 * fs) as usize..][..w], fs, f_n);
    let sigma = (a1 / a2).ln() / (t2 - t1);
    PI * f_n / sigma
}

/// The measured decay Q of partial `n` (1-based) of a plucked string at host 48 kHz and internal
/// `quality`: each partial is tracked from the two below it and its amplitude compared in
/// two Hann windows about its own decay time τ_n = Q/(π·f_n) long, 2τ_n apart.
fn partial_qs(quality: Quality, partials: usize) -> Vec<(usize, f64, f64)> {
    let fs = 48_000.0;
    let (f0, beta) = (146.8, 0.13);
    let config = VoiceConfig {
        quality: Some(quality),
        ..VoiceConfig::default()
    };
    let mut v = Voice::new(&config, fs).unwrap();
    assert_eq!(v.internal_rate_hz(), quality.target_rate_hz());
    v.set_controls(&Controls {
        f0_hz: f0,
        beta,
        ..Controls::default()
    });
    v.excite(0.01);
    let mut out = vec![0.0f32; (2.2 * fs) as usize];
    v.process(&mut out);
    let x: Vec<f64> = out.iter().map(|&x| x as f64).collect();
    let q_set = config.string.q_transverse;
    // The partials are tracked one by one, each searched for within a third of the last
    // spacing of where the previous two place it: the model's upper partials are not where
    // the continuous stiff-string formula puts them (the four-allpass dispersion follows the
    // stiff string only up to its fit frequency, DISPERSION_FIT_HZ), and a fixed window about
    // that formula lands between partials above about partial 34. Frequencies from 0.5 s.
    let spectrum = &x[2400..2400 + 24_000];
    let mut found: Vec<f64> = Vec::with_capacity(partials);
    for _ in 0..partials {
        let (guess, halfwidth) = match found.len() {
            0 => (f0, 0.1 * f0),
            1 => (2.0 * found[0], 0.2 * f0),
            k => {
                let spacing = found[k - 1] - found[k - 2];
                (found[k - 1] + spacing, spacing / 3.0)
            }
        };
        found.push(peak_frequency(spectrum, fs, guess, halfwidth));
    }
    found
        .iter()
        .enumerate()
        .map(|(i, &f_n)| {
            let tau = q_set / (PI * f_n);
            let len = tau.clamp(0.03, 0.5);
            let gap = (2.0 * tau).clamp(0.03, 1.2);
            (i + 1, f_n, measured_q(&x, fs, f_n, 0.05, 0.05 + gap, len))
        })
        .collect()
}

/// Constant Q (physics.md §3.3): every partial from 1 to 60 of the cello D decays with the set Q
/// within ±10 % at 48, 96 and 192 kHz internal.
#[test]
fn transverse_damping_is_constant_q_to_partial_60_at_every_rate() {
    let q_set = VoiceConfig::default().string.q_transverse;
    let mut failures = Vec::new();
    for quality in [Quality::Draft, Quality::Normal, Quality::High] {
        let qs = partial_qs(quality, 60);
        let (lo, hi) = qs
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), &(_, _, q)| {
                (lo.min(q), hi.max(q))
            });
        eprintln!(
            "{:.0} kHz: Q {lo:.0}–{hi:.0} over partials 1–60",
            quality.target_rate_hz() / 1e3
        );
        for &(n, f_n, q) in &qs {
            eprintln!("  partial {n}: {f_n:.2} Hz, Q = {q:.0}");
            if (q / q_set - 1.0).abs() > 0.10 {
                failures.push(format!(
                    "{:.0} kHz partial {n} ({f_n:.0} Hz): Q {q:.0}",
                    quality.target_rate_hz() / 1e3
                ));
            }
        }
    }
    assert!(failures.is_empty(), "set Q {q_set}: {failures:?}");
}

#[test]
fn loss_filters_are_passive() {
    for &fs in &[44_100.0, 96_000.0, 384_000.0] {
        for &f0 in &[30.0, 146.8, 2000.0] {
            for &frac in &[0.005, 0.1, 0.5, 0.995] {
                for &q in &[5.0, 45.0, 500.0, 1e5] {
                    let c = design_loss(frac / f0, q, f0, fs, |_| 1.0);
                    for i in 0..=1000 {
                        let w = PI * i as f64 / 1000.0;
                        assert!(
                            c.magnitude(w) <= 1.0,
                            "gain {} at {w} (fs {fs}, f0 {f0}, frac {frac}, q {q})",
                            c.magnitude(w)
                        );
                    }
                    assert!(c.p >= 0.0 && c.p < 1.0);
                }
            }
        }
    }
    // The filters the waveguide actually designs, including the dispersion allpasses.
    let mut s = BowedString::new(&VoiceConfig::default(), 96_000.0).unwrap();
    for &(f0, beta) in &[(65.0, 0.02), (146.8, 0.1), (1000.0, 0.3), (2000.0, 0.49)] {
        s.set_controls(&Controls {
            f0_hz: f0,
            beta,
            ..Controls::default()
        });
        s.tick();
        for seg in s.waveguide().segments() {
            let l = seg.loss();
            assert!((0..=500).all(|i| l.magnitude(PI * i as f64 / 500.0) <= 1.0));
            assert!(seg.dispersion_coeff().abs() < 1.0);
        }
        s.reset();
    }
}

/// The shift (cents) of a partial at `f_hz` from the loss and band-limit filters' own phase:
/// both are causal and frequency-dependent, so their phase delay changes with frequency
/// (Kramers–Kronig), and the tuning accounts for it at the fundamental only. The rising loss
/// shortens the loop's phase delay at high frequencies (upper partials sharp, about
/// 1731·ln(n)/(πQ) cents for an ideal constant-Q loss); the band limit lengthens it a little.
/// Computed from the filters the waveguide designs for the plucked D at `internal_rate`.
fn filter_dispersion_cents(config: &VoiceConfig, internal_rate: f64, f1: f64, f_hz: f64) -> f64 {
    let mut s = BowedString::new(config, internal_rate).unwrap();
    s.set_controls(&Controls {
        f0_hz: f1,
        beta: 0.13,
        ..Controls::default()
    });
    s.tick();
    let band = BandLimit::new(config.string.band_limit_hz, internal_rate);
    let delay = |f: f64| {
        let w = 2.0 * PI * f / internal_rate;
        s.waveguide().segments()[..2]
            .iter()
            .map(|seg| seg.loss().phase_delay(w) + band.phase_delay(w))
            .sum::<f64>()
    };
    let loop_samples = internal_rate / f1;
    -1200.0 * (1.0 + (delay(f_hz) - delay(f1)) / loop_samples).log2()
}

/// Stiffness sharpens the upper partials as the stiff string does (physics.md §3.3), on top
/// of the small sharpening the causal loss itself brings (kept: a real string's damping is
/// causal too, and its partials carry the same shift; see [`filter_dispersion_cents`]).
#[test]
fn bending_stiffness_makes_upper_partials_sharp() {
    // Inharmonicity B = π²·EI/(T·L²) ≈ 5.6e-5: partial n sharp by ≈ 1731·(n²−1)·B/2 cents.
    let fs = 96_000.0;
    let f0 = 146.8;
    let config = VoiceConfig::default();
    let rate = Voice::new(&config, fs).unwrap().internal_rate_hz();
    let x = pluck_voice(fs, f0, 0.13, 1.5);
    let s = &config.string;
    let b = PI * PI * s.bending_stiffness_n_m2 / (s.tension_n() * s.length_m * s.length_m);
    let f1 = peak_frequency(&x[9600..], fs, f0, 2.0);
    for &n in &[8usize, 12] {
        let nf = n as f64;
        let f_n = peak_frequency(&x[9600..], fs, nf * f1, 0.01 * nf * f1);
        let measured = cents(f_n, nf * f1);
        let stiff = 1200.0 * ((1.0 + b * nf * nf) / (1.0 + b)).sqrt().log2();
        let filters = filter_dispersion_cents(&config, rate, f1, f_n);
        let theory = stiff + filters;
        eprintln!(
            "partial {n}: {measured:+.2} cents (stiff string {stiff:+.2}, filters {filters:+.2})"
        );
        assert!(
            measured > stiff + filters - 0.5 * stiff && measured < theory + 0.5 * stiff,
            "partial {n}: {measured:+.2} vs {theory:+.2} cents"
        );
    }
    // Without stiffness the partials are harmonic but for the filters' own shift.
    let mut config = VoiceConfig::default();
    config.string.bending_stiffness_n_m2 = 0.0;
    let mut v = Voice::new(&config, fs).unwrap();
    v.set_controls(&Controls {
        f0_hz: f0,
        beta: 0.13,
        ..Controls::default()
    });
    v.excite(0.01);
    let mut out = vec![0.0f32; (1.5 * fs) as usize];
    v.process(&mut out);
    let y: Vec<f64> = out.iter().map(|&x| x as f64).collect();
    let f1 = peak_frequency(&y[9600..], fs, f0, 2.0);
    let f12 = peak_frequency(&y[9600..], fs, 12.0 * f1, 0.01 * 12.0 * f1);
    let filters = filter_dispersion_cents(&config, rate, f1, f12);
    let measured = cents(f12, 12.0 * f1);
    eprintln!("EI = 0, partial 12: {measured:+.2} cents (filters {filters:+.2})");
    assert!(
        (measured - filters).abs() < 1.0,
        "EI = 0 gives {measured:+.2} cents, the filters {filters:+.2}"
    );
}

#[test]
fn energy_decays_after_the_bow_lifts() {
    let fs = 48_000.0;
    let mut v = Voice::new(&VoiceConfig::default(), fs).unwrap();
    let bowed = common::bowed(0.3, 0.1);
    v.set_controls(&bowed);
    let mut out = vec![0.0f32; 24_000];
    v.process(&mut out);
    v.set_controls(&Controls {
        bow_on: false,
        ..bowed
    });
    let mut last = f64::INFINITY;
    for window in 0..10 {
        v.process(&mut out[..4_800]);
        let rms = (out[..4_800]
            .iter()
            .map(|&x| (x as f64).powi(2))
            .sum::<f64>()
            / 4_800.0)
            .sqrt();
        assert!(
            rms < last,
            "window {window}: rms {rms} did not fall below {last}"
        );
        last = rms;
    }
}
