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
//! **The string side: a disc on a half-space.** The contact patch on the string is a disc of
//! radius a that stays put, so after a time a²/D (≈ 40 ms at 0.3 N) heat spreads sideways
//! and the 1-D kernel, which never reaches a steady state, overestimates the temperature more
//! and more. For a uniformly heated disc the flux that a given *mean* temperature θ drives has
//! the step response `G∞ + ∫ρ(ξ)e^(−ξt)dξ` with `G∞ = (3π/8)K/a` and
//! `ρ(ξ) = e·m(ξa²/D)/(π√ξ)` ([`disc_weight_factor_exact`]), so it is the same quadrature with
//! each node weight multiplied by m̄(ξ_j a²/D) (m averaged over the node's cell) plus a
//! memoryless conductance G∞ on θ ([`ConductionKernel::disc_weights`]). m is tabulated once,
//! so a change of force (a ∝ sqrt(F)) costs 11 look-ups on the audio thread. Against the exact
//! mean temperature of a disc under a step of flux (Hankel integral) the kernel is within 1 %
//! from 1 ms to 100 s at 0.3 N and 3 N, 48 and 192 kHz (`tests/thermal3d.rs`).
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
    disc: DiscFactor,
    /// ln(ξ_j/σ_min), so that the disc factor's table position at σ_j = ξ_j·a²/D takes one
    /// logarithm for all nodes, ln(a²/D), not one per node.
    log_xi_over_sigma_min: [f64; MODES],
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
        // The stationary coefficients (γ = 0), from which every swept side's are formed.
        let rate_h = xi.map(|x| x * h);
        let decay0 = rate_h.map(|r| (-r).exp());
        let gain0: [f64; MODES] = std::array::from_fn(|j| (1.0 - decay0[j]) / rate_h[j]);
        let modal_first: f64 = (0..MODES).map(|j| w[j] * gain0[j]).sum();
        Self {
            h,
            xi,
            w,
            decay0,
            gain0,
            c_inst: 2.0 / (PI * h).sqrt() - modal_first,
            disc: DiscFactor::smoothed(delta),
            log_xi_over_sigma_min: xi.map(|x| (x / DISC_SIGMA_MIN).ln()),
        }
    }

    /// Per-step decay `E_j = E_j(0)·e^(−γh)` and input gain `b_j = (1 − E_j)/((ξ_j + γ)·h)` at
    /// renewal rate `gamma` (1/s). One surface: [`ConductionKernel::coefficients_lanes`] with
    /// one lane.
    pub fn coefficients(&self, gamma: f64, decay: &mut [f64; MODES], gain: &mut [f64; MODES]) {
        let (mut d, mut g) = ([[0.0; 1]; MODES], [[0.0; 1]; MODES]);
        self.coefficients_lanes(&[gamma], &[self.renewal_decay(gamma)], &mut d, &mut g);
        *decay = d.map(|[x]| x);
        *gain = g.map(|[x]| x);
    }

    /// The decay `e^(−γh)` over one step of the renewal at rate `gamma` (1/s), which every
    /// node's decay shares.
    #[inline(always)]
    pub fn renewal_decay(&self, gamma: f64) -> f64 {
        (-gamma * self.h).exp()
    }

    /// [`ConductionKernel::coefficients`] for `N` surfaces at once, one renewal rate per lane:
    /// `decay[j][l]` and `gain[j][l]` are node j's coefficients at `gamma[l]`, whose
    /// [`ConductionKernel::renewal_decay`] is `renewal[l]` (the caller keeps those, so that a
    /// lane whose rate has not moved takes no exponential).
    ///
    /// The heat model asks for these on every sample while the bow slips. Always inlined, with
    /// no branch in the loop, so that the voice's AVX2 build runs the divisions as vectors
    /// (about 40 fewer instructions per sample, of 990, for a voice that only slips; the same
    /// bits). At γ = 0 the formula gives the stationary coefficients bit for bit (`e^(−0) = 1`),
    /// so lanes at rest need no case of their own.
    #[inline(always)]
    pub fn coefficients_lanes<const N: usize>(
        &self,
        gamma: &[f64; N],
        renewal: &[f64; N],
        decay: &mut [[f64; N]; MODES],
        gain: &mut [[f64; N]; MODES],
    ) {
        for j in 0..MODES {
            for l in 0..N {
                let rate_h = (self.xi[j] + gamma[l]) * self.h;
                let e = self.decay0[j] * renewal[l];
                decay[j][l] = e;
                gain[j][l] = (1.0 - e) / rate_h;
            }
        }
    }

    /// Node weights of a stationary disc of radius a on a half-space of diffusivity D, with
    /// `a2_over_d = a²/D` (s): `w_j·m̄(ξ_j·a²/D)` into `weights`, where m̄ is the cell average
    /// of [`disc_weight_factor_exact`]. Returns the instantaneous gain `Σ w_j m̄_j b_j + c_inst`
    /// (γ = 0). The flux per unit effusivity is then `Σ weights_j·s_j + gain·x[n] + g∞·θ[n]`
    /// with the steady term `g∞ = (3π/8)·sqrt(D)/a` ([`DISC_STEADY_FACTOR`]). No allocation.
    ///
    /// Never inlined: the heat model calls it only once the bow force has moved enough, and
    /// inlined into a loop that steps contacts one after the other, the compiler was seen to
    /// take its logarithm on every sample, ahead of the test that skips it (45 instructions a
    /// sample, in the `heat` bench's first form); out of line it costs a voice bowed with a
    /// moving force 8 instructions a sample of 1044.
    #[inline(never)]
    pub fn disc_weights(&self, a2_over_d: f64, weights: &mut [f64; MODES]) -> f64 {
        let mut gain = self.c_inst;
        // This runs on every sample while the bow force moves; one logarithm serves all nodes.
        let log_a2_over_d = a2_over_d.ln();
        for j in 0..MODES {
            let m = self.disc.at_with_log(
                self.xi[j] * a2_over_d,
                self.log_xi_over_sigma_min[j] + log_a2_over_d,
            );
            weights[j] = self.w[j] * m;
            gain += weights[j] * self.gain0[j];
        }
        gain
    }

    /// Node rates ξ_j (1/s).
    pub fn rates(&self) -> &[f64; MODES] {
        &self.xi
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

/// The history weights `weights_j·E_j` of [`ModeBank::history_of`]: each node's weight times
/// its decay over one step.
#[inline(always)]
pub fn history_weights(weights: &[f64; MODES], decay: &[f64; MODES]) -> [f64; MODES] {
    std::array::from_fn(|j| weights[j] * decay[j])
}

/// [`history_weights`] for `N` surfaces that share their node weights, each with its own
/// decays.
#[inline(always)]
pub fn history_weights_lanes<const N: usize>(
    weights: &[f64; MODES],
    decay: &[[f64; N]; MODES],
) -> [[f64; N]; MODES] {
    let mut h = [[0.0; N]; MODES];
    for j in 0..MODES {
        for l in 0..N {
            h[j][l] = weights[j] * decay[j][l];
        }
    }
    h
}

/// The node states of `N` surfaces (lanes) side by side, node by node: `s[j][l]` is node j of
/// surface l. The scalar methods are for one surface (`N = 1`), the `_lanes` ones for any
/// number; they are one computation, lane by lane in the same order, so each lane of a bank
/// computes the bits one surface alone would.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeBank<const N: usize = 1> {
    s: [[f64; N]; MODES],
}

