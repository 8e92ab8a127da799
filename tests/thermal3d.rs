//! Three-dimensional conduction into the string and the bowing-contact calibration
//! (issue 12, items 4 and 5): the contact reaches a thermal steady state under steady bowing, and
//! steady sliding of the bowing contact reproduces the paper's Fig. 1.

mod common;

use common::{bowed, run};
use rosin::calibration::{bowing_steady_temperature_rise_k, ThermalCalibration};
use rosin::classify::{classify, episodes, Regime};
use rosin::kernel::{bessel_j1, ConductionKernel, ModeBank, DISC_STEADY_FACTOR, MODES};
use rosin::thermal::{ThermalCoefficients, ThermalContact};
use rosin::{
    BowedString, CalibrationContact, ContactConfig, Frame, FrictionCurve, FrictionModel, Quality,
    StringConduction, VoiceConfig,
};
use std::f64::consts::PI;

const P0_HZ: f64 = 146.8;

fn rate() -> f64 {
    let q = Quality::default_for(FrictionModel::Thermal).target_rate_hz();
    48_000.0 * (q / 48_000.0).round()
}

/// Per-period means of θ, θ_min and the mean μ at slip onset over `periods` periods ending at
/// `end` (a frame index).
fn window(frames: &[Frame], fs: f64, end: usize, periods: f64) -> (f64, f64, f64) {
    let p0 = fs / P0_HZ;
    let start = end - (periods * p0) as usize;
    let tail = &frames[start..end];
    let mean = tail.iter().map(|f| f.temperature_rise_k).sum::<f64>() / tail.len() as f64;
    let lo = tail
        .iter()
        .map(|f| f.temperature_rise_k)
        .fold(f64::MAX, f64::min);
    let slipping: Vec<bool> = frames.iter().map(|f| f.contact.is_slipping()).collect();
    let onsets: Vec<f64> = episodes(&slipping[..end], p0)
        .iter()
        .filter(|e| e.start >= start)
        .map(|e| frames[e.start].friction_coefficient)
        .collect();
    let mu_onset = onsets.iter().sum::<f64>() / onsets.len().max(1) as f64;
    (mean, lo, mu_onset)
}

/// At the paper's operating point (0.3 N, β = 0.1, 0.05 m/s) the mean contact temperature
/// settles: the one-period means from 0.2 s to 2 s stay within 1 K. With 1-D conduction into
/// the string it kept rising (5.25 K over the same span) because a 1-D half-space never reaches
/// a steady state; heat spreading in three dimensions from the contact patch does.
#[test]
fn contact_temperature_reaches_a_steady_state_under_steady_bowing() {
    let fs = rate();
    let frames = run(FrictionModel::Thermal, fs, &bowed(0.3, 0.1), 2.0);
    let p0 = fs / P0_HZ;
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    let mut k = 1;
    loop {
        let end = (0.2 * fs) as usize + (k as f64 * p0) as usize;
        if end > frames.len() {
            break;
        }
        let (m, _, _) = window(&frames, fs, end, 1.0);
        lo = lo.min(m);
        hi = hi.max(m);
        k += 1;
    }
    for t in [0.16, 0.4, 1.0, 2.0] {
        let end = ((t * fs) as usize).min(frames.len());
        let (m, tmin, mu) = window(&frames, fs, end, 5.0);
        eprintln!("t = {t} s: mean θ {m:.2} K, θ_min {tmin:.2} K, μ at slip onset {mu:.3}");
    }
    eprintln!(
        "period-mean θ from 0.2 s to 2 s: {lo:.2}..{hi:.2} K (drift {:.2} K)",
        hi - lo
    );
    assert!(hi - lo <= 1.0, "mean θ drifts by {:.2} K", hi - lo);
    // Still the paper's Helmholtz motion at the end.
    let slipping: Vec<bool> = frames.iter().map(|f| f.contact.is_slipping()).collect();
    let v: Vec<f64> = frames.iter().map(|f| f.v_string_m_per_s).collect();
    let b: Vec<f64> = frames.iter().map(|f| f.bridge_force_n).collect();
    let c = classify(&slipping, &v, &b, p0, 0.1, 0.05);
    assert_eq!(c.regime, Regime::Helmholtz, "{c:?}");
}

