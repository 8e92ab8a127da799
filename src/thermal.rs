//! The thermal friction model: contact temperature from the heat balance, friction from the
//! temperature (Woodhouse 2003; Smith & Woodhouse 2000; `physics.md` §2.2–2.7).
//!
//! Per unit contact area, the frictional heat `q/A = |f·Δv|/A` balances storage in the sheared
//! layer, convection by rosin flowing through the contact, and conduction into the stationary
//! side (the string, γ = 0) and into the side swept through the contact (the bow, renewal rate
//! `γ = 3u/(8a)` at sliding speed `u = |Δv|`):
//!
//! `q/A = ρcδ·dθ/dt + ρcδ·u·(a/A)·θ + q_s[θ] + e_b·(d/dt + γ)^½θ`
//!
//! The string side `q_s` is the flux a uniformly heated disc of the contact radius a draws from
//! a half-space at mean temperature θ ([`crate::kernel::ConductionKernel::disc_weights`]): the 1-D
//! half-derivative `e_s·D^½θ` at times short against a²/D (≈ 40 ms at 0.3 N), steady spreading
//! `(3π/8)·(K_s/a)·θ` at long ones, so that under steady bowing the contact settles instead of
//! warming for as long as the bow is drawn. [`StringConduction::OneDimensional`] keeps the 1-D
//! half-space throughout.
//!
//! The storage term is backward-differenced and the conduction terms use the exponential-sum
//! kernel of [`crate::kernel`], so θ\[n\] solves a linear equation: unconditionally stable
//! (§2.7; the explicit form is unstable because conduction outweighs storage 5–50×). θ is
//! clamped at ≥ 0. The geometry follows the bow force: `A = π·a1²·F`, `a = a1·sqrt(F)`.
//!
//! Inputs: heat (W), sliding speed (m/s), bow force (N). Output: θ (K above ambient) and
//! `μ(θ)` from the calibration table.

use crate::calibration::{ThermalCalibration, RENEWAL_FACTOR};
use crate::config::{ContactConfig, StringConduction};
use crate::error::ConfigError;
use crate::friction_curve::FrictionCurve;
use crate::kernel::{
    history_weights, history_weights_lanes, ConductionKernel, ModeBank, DISC_STEADY_FACTOR, MODES,
};
use std::f64::consts::PI;
use std::sync::Arc;

/// Forces below this (N) count as no contact for the geometry (avoids dividing by zero area).
pub const MIN_CONTACT_FORCE_N: f64 = 1e-6;
/// While the bow force moves, the contact's area and radius follow it on every sample, but the
/// disc kernel's node weights (eleven table lookups) are computed again only once a²/D, which is
/// proportional to the force, has moved by this share since they were: they are then off by at
/// most this times [`crate::kernel::MAX_DISC_LOG_SLOPE`], 9e-5, within the 1e-4 accuracy of the
/// disc factor's own table. (At 1e-4 a voice bowed with a moving force computed them on about
/// every other sample, some 13 % of its instructions; at 3e-4 on about every seventh.)
pub const DISC_WEIGHT_TOLERANCE: f64 = 3e-4;

/// Coefficients of the thermal contact for one time step (pure function of config and rate).
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalCoefficients {
    kernel: ConductionKernel,
    storage: f64,
    layer_capacity: f64,
    e_string: f64,
    k_string: f64,
    d_string: f64,
    string_conduction: StringConduction,
    e_bow: f64,
    radius_at_1n: f64,
    mu_scale: f64,
    calibration: Arc<ThermalCalibration>,
}

impl ThermalCoefficients {
    /// Derives the coefficients for time step `h` (s). Allocates; the calibration table is
    /// computed once per process for each contact ([`ThermalCalibration::shared`]); the
    /// first call in a process also tabulates the disc kernel's factor (about 50 ms).
    pub fn new(
        curve: &FrictionCurve,
        contact: &ContactConfig,
        h: f64,
    ) -> Result<Self, ConfigError> {
        let layer_capacity = contact.layer_heat_capacity_j_per_m2_k();
        let kernel = ConductionKernel::new(h);
        Ok(Self {
            kernel,
            storage: layer_capacity / h,
            layer_capacity,
            e_string: contact.string_side.effusivity(),
            k_string: contact.string_side.conductivity_w_per_m_k,
            d_string: contact.string_side.conductivity_w_per_m_k
                / (contact.string_side.density_kg_per_m3
                    * contact.string_side.specific_heat_j_per_kg_k),
            string_conduction: contact.string_conduction,
            e_bow: contact.bow_side.effusivity(),
            radius_at_1n: contact.contact_radius_at_1n_m,
            mu_scale: contact.mu_scale,
            calibration: ThermalCalibration::shared(curve, contact)?,
        })
    }

    /// The calibration table.
    pub fn calibration(&self) -> &ThermalCalibration {
        &self.calibration
    }

    /// The conduction kernel.
    pub fn kernel(&self) -> &ConductionKernel {
        &self.kernel
    }
}

