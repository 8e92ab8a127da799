//! Physics against the paper and physics.md §10: calibration, kernel, stick/slip law, heat limits,
//! Helmholtz motion of both models at the paper's operating point, the friction loop.

mod common;

use common::{bowed, run};
use rosin::bow::coulomb;
use rosin::calibration::{steady_temperature_rise_k, ThermalCalibration};
use rosin::classify::{classify, episodes, Regime};
use rosin::friction_curve::CurveMemory;
use rosin::kernel::{ConductionKernel, ModeBank, MODES};
use rosin::{
    CalibrationContact, ContactConfig, ContactState, Controls, Frame, FrictionCurve, FrictionModel,
    Quality, StringConfig,
};
use std::f64::consts::PI;

const P0_HZ: f64 = 146.8;

fn rate(model: FrictionModel) -> f64 {
    // The internal rate of a 48 kHz host at the model's default quality.
    let q = Quality::default_for(model).target_rate_hz();
    48_000.0 * (q / 48_000.0).round()
}

#[test]
fn calibration_matches_the_reconstruction_table() {
    // physics.md §2.6, "Our reconstruction of the calibration" [X].
    let table = [
        (0.0, 1.200),
        (2.0, 1.198),
        (5.0, 1.185),
        (10.0, 1.138),
        (15.0, 1.053),
        (20.0, 0.923),
        (25.0, 0.769),
        (30.0, 0.659),
        (35.0, 0.563),
        (40.0, 0.441),
        (45.0, 0.379),
        (50.0, 0.360),
        (60.0, 0.351),
        (70.0, 0.350),
    ];
    // W03's procedure, the perspex rig: the check that our heat model is the paper's. The
    // engine's default calibration simulates the bowing contact instead (tests/thermal3d.rs).
    let rig = ContactConfig {
        calibration: CalibrationContact::Rig,
        ..ContactConfig::default()
    };
    let cal = ThermalCalibration::compute(&FrictionCurve::default(), &rig).unwrap();
    for (theta, mu) in table {
        let got = cal.mu(theta);
        assert!(
            (got - mu).abs() < 0.01,
            "μ({theta} K) = {got:.4}, table {mu}"
        );
    }
    // W03 Fig. 3 as digitised by a third party [S]: agreement within 0.05.
    let w03 = [
        (0.0, 1.20),
        (5.0, 1.19),
        (10.0, 1.14),
        (15.0, 1.075),
        (20.0, 0.965),
        (25.0, 0.81),
        (30.0, 0.68),
        (35.0, 0.58),
        (40.0, 0.44),
        (45.0, 0.373),
        (50.0, 0.36),
        (60.0, 0.35),
    ];
    for (theta, mu) in w03 {
        assert!(
            (cal.mu(theta) - mu).abs() < 0.05,
            "μ({theta} K) = {:.3} vs W03 {mu}",
            cal.mu(theta)
        );
    }
    // μ(θ) is non-increasing and θ(v) strictly increasing.
    let mut last = f64::INFINITY;
    for i in 0..2000 {
        let m = cal.mu(i as f64 * 0.1);
        assert!(m <= last + 1e-12);
        last = m;
    }
    let curve = FrictionCurve::default();
    for contact in [rig, ContactConfig::default()] {
        let mut last = 0.0;
        for i in 1..500 {
            let t = steady_temperature_rise_k(&curve, &contact, 1e-6 * 1.03f64.powi(i));
            assert!(t > last);
            last = t;
        }
    }
}

#[test]
fn calibration_follows_the_contact_parameters() {
    // Computed, not pasted: a smaller contact runs hotter for the same speed, so reaches a given μ
    // at a higher θ.
    let small = ContactConfig {
        contact_radius_at_1n_m: 150e-6,
        ..ContactConfig::default()
    };
    let a =
        ThermalCalibration::compute(&FrictionCurve::default(), &ContactConfig::default()).unwrap();
    let b = ThermalCalibration::compute(&FrictionCurve::default(), &small).unwrap();
    assert!(
        b.mu(30.0) > a.mu(30.0) + 0.05,
        "{} vs {}",
        b.mu(30.0),
        a.mu(30.0)
    );
}