/// Not a check: the highest force of Helmholtz motion from rest (0.4 s runs, the paper's
/// protocol) on a geometric force grid (12 per decade), for each heat model × calibration.
/// `cargo test --release --test thermal3d -- --ignored --nocapture`.
#[test]
#[ignore]
fn upper_helmholtz_edge() {
    let fs = rate();
    let p0 = fs / P0_HZ;
    for (conduction, calibration) in [
        (StringConduction::OneDimensional, CalibrationContact::Rig),
        (StringConduction::Disc, CalibrationContact::Rig),
        (StringConduction::OneDimensional, CalibrationContact::Bowing),
        (StringConduction::Disc, CalibrationContact::Bowing),
    ] {
        let mut config = VoiceConfig::default();
        config.contact.string_conduction = conduction;
        config.contact.calibration = calibration;
        for beta in [0.05, 0.1, 0.2] {
            let mut last = None;
            for i in 0..=24 {
                let force = 0.1 * 10f64.powf(i as f64 / 12.0);
                let mut s = BowedString::new(&config, fs).unwrap();
                s.set_controls(&bowed(force, beta));
                let frames: Vec<Frame> = (0..(0.4 * fs) as usize).map(|_| s.tick()).collect();
                let slipping: Vec<bool> = frames.iter().map(|f| f.contact.is_slipping()).collect();
                let v: Vec<f64> = frames.iter().map(|f| f.v_string_m_per_s).collect();
                let b: Vec<f64> = frames.iter().map(|f| f.bridge_force_n).collect();
                let c = classify(&slipping, &v, &b, p0, beta, 0.05);
                if c.regime == Regime::Helmholtz {
                    last = Some(force);
                }
            }
            eprintln!(
                "{conduction:?} + {calibration:?}, β {beta}: highest Helmholtz force {last:.3?} N"
            );
        }
    }
}

/// erfc by the Chebyshev fit of Numerical Recipes §6.2 (relative error < 1.2e-7).
fn erf(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let c = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        1.0 - c
    } else {
        c - 1.0
    }
}

/// Exact mean temperature rise of a disc of radius a on a half-space (K, D) after a unit step
/// of uniform flux at t = 0: `(2a/K)·∫_0^∞ J1²(x)/x²·erf(x·sqrt(Dt)/a) dx` (Hankel transform;
/// Carslaw & Jaeger §10.5), by Simpson's rule to x = 400 plus the tail 1/(2πX²).
fn disc_step_temperature(a: f64, k: f64, d: f64, t: f64) -> f64 {
    let r = (d * t).sqrt() / a;
    let (x_top, n) = (400.0, 160_000);
    let h = x_top / n as f64;
    let f = |x: f64| {
        if x == 0.0 {
            0.25 * 0.0
        } else {
            let j = bessel_j1(x);
            j * j / (x * x) * erf(x * r)
        }
    };
    let mut s = f(0.0) + f(x_top);
    for i in 1..n {
        s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * h);
    }
    2.0 * a / k * (s * h / 3.0 + 1.0 / (2.0 * PI * x_top * x_top))
}