/// The state of the thermal contact, temperature and conduction memories, for `N` contacts
/// side by side (lanes) that share their [`ThermalCoefficients`]: `N = 1` is one bowed string's
/// contact (the scalar methods), more are a group of voices on one string (the `_lanes`
/// methods). It is one computation either way: each lane runs the operations one contact alone
/// would, in the same order, so it computes the same bits (`tests/lanes.rs`).
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalContact<const N: usize = 1> {
    theta_k: [f64; N],
    string_side: ModeBank<N>,
    bow_side: ModeBank<N>,
    decay: [[f64; N]; MODES],
    gain: [[f64; N]; MODES],
    /// The bow side's history weights for `decay` ([`history_weights`]).
    bow_history: [[f64; N]; MODES],
    last_gamma: [f64; N],
    /// `e^(−γh)` at `last_gamma` ([`ConductionKernel::renewal_decay`]).
    renewal: [f64; N],
    bow_gain: [f64; N],
    force_cache_n: [f64; N],
    inv_area: [f64; N],
    inv_radius: [f64; N],
    radius: [f64; N],
    /// The string side's history weights: its node weights times the stationary decays.
    string_history: [[f64; N]; MODES],
    /// The a²/D the disc weights were computed for (0: not yet).
    weights_a2_over_d: [f64; N],
    string_gain: [f64; N],
    string_steady: [f64; N],
}

impl ThermalContact<1> {
    /// A cold contact.
    pub fn new(coeffs: &ThermalCoefficients) -> Self {
        Self::new_lanes(coeffs)
    }

    /// Contact temperature rise above ambient (K), ≥ 0.
    #[inline]
    pub fn temperature_rise_k(&self) -> f64 {
        self.theta_k[0]
    }

    /// Friction coefficient at the current temperature, `mu_scale·μ_rig(θ)`.
    #[inline]
    pub fn mu(&self, coeffs: &ThermalCoefficients) -> f64 {
        let [mu] = self.mu_lanes(coeffs);
        mu
    }

    /// Advances one step with frictional heat `heat_w` (W), sliding speed `sliding_m_per_s`
    /// (m/s, ≥ 0) and bow force `force_n` (N; 0 = bow lifted: no heat, no sweeping, the
    /// contact spot cools by conduction). Returns the new θ (K).
    #[inline(always)]
    pub fn step(
        &mut self,
        coeffs: &ThermalCoefficients,
        heat_w: f64,
        sliding_m_per_s: f64,
        force_n: f64,
    ) -> f64 {
        let [theta] = self.step_lanes(coeffs, [heat_w], [sliding_m_per_s], [force_n]);
        theta
    }
}

impl<const N: usize> ThermalContact<N> {
    /// `N` cold contacts.
    pub fn new_lanes(coeffs: &ThermalCoefficients) -> Self {
        let k = &coeffs.kernel;
        let (d, g) = k.stationary();
        let decay = d.map(|x| [x; N]);
        let gain = g.map(|x| [x; N]);
        // A one-dimensional string side does not depend on the force: its history weights and
        // gain are the stationary kernel's, set once. A disc's follow the force (`set_force`).
        let (string_history, string_gain) = match coeffs.string_conduction {
            StringConduction::OneDimensional => (
                history_weights_lanes(k.weights(), &decay),
                ModeBank::gain_lanes(k, &gain),
            ),
            StringConduction::Disc => ([[0.0; N]; MODES], [0.0; N]),
        };
        let mut c = Self {
            theta_k: [0.0; N],
            string_side: ModeBank::default(),
            bow_side: ModeBank::default(),
            decay,
            gain,
            bow_history: history_weights_lanes(k.weights(), &decay),
            last_gamma: [0.0; N],
            renewal: [1.0; N],
            bow_gain: ModeBank::gain_lanes(k, &gain),
            force_cache_n: [f64::NAN; N],
            inv_area: [0.0; N],
            inv_radius: [0.0; N],
            radius: [0.0; N],
            string_history,
            weights_a2_over_d: [0.0; N],
            string_gain,
            string_steady: [0.0; N],
        };
        for lane in 0..N {
            c.set_force(coeffs, lane, 1.0);
        }
        c
    }

    /// Back to ambient with no memory.
    pub fn reset(&mut self, coeffs: &ThermalCoefficients) {
        *self = Self::new_lanes(coeffs);
    }

    /// Each lane's contact temperature rise above ambient (K), ≥ 0.
    #[inline]
    pub fn temperature_rise_lanes(&self) -> [f64; N] {
        self.theta_k
    }

    /// Each lane's friction coefficient at its temperature, `mu_scale·μ_rig(θ)`.
    #[inline]
    pub fn mu_lanes(&self, coeffs: &ThermalCoefficients) -> [f64; N] {
        let mut mu = [0.0; N];
        for l in 0..N {
            mu[l] = coeffs.mu_scale * coeffs.calibration.mu(self.theta_k[l]);
        }
        mu
    }

