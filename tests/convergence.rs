//! The default internal rate of each model has converged: at the paper's operating point the
//! regime, the pitch and (thermal) the temperature range match a run at four times the rate
//! (physics.md §3.7, §10.7).

mod common;

use common::{bowed, run};
use rosin::classify::{classify, episodes, Classification};
use rosin::{Frame, FrictionModel, Quality};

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