impl<const N: usize> Default for ModeBank<N> {
    fn default() -> Self {
        Self {
            s: [[0.0; N]; MODES],
        }
    }
}

impl ModeBank<1> {
    /// History part of the flux (per unit effusivity) before this step's input:
    /// `Σ w_j·E_j·s_j[n−1]`.
    pub fn history(&self, k: &ConductionKernel, decay: &[f64; MODES]) -> f64 {
        self.history_weighted(&k.w, decay)
    }

    /// History part of the flux with explicit node weights (the disc kernel):
    /// `Σ weights_j·E_j·s_j[n−1]`.
    pub fn history_weighted(&self, weights: &[f64; MODES], decay: &[f64; MODES]) -> f64 {
        self.history_of(&history_weights(weights, decay))
    }

    /// History part of the flux for history weights `h_j = weights_j·E_j` formed beforehand
    /// ([`history_weights`]): `Σ h_j·s_j[n−1]`, the same bits as
    /// [`ModeBank::history_weighted`].
    pub fn history_of(&self, h: &[f64; MODES]) -> f64 {
        let [x] = self.history_of_lanes(&h.map(|x| [x]));
        x
    }

    /// Instantaneous gain G = Σ w_j·b_j + c_inst: flux per unit of this step's input x\[n\].
    pub fn gain(k: &ConductionKernel, gain: &[f64; MODES]) -> f64 {
        let [g] = Self::gain_lanes(k, &gain.map(|x| [x]));
        g
    }