#[test]
fn shared_calibrations_are_the_computed_ones_per_contact() {
    let curve = FrictionCurve::default();
    let small = ContactConfig {
        contact_radius_at_1n_m: 150e-6,
        ..ContactConfig::default()
    };
    let a = ThermalCalibration::shared(&curve, &ContactConfig::default()).unwrap();
    let b = ThermalCalibration::shared(&curve, &small).unwrap();
    let a_again = ThermalCalibration::shared(&curve, &ContactConfig::default()).unwrap();
    assert!(std::sync::Arc::ptr_eq(&a, &a_again), "computed once");
    assert_eq!(
        *a,
        ThermalCalibration::compute(&curve, &ContactConfig::default()).unwrap()
    );
    assert_eq!(*b, ThermalCalibration::compute(&curve, &small).unwrap());
    assert_ne!(*a, *b, "each contact its own table");
}

/// Exact discrete kernel (physics.md §2.7): average flux of step n for θ piecewise constant.
fn exact_flux(theta: &[f64], h: f64, n: usize) -> f64 {
    let c = 2.0 / (PI * h).sqrt();
    let mut acc = theta[n];
    for k in 1..=n {
        let w = ((k + 1) as f64).sqrt() - 2.0 * (k as f64).sqrt() + ((k - 1) as f64).sqrt();
        acc += w * theta[n - k];
    }
    c * acc
}

#[test]
fn conduction_kernel_matches_the_exact_discrete_kernel() {
    for fs in [48_000.0, 192_000.0] {
        kernel_at(fs);
    }
}

fn kernel_at(fs: f64) {
    let h = 1.0 / fs;
    let k = ConductionKernel::new(h);
    let (d, g) = k.stationary();
    for &f in &[5.0f64, 50.0, 500.0, 5000.0] {
        // Two periods (at least 20 ms) of a raised sinusoid; compare on the last period.
        let n = ((2.0 / f).max(0.02) * fs) as usize;
        let theta: Vec<f64> = (0..n)
            .map(|i| 10.0 + 5.0 * (2.0 * PI * f * i as f64 * h).sin())
            .collect();
        let mut bank = ModeBank::default();
        let gain = ModeBank::gain(&k, g);
        let mut prev = 0.0;
        let mut modal = vec![0.0; n];
        for i in 0..n {
            modal[i] = bank.history(&k, d) + gain * (theta[i] - prev);
            bank.commit(d, g, theta[i] - prev);
            prev = theta[i];
        }
        let last = n - (fs / f).min(n as f64 / 2.0) as usize;
        let idx: Vec<usize> = (last..n).step_by(((n - last) / 40).max(1)).collect();
        let (mut err, mut norm) = (0.0, 0.0);
        for &i in &idx {
            let e = exact_flux(&theta, h, i);
            err += (modal[i] - e).powi(2);
            norm += e * e;
        }
        let rel = (err / norm).sqrt();
        eprintln!("kernel at {fs} Hz, {f} Hz sinusoid: relative RMS error {rel:.4}");
        assert!(
            rel < 0.05,
            "{fs} Hz rate, {f} Hz: relative RMS error {rel:.4}"
        );
    }
    // A surface swept at renewal rate γ, held at constant θ, converges to e·sqrt(γ)·θ per unit e.
    let gamma = 2000.0;
    let (mut d, mut g) = ([0.0; MODES], [0.0; MODES]);
    k.coefficients(gamma, &mut d, &mut g);
    let gain = ModeBank::gain(&k, &g);
    let mut bank = ModeBank::default();
    let (theta, mut prev, mut flux) = (1.0, 0.0, 0.0);
    for _ in 0..(0.05 * fs) as usize {
        let x = theta * (1.0 + h * gamma) - prev;
        flux = bank.history(&k, &d) + gain * x;
        bank.commit(&d, &g, x);
        prev = theta;
    }
    let steady = gamma.sqrt();
    assert!(
        (flux / steady - 1.0).abs() < 0.02,
        "swept flux {flux:.3} vs {steady:.3}"
    );
}

