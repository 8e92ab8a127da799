//! The steady-sliding friction curve and the friction-curve bow solver.
//!
//! Models the friction coefficient of rosin as a function of sliding speed alone, with the
//! exponential fit of Smith & Woodhouse (2000, eq. 2; reused in W03 Fig. 1; `physics.md` §2.1):
//! `μ(v) = A1·e^(−|v|/V1) + A2·e^(−|v|/V2) + μ_d`. The bow solver (`physics.md` §3.5) intersects
//! this curve with the string's load line, with the stick/slip hysteresis rule of McIntyre &
//! Woodhouse (1979) resolving the Friedlander ambiguity.
//!
//! ```
//! use rosin::FrictionCurve;
//! let c = FrictionCurve::default();
//! assert!((c.mu(0.0) - 1.2).abs() < 1e-12);
//! assert!((c.mu(0.1) - 0.516).abs() < 1e-3);
//! ```

use crate::bow::ContactState;
use crate::error::{check_positive, check_range, ConfigError};
use serde::{Deserialize, Serialize};

/// Iteration cap of the Newton solves; the documented fallback is the last iterate, which lies
/// on the safe (dissipative) side of the root, and the diagnostic [`ContactState::NotConverged`].
pub const MAX_ITERATIONS: usize = 50;
/// Convergence tolerance on the sliding speed (m/s).
pub const TOLERANCE_M_PER_S: f64 = 1e-11;

/// What the friction-curve solver carries from one sample to the next: the stick/slip memory,
/// and where the slip branch ends for the load line and bow force it last met.
///
/// The end of the slip branch (the speed where `g` of [`FrictionCurve::solve`] peaks, a Newton
/// solve of about nine steps with four exponentials each) depends on the load slope and the bow
/// force only, not on the string's motion, so it is solved once while they hold still instead of
/// on every slipping sample where sticking is possible: a quarter of the model's exponentials in
/// a Schelleng run. The results are the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveMemory {
    /// Whether the string sticks to the bow (the hysteresis memory).
    pub stuck: bool,
    /// The (load slope, bow force) `branch_end` was solved for; NaN before the first solve.
    branch_for: (f64, f64),
    /// The speed where the slip branch ends and μ there; `None` when `g` only falls from 0.
    branch_end: Option<(f64, f64)>,
}

impl CurveMemory {
    /// A string stuck to the bow or not, nothing solved yet.
    pub fn new(stuck: bool) -> Self {
        Self {
            stuck,
            branch_for: (f64::NAN, f64::NAN),
            branch_end: None,
        }
    }
}

impl Default for CurveMemory {
    /// A string stuck to the bow, nothing solved yet.
    fn default() -> Self {
        Self::new(true)
    }
}

/// Steady-sliding friction fit: two exponentials over a dynamic floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionCurve {
    /// Amplitude of the fast exponential. Default 0.4 \[S, SW00 eq. 2\].
    pub fast_amplitude: f64,
    /// Speed scale of the fast exponential (m/s). Default 0.01 \[S\].
    pub fast_speed_m_per_s: f64,
    /// Amplitude of the slow exponential. Default 0.45 \[S\].
    pub slow_amplitude: f64,
    /// Speed scale of the slow exponential (m/s). Default 0.1 \[S\].
    pub slow_speed_m_per_s: f64,
    /// High-speed (dynamic) friction coefficient μ_d. Default 0.35 \[S\].
    pub dynamic_mu: f64,
}

impl Default for FrictionCurve {
    fn default() -> Self {
        Self {
            fast_amplitude: 0.4,
            fast_speed_m_per_s: 0.01,
            slow_amplitude: 0.45,
            slow_speed_m_per_s: 0.1,
            dynamic_mu: 0.35,
        }
    }
}

impl FrictionCurve {
    /// Friction coefficient at sliding speed `speed` (m/s, sign ignored).
    #[inline]
    pub fn mu(&self, speed: f64) -> f64 {
        let s = speed.abs();
        self.fast_amplitude * (-s / self.fast_speed_m_per_s).exp()
            + self.slow_amplitude * (-s / self.slow_speed_m_per_s).exp()
            + self.dynamic_mu
    }

    /// Static coefficient μ_s = μ(0).
    pub fn static_mu(&self) -> f64 {
        self.fast_amplitude + self.slow_amplitude + self.dynamic_mu
    }