    /// Lane `lane`'s geometry for bow force `force_n` (N): area, radius and, with a disc on the
    /// string side, its weights, each computed again only when the force has moved.
    #[inline(always)]
    fn set_force(&mut self, coeffs: &ThermalCoefficients, lane: usize, force_n: f64) {
        if force_n != self.force_cache_n[lane] {
            let f = force_n.max(MIN_CONTACT_FORCE_N);
            self.force_cache_n[lane] = force_n;
            self.inv_area[lane] = 1.0 / (PI * coeffs.radius_at_1n * coeffs.radius_at_1n * f);
            let radius = coeffs.radius_at_1n * f.sqrt();
            self.radius[lane] = radius;
            self.inv_radius[lane] = 1.0 / radius;
            // A disc on the string side, per unit effusivity: node weights and instantaneous
            // gain; and the steady spreading conductance (W/(m²·K)) of a disc of this radius.
            if coeffs.string_conduction == StringConduction::Disc {
                let k = &coeffs.kernel;
                let a2_over_d = radius * radius / coeffs.d_string;
                let moved = a2_over_d / self.weights_a2_over_d[lane] - 1.0;
                if !(moved.abs() <= DISC_WEIGHT_TOLERANCE) {
                    let mut weights = [0.0; MODES];
                    self.string_gain[lane] = k.disc_weights(a2_over_d, &mut weights);
                    let history = history_weights(&weights, k.stationary().0);
                    for j in 0..MODES {
                        self.string_history[j][lane] = history[j];
                    }
                    self.weights_a2_over_d[lane] = a2_over_d;
                }
                self.string_steady[lane] =
                    DISC_STEADY_FACTOR * coeffs.k_string * self.inv_radius[lane];
            }
        }
    }

    /// [`ThermalContact::step`] for every lane: lane `l` advances with heat `heat_w[l]` (W),
    /// sliding speed `sliding_m_per_s[l]` (m/s, ≥ 0) and bow force `force_n[l]` (N). Returns
    /// each lane's new θ (K).
    #[inline(always)]
    pub fn step_lanes(
        &mut self,
        coeffs: &ThermalCoefficients,
        heat_w: [f64; N],
        sliding_m_per_s: [f64; N],
        force_n: [f64; N],
    ) -> [f64; N] {
        let k = &coeffs.kernel;
        let mut u = [0.0; N];
        let mut flux_in = [0.0; N];
        for l in 0..N {
            if force_n[l] > 0.0 {
                self.set_force(coeffs, l, force_n[l]);
                u[l] = sliding_m_per_s[l];
                flux_in[l] = heat_w[l] * self.inv_area[l];
            }
        }
        let mut gamma = [0.0; N];
        for l in 0..N {
            gamma[l] = RENEWAL_FACTOR * u[l] * self.inv_radius[l];
        }
        if gamma != self.last_gamma {
            for l in 0..N {
                if gamma[l] != self.last_gamma[l] {
                    self.renewal[l] = k.renewal_decay(gamma[l]);
                }
            }
            k.coefficients_lanes(&gamma, &self.renewal, &mut self.decay, &mut self.gain);
            self.bow_gain = ModeBank::gain_lanes(k, &self.gain);
            self.bow_history = history_weights_lanes(k.weights(), &self.decay);
            self.last_gamma = gamma;
        }
        let (d0, g0) = k.stationary();
        let h = k.step_s();
        let prev = self.theta_k;
        let string_hist = self.string_side.history_of_lanes(&self.string_history);
        let bow_hist = self.bow_side.history_of_lanes(&self.bow_history);
        let mut theta = [0.0; N];
        let mut renew = [0.0; N];
        let mut string_input = [0.0; N];
        let mut bow_input = [0.0; N];
        for l in 0..N {
            let string_gain = self.string_gain[l];
            // Convection per unit area: ρcδ·u·a/A.
            let convection = coeffs.layer_capacity * u[l] * self.radius[l] * self.inv_area[l];
            renew[l] = 1.0 + h * gamma[l];
            let numerator = flux_in[l] + coeffs.storage * prev[l]
                - coeffs.e_string * (string_hist[l] - string_gain * prev[l])
                - coeffs.e_bow * (bow_hist[l] - self.bow_gain[l] * prev[l]);
            let denominator = coeffs.storage
                + convection
                + coeffs.e_string * string_gain
                + self.string_steady[l]
                + coeffs.e_bow * self.bow_gain[l] * renew[l];
            theta[l] = (numerator / denominator).max(0.0);
            string_input[l] = theta[l] - prev[l];
            bow_input[l] = renew[l] * theta[l] - prev[l];
        }
        self.string_side.commit_shared(d0, g0, string_input);
        let (decay, gain) = (self.decay, self.gain);
        self.bow_side.commit_lanes(&decay, &gain, bow_input);
        self.theta_k = theta;
        self.theta_k
    }

    /// Flushes tiny states to zero (call at least every 64 samples).
    pub fn flush_states(&mut self) {
        self.theta_k = self.theta_k.map(crate::flush);
        self.string_side.flush_states();
        self.bow_side.flush_states();
    }

    /// Whether all state is finite.
    pub fn is_finite(&self) -> bool {
        self.theta_k.iter().all(|t| t.is_finite())
            && self.string_side.is_finite()
            && self.bow_side.is_finite()
    }
}
