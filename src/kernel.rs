//! Real-time approximation of the conduction memory kernel (`physics.md` §2.5, §2.7).
//!
//! The heat flux into a solid half-space (effusivity e) whose surface temperature is θ(t) is the
//! half-derivative `q = e·∫ θ'(τ)·K(t−τ) dτ` with `K(t) = 1/sqrt(π t)`; for a surface swept
//! through the contact with renewal rate γ the kernel becomes `e^(−γt)/sqrt(π t)` with source
//! `θ' + γθ`. The kernel is written as a sum of exponentials by quadrature of
//! `1/sqrt(π t) = (1/π)∫ ξ^(−1/2) e^(−ξ t) dξ` on nodes log-spaced from [`XI_MIN_PER_S`] to
//! `XI_MAX_STEPS/h` (trapezoid rule in ln ξ with spacing Δ ≈ 1.7–1.9 at 48–192 kHz; its error
//! falls like e^(−π²/Δ), about 0.5 %),
//! plus a memoryless term that makes the first-step average exact (it stands for the nodes
//! above ξ_max, which decay within a fraction of a step).
//!
//! Each node is a one-pole state averaged over the step (θ piecewise constant):
//! `s_j[n] = E_j·s_j[n−1] + b_j·x[n]`, `E_j = e^(−(ξ_j+γ)h)`, `b_j = (1−E_j)/((ξ_j+γ)h)`,
//! `x[n] = θ[n] − θ[n−1] + hγθ[n]`, flux `= e·(Σ w_j s_j[n] + c_inst·x[n])`. The flux is linear
//! in θ\[n\], so the implicit heat balance stays closed-form.
//!
//! ```
//! use rosin::kernel::ConductionKernel;
//! let k = ConductionKernel::new(1.0 / 96_000.0);
//! // Average flux over the first step of a unit step in θ: exactly 2/sqrt(π h).
//! let h: f64 = 1.0 / 96_000.0;
//! assert!((k.step_response(0, 0.0) - 2.0 / (std::f64::consts::PI * h).sqrt()).abs() < 1e-6);
//! ```

use std::f64::consts::PI;

/// Number of exponential nodes per surface.
pub const MODES: usize = 11;
/// Slowest node (1/s). It carries the whole quadrature mass below it, `(2/π)·sqrt(ξ)` up to the
/// midpoint to the next node, so memory is kept for lags up to about 1/ξ_min = 100 s.
pub const XI_MIN_PER_S: f64 = 0.01;
/// Fastest node, in units of 1/h: it decays by e^(−5) per step; faster ones would only act
/// within the current step, which the memoryless term covers exactly.
pub const XI_MAX_STEPS: f64 = 5.0;

/// Node rates, weights and per-step coefficients for one time step `h`.
#[derive(Debug, Clone, PartialEq)]
pub struct ConductionKernel {
    h: f64,
    xi: [f64; MODES],
    w: [f64; MODES],
    decay0: [f64; MODES],
    gain0: [f64; MODES],
    c_inst: f64,
}

impl ConductionKernel {
    /// Builds the quadrature for time step `h` (s).
    pub fn new(h: f64) -> Self {
        let xi_max = XI_MAX_STEPS / h;
        let delta = (xi_max / XI_MIN_PER_S).ln() / (MODES - 1) as f64;
        let mut xi = [0.0; MODES];
        let mut w = [0.0; MODES];
        for j in 0..MODES {
            xi[j] = XI_MIN_PER_S * (delta * j as f64).exp();
            w[j] = if j == 0 {
                // ∫_0^{ξ_0·e^{Δ/2}} ξ^{-1/2} dξ / π: the slow tail lumped into the lowest node.
                2.0 / PI * (xi[j] * (0.5 * delta).exp()).sqrt()
            } else if j == MODES - 1 {
                0.5 * xi[j].sqrt() * delta / PI
            } else {
                xi[j].sqrt() * delta / PI
            };
        }
        let mut k = Self {
            h,
            xi,
            w,
            decay0: [0.0; MODES],
            gain0: [0.0; MODES],
            c_inst: 0.0,
        };
        let (mut d0, mut g0) = ([0.0; MODES], [0.0; MODES]);
        k.coefficients(0.0, &mut d0, &mut g0);
        k.decay0 = d0;
        k.gain0 = g0;
        let modal_first: f64 = (0..MODES).map(|j| w[j] * g0[j]).sum();
        k.c_inst = 2.0 / (PI * h).sqrt() - modal_first;
        k
    }