#[test]
fn stick_slip_law_holds_for_both_solvers() {
    let curve = FrictionCurve::default();
    let z = 0.842;
    let mut seed = 0x9e3779b97f4a7c15u64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..20_000 {
        let d = (rnd() - 0.5) * 2.0;
        let force = 0.01 + 2.0 * rnd();
        let mu = 0.35 + 0.85 * rnd();
        // Coulomb (thermal model).
        let (f, s) = coulomb(d, z, force, mu);
        // v_rel = v − v_bow = (v_h + f/z) − v_bow = f/z − d.
        let v_rel = if s == ContactState::Stick {
            0.0
        } else {
            f / z - d
        };
        assert_eq!(s == ContactState::Stick, (z * d).abs() <= mu * force);
        if s == ContactState::Slip {
            assert!((f.abs() - mu * force).abs() < 1e-12);
            assert_eq!(f.signum(), d.signum());
            assert!(f * v_rel <= 0.0, "friction must dissipate");
        }
        // Friction curve, from both hysteresis states.
        for start_stuck in [true, false] {
            let mut memory = CurveMemory::new(start_stuck);
            let (f, s) = curve.solve(d, z, force, &mut memory);
            let stick_possible = (z * d).abs() <= curve.static_mu() * force;
            if start_stuck && stick_possible {
                assert_eq!(s, ContactState::Stick);
            }
            if !stick_possible {
                assert!(s.is_slipping());
            }
            if s.is_slipping() {
                assert_eq!(
                    s,
                    ContactState::Slip,
                    "solver did not converge for d {d}, F {force}"
                );
                let u = d - f / z; // v_bow − v
                assert!(u * d >= 0.0 && u.abs() <= d.abs() + 1e-12);
                assert!(
                    (f.abs() - force * curve.mu(u)).abs() < 1e-9,
                    "slip point off the curve"
                );
                assert!(f * -u <= 0.0);
            } else {
                assert!((f - z * d).abs() < 1e-12);
            }
        }
    }
}

/// The solver's memory keeps where the slip branch ends for the load line and force it last
/// met; a memory carried along a stick-slip cycle, through force changes, gives the same bits as
/// one that solves the branch afresh at every sample.
#[test]
fn the_curve_solver_memory_changes_no_result() {
    let curve = FrictionCurve::default();
    let z = 2.0 * StringConfig::default().bow_point_impedance_kg_per_s();
    let mut kept = CurveMemory::default();
    let mut fresh_stuck = true;
    let mut slips_where_stick_possible = 0;
    for i in 0..20_000 {
        let t = i as f64 / 20_000.0;
        // A relative velocity swinging through sticking and slipping, and the force stepping
        // every 5000 samples (the memory solves the branch again after each step).
        let d = 0.4 * (2.0 * PI * 7.0 * t).sin() + 0.05;
        let force = [0.3, 0.8, 0.1, 2.0][i / 5000];
        let mut fresh = CurveMemory::new(fresh_stuck);
        let was_slipping = !kept.stuck;
        let a = curve.solve(d, z, force, &mut kept);
        let b = curve.solve(d, z, force, &mut fresh);
        assert_eq!(a.0.to_bits(), b.0.to_bits(), "sample {i}");
        assert_eq!((a.1, kept.stuck), (b.1, fresh.stuck), "sample {i}");
        fresh_stuck = fresh.stuck;
        if was_slipping && (z * d).abs() <= curve.static_mu() * force {
            slips_where_stick_possible += 1;
        }
    }
    // The branch test (what the memory serves) was reached often.
    assert!(
        slips_where_stick_possible > 100,
        "{slips_where_stick_possible}"
    );
}

fn slip_flags(frames: &[Frame]) -> Vec<bool> {
    frames.iter().map(|f| f.contact.is_slipping()).collect()
}