    /// Commits this step's input `x` (K).
    pub fn commit(&mut self, decay: &[f64; MODES], gain: &[f64; MODES], x: f64) {
        self.commit_shared(decay, gain, [x]);
    }
}

impl<const N: usize> ModeBank<N> {
    /// [`ModeBank::history_of`] lane by lane: `Σ h_j·s_j[n−1]` for each lane's history weights.
    /// The heat model keeps the products while the weights and decays hold still (the decays
    /// move only while the bow slips, the disc weights only with the bow force), which saves
    /// eleven multiplications per side and sample.
    #[inline(always)]
    pub fn history_of_lanes(&self, h: &[[f64; N]; MODES]) -> [f64; N] {
        // Four partial sums: this sum is on the heat model's path from one sample to the next
        // (θ[n−1] → states → history → θ[n]), where one running sum would chain eleven
        // additions.
        let mut acc = [[0.0; N]; 4];
        for j in 0..MODES {
            for l in 0..N {
                acc[j % 4][l] += h[j][l] * self.s[j][l];
            }
        }
        let mut sum = [0.0; N];
        for l in 0..N {
            sum[l] = (acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]);
        }
        sum
    }

    /// [`ModeBank::gain`] lane by lane, for each lane's input gains.
    #[inline(always)]
    pub fn gain_lanes(k: &ConductionKernel, gain: &[[f64; N]; MODES]) -> [f64; N] {
        let mut acc = [k.c_inst; N];
        for j in 0..MODES {
            for l in 0..N {
                acc[l] += k.w[j] * gain[j][l];
            }
        }
        acc
    }

    /// Commits each lane's input `x[l]` (K) with each lane's coefficients.
    #[inline(always)]
    pub fn commit_lanes(
        &mut self,
        decay: &[[f64; N]; MODES],
        gain: &[[f64; N]; MODES],
        x: [f64; N],
    ) {
        for j in 0..MODES {
            for l in 0..N {
                self.s[j][l] = decay[j][l] * self.s[j][l] + gain[j][l] * x[l];
            }
        }
    }

    /// Commits each lane's input `x[l]` (K) with coefficients all lanes share (the stationary
    /// side's).
    #[inline(always)]
    pub fn commit_shared(&mut self, decay: &[f64; MODES], gain: &[f64; MODES], x: [f64; N]) {
        for j in 0..MODES {
            for l in 0..N {
                self.s[j][l] = decay[j] * self.s[j][l] + gain[j] * x[l];
            }
        }
    }

    /// Flushes tiny states to zero (call at least every 64 samples).
    pub fn flush_states(&mut self) {
        self.s = self.s.map(|node| node.map(crate::flush));
    }

    /// Clears the memory.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Whether every state is finite.
    pub fn is_finite(&self) -> bool {
        self.s.iter().flatten().all(|x| x.is_finite())
    }
}