/// The disc kernel against the exact response: a constant flux into the disc, the mean
/// temperature solved step by step from the kernel, compared with the closed-form Hankel
/// integral from 1 ms to 100 s (1-D regime, crossover at a²/D ≈ 40 ms, steady spreading), at
/// 0.3 N and 3 N.
#[test]
fn disc_kernel_matches_the_exact_step_response() {
    let contact = ContactConfig::default();
    let m = contact.string_side;
    let (k_s, d_s) = (
        m.conductivity_w_per_m_k,
        m.conductivity_w_per_m_k / (m.density_kg_per_m3 * m.specific_heat_j_per_kg_k),
    );
    let e = m.effusivity();
    for fs in [48_000.0, 192_000.0] {
        let h = 1.0 / fs;
        let kern = ConductionKernel::new(h);
        let (dec, gain0) = kern.stationary();
        for force in [0.3, 3.0] {
            let a: f64 = contact.contact_radius_at_1n_m * f64::sqrt(force);
            let mut w = [0.0; MODES];
            let gain = e * kern.disc_weights(a * a / d_s, &mut w);
            let w = w.map(|x| x * e);
            let g_inf = DISC_STEADY_FACTOR * k_s / a;
            let mut bank = ModeBank::default();
            let (q, mut prev) = (1e5, 0.0);
            let mut worst: f64 = 0.0;
            let mut next = 1e-3;
            let steps = (if fs > 100e3 { 2.0 } else { 100.0 } * fs) as usize;
            for n in 0..steps {
                let hist = bank.history_weighted(&w, dec);
                let theta = (q - hist + gain * prev) / (gain + g_inf);
                bank.commit(dec, gain0, theta - prev);
                prev = theta;
                let t = (n as f64 + 1.0) * h;
                if t >= next {
                    let exact = q * disc_step_temperature(a, k_s, d_s, t);
                    let rel = theta / exact - 1.0;
                    worst = worst.max(rel.abs());
                    if fs < 100e3 {
                        eprintln!("{force} N, t = {t:.4} s: θ {theta:.4} K, exact {exact:.4} K ({rel:+.4})");
                    }
                    next *= 10f64.powf(0.25);
                }
            }
            let steady = q / g_inf;
            eprintln!(
                "{fs} Hz, {force} N: worst relative error {worst:.4}; steady θ {steady:.3} K"
            );
            assert!(worst < 0.03, "{fs} Hz, {force} N: error {worst:.4}");
        }
    }
}

/// Steady sliding of the bowing contact, as the engine computes it, gives back the paper's
/// Fig. 1 within 0.02 in μ over 1 mm/s–1 m/s at the calibration force (1 N). The rig's μ(θ)
/// would not (printed for the record), nor does the bowing model at 0.3 N: the thermal model's
/// steady friction depends on the load, and Fig. 1 is a measurement at one load.
#[test]
fn steady_sliding_of_the_bowing_contact_reproduces_fig_1() {
    let curve = FrictionCurve::default();
    let bowing = ContactConfig::default();
    assert_eq!(bowing.calibration, CalibrationContact::Bowing);
    let rig = ContactConfig {
        calibration: CalibrationContact::Rig,
        ..ContactConfig::default()
    };
    // A coarse step: the steady state does not depend on it, and 600 s of sliding stays cheap
    // (the slowest conduction memory decays over ~100 s).
    let h = 1.0 / 4000.0;
    let slide = |contact: &ContactConfig, v: f64, force: f64| {
        let coeffs = ThermalCoefficients::new(&curve, contact, h).unwrap();
        let mut c = ThermalContact::new(&coeffs);
        let mut mu = c.mu(&coeffs);
        for _ in 0..(600.0 / h) as usize {
            c.step(&coeffs, mu * force * v, v, force);
            mu = c.mu(&coeffs);
        }
        mu
    };
    let calibration_force = bowing.calibration_force_n;
    let (mut worst, mut worst_rig, mut worst_03) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..=12 {
        let v = 1e-3 * 10f64.powf(i as f64 / 4.0);
        let target = curve.mu(v);
        let got = slide(&bowing, v, calibration_force);
        let with_rig = slide(&rig, v, calibration_force);
        let at_03 = slide(&bowing, v, 0.3);
        eprintln!(
            "v {v:.4} m/s: Fig. 1 {target:.4}; bowing {got:.4} at {calibration_force} N, \
             {at_03:.4} at 0.3 N; rig-calibrated {with_rig:.4}; θ {:.2} K",
            bowing_steady_temperature_rise_k(&curve, &bowing, v, calibration_force)
        );
        worst = worst.max((got - target).abs());
        worst_rig = worst_rig.max((with_rig - target).abs());
        worst_03 = worst_03.max((at_03 - target).abs());
    }
    eprintln!("max |Δμ|: bowing calibration {worst:.4} at {calibration_force} N, {worst_03:.4} at 0.3 N; rig calibration {worst_rig:.4}");
    assert!(worst <= 0.02, "steady sliding misses Fig. 1 by {worst:.4}");
    // The two calibrations are different tables: the rig's is the check of W03's Fig. 3
    // (tests/physics.rs), not the bowing contact's friction.
    let a = ThermalCalibration::compute(&curve, &bowing).unwrap();
    let b = ThermalCalibration::compute(&curve, &rig).unwrap();
    assert!((a.mu(20.0) - b.mu(20.0)).abs() > 0.05);
}