/// One slip per period over the last 10 periods, onsets within ±3 % of P0.
fn assert_helmholtz(frames: &[Frame], fs: f64, label: &str) {
    let p0 = fs / P0_HZ;
    let slipping = slip_flags(frames);
    let start = frames.len() - (10.0 * p0) as usize;
    let onsets: Vec<usize> = episodes(&slipping, p0)
        .iter()
        .map(|e| e.start)
        .filter(|&s| s >= start)
        .collect();
    assert!(
        (9..=11).contains(&onsets.len()),
        "{label}: {} slips in the last 10 periods",
        onsets.len()
    );
    for w in onsets.windows(2) {
        let r = (w[1] - w[0]) as f64 / p0;
        assert!((r - 1.0).abs() <= 0.03, "{label}: slip interval {r:.4} P0");
    }
    let v: Vec<f64> = frames.iter().map(|f| f.v_string_m_per_s).collect();
    let b: Vec<f64> = frames.iter().map(|f| f.bridge_force_n).collect();
    let c = classify(&slipping, &v, &b, p0, 0.1, 0.05);
    assert_eq!(c.regime, Regime::Helmholtz, "{label}: classified {c:?}");
}

#[test]
fn helmholtz_motion_with_the_thermal_model() {
    let fs = rate(FrictionModel::Thermal);
    for force in [0.2, 0.3, 0.5] {
        let frames = run(FrictionModel::Thermal, fs, &bowed(force, 0.1), 0.4);
        assert_helmholtz(&frames, fs, &format!("thermal F={force}"));
    }
}

/// The friction-curve model at 0.3–0.5 N. At 0.2 N it sits just below its Helmholtz region
/// (multiple slipping at 96, 384 and 768 kHz; see docs/findings.md): the thermal model is
/// the easier one to play, as the paper finds.
#[test]
fn helmholtz_motion_with_the_friction_curve_model() {
    let fs = rate(FrictionModel::Curve);
    for force in [0.3, 0.4, 0.5] {
        let frames = run(FrictionModel::Curve, fs, &bowed(force, 0.1), 0.4);
        assert_helmholtz(&frames, fs, &format!("curve F={force}"));
        // Every slipping point lies on the steady curve...
        let curve = FrictionCurve::default();
        let tail = &frames[frames.len() - (10.0 * fs / P0_HZ) as usize..];
        for f in tail.iter().filter(|f| f.contact.is_slipping()) {
            assert!((f.friction_coefficient - curve.mu(f.v_rel_m_per_s)).abs() < 1e-9);
        }
        // ...and the steep low-speed part is jumped over (Friedlander construction).
        let slowest = tail
            .iter()
            .filter(|f| f.contact.is_slipping())
            .map(|f| f.v_rel_m_per_s.abs())
            .fold(f64::INFINITY, f64::min);
        assert!(slowest > 0.02, "F={force}: slip at only {slowest:.4} m/s");
    }
}

