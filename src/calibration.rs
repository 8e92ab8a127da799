//! Calibration of the thermal model: the steady-sliding friction curve re-plotted against the
//! contact temperature it implies, μ(θ) (`physics.md` §2.6; W03 §2.1, "Fig. 3").
//!
//! In the steady-sliding rig a rosin-coated perspex cylinder slides at speed v over a stationary
//! one. In steady state the frictional heat balances convection by the rosin flowing through the
//! contact and conduction into the moving surface (the stationary body's 1-D conduction decays to
//! zero) \[D\]:
//!
//! `μ_ss(v)·F·v = θ(v)·[ρ_r·c_r·δ·a·v + A·e_m·sqrt(3v/(8a))]`, with `A = π·a1²·F`, `a = a1·sqrt(F)`.
//!
//! θ(v) is strictly increasing, so μ(θ) = μ_ss(v(θ)) is single-valued. This module computes the
//! table in code from the curve and the contact parameters; nothing is pasted.
//!
//! ```
//! use rosin::calibration::ThermalCalibration;
//! let cal = ThermalCalibration::compute(&Default::default(), &Default::default()).unwrap();
//! assert!((cal.mu(20.0) - 0.923).abs() < 0.01); // physics.md §2.6 reconstruction
//! ```

use crate::config::ContactConfig;
use crate::error::ConfigError;
use crate::friction_curve::FrictionCurve;
use std::f64::consts::PI;

/// Number of entries of the μ(θ) table.
pub const TABLE_LEN: usize = 1024;
/// Sliding speed at the hot end of the table (m/s); μ_ss there equals μ_d to 1e-13.
pub const TABLE_TOP_SPEED_M_PER_S: f64 = 3.0;
/// Renewal factor 3/8 of a surface swept through a circular contact of radius a: each element
/// of the moving surface stays in contact for a mean time 8a/(3u) (SW00 eq. 20 \[S\]).
pub const RENEWAL_FACTOR: f64 = 3.0 / 8.0;

/// Steady contact temperature rise θ(v) (K) in the calibration rig at sliding speed `v` (m/s).
pub fn steady_temperature_rise_k(curve: &FrictionCurve, contact: &ContactConfig, v: f64) -> f64 {
    let v = v.abs();
    if v == 0.0 {
        return 0.0;
    }
    let force = contact.calibration_force_n;
    let radius = contact.contact_radius_at_1n_m * force.sqrt();
    let area = PI * contact.contact_radius_at_1n_m.powi(2) * force;
    let convection = contact.layer_heat_capacity_j_per_m2_k() * radius * v;
    let conduction =
        area * contact.rig_moving_side.effusivity() * (RENEWAL_FACTOR * v / radius).sqrt();
    curve.mu(v) * force * v / (convection + conduction)
}

/// Checks that θ(v) is strictly increasing on a fine log grid from 1e-8 m/s to the top of the
/// table, so that μ(θ) is single-valued.
pub fn check_monotonic(curve: &FrictionCurve, contact: &ContactConfig) -> Result<(), ConfigError> {
    let mut last = 0.0;
    for i in 0..=2000 {
        let v = 1e-8 * (TABLE_TOP_SPEED_M_PER_S / 1e-8).powf(i as f64 / 2000.0);
        let t = steady_temperature_rise_k(curve, contact, v);
        if !(t > last) {
            return Err(ConfigError::new(
                "bow.contact",
                format!("steady contact temperature is not increasing with speed near {v:.3e} m/s; μ(θ) would be ambiguous"),
            ));
        }
        last = t;
    }
    Ok(())
}

/// The μ(θ) table of the thermal model, uniformly spaced in θ from 0 K.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalCalibration {
    step_k: f64,
    inv_step: f64,
    mu: Vec<f64>,
}

impl ThermalCalibration {
    /// Computes the table by inverting θ(v) with bisection in log v.
    ///
    /// Allocates. Fails if θ(v) is not strictly increasing for these parameters.
    pub fn compute(curve: &FrictionCurve, contact: &ContactConfig) -> Result<Self, ConfigError> {
        check_monotonic(curve, contact)?;
        let theta = |v: f64| steady_temperature_rise_k(curve, contact, v);
        let theta_top = theta(TABLE_TOP_SPEED_M_PER_S);
        let step_k = theta_top / (TABLE_LEN - 1) as f64;
        let mut mu = Vec::with_capacity(TABLE_LEN);
        mu.push(curve.static_mu());
        for i in 1..TABLE_LEN {
            let target = i as f64 * step_k;
            let (mut lo, mut hi) = (1e-12f64.ln(), TABLE_TOP_SPEED_M_PER_S.ln());
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if theta(mid.exp()) < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            mu.push(curve.mu((0.5 * (lo + hi)).exp()));
        }
        Ok(Self {
            step_k,
            inv_step: 1.0 / step_k,
            mu,
        })
    }

    /// Friction coefficient at contact temperature rise `theta_k` (K); linear interpolation,
    /// clamped to μ_s below 0 K and to the hot end above the table (`physics.md` §2.3).
    #[inline]
    pub fn mu(&self, theta_k: f64) -> f64 {
        let x = (theta_k * self.inv_step).max(0.0);
        let i = x as usize;
        if i >= TABLE_LEN - 1 {
            return self.mu[TABLE_LEN - 1];
        }
        let frac = x - i as f64;
        self.mu[i] + frac * (self.mu[i + 1] - self.mu[i])
    }

    /// Table spacing (K).
    pub fn step_k(&self) -> f64 {
        self.step_k
    }

    /// Hottest tabulated temperature rise (K).
    pub fn top_k(&self) -> f64 {
        self.step_k * (TABLE_LEN - 1) as f64
    }
}