    /// Per-step decay `E_j` and input gain `b_j` at renewal rate `gamma` (1/s).
    #[inline]
    pub fn coefficients(&self, gamma: f64, decay: &mut [f64; MODES], gain: &mut [f64; MODES]) {
        if gamma == 0.0 && self.decay0[0] != 0.0 {
            *decay = self.decay0;
            *gain = self.gain0;
            return;
        }
        let eg = (-gamma * self.h).exp();
        for j in 0..MODES {
            let rate_h = (self.xi[j] + gamma) * self.h;
            // decay0 is filled once by `new`; before that, compute from scratch.
            let e = if self.decay0[0] != 0.0 {
                self.decay0[j] * eg
            } else {
                (-rate_h).exp()
            };
            decay[j] = e;
            gain[j] = (1.0 - e) / rate_h;
        }
    }

    /// Coefficients at γ = 0 (the stationary side), precomputed.
    pub fn stationary(&self) -> (&[f64; MODES], &[f64; MODES]) {
        (&self.decay0, &self.gain0)
    }

    /// Node weights w_j.
    pub fn weights(&self) -> &[f64; MODES] {
        &self.w
    }

    /// Memoryless weight c_inst.
    pub fn instantaneous(&self) -> f64 {
        self.c_inst
    }

    /// Time step h (s).
    pub fn step_s(&self) -> f64 {
        self.h
    }

    /// Average flux over step `n` (per unit effusivity) after a unit step of θ at step 0, at
    /// renewal rate `gamma`; for γ = 0 compare with the exact `(2/sqrt(πh))·(sqrt(n+1)−sqrt(n))`.
    pub fn step_response(&self, n: usize, gamma: f64) -> f64 {
        let (mut d, mut g) = ([0.0; MODES], [0.0; MODES]);
        self.coefficients(gamma, &mut d, &mut g);
        let mut s = 0.0;
        for j in 0..MODES {
            s += self.w[j] * g[j] * d[j].powi(n as i32);
        }
        if n == 0 {
            s += self.c_inst;
        }
        s
    }
}

/// The node states of one surface.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModeBank {
    s: [f64; MODES],
}

impl ModeBank {
    /// History part of the flux (per unit effusivity) before this step's input:
    /// `Σ w_j·E_j·s_j[n−1]`.
    #[inline(always)]
    pub fn history(&self, k: &ConductionKernel, decay: &[f64; MODES]) -> f64 {
        let mut acc = 0.0;
        for j in 0..MODES {
            acc += k.w[j] * decay[j] * self.s[j];
        }
        acc
    }

    /// Instantaneous gain G = Σ w_j·b_j + c_inst: flux per unit of this step's input x\[n\].
    #[inline(always)]
    pub fn gain(k: &ConductionKernel, gain: &[f64; MODES]) -> f64 {
        let mut acc = k.c_inst;
        for j in 0..MODES {
            acc += k.w[j] * gain[j];
        }
        acc
    }

    /// Commits this step's input `x` (K).
    #[inline(always)]
    pub fn commit(&mut self, decay: &[f64; MODES], gain: &[f64; MODES], x: f64) {
        for j in 0..MODES {
            self.s[j] = decay[j] * self.s[j] + gain[j] * x;
        }
    }

    /// Flushes tiny states to zero (call at least every 64 samples).
    pub fn flush_states(&mut self) {
        self.s = self.s.map(crate::flush);
    }

    /// Clears the memory.
    pub fn reset(&mut self) {
        self.s = [0.0; MODES];
    }

    /// Whether every state is finite.
    pub fn is_finite(&self) -> bool {
        self.s.iter().all(|x| x.is_finite())
    }
}
