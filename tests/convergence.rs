//! The default internal rate of each model has converged: at the paper's operating point the
//! regime, the pitch and (thermal) the temperature range match a run at four times the rate
//! (physics.md §3.7, §10.7). Over a Schelleng grid, though, single cells have not converged:
//! the last test compares a 12 × 12 grid at the default rate and twice it, and holds it to what
//! was measured (docs/findings.md: on the default 30 × 30 grid 90.0 % of thermal cells and
//! 70.9 % of friction-curve cells keep their class when the rate doubles, and the agreement does
//! not grow at higher rates; issue 12 asks for 95 %). Whether a cell is Helmholtz or not, the
//! paper's map, has converged for the thermal model: 96.8 % of the 30 × 30 cells agree.

mod common;

use common::{bowed, classify_runs, run};
use rosin::classify::{classify, episodes, Classification, Regime};
use rosin::research::{log_space, RunSpec};
use rosin::{Frame, FrictionModel, Quality, VoiceConfig};

struct Summary {
    class: Classification,
    period_samples: f64,
    theta: (f64, f64, f64),
}

fn summarise(frames: &[Frame], fs: f64, beta: f64) -> Summary {
    let p0 = fs / 146.8;
    let slipping: Vec<bool> = frames.iter().map(|f| f.contact.is_slipping()).collect();
    let v: Vec<f64> = frames.iter().map(|f| f.v_string_m_per_s).collect();
    let b: Vec<f64> = frames.iter().map(|f| f.bridge_force_n).collect();
    let class = classify(&slipping, &v, &b, p0, beta, 0.05);
    let start = frames.len() - (10.0 * p0) as usize;
    let onsets: Vec<usize> = episodes(&slipping, p0)
        .iter()
        .map(|e| e.start)
        .filter(|&s| s >= start)
        .collect();
    let period_samples = (onsets[onsets.len() - 1] - onsets[0]) as f64 / (onsets.len() - 1) as f64;
    let tail = &frames[start..];
    let lo = tail
        .iter()
        .map(|f| f.temperature_rise_k)
        .fold(f64::MAX, f64::min);
    let hi = tail
        .iter()
        .map(|f| f.temperature_rise_k)
        .fold(f64::MIN, f64::max);
    let mean = tail.iter().map(|f| f.temperature_rise_k).sum::<f64>() / tail.len() as f64;
    Summary {
        class,
        period_samples: period_samples / fs,
        theta: (lo, mean, hi),
    }
}

fn check(model: FrictionModel, forces: &[f64]) {
    let default_rate = Quality::default_for(model).target_rate_hz();
    let reference_rate = 4.0 * default_rate;
    for &force in forces {
        let c = bowed(force, 0.1);
        let a = summarise(&run(model, default_rate, &c, 0.4), default_rate, 0.1);
        let r = summarise(&run(model, reference_rate, &c, 0.4), reference_rate, 0.1);
        let label = format!("{} F={force}", model.name());
        assert_eq!(
            a.class.regime, r.class.regime,
            "{label}: regime differs: {:?} vs {:?}",
            a.class, r.class
        );
        let cents = 1200.0 * (r.period_samples / a.period_samples).log2();
        eprintln!(
            "{label}: period differs by {cents:+.2} cents; θ {:.1?} vs {:.1?}",
            a.theta, r.theta
        );
        assert!(
            cents.abs() < 5.0,
            "{label}: pitch differs by {cents:.2} cents"
        );
        for (x, y) in [
            (a.theta.0, r.theta.0),
            (a.theta.1, r.theta.1),
            (a.theta.2, r.theta.2),
        ] {
            assert!(
                (x - y).abs() <= 0.05 * y.max(1.0),
                "{label}: θ {:?} vs reference {:?}",
                a.theta,
                r.theta
            );
        }
    }
}

#[test]
fn thermal_default_rate_has_converged() {
    check(FrictionModel::Thermal, &[0.2, 0.3, 0.5]);
}

#[test]
fn curve_default_rate_has_converged() {
    // 0.2 N is below this model's Helmholtz region (see tests/physics.rs).
    check(FrictionModel::Curve, &[0.3, 0.4, 0.5]);
}

/// The classes of a `n` × `n` grid (β 0.02–0.4, F 0.01–10 N, the paper's 0.4 s from rest) of
/// `model` at `rate_hz`, on two threads.
fn grid_classes(model: FrictionModel, rate_hz: f64, n: usize) -> Vec<Regime> {
    let specs: Vec<RunSpec> = log_space(0.02, 0.4, n)
        .into_iter()
        .flat_map(|b| {
            log_space(0.01, 10.0, n).into_iter().map(move |f| RunSpec {
                rate_hz,
                ..RunSpec::paper(model, b, f)
            })
        })
        .collect();
    classify_runs(&VoiceConfig::default(), &specs)
        .into_iter()
        .map(|c| c.regime)
        .collect()
}

#[test]
fn a_schelleng_grid_at_the_default_rate_and_twice_it() {
    // (model, least share of cells with the same class, least share that agree on Helmholtz or
    // not, largest Helmholtz count difference as a share of the count). Measured on this grid:
    // thermal 48 / 96 kHz 133 of 144 cells agree (92.4 %), 139 (96.5 %) on Helmholtz or not, 40
    // and 41 Helmholtz cells; friction curve 192 / 384 kHz 100 of 144 (69.4 %), 135 (93.8 %),
    // 25 and 18 Helmholtz cells: its count has not converged, so only the thermal count is held.
    // The Helmholtz map is issue 12's 95 % for the thermal model (on 30 x 30: 96.8 %).
    for (model, agreement, map_agreement, count) in [
        (FrictionModel::Thermal, 0.85, 0.95, Some(0.03)),
        (FrictionModel::Curve, 0.6, 0.85, None),
    ] {
        let rate = Quality::default_for(model).target_rate_hz();
        let a = grid_classes(model, rate, 12);
        let b = grid_classes(model, 2.0 * rate, 12);
        let same = a.iter().zip(&b).filter(|(x, y)| x == y).count();
        let is_helmholtz = |r: &Regime| *r == Regime::Helmholtz;
        let same_map = a
            .iter()
            .zip(&b)
            .filter(|(x, y)| is_helmholtz(x) == is_helmholtz(y))
            .count();
        let helmholtz = |g: &[Regime]| g.iter().filter(|r| is_helmholtz(r)).count();
        let (ha, hb) = (helmholtz(&a), helmholtz(&b));
        eprintln!(
            "{}: {same} of {} cells agree, {same_map} on Helmholtz or not; Helmholtz {ha} vs {hb}",
            model.name(),
            a.len()
        );
        assert!(
            same_map as f64 >= map_agreement * a.len() as f64,
            "{}: only {same_map} of {} cells agree on Helmholtz or not",
            model.name(),
            a.len()
        );
        assert!(
            same as f64 >= agreement * a.len() as f64,
            "{}: only {same} of {} cells agree",
            model.name(),
            a.len()
        );
        assert!(ha > 10, "{}: {ha} Helmholtz cells", model.name());
        if let Some(share) = count {
            // Within the share, or one cell on a grid this small.
            let allowed = (share * ha as f64).max(1.0);
            assert!(
                (ha as f64 - hb as f64).abs() <= allowed,
                "{}: Helmholtz {ha} vs {hb}",
                model.name()
            );
        }
    }
}
