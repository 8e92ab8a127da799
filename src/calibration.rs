//! Calibration of the thermal model: the steady-sliding friction curve re-plotted against the
//! contact temperature it implies, μ(θ) (`physics.md` §2.6; W03 §2.1, "Fig. 3").
//!
//! The paper's procedure (W03 §2.1): simulate the steady-sliding experiment that measured
//! Fig. 1 with the heat model, which gives the contact temperature θ(v) as a function of sliding
//! speed; since θ(v) is strictly increasing, μ(θ) = μ_ss(v(θ)) is single-valued. In steady
//! state the frictional heat balances convection by the rosin flowing through the contact and
//! conduction; which conduction depends on the contact simulated
//! ([`crate::config::CalibrationContact`]):
//!
//! - **Rig** (W03): a rosin-coated perspex cylinder slides over a stationary one; the moving
//!   cylinder is swept at the sliding speed and the stationary one, a 1-D half-space, takes no
//!   heat in steady state \[D\]:
//!   `μ_ss(v)·F·v = θ(v)·[ρ_r·c_r·δ·a·v + A·e_m·sqrt(3v/(8a))]`, with `A = π·a1²·F`,
//!   `a = a1·sqrt(F)`. This reproduces W03's Fig. 3 (`physics.md` §2.6) and is kept as that
//!   check.
//! - **Bowing** (default): the bowing contact itself, with the bow side (effusivity e_b) swept
//!   and steady 3-D spreading into the string (`(3π/8)·K_s/a`), at the calibration force. Then
//!   steady sliding of the bowing model gives back Fig. 1 at that force, so the two friction
//!   models compared by the paper share their steady friction. The rig's μ(θ) would not: its
//!   moving side (577) is more effusive than the bow side (449) and its stationary side takes no
//!   steady heat, so the bowing contact would slide at other temperatures, hence other μ, than
//!   the rig at the same speed.
//!
//! Fig. 1 is one measurement at one load. The thermal model's steady friction depends on the
//! load (θ grows like F^¼–F^½ at a given speed because A ∝ F and a ∝ sqrt(F)), so the
//! calibration is made at the force of that measurement, [`ContactConfig::calibration_force_n`]
//! (1 N: the force at which W03's Fig. 3 is reproduced, §2.6 \[X\]). At other forces steady
//! sliding departs from Fig. 1; that is the model's prediction, not a calibration error, and a
//! μ(θ) that is a property of the rosin (κ_A·τ_y(θ)) cannot be fitted to every load at once.
//!
//! This module computes the table in code from the curve and the contact parameters; nothing is
//! pasted.
//!
//! ```
//! use rosin::calibration::ThermalCalibration;
//! use rosin::{CalibrationContact, ContactConfig};
//! let rig = ContactConfig { calibration: CalibrationContact::Rig, ..Default::default() };
//! let cal = ThermalCalibration::compute(&Default::default(), &rig).unwrap();
//! assert!((cal.mu(20.0) - 0.923).abs() < 0.01); // physics.md §2.6 reconstruction
//! ```

use crate::config::{CalibrationContact, ContactConfig, StringConduction};
use crate::error::ConfigError;
use crate::friction_curve::FrictionCurve;
use crate::kernel::DISC_STEADY_FACTOR;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex, PoisonError};

/// Number of entries of the μ(θ) table.
pub const TABLE_LEN: usize = 1024;
/// Sliding speed at the hot end of the table (m/s); μ_ss there equals μ_d to 1e-13.
pub const TABLE_TOP_SPEED_M_PER_S: f64 = 3.0;
/// Renewal factor 3/8 of a surface swept through a circular contact of radius a: each element
/// of the moving surface stays in contact for a mean time 8a/(3u) (SW00 eq. 20 \[S\]).
pub const RENEWAL_FACTOR: f64 = 3.0 / 8.0;

