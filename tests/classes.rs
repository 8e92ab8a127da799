//! The classifier (`rosin::classify`, physics.md §5.4) on real runs that are each outcome:
//! cells of the default 30 × 30 Schelleng grid (β 0.02–0.4, F 0.01–10 N, 0.4 s from rest at
//! 0.05 m/s) that the classifier once got wrong. Each runs at the rate that shows the case: the
//! thermal near-continuous sliding of β = 0.046 shows at the default 48 kHz (and at 96 and
//! 192 kHz), the friction curve's at β = 0.022 only at 384 kHz (at its default 192 kHz the same
//! run slides without ever sticking long enough to count, and is decaying).

use rosin::classify::{episodes, Regime, RIPPLE_DEPTH_FRACTION, WINDOW_PERIODS};
use rosin::research::{log_space, run, RunOutput, RunSpec};
use rosin::{CalibrationContact, FrictionModel, StringConduction, VoiceConfig};

/// β of column `i` of the default grid.
fn beta(i: usize) -> f64 {
    log_space(0.02, 0.4, 30)[i]
}

/// Force (N) of row `j` of the default grid.
fn force(j: usize) -> f64 {
    log_space(0.01, 10.0, 30)[j]
}

/// The thermal specimens were found with W03's heat model as first reconstructed: 1-D
/// conduction into the string and μ(θ) from the perspex rig. These tests are about the
/// classifier, not the heat model, so they keep producing the same motions with that model
/// (selected by `string_conduction` and `calibration`); the engine's default (disc conduction,
/// bowing-contact calibration) moves the cells, which says nothing about the classifier.
fn specimen_config() -> VoiceConfig {
    let mut config = VoiceConfig::default();
    config.contact.string_conduction = StringConduction::OneDimensional;
    config.contact.calibration = CalibrationContact::Rig;
    config
}

fn at(model: FrictionModel, beta: f64, force_n: f64, rate_hz: Option<f64>) -> RunOutput {
    let mut spec = RunSpec::paper(model, beta, force_n);
    if let Some(r) = rate_hz {
        spec.rate_hz = r;
    }
    run(&specimen_config(), &spec, true).unwrap()
}

#[test]
fn near_continuous_sliding_at_beta_0_046_is_not_helmholtz() {
    // Thermal, β = 0.046, 0.067 N, the default 48 kHz: one slip per period lasting 0.976 of it;
    // the string rests under the bow while a pulse circulates. A periodic motion at the pitch,
    // not Helmholtz. (The same at 96 and 192 kHz; at 384 kHz the run is raucous.)
    let c = at(FrictionModel::Thermal, beta(8), force(8), None).classification;
    assert_eq!(c.regime, Regime::HigherType, "{c:?}");
    assert_eq!(c.slips_per_period, 1, "{c:?}");
    assert!((c.period_ratio.unwrap() - 1.0).abs() < 0.03, "{c:?}");
    assert!(c.slip_fraction.unwrap() > 0.9, "{c:?}");
    // Friction curve, β = 0.022, 0.020 N, 384 kHz: the same motion, the slip lasting 0.972 of
    // the period.
    let c = at(FrictionModel::Curve, beta(1), force(3), Some(384_000.0)).classification;
    assert_eq!(c.regime, Regime::HigherType, "{c:?}");
    assert_eq!(c.slips_per_period, 1, "{c:?}");
    assert!(c.slip_fraction.unwrap() > 0.9, "{c:?}");
    // At the curve's default 192 kHz the sticks are shorter than a micro-stick: one endless
    // slide.
    let c = at(FrictionModel::Curve, beta(1), force(3), None).classification;
    assert_eq!(c.regime, Regime::Decaying, "{c:?}");
}