/// Steady spreading conductance of a uniformly heated disc on a half-space, in units of K/a:
/// the mean temperature of a disc of radius a carrying flux q is `8qa/(3πK)` at steady state,
/// so the steady flux per unit mean temperature is `(3π/8)·K/a` (Carslaw & Jaeger §10.5) \[D\].
pub const DISC_STEADY_FACTOR: f64 = 3.0 * PI / 8.0;
/// Low-frequency limit of [`disc_weight_factor_exact`]: `(3π/8)²/2 = 9π²/128` \[D\].
pub const DISC_LOW_FACTOR: f64 = 9.0 * PI * PI / 128.0;
/// Entries of the tabulated [`disc_weight_factor_exact`], log-spaced in σ.
pub const DISC_TABLE_LEN: usize = 121;
/// Smallest tabulated dimensionless rate σ = ξa²/D; below it the factor is its limit.
pub const DISC_SIGMA_MIN: f64 = 1e-6;
/// Largest tabulated σ; above it the factor approaches 1 like σ^(−1/2).
pub const DISC_SIGMA_MAX: f64 = 1e6;

/// Bessel function of the first kind of order one, J1(x); rational approximation of
/// Numerical Recipes §6.5 (Hart), absolute error below 1e-8.
pub fn bessel_j1(x: f64) -> f64 {
    let ax = x.abs();
    if ax < 8.0 {
        let y = x * x;
        let n = x
            * (72_362_614_232.0
                + y * (-7_895_059_235.0
                    + y * (242_396_853.1
                        + y * (-2_972_611.439 + y * (15_704.482_60 + y * (-30.160_366_06))))));
        let d = 144_725_228_442.0
            + y * (2_300_535_178.0
                + y * (18_583_304.74 + y * (99_447.433_94 + y * (376.999_139_7 + y))));
        n / d
    } else {
        let z = 8.0 / ax;
        let y = z * z;
        let xx = ax - 3.0 * std::f64::consts::FRAC_PI_4;
        let p = 1.0
            + y * (0.183_105e-2
                + y * (-0.351_639_649_6e-4 + y * (0.245_752_017_4e-5 + y * (-0.240_337_019e-6))));
        let q = 0.046_874_999_95
            + y * (-0.200_269_087_3e-3
                + y * (0.844_919_909_6e-5 + y * (-0.882_289_87e-6 + y * 0.105_787_412e-6)));
        let ans = (std::f64::consts::FRAC_2_PI / ax).sqrt() * (xx.cos() * p - z * xx.sin() * q);
        if x < 0.0 {
            -ans
        } else {
            ans
        }
    }
}

/// Composite Simpson rule of `f` on `[a, b]` with `n` (made even) intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let n = (n + n % 2).max(2);
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(a + i as f64 * h);
    }
    s * h / 3.0
}