/// Steady contact temperature rise θ(v) (K) of the calibration at sliding speed `v` (m/s): the
/// rig ([`rig_steady_temperature_rise_k`]) or the bowing contact
/// ([`bowing_steady_temperature_rise_k`] at the calibration force), as `contact.calibration`
/// says.
pub fn steady_temperature_rise_k(curve: &FrictionCurve, contact: &ContactConfig, v: f64) -> f64 {
    match contact.calibration {
        CalibrationContact::Rig => rig_steady_temperature_rise_k(curve, contact, v),
        CalibrationContact::Bowing => {
            bowing_steady_temperature_rise_k(curve, contact, v, contact.calibration_force_n)
        }
    }
}

/// Steady contact temperature rise θ(v) (K) in the perspex rig at sliding speed `v` (m/s),
/// W03's calibration: convection plus the swept moving cylinder; the stationary cylinder is a
/// 1-D half-space, whose flux decays to zero.
pub fn rig_steady_temperature_rise_k(
    curve: &FrictionCurve,
    contact: &ContactConfig,
    v: f64,
) -> f64 {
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

/// Steady conductance of the string side per unit area (W/(m²·K)) at contact radius `radius`:
/// `(3π/8)·K/a` for [`StringConduction::Disc`], 0 for a 1-D half-space.
pub fn string_steady_conductance(contact: &ContactConfig, radius: f64) -> f64 {
    match contact.string_conduction {
        StringConduction::Disc => {
            DISC_STEADY_FACTOR * contact.string_side.conductivity_w_per_m_k / radius
        }
        StringConduction::OneDimensional => 0.0,
    }
}

/// Steady contact temperature rise θ(v) (K) of the bowing contact sliding steadily at `v`
/// (m/s) under normal force `force_n` (N) with friction μ_ss(v): the heat balance of
/// [`crate::thermal`] at steady state, i.e. convection, the bow side swept at renewal rate
/// 3v/(8a) and steady spreading into the string:
/// `μ_ss(v)·F·v = θ·[ρ_r c_r δ a v + A·(e_b·sqrt(3v/(8a)) + g_s)]`, `g_s` from
/// [`string_steady_conductance`].
pub fn bowing_steady_temperature_rise_k(
    curve: &FrictionCurve,
    contact: &ContactConfig,
    v: f64,
    force_n: f64,
) -> f64 {
    let v = v.abs();
    if v == 0.0 {
        return 0.0;
    }
    let radius = contact.contact_radius_at_1n_m * force_n.sqrt();
    let area = PI * contact.contact_radius_at_1n_m.powi(2) * force_n;
    let convection = contact.layer_heat_capacity_j_per_m2_k() * radius * v;
    let conduction = area
        * (contact.bow_side.effusivity() * (RENEWAL_FACTOR * v / radius).sqrt()
            + string_steady_conductance(contact, radius));
    curve.mu(v) * force_n * v / (convection + conduction)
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

/// Calibrations kept by [`ThermalCalibration::shared`], the most recently used last.
const SHARED_CAPACITY: usize = 8;

/// The calibrations computed so far in this process, with the parameters they were computed for.
type SharedTable = (FrictionCurve, ContactConfig, Arc<ThermalCalibration>);
static SHARED: Mutex<Vec<SharedTable>> = Mutex::new(Vec::new());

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

    /// The table for these parameters, computed once per process and shared: equal to
    /// [`ThermalCalibration::compute`]'s, which takes about 5 ms, and every string, research run
    /// and plugin voice of one contact uses the same one. The last eight parameter sets are
    /// kept. Allocates and locks; never call it on the audio thread.
    pub fn shared(
        curve: &FrictionCurve,
        contact: &ContactConfig,
    ) -> Result<Arc<Self>, ConfigError> {
        // Held while computing, so that threads asking for the same table wait for one
        // computation instead of each making it. A panic elsewhere cannot leave the list
        // inconsistent (it is only pushed to and removed from), so a poisoned lock is used.
        let mut shared = SHARED.lock().unwrap_or_else(PoisonError::into_inner);
        let found = shared
            .iter()
            .position(|(c, k, _)| c == curve && k == contact);
        let entry = match found {
            Some(i) => shared.remove(i),
            None => {
                let table = Arc::new(Self::compute(curve, contact)?);
                if shared.len() == SHARED_CAPACITY {
                    shared.remove(0);
                }
                (*curve, contact.clone(), table)
            }
        };
        let table = Arc::clone(&entry.2);
        shared.push(entry);
        Ok(table)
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