    /// `(μ(s), dμ/ds)` at speed `s ≥ 0` (m/s).
    #[inline]
    fn mu_and_slope(&self, s: f64) -> (f64, f64) {
        let e1 = self.fast_amplitude * (-s / self.fast_speed_m_per_s).exp();
        let e2 = self.slow_amplitude * (-s / self.slow_speed_m_per_s).exp();
        (
            e1 + e2 + self.dynamic_mu,
            -e1 / self.fast_speed_m_per_s - e2 / self.slow_speed_m_per_s,
        )
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("bow.curve.fast_amplitude", self.fast_amplitude, 0.0, 10.0)?;
        check_positive(
            "bow.curve.fast_speed_m_per_s",
            self.fast_speed_m_per_s,
            100.0,
        )?;
        check_range("bow.curve.slow_amplitude", self.slow_amplitude, 0.0, 10.0)?;
        check_positive(
            "bow.curve.slow_speed_m_per_s",
            self.slow_speed_m_per_s,
            100.0,
        )?;
        check_positive("bow.curve.dynamic_mu", self.dynamic_mu, 10.0)
    }

    /// Solves the bow–string junction for the friction force (N).
    ///
    /// Inputs: `d = v_bow − v_h` (m/s, signed), `load_slope = 2·Z_e` (kg/s), bow force (N, > 0),
    /// and the solver's `memory` (the hysteresis state and the slip branch's end), updated in
    /// place. The load line is
    /// `f = load_slope·(d − u)` with `u = v_bow − v`; a slip solves
    /// `g(u) = load_slope·(|d| − |u|) − F·μ(|u|) = 0`. Because μ is convex, `g` is concave, so it
    /// has at most two roots; the stable slip root is always the largest one, found by Newton's
    /// method from `|d|`, which converges monotonically from the right.
    ///
    /// Rule: a stuck string stays stuck while `|load_slope·d| ≤ μ_s·F`; a slipping string follows
    /// the slip root and re-sticks only when that root disappears.
    pub fn solve(
        &self,
        d: f64,
        load_slope: f64,
        force_n: f64,
        memory: &mut CurveMemory,
    ) -> (f64, ContactState) {
        let sign = if d < 0.0 { -1.0 } else { 1.0 };
        let dmag = d.abs();
        let stick_possible = load_slope * dmag <= self.static_mu() * force_n;
        if stick_possible
            && (memory.stuck || !self.slip_root_exists(dmag, load_slope, force_n, memory))
        {
            memory.stuck = true;
            return (load_slope * d, ContactState::Stick);
        }
        memory.stuck = false;
        let g = |u: f64| {
            let (mu, slope) = self.mu_and_slope(u);
            (
                load_slope * (dmag - u) - force_n * mu,
                -load_slope - force_n * slope,
            )
        };
        let mut u = dmag;
        let mut state = ContactState::NotConverged;
        for _ in 0..MAX_ITERATIONS {
            let (gv, gd) = g(u);
            let step = gv / gd;
            u -= step;
            if step.abs() <= TOLERANCE_M_PER_S || !(u > 0.0) {
                state = ContactState::Slip;
                break;
            }
        }
        let u = u.clamp(0.0, dmag);
        (sign * force_n * self.mu(u), state)
    }

    /// Whether the slip branch still exists for a string that was slipping while the load line
    /// now also allows sticking: the maximum of the concave `g` on `(0, |d|]` is ≥ 0.
    fn slip_root_exists(
        &self,
        dmag: f64,
        load_slope: f64,
        force_n: f64,
        memory: &mut CurveMemory,
    ) -> bool {
        if memory.branch_for != (load_slope, force_n) {
            memory.branch_end = self.slip_branch_end(load_slope, force_n);
            memory.branch_for = (load_slope, force_n);
        }
        let Some((u, mu)) = memory.branch_end else {
            return false;
        };
        if u >= dmag {
            return false;
        }
        load_slope * (dmag - u) - force_n * mu >= 0.0
    }

    /// Where `g` peaks, `(u, μ(u))`, for this load slope and force (`None` if `g` falls from 0).
    fn slip_branch_end(&self, load_slope: f64, force_n: f64) -> Option<(f64, f64)> {
        // g'(u) = −load_slope − F·μ'(u) = 0  ⇔  −μ'(u) = load_slope/F; −μ' is convex, decreasing.
        let target = load_slope / force_n;
        let h = |u: f64| {
            let (_, slope) = self.mu_and_slope(u);
            let e1 = self.fast_amplitude * (-u / self.fast_speed_m_per_s).exp();
            let e2 = self.slow_amplitude * (-u / self.slow_speed_m_per_s).exp();
            let curvature = e1 / (self.fast_speed_m_per_s * self.fast_speed_m_per_s)
                + e2 / (self.slow_speed_m_per_s * self.slow_speed_m_per_s);
            (-slope - target, -curvature)
        };
        if h(0.0).0 <= 0.0 {
            return None; // g decreasing on (0, |d|] and g(0) ≤ 0: no slip root.
        }
        let mut u = 0.0;
        for _ in 0..MAX_ITERATIONS {
            let (hv, hd) = h(u);
            let step = hv / hd;
            u -= step;
            if step.abs() <= TOLERANCE_M_PER_S {
                break;
            }
        }
        Some((u, self.mu(u)))
    }
}