/// The ratio m(σ) of the spectral density of the disc kernel to that of the 1-D kernel at the
/// dimensionless rate σ = ξa²/D, computed from the exact transfer function (no table):
///
/// A uniform flux q(t) on a disc of radius a on a half-space (conductivity K, diffusivity D)
/// raises the disc's mean temperature by `θ̄(s) = Z(s)·q(s)` with
/// `Z(s) = (2√D/K)∫_0^∞ J1²(λa)/(λ·sqrt(s + λ²D)) dλ` (Hankel transform of the surface
/// temperature, averaged over the disc) \[D\]. The flux that a given mean temperature drives is
/// `Y(s)·θ̄` with `Y = 1/Z`; `Y(s)/s` is a Stieltjes function, so the flux after a unit step of θ̄
/// is `G∞ + ∫ρ(ξ)e^(−ξt)dξ` with `G∞ = (3π/8)K/a` and ρ ≥ 0, read off the branch cut:
/// with `z(−σ ± i0) = 2(P ∓ iQ)`,
/// `P = ∫_{√σ}^∞ J1²(x)/(x·sqrt(x²−σ)) dx`, `Q = ∫_0^{√σ} J1²(x)/(x·sqrt(σ−x²)) dx`,
/// `ρ = e·m(σ)/(π·sqrt(ξ))` with `m(σ) = Q / (2√σ·(P² + Q²))`.
/// For the 1-D half-space m = 1; for the disc m → 1 as σ → ∞ (short times: 1-D) and
/// m → 9π²/128 ≈ 0.694 as σ → 0 (long times: the slow approach to steady spreading).
pub fn disc_weight_factor_exact(sigma: f64) -> f64 {
    let rs = sigma.sqrt();
    let j1sq_over_x = |x: f64| {
        if x < 1e-12 {
            0.0
        } else {
            let j = bessel_j1(x);
            j * j / x
        }
    };
    // Q: x = √σ·sin φ removes the end singularity.
    let nq = 64 + (8.0 * rs) as usize;
    let q = simpson(|phi: f64| j1sq_over_x(rs * phi.sin()), 0.0, 0.5 * PI, nq);
    // P: x = √σ·cosh u on [√σ, √σ + 1] (there J1²/(x·sqrt(x²−σ))·dx = J1²(x)/x·du), then x
    // directly up to X = √σ + 401, then the averaged tail J1² ≈ 1/(πx):
    // ∫_X^∞ dx/(πx²·sqrt(x²−σ)) = 1/(πX²·(1 + sqrt(1 − σ/X²))).
    let x1 = rs + 1.0;
    let p_near = if rs > 0.0 {
        simpson(
            |u: f64| j1sq_over_x(rs * u.cosh()),
            0.0,
            (x1 / rs).acosh(),
            400,
        )
    } else {
        0.0
    };
    let x_top = x1 + 400.0;
    let p_far = simpson(
        |x: f64| {
            let j = bessel_j1(x);
            j * j / (x * (x * x - sigma).sqrt())
        },
        x1,
        x_top,
        20_000,
    );
    let tail = 1.0 / (PI * x_top * x_top * (1.0 + (1.0 - sigma / (x_top * x_top)).sqrt()));
    let p = p_near + p_far + tail;
    q / (2.0 * rs * (p * p + q * q))
}

/// [`disc_weight_factor_exact`] on [`DISC_TABLE_LEN`] log-spaced σ from [`DISC_SIGMA_MIN`] to
/// [`DISC_SIGMA_MAX`], computed once per process (about 10⁶ Bessel evaluations).
fn disc_table() -> &'static [f64; DISC_TABLE_LEN] {
    static TABLE: std::sync::OnceLock<[f64; DISC_TABLE_LEN]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0.0; DISC_TABLE_LEN];
        let step = (DISC_SIGMA_MAX / DISC_SIGMA_MIN).ln() / (DISC_TABLE_LEN - 1) as f64;
        for (i, m) in t.iter_mut().enumerate() {
            *m = disc_weight_factor_exact(DISC_SIGMA_MIN * (step * i as f64).exp());
        }
        t
    })
}

/// A bound on |d ln m / d ln σ| of the disc factor (checked by a test): the factor moves by less
/// than this share of a relative change of σ.
pub const MAX_DISC_LOG_SLOPE: f64 = 0.3;

/// The disc factor m(σ) from a table held by value (no allocation, no global access).
#[derive(Debug, Clone, PartialEq)]
pub struct DiscFactor {
    m: [f64; DISC_TABLE_LEN],
    inv_step: f64,
}

impl Default for DiscFactor {
    fn default() -> Self {
        Self {
            m: *disc_table(),
            inv_step: (DISC_TABLE_LEN - 1) as f64 / (DISC_SIGMA_MAX / DISC_SIGMA_MIN).ln(),
        }
    }
}

impl DiscFactor {
    /// m averaged over a quadrature cell of width `delta` in ln σ, with the 1-D density's
    /// weight σ^½ (what a node of a log-spaced quadrature with spacing `delta` stands for):
    /// m(σ) oscillates by a few per cent around σ ≈ 10–100 (the disc's sharp edge), on a
    /// scale finer than the node spacing.
    pub fn smoothed(delta: f64) -> Self {
        let raw = Self::default();
        let mut m = [0.0; DISC_TABLE_LEN];
        let step = 1.0 / raw.inv_step;
        const SUB: usize = 32;
        for (i, out) in m.iter_mut().enumerate() {
            let (mut num, mut den) = (0.0, 0.0);
            for k in 0..SUB {
                let d = delta * ((k as f64 + 0.5) / SUB as f64 - 0.5);
                let wgt = (0.5 * d).exp();
                num += wgt * raw.at(DISC_SIGMA_MIN * (step * i as f64 + d).exp());
                den += wgt;
            }
            *out = num / den;
        }
        Self {
            m,
            inv_step: raw.inv_step,
        }
    }