#[test]
fn thermal_temperature_and_anticlockwise_friction_loop() {
    let fs = rate(FrictionModel::Thermal);
    let (curve, contact) = (FrictionCurve::default(), ContactConfig::default());
    let cal = ThermalCalibration::compute(&curve, &contact).unwrap();
    let theta_at = |v: f64| steady_temperature_rise_k(&curve, &contact, v);
    for force in [0.2, 0.3, 0.5] {
        let frames = run(FrictionModel::Thermal, fs, &bowed(force, 0.1), 0.4);
        let tail = &frames[frames.len() - (10.0 * fs / P0_HZ) as usize..];
        let theta: Vec<f64> = tail.iter().map(|f| f.temperature_rise_k).collect();
        let (lo, hi) = theta
            .iter()
            .fold((f64::MAX, f64::MIN), |a, &t| (a.0.min(t), a.1.max(t)));
        let mean = theta.iter().sum::<f64>() / theta.len() as f64;
        // The bounds come from the calibration, not from a particular run (they were 8–22 K
        // of swing on a 15–60 K mean with 1-D conduction into the string and the rig's μ(θ),
        // whose temperatures were about twice as high at the same sliding speed): the
        // temperature swings across the steep part of μ(θ), so that friction falls by a good
        // part of μ_s − μ_d within each period, and the mean is the temperature of steady
        // sliding at a speed between a tenth of the bow speed and the Helmholtz slip speed
        // v_b·(1−β)/β.
        let (mu_lo, mu_hi) = (cal.mu(lo), cal.mu(hi));
        let (t_slow, t_fast) = (theta_at(0.1 * 0.05), theta_at(0.05 * 0.9 / 0.1));
        eprintln!(
            "F={force}: θ {lo:.1}..{hi:.1} K, mean {mean:.1} K; μ(θ) {mu_lo:.3}..{mu_hi:.3}; \
             steady θ {t_slow:.1}..{t_fast:.1} K"
        );
        assert!(
            mu_lo - mu_hi > 0.3 * (1.2 - 0.35),
            "F={force}: μ swings only {mu_lo:.3}..{mu_hi:.3}"
        );
        assert!(
            (t_slow..=t_fast).contains(&mean),
            "F={force}: mean rise {mean:.1} K outside {t_slow:.1}..{t_fast:.1} K"
        );
        // The f–v path over the last 10 periods: shoelace area in (v_string, μ) > 0 means
        // anticlockwise; and μ is higher on the way into each slip than on the way out.
        let slip_only: Vec<&Frame> = tail
            .iter()
            .filter(|f| f.contact == ContactState::Slip)
            .collect();
        let mut area = 0.0;
        for w in tail.windows(2) {
            area += w[0].v_string_m_per_s * w[1].friction_coefficient
                - w[1].v_string_m_per_s * w[0].friction_coefficient;
        }
        assert!(area > 0.0, "F={force}: loop area {area} (clockwise)");
        let (mut into, mut out) = (vec![], vec![]);
        for w in slip_only.windows(2) {
            if w[1].v_rel_m_per_s < w[0].v_rel_m_per_s {
                into.push(w[1].friction_coefficient)
            } else {
                out.push(w[1].friction_coefficient)
            }
        }
        let m_in = into.iter().sum::<f64>() / into.len() as f64;
        let m_out = out.iter().sum::<f64>() / out.len() as f64;
        assert!(
            m_in > m_out + 0.02,
            "F={force}: μ into slip {m_in:.3}, out {m_out:.3}"
        );
    }
}

#[test]
fn temperature_is_never_negative_rises_only_in_slip_and_decays_when_lifted() {
    let fs = rate(FrictionModel::Thermal);
    let config = rosin::VoiceConfig::default();
    let mut s = rosin::BowedString::new(&config, fs).unwrap();
    let c = bowed(0.3, 0.1);
    s.set_controls(&c);
    let mut prev = 0.0;
    for _ in 0..(0.3 * fs) as usize {
        let f = s.tick();
        assert!(f.temperature_rise_k >= 0.0);
        if f.contact == ContactState::Stick {
            assert!(f.temperature_rise_k <= prev + 1e-9, "θ rose while sticking");
        }
        prev = f.temperature_rise_k;
    }
    // Warm after 0.3 s of Helmholtz motion: at 0.3 N the contact never cools below about 5 K
    // during sticking (tests/thermal3d.rs), so any sample is above 4 K. (It was 10 K with 1-D
    // conduction into the string and the rig's μ(θ), which ran about twice as hot.)
    assert!(prev > 4.0, "θ only {prev:.2} K after 0.3 s");
    let hot = prev;
    s.set_controls(&Controls { bow_on: false, ..c });
    // The bow leaves the string over the control ramp (64 samples at 48 kHz); then θ only falls.
    for _ in 0..(2.0 * rosin::controls::DEFAULT_RAMP_S * fs) as usize {
        prev = s.tick().temperature_rise_k;
    }
    for _ in 0..(0.5 * fs) as usize {
        let t = s.tick().temperature_rise_k;
        assert!(
            t >= 0.0 && t <= prev + 1e-12,
            "θ rose with the bow lifted: {prev} → {t}"
        );
        prev = t;
    }
    // A 1-D half-space heated for 0.3 s and then insulated cools like sqrt(0.3 + t) − sqrt(t):
    // to about a third after 0.5 s; spreading in three dimensions from the patch cools it
    // faster still. Heat conducts away slowly, but it does go.
    assert!(
        prev < 0.45 * hot,
        "θ still {prev:.2} K after 0.5 s lifted (from {hot:.2} K)"
    );
}