#[test]
fn nine_slips_per_period_at_beta_0_05_are_multiple_slipping() {
    // Friction curve, β = 0.051, 0.020 N: nine slips per period, repeating every period. More
    // than the six the classifier once capped the count at.
    let c = at(FrictionModel::Curve, beta(9), force(3), None).classification;
    assert_eq!(c.regime, Regime::MultipleSlip, "{c:?}");
    assert_eq!(c.slips_per_period, 9, "{c:?}");
    assert!((c.period_ratio.unwrap() - 1.0).abs() < 0.03, "{c:?}");
}

#[test]
fn motion_at_half_and_a_third_of_the_period_is_multiple_slipping() {
    // Thermal, β = 0.128, 0.042 N: two slips per period, 0.50 P0 apart.
    let c = at(FrictionModel::Thermal, beta(18), force(6), None).classification;
    assert_eq!(c.regime, Regime::MultipleSlip, "{c:?}");
    assert_eq!(c.slips_per_period, 2, "{c:?}");
    assert!((c.period_ratio.unwrap() - 0.5).abs() < 0.03, "{c:?}");
    // Friction curve, β = 0.158, 0.01 N: three slips per period, 0.33 P0 apart.
    let c = at(FrictionModel::Curve, beta(20), force(0), None).classification;
    assert_eq!(c.regime, Regime::MultipleSlip, "{c:?}");
    assert_eq!(c.slips_per_period, 3, "{c:?}");
    assert!((c.period_ratio.unwrap() - 1.0 / 3.0).abs() < 0.03, "{c:?}");
}

#[test]
fn a_string_held_by_ten_newtons_at_beta_0_4_is_stuck() {
    for model in FrictionModel::ALL {
        let out = at(model, 0.4, 10.0, None);
        assert_eq!(out.classification.regime, Regime::Stuck, "{model:?}");
        // It is: every sample of the window sticks, moving with the bow.
        let window = (WINDOW_PERIODS * out.period_samples) as usize;
        let tail = &out.frames[out.frames.len() - window..];
        assert!(tail.iter().all(|f| !f.contact.is_slipping()), "{model:?}");
        assert!(tail
            .iter()
            .all(|f| (f.v_string_m_per_s - 0.05).abs() < 1e-9));
    }
}

#[test]
fn helmholtz_inside_the_wedge_at_beta_0_265_despite_ripple_slips() {
    // Thermal, β = 0.265, 0.053-0.085 N: after each recapture a second, shallow slip (1.5-4.4 %
    // of the main slip's sliding speed). Ripples, not slips: Helmholtz motion. (The next two
    // forces, 0.108 and 0.137 N, are Helmholtz too, with ripples in only some periods. The
    // grid's only other run of three such forces is at β = 0.158, 0.356-0.574 N.)
    for j in 7..=9 {
        let out = at(FrictionModel::Thermal, beta(25), force(j), None);
        let c = out.classification;
        assert_eq!(c.regime, Regime::Helmholtz, "F = {:.3} N: {c:?}", force(j));
        // The record does hold a second slip in every period, and a shallow one.
        let p = out.period_samples;
        let slipping: Vec<bool> = out.frames.iter().map(|f| f.contact.is_slipping()).collect();
        let start = out.frames.len() - (WINDOW_PERIODS * p) as usize;
        let depths: Vec<f64> = episodes(&slipping, p)
            .iter()
            .filter(|e| e.start >= start && e.start + e.len < slipping.len())
            .map(|e| {
                out.frames[e.start..e.start + e.len]
                    .iter()
                    .map(|f| f.v_rel_m_per_s.abs())
                    .fold(0.0, f64::max)
            })
            .collect();
        assert!(
            depths.len() >= 18,
            "F = {:.3} N: {} slips",
            force(j),
            depths.len()
        );
        let main = depths.iter().copied().fold(0.0, f64::max);
        let shallow = depths
            .iter()
            .filter(|&&d| d < RIPPLE_DEPTH_FRACTION * main)
            .count();
        assert!(shallow >= 9, "F = {:.3} N: depths {depths:.3?}", force(j));
    }
}
