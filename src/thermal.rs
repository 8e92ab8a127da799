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
use crate::kernel::{history_weights, ConductionKernel, ModeBank, DISC_STEADY_FACTOR, MODES};
use std::f64::consts::PI;
use std::sync::Arc;

/// Forces below this (N) count as no contact for the geometry (avoids dividing by zero area).
pub const MIN_CONTACT_FORCE_N: f64 = 1e-6;
/// While the bow force moves, the contact's area and radius follow it on every sample, but the
/// disc kernel's node weights (eleven table lookups) are computed again only once a²/D, which is
/// proportional to the force, has moved by this share since they were: they are then off by at
/// most this times [`crate::kernel::MAX_DISC_LOG_SLOPE`], 3e-5, below the 1e-4 accuracy of the
/// disc factor's own table.
pub const DISC_WEIGHT_TOLERANCE: f64 = 1e-4;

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

/// The state of the thermal contact: temperature and conduction memories.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalContact {
    theta_k: f64,
    string_side: ModeBank,
    bow_side: ModeBank,
    decay: [f64; MODES],
    gain: [f64; MODES],
    /// The bow side's history weights for `decay` ([`history_weights`]).
    bow_history: [f64; MODES],
    last_gamma: f64,
    bow_gain: f64,
    force_cache_n: f64,
    inv_area: f64,
    inv_radius: f64,
    radius: f64,
    /// The string side's history weights: its node weights times the stationary decays.
    string_history: [f64; MODES],
    /// The a²/D the disc weights were computed for (0: not yet).
    weights_a2_over_d: f64,
    string_gain: f64,
    string_steady: f64,
}

impl ThermalContact {
    /// A cold contact.
    pub fn new(coeffs: &ThermalCoefficients) -> Self {
        let (d, g) = coeffs.kernel.stationary();
        let mut c = Self {
            theta_k: 0.0,
            string_side: ModeBank::default(),
            bow_side: ModeBank::default(),
            decay: *d,
            gain: *g,
            bow_history: history_weights(coeffs.kernel.weights(), d),
            last_gamma: 0.0,
            bow_gain: ModeBank::gain(&coeffs.kernel, g),
            force_cache_n: f64::NAN,
            inv_area: 0.0,
            inv_radius: 0.0,
            radius: 0.0,
            string_history: [0.0; MODES],
            weights_a2_over_d: 0.0,
            string_gain: 0.0,
            string_steady: 0.0,
        };
        c.set_force(coeffs, 1.0);
        c
    }

    /// Back to ambient with no memory.
    pub fn reset(&mut self, coeffs: &ThermalCoefficients) {
        *self = Self::new(coeffs);
    }

    /// Contact temperature rise above ambient (K), ≥ 0.
    #[inline]
    pub fn temperature_rise_k(&self) -> f64 {
        self.theta_k
    }

    /// Friction coefficient at the current temperature, `mu_scale·μ_rig(θ)`.
    #[inline]
    pub fn mu(&self, coeffs: &ThermalCoefficients) -> f64 {
        coeffs.mu_scale * coeffs.calibration.mu(self.theta_k)
    }

    #[inline(always)]
    fn set_force(&mut self, coeffs: &ThermalCoefficients, force_n: f64) {
        if force_n != self.force_cache_n {
            let f = force_n.max(MIN_CONTACT_FORCE_N);
            self.force_cache_n = force_n;
            self.inv_area = 1.0 / (PI * coeffs.radius_at_1n * coeffs.radius_at_1n * f);
            self.radius = coeffs.radius_at_1n * f.sqrt();
            self.inv_radius = 1.0 / self.radius;
            // String side per unit effusivity: node weights and instantaneous gain; and the
            // steady spreading conductance (W/(m²·K)) of a disc of this radius.
            let k = &coeffs.kernel;
            match coeffs.string_conduction {
                StringConduction::Disc => {
                    let a2_over_d = self.radius * self.radius / coeffs.d_string;
                    let moved = a2_over_d / self.weights_a2_over_d - 1.0;
                    if !(moved.abs() <= DISC_WEIGHT_TOLERANCE) {
                        let mut weights = [0.0; MODES];
                        self.string_gain = k.disc_weights(a2_over_d, &mut weights);
                        self.string_history = history_weights(&weights, k.stationary().0);
                        self.weights_a2_over_d = a2_over_d;
                    }
                    self.string_steady = DISC_STEADY_FACTOR * coeffs.k_string * self.inv_radius;
                }
                StringConduction::OneDimensional => {
                    self.string_history = history_weights(k.weights(), k.stationary().0);
                    self.string_gain = ModeBank::gain(k, k.stationary().1);
                    self.string_steady = 0.0;
                }
            }
        }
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
        let k = &coeffs.kernel;
        let (u, flux_in) = if force_n > 0.0 {
            self.set_force(coeffs, force_n);
            (sliding_m_per_s, heat_w * self.inv_area)
        } else {
            (0.0, 0.0)
        };
        let gamma = RENEWAL_FACTOR * u * self.inv_radius;
        if gamma != self.last_gamma {
            k.coefficients(gamma, &mut self.decay, &mut self.gain);
            self.bow_gain = ModeBank::gain(k, &self.gain);
            self.bow_history = history_weights(k.weights(), &self.decay);
            self.last_gamma = gamma;
        }
        let (d0, g0) = k.stationary();
        let h = k.step_s();
        let prev = self.theta_k;
        let string_hist = self.string_side.history_of(&self.string_history);
        let string_gain = self.string_gain;
        let bow_hist = self.bow_side.history_of(&self.bow_history);
        // Convection per unit area: ρcδ·u·a/A.
        let convection = coeffs.layer_capacity * u * self.radius * self.inv_area;
        let renew = 1.0 + h * gamma;
        let numerator = flux_in + coeffs.storage * prev
            - coeffs.e_string * (string_hist - string_gain * prev)
            - coeffs.e_bow * (bow_hist - self.bow_gain * prev);
        let denominator = coeffs.storage
            + convection
            + coeffs.e_string * string_gain
            + self.string_steady
            + coeffs.e_bow * self.bow_gain * renew;
        let theta = (numerator / denominator).max(0.0);
        self.string_side.commit(d0, g0, theta - prev);
        let (decay, gain) = (self.decay, self.gain);
        self.bow_side.commit(&decay, &gain, renew * theta - prev);
        self.theta_k = theta;
        self.theta_k
    }

    /// Flushes tiny states to zero (call at least every 64 samples).
    pub fn flush_states(&mut self) {
        self.theta_k = crate::flush(self.theta_k);
        self.string_side.flush_states();
        self.bow_side.flush_states();
    }

    /// Whether all state is finite.
    pub fn is_finite(&self) -> bool {
        self.theta_k.is_finite() && self.string_side.is_finite() && self.bow_side.is_finite()
    }
}