    /// m(σ): linear in ln σ inside the table (spacing 0.1 decade, error below 1e-4); the
    /// σ → 0 limit below it; `1 − (1 − m_max)·sqrt(σ_max/σ)` above it.
    #[inline]
    pub fn at(&self, sigma: f64) -> f64 {
        self.at_with_log(sigma, (sigma / DISC_SIGMA_MIN).ln())
    }

    /// As [`DiscFactor::at`], given also `log_ratio` = ln(σ/σ_min) (computed by the caller, who
    /// may share one logarithm among several σ).
    #[inline]
    pub fn at_with_log(&self, sigma: f64, log_ratio: f64) -> f64 {
        if !(sigma > DISC_SIGMA_MIN) {
            return self.m[0];
        }
        if sigma >= DISC_SIGMA_MAX {
            let last = self.m[DISC_TABLE_LEN - 1];
            return 1.0 - (1.0 - last) * (DISC_SIGMA_MAX / sigma).sqrt();
        }
        let x = log_ratio * self.inv_step;
        // The cell through i32, as `delay::DelayLine::tap` does (the same cell and fraction;
        // eleven of these on every other sample while the bow force moves).
        let i = (x as i32).clamp(0, DISC_TABLE_LEN as i32 - 2);
        let f = x - f64::from(i);
        let i = i as usize;
        self.m[i] + f * (self.m[i + 1] - self.m[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bessel_j1_matches_its_integral_representation() {
        // J1(x) = (1/π)∫_0^π cos(τ − x·sin τ) dτ; the trapezoid rule is spectrally accurate here.
        for &x in &[0.1, 1.0, 3.0, 5.0, 7.9, 8.1, 10.0, 30.0, 200.0] {
            let n = 2000;
            let mut s = 0.0;
            for i in 0..=n {
                let t = PI * i as f64 / n as f64;
                let w = if i == 0 || i == n { 0.5 } else { 1.0 };
                s += w * (t - x * t.sin()).cos();
            }
            let exact = s / n as f64;
            assert!((bessel_j1(x) - exact).abs() < 2e-8, "J1({x})");
        }
    }

    #[test]
    fn disc_factor_varies_slowly_in_log_sigma() {
        // The heat model refreshes the disc weights only when a²/D has moved by
        // `thermal::DISC_WEIGHT_TOLERANCE`; the weights are then off by at most that times the
        // largest |d ln m / d ln σ|, which this bounds (smoothed table, as the kernel uses it).
        let d = DiscFactor::smoothed(1.0);
        let step = (DISC_SIGMA_MAX / DISC_SIGMA_MIN).ln() / (DISC_TABLE_LEN - 1) as f64;
        let slope = (0..DISC_TABLE_LEN - 1)
            .map(|i| (d.m[i + 1] / d.m[i]).ln().abs() / step)
            .fold(0.0, f64::max);
        eprintln!("largest |d ln m / d ln σ|: {slope:.4}");
        assert!(slope < MAX_DISC_LOG_SLOPE, "{slope}");
    }

    #[test]
    fn disc_factor_has_the_right_limits() {
        let d = DiscFactor::default();
        for i in 0..DISC_TABLE_LEN {
            let s = DISC_SIGMA_MIN * 10f64.powf(12.0 * i as f64 / (DISC_TABLE_LEN - 1) as f64);
            eprintln!("σ {s:.3e}: m {:.5}", d.m[i]);
        }
        assert!(
            (d.at(1e-7) - DISC_LOW_FACTOR).abs() < 0.01,
            "{}",
            d.at(1e-7)
        );
        assert!((d.at(1e7) - 1.0).abs() < 0.01, "{}", d.at(1e7));
        for i in 0..DISC_TABLE_LEN {
            assert!(d.m[i] > 0.0 && d.m[i] < 1.2);
        }
    }
}
