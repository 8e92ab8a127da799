//! Reflection filters of one string segment (bow → termination → bow): constant-Q loss and
//! stiff-string dispersion (`physics.md` §3.3, "real-time alternative").
//!
//! - **Loss** ([`design_constant_q`]): [`LOSS_SECTIONS`] first-order sections: shelves fitted so
//!   that the loss per round trip is `ω·τ_g(ω)/(2Q)` nepers (τ_g the segment's round-trip group
//!   delay) from the loop fundamental to [`LOSS_FIT_MAX_HZ`], with the band limit's own loss
//!   divided out, and a low cut that gives DC the fundamental's loss ([`DC_LOSS_FRACTION`]).
//!   The delay lines' Lagrange interpolators' loss at the read positions of the design is
//!   divided out too (two design passes; it matters at 48 kHz only, 4 % per pass at 9 kHz).
//!   Measured on the plucked cello D (`tests/string.rs`, set Q 500, partials tracked one by
//!   one): Q 470–499 at 48 kHz, 489–518 at 96 kHz, 489–520 at 192 kHz over partials 1–60
//!   (146.8 Hz–9.17 kHz). The minimum-phase loss sharpens upper partials, as Kramers–Kronig
//!   requires of any causal frequency-dependent loss (an ideal constant-Q loss: about
//!   1731·ln(n)/(πQ) cents at partial n): +1.7 cents at partial 8 and +2.1 at partial 12 from
//!   the designed loss and band-limit filters. It is kept, not compensated: a real string's
//!   damping is causal and its partials carry the same shift, and the stiffness allpass models
//!   `EI` alone. The test expects stiffness plus this shift, computed from the filters. The old
//!   two-anchor one-pole ([`design_loss`]) is kept for the plugin's sympathetic strings only
//!   (its Q is ×0.65–×1.3 of the set value at harmonics 1–12, and falls to a quarter of it by
//!   harmonic 50).
//! - **Dispersion**: a cascade of [`DISPERSION_STAGES`] identical first-order allpasses with
//!   coefficient `a ≤ 0`, whose phase delay falls with frequency like the stiff string's,
//!   `τ(ω) = 2ℓ·k(ω)/ω` with `m·ω² = T·k² + EI·k⁴`. `a` is solved by bisection so that the
//!   drop in phase delay from f0 to [`DISPERSION_FIT_HZ`] matches the string's.
//!
//! All design functions are pure functions of physical values and the sample rate.
//!
//! ```
//! use rosin::reflection::{design_loss, OnePole};
//! let c = design_loss(0.0068, 500.0, 146.8, 96_000.0, |_| 1.0);
//! // Passive: no gain at any frequency.
//! assert!((0..100).all(|i| c.magnitude(i as f64 * 0.0314) <= 1.0));
//! ```

use std::f64::consts::PI;

/// Lower loss-fit anchor, in harmonics of the loop fundamental.
pub const LOSS_FIT_LOW: f64 = 1.66;
/// Upper loss-fit anchor, in harmonics of the loop fundamental.
pub const LOSS_FIT_HIGH: f64 = 12.0;
/// Highest normalised frequency (rad/sample) used for a loss anchor.
pub const LOSS_FIT_MAX_RAD: f64 = 0.25 * PI;
/// Allpass stages per transverse segment.
pub const DISPERSION_STAGES: usize = 4;
/// Frequency (Hz) at which the dispersion is matched (capped at fs/8).
pub const DISPERSION_FIT_HZ: f64 = 3000.0;
/// Most negative allpass coefficient allowed (DC delay (1−a)/(1+a) ≤ 19 samples per stage).
pub const DISPERSION_MIN_COEFF: f64 = -0.9;

/// Coefficients of a one-pole lowpass `y[n] = b0·x[n] + p·y[n−1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnePole {
    /// Input gain.
    pub b0: f64,
    /// Pole, in [0, 1).
    pub p: f64,
}

impl Default for OnePole {
    fn default() -> Self {
        Self { b0: 1.0, p: 0.0 }
    }
}

impl OnePole {
    /// |H(e^{iω})| at `w` rad/sample.
    pub fn magnitude(&self, w: f64) -> f64 {
        self.b0 / (1.0 - 2.0 * self.p * w.cos() + self.p * self.p).sqrt()
    }
    /// Phase delay (samples) at `w` rad/sample (w > 0).
    pub fn phase_delay(&self, w: f64) -> f64 {
        (self.p * w.sin()).atan2(1.0 - self.p * w.cos()) / w
    }
}

/// Constant-Q loss for a segment of round-trip time `round_trip_s`, loop fundamental `f0_hz`,
/// at sample rate `fs_hz`.
///
/// `other(w)` is the magnitude of the segment's other filters at `w` rad/sample (the band
/// limit); the loss is fitted to the constant-Q target divided by it where that stays passive.
pub fn design_loss(
    round_trip_s: f64,
    q: f64,
    f0_hz: f64,
    fs_hz: f64,
    other: impl Fn(f64) -> f64,
) -> OnePole {
    let target =
        |w: f64| ((-w * fs_hz * round_trip_s / (2.0 * q)).exp() / other(w)).min(1.0 - 1e-9);
    let w0 = 2.0 * PI * f0_hz / fs_hz;
    let wa = (LOSS_FIT_LOW * w0).min(0.5 * LOSS_FIT_MAX_RAD);
    let wb = (LOSS_FIT_HIGH * w0).min(LOSS_FIT_MAX_RAD).max(wa * 1.5);
    let (la, lb) = (target(wa), target(wb));
    // |H(wb)|²/|H(wa)|² = (1 − 2p·cos wa + p²)/(1 − 2p·cos wb + p²) = r  ⇒  quadratic in p whose
    // roots are p and 1/p.
    let r = (lb / la).powi(2);
    let (ca, cb) = (wa.cos(), wb.cos());
    let qa = r - 1.0;
    let qb = -2.0 * (r * cb - ca);
    let disc = qb * qb - 4.0 * qa * qa;
    let p = if qa.abs() < 1e-300 || disc < 0.0 {
        0.0
    } else {
        let s = disc.sqrt();
        let r1 = (-qb + s) / (2.0 * qa);
        let r2 = (-qb - s) / (2.0 * qa);
        let p = if r1.abs() < 1.0 { r1 } else { r2 };
        p.clamp(0.0, 0.999)
    };
    let mut b0 = la * (1.0 - 2.0 * p * ca + p * p).sqrt();
    // Passivity: DC gain b0/(1−p) strictly below one.
    b0 = b0.min((1.0 - p) * (1.0 - 1e-9));
    OnePole { b0, p }
}

/// Round-trip phase delay (s) of a stiff string segment of length `length_m` at `w_rad_s`,
/// tension `tension_n`, mass `mass_kg_per_m`, bending stiffness `ei_n_m2` \[D\].
pub fn stiff_phase_delay_s(
    w_rad_s: f64,
    length_m: f64,
    tension_n: f64,
    mass_kg_per_m: f64,
    ei_n_m2: f64,
) -> f64 {
    let k = stiff_wavenumber(w_rad_s, tension_n, mass_kg_per_m, ei_n_m2);
    2.0 * length_m * k / w_rad_s
}

/// Wavenumber k (rad/m) of a stiff string at `w_rad_s`, from `m·ω² = T·k² + EI·k⁴` \[D\]:
/// k² = (−T + sqrt(T² + 4·EI·m·ω²))/(2·EI), rationalised so that it is exact for EI → 0:
/// k² = 2·m·ω²/(T + sqrt(T² + 4·EI·m·ω²)).
fn stiff_wavenumber(w_rad_s: f64, tension_n: f64, mass_kg_per_m: f64, ei_n_m2: f64) -> f64 {
    let w2 = w_rad_s * w_rad_s;
    let s = (tension_n * tension_n + 4.0 * ei_n_m2.max(0.0) * mass_kg_per_m * w2).sqrt();
    (2.0 * mass_kg_per_m * w2 / (tension_n + s)).sqrt()
}

/// Round-trip group delay (s) of a stiff string segment (as [`stiff_phase_delay_s`]):
/// `2ℓ·dk/dω` with `dk/dω = m·ω/(T·k + 2·EI·k³)` \[D\]. The constant-Q loss per round trip is
/// `ω·τ_g(ω)/(2Q)` (physics.md §3.3): a stiff string's upper partials travel faster and meet
/// the ends more often.
pub fn stiff_group_delay_s(
    w_rad_s: f64,
    length_m: f64,
    tension_n: f64,
    mass_kg_per_m: f64,
    ei_n_m2: f64,
) -> f64 {
    let ei = ei_n_m2.max(0.0);
    let k = stiff_wavenumber(w_rad_s, tension_n, mass_kg_per_m, ei_n_m2);
    2.0 * length_m * mass_kg_per_m * w_rad_s / (tension_n * k + 2.0 * ei * k * k * k)
}

/// Phase delay (samples) of one first-order allpass `(a + z⁻¹)/(1 + a·z⁻¹)` at `w` rad/sample.
pub fn allpass_phase_delay(a: f64, w: f64) -> f64 {
    1.0 - 2.0 * (a * w.sin()).atan2(1.0 + a * w.cos()) / w
}

/// The sum of the arguments of `factors` (complex numbers as (re, im), each argument taken in
/// (−π, π] as `atan2` gives it), by one arctangent of their product instead of one per factor: a
/// retune of the string takes the phase delays of every segment's filter sections at f0, and
/// their arctangents were most of its cost. The product's argument is the sum while each partial
/// product stays in the right half-plane: one there, times a factor whose argument is below π
/// in size, lands there again only if the summed argument is within ±π/2. Where one does not
/// (the loss shelves and the band limit stay well inside at the fundamental), the arctangents
/// are summed one by one. For factors of moderate size, as filter sections' responses are.
pub fn summed_args<const N: usize>(factors: [(f64, f64); N]) -> f64 {
    let (mut re, mut im) = (1.0, 0.0);
    for (fr, fi) in factors {
        (re, im) = (re * fr - im * fi, re * fi + im * fr);
        if !(re > 0.0) {
            return factors.iter().map(|&(fr, fi)| fi.atan2(fr)).sum();
        }
    }
    im.atan2(re)
}

/// Allpass coefficient whose [`DISPERSION_STAGES`]-stage cascade drops in phase delay from `w0`
/// to `wd` (rad/sample) by `drop_samples` (≥ 0): the midpoint of the cell of
/// [`DISPERSION_BISECTIONS`] halvings of [[`DISPERSION_MIN_COEFF`], 0] that holds the exact
/// coefficient, or the least coefficient when even that drops less. Returns 0 for no
/// dispersion. No allocation.
///
/// The halvings need not each take the drop (two arctangents): the exact coefficient is found
/// first by Newton's method (`dispersion_root`), and each halving compares its midpoint with
/// that, taking the drop only at a midpoint within [`DISPERSION_ROOT_MARGIN`] of it. The drop
/// falls monotonically with the coefficient, so every comparison comes out as the drop's would,
/// and the coefficient is the one that halving on the drop alone gives, bit for bit, from 5 to
/// 11 drops instead of 15 (one of them at a = 0, whose arctangents are of 0). A retune of the
/// string runs this for both transverse segments whenever f0 or β has moved (see
/// `crate::waveguide`), many times a second under vibrato or a glide.
pub fn design_dispersion(drop_samples: f64, w0: f64, wd: f64) -> f64 {
    if !(drop_samples > 1e-6) || wd <= w0 {
        return 0.0;
    }
    let stages = DISPERSION_STAGES as f64;
    let drop = |a: f64| stages * (allpass_phase_delay(a, w0) - allpass_phase_delay(a, wd));
    if drop(DISPERSION_MIN_COEFF) <= drop_samples {
        return DISPERSION_MIN_COEFF;
    }
    let root = dispersion_root(drop_samples, w0, wd);
    let (mut lo, mut hi) = (DISPERSION_MIN_COEFF, 0.0);
    for _ in 0..DISPERSION_BISECTIONS {
        let mid = 0.5 * (lo + hi);
        let beyond = if (mid - root).abs() > DISPERSION_ROOT_MARGIN {
            mid < root
        } else {
            drop(mid) > drop_samples
        };
        if beyond {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Halvings of [`design_dispersion`]'s coefficient range: |Δa| < 6e-5 from the exact
/// coefficient, which moves the matched drop by about 0.1 %; the tuning is unaffected (it uses
/// the phase delay of the coefficient actually chosen).
pub const DISPERSION_BISECTIONS: usize = 14;
/// How near `dispersion_root`'s coefficient a midpoint of [`design_dispersion`] is compared by
/// its drop instead: ten times the root's tolerance, [`DISPERSION_ROOT_TOLERANCE`] (its last
/// Newton step; the test samples come within 1e-13 of a 60-step bisection).
pub const DISPERSION_ROOT_MARGIN: f64 = 10.0 * DISPERSION_ROOT_TOLERANCE;
/// The last Newton step of `dispersion_root`.
pub const DISPERSION_ROOT_TOLERANCE: f64 = 1e-10;
/// Most steps `dispersion_root` takes; the Newton steps converge long before (at most nine
/// in its test's sampling), and 60 bisections alone would narrow the bracket below 1e-16.
const DISPERSION_MAX_STEPS: usize = 60;

/// The exact coefficient of [`design_dispersion`] (to [`DISPERSION_ROOT_TOLERANCE`]), for a drop
/// that the least coefficient exceeds. It is sought through u = (1 − a)/(1 + a), a stage's delay
/// at DC (from 1 at a = 0 to 19 at −0.9), in which the drop grows smoothly and nearly in
/// proportion, by Newton's method (the derivative has a closed form) kept inside a bracket: a
/// step that would leave it bisects instead. Three to nine steps (sampled over 30 Hz–2 kHz,
/// 44.1–192 kHz and drops from 1e-4 to 0.999 of the largest).
fn dispersion_root(drop_samples: f64, w0: f64, wd: f64) -> f64 {
    let stages = DISPERSION_STAGES as f64;
    let ((s0, c0), (sd, cd)) = (w0.sin_cos(), wd.sin_cos());
    let coeff = |u: f64| (1.0 - u) / (1.0 + u);
    // The drop at u minus the target, and its derivative in u. One stage's phase delay is
    // 1 − 2·atan2(a·sin w, 1 + a·cos w)/w; d/da atan2(a·s, 1 + a·c) = s/(1 + 2ac + a²), and
    // da/du = −2/(1 + u)².
    let excess = |u: f64| -> (f64, f64) {
        let a = coeff(u);
        let delay = |s: f64, c: f64, w: f64| 1.0 - 2.0 * (a * s).atan2(1.0 + a * c) / w;
        let slope = |s: f64, c: f64, w: f64| -2.0 * s / ((1.0 + a * (2.0 * c + a)) * w);
        (
            stages * (delay(s0, c0, w0) - delay(sd, cd, wd)) - drop_samples,
            stages * (slope(s0, c0, w0) - slope(sd, cd, wd)) * -2.0 / ((1.0 + u) * (1.0 + u)),
        )
    };
    // The excess is −drop_samples at u = 1 (a = 0), grows with u, and is positive at the last u.
    let (mut lo, mut hi) = (
        1.0,
        (1.0 - DISPERSION_MIN_COEFF) / (1.0 + DISPERSION_MIN_COEFF),
    );
    let (mut u, mut a) = (1.0, 0.0);
    let (mut f, mut df) = excess(u);
    for _ in 0..DISPERSION_MAX_STEPS {
        if f > 0.0 {
            hi = u;
        } else {
            lo = u;
        }
        let newton = u - f / df;
        u = if (lo..=hi).contains(&newton) {
            newton
        } else {
            0.5 * (lo + hi)
        };
        let next = coeff(u);
        let step = next - a;
        a = next;
        if step.abs() <= DISPERSION_ROOT_TOLERANCE {
            break;
        }
        (f, df) = excess(u);
    }
    a
}

/// Default cutoff (Hz) of the high-frequency loss at each end of the string
/// ([`crate::config::StringConfig::band_limit_hz`]): an eighth-order Butterworth lowpass on every
/// reflection, −3 dB at the cutoff, −0.06 dB at harmonic 60 of the cello D (9.2 kHz), −48 dB
/// per octave above \[E\]. (A fourth-order one at 14 kHz, tried first, let the friction-curve
/// model's motion depend more on the internal rate; at 11 kHz it took more loss below 9.2 kHz than
/// a passive fit could give back.) It keeps the string's response the same at every internal rate (what
/// lies above it is gone after a few reflections), and its loss below the fitted band is
/// divided out of the constant-Q fit ([`design_constant_q`]), so the decay Q of harmonics 1–60
/// is unchanged by it.
pub const BAND_LIMIT_HZ: f64 = 12_000.0;

/// Biquads of the band limit: an eighth-order Butterworth lowpass.
pub const BAND_SECTIONS: usize = 4;
/// Q factors of the biquads of an eighth-order Butterworth lowpass, 1/(2·cos((2k+1)π/16)).
const BUTTERWORTH8_Q: [f64; BAND_SECTIONS] = [
    0.5097955791041592,
    0.6013448869350453,
    0.8999762231364156,
    2.5629154477415055,
];

/// One biquad `(b0 + b1·z⁻¹ + b2·z⁻²)/(1 + a1·z⁻¹ + a2·z⁻²)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    /// Feed-forward coefficients.
    pub b: [f64; 3],
    /// Feedback coefficients a1, a2.
    pub a: [f64; 2],
}

impl Biquad {
    /// Response at `w` rad/sample, as (re, im).
    fn response(&self, w: f64) -> (f64, f64) {
        self.response_at(&Harmonics::of(w))
    }
    /// Response at the frequency of `h`, as (re, im).
    fn response_at(&self, h: &Harmonics) -> (f64, f64) {
        let (c1, s1, c2, s2) = (h.cos[1], h.sin[1], h.cos[2], h.sin[2]);
        let (nr, ni) = (
            self.b[0] + self.b[1] * c1 + self.b[2] * c2,
            -self.b[1] * s1 - self.b[2] * s2,
        );
        let (dr, di) = (
            1.0 + self.a[0] * c1 + self.a[1] * c2,
            -self.a[0] * s1 - self.a[1] * s2,
        );
        let d2 = dr * dr + di * di;
        ((nr * dr + ni * di) / d2, (ni * dr - nr * di) / d2)
    }
    /// Group delay (samples) at the frequency of `h`: Re(Σk·c_k·e^{−ikω} / Σc_k·e^{−ikω}) of
    /// the numerator less that of the denominator.
    fn group_delay_at(&self, h: &Harmonics) -> f64 {
        let tau = |c: [f64; 3]| {
            let (mut re, mut im, mut kre, mut kim) = (0.0, 0.0, 0.0, 0.0);
            for (k, &ck) in c.iter().enumerate() {
                re += ck * h.cos[k];
                im -= ck * h.sin[k];
                kre += k as f64 * ck * h.cos[k];
                kim -= k as f64 * ck * h.sin[k];
            }
            (kre * re + kim * im) / (re * re + im * im)
        };
        tau(self.b) - tau([1.0, self.a[0], self.a[1]])
    }
}

/// cos(kω) and sin(kω) for k = 0..3 at one frequency ω (rad/sample): what the design needs to
/// evaluate its filters there without a trigonometric call per filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonics {
    /// The frequency (rad/sample).
    pub w: f64,
    /// cos(kω).
    pub cos: [f64; 4],
    /// sin(kω).
    pub sin: [f64; 4],
}

impl Harmonics {
    /// At `w` rad/sample: one sin/cos, the rest by the angle-addition recurrence.
    pub fn of(w: f64) -> Self {
        let (s1, c1) = w.sin_cos();
        let mut cos = [1.0, c1, 0.0, 0.0];
        let mut sin = [0.0, s1, 0.0, 0.0];
        for k in 2..4 {
            cos[k] = cos[k - 1] * c1 - sin[k - 1] * s1;
            sin[k] = sin[k - 1] * c1 + cos[k - 1] * s1;
        }
        Self { w, cos, sin }
    }
}

/// Group delay (samples) of one first-order allpass `(a + z⁻¹)/(1 + a·z⁻¹)` at cos ω = `c`:
/// (1 − a²)/(1 + 2a·cos ω + a²).
#[inline]
pub fn allpass_group_delay(a: f64, c: f64) -> f64 {
    (1.0 - a * a) / (1.0 + 2.0 * a * c + a * a)
}

/// The band limit of every reflection: an eighth-order Butterworth lowpass ([`BAND_SECTIONS`]
/// biquads) by the bilinear transform with the cutoff prewarped, so its magnitude
/// `1/sqrt(1 + (f/fc)¹⁶)` is nearly the same at every sample rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandLimit {
    /// The biquads, in cascade.
    pub sections: [Biquad; BAND_SECTIONS],
}

impl BandLimit {
    /// The band limit for cutoff `fc_hz` at `fs_hz` (cutoffs at or above 0.45·fs are capped).
    pub fn new(fc_hz: f64, fs_hz: f64) -> Self {
        let k = (PI * fc_hz.min(0.45 * fs_hz) / fs_hz).tan();
        let section = |q: f64| {
            let norm = 1.0 / (1.0 + k / q + k * k);
            let b0 = k * k * norm;
            Biquad {
                b: [b0, 2.0 * b0, b0],
                a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
            }
        };
        Self {
            sections: BUTTERWORTH8_Q.map(section),
        }
    }
    /// |H(e^{iω})| at `w` rad/sample.
    pub fn magnitude(&self, w: f64) -> f64 {
        self.sections
            .iter()
            .map(|s| {
                let (re, im) = s.response(w);
                (re * re + im * im).sqrt()
            })
            .product()
    }
    /// Phase delay (samples) at `w` rad/sample (w > 0): minus the sections' summed phases
    /// ([`summed_args`]) over `w`.
    pub fn phase_delay(&self, w: f64) -> f64 {
        let h = Harmonics::of(w);
        -summed_args(self.sections.map(|s| s.response_at(&h))) / w
    }
    /// Loss (nepers, −ln|H|) at the frequency of `h`.
    pub fn nepers_at(&self, h: &Harmonics) -> f64 {
        let power: f64 = self
            .sections
            .iter()
            .map(|s| {
                let (re, im) = s.response_at(h);
                re * re + im * im
            })
            .product();
        -0.5 * power.ln()
    }
    /// Group delay (samples) at the frequency of `h`.
    pub fn group_delay_at(&self, h: &Harmonics) -> f64 {
        self.sections.iter().map(|s| s.group_delay_at(h)).sum()
    }
}

/// State of a [`BandLimit`] filtering `L` independent signals at once (lanes), all with the same
/// coefficients: the four segments of a string run as four lanes of one filter, which the
/// compiler turns into vector arithmetic. `L = 1` is the single filter ([`BandLimitState::tick`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandLimitState<const L: usize = 1> {
    x: [[[f64; L]; 2]; BAND_SECTIONS],
    y: [[[f64; L]; 2]; BAND_SECTIONS],
}

impl<const L: usize> Default for BandLimitState<L> {
    fn default() -> Self {
        Self {
            x: [[[0.0; L]; 2]; BAND_SECTIONS],
            y: [[[0.0; L]; 2]; BAND_SECTIONS],
        }
    }
}

impl<const L: usize> BandLimitState<L> {
    /// Filters one sample in every lane.
    #[inline(always)]
    pub fn tick_lanes(&mut self, c: &BandLimit, mut x: [f64; L]) -> [f64; L] {
        for s in 0..BAND_SECTIONS {
            let q = &c.sections[s];
            let (xs, ys) = (&mut self.x[s], &mut self.y[s]);
            for l in 0..L {
                // The past terms first, the new input last: the input's path through the
                // cascade is then one multiply-add per section, not five operations.
                let past = (q.b[1] * xs[0][l] + q.b[2] * xs[1][l])
                    - (q.a[0] * ys[0][l] + q.a[1] * ys[1][l]);
                let y = q.b[0] * x[l] + past;
                xs[1][l] = xs[0][l];
                xs[0][l] = x[l];
                ys[1][l] = ys[0][l];
                ys[0][l] = y;
                x[l] = y;
            }
        }
        x
    }

    /// Flushes tiny states to zero (call at least every 64 samples).
    pub fn flush_states(&mut self) {
        self.x = self.x.map(|v| v.map(|l| l.map(crate::flush)));
        self.y = self.y.map(|v| v.map(|l| l.map(crate::flush)));
    }

    /// Adds the state of a single filter to lane `lane`: the filter is linear, so the sum is the
    /// state after the sum of both inputs (a pluck's waves joining the motion, [`crate::pluck`]).
    pub fn add_to_lane(&mut self, lane: usize, other: &BandLimitState) {
        for s in 0..BAND_SECTIONS {
            for i in 0..2 {
                self.x[s][i][lane] += other.x[s][i][0];
                self.y[s][i][lane] += other.y[s][i][0];
            }
        }
    }
}

impl BandLimitState {
    /// Filters one sample.
    #[inline(always)]
    pub fn tick(&mut self, c: &BandLimit, x: f64) -> f64 {
        self.tick_lanes(c, [x])[0]
    }
}

/// A segment's loss at DC, as a share of its loss at the loop fundamental. Shelves alone pass
/// DC, and the loop's mean wave, which no real string carries (it would be a net displacement of
/// one end against the other), would then never die once an event left one (a junction moving
/// under a static deflection, a pluck's discretised shape). A low cut ([`Shelf::low_cut`], its
/// corner the lowest shelf's, half the fundamental) gives DC this loss, so that mean decays as
/// fast as the fundamental, and gives up all but a fifth of it at the fundamental, where the
/// fitted shelves take over. A DC blocker instead would be wrong: each segment's own DC waves
/// hold the static deflection that balances the bow's mean friction force.
pub const DC_LOSS_FRACTION: f64 = 1.0;
/// First-order sections of the constant-Q loss ([`design_constant_q`]): the fitted shelves and,
/// last, the low cut.
pub const LOSS_SECTIONS: usize = 6;
/// Of these, the shelves whose zeros are fitted.
const FITTED_SECTIONS: usize = LOSS_SECTIONS - 1;
/// Frequencies (log-spaced) at which the constant-Q loss is fitted.
pub const LOSS_FIT_POINTS: usize = 32;
/// Top of the constant-Q fit (Hz): above partial 60 of the cello D (9.17 kHz in the model);
/// capped at 0.4·fs.
pub const LOSS_FIT_MAX_HZ: f64 = 10_000.0;
/// Gauss–Newton refinements of the constant-Q fit after its first step.
pub const LOSS_FIT_ITERATIONS: usize = 2;

/// One first-order section `g·(1 − z·z⁻¹)/(1 − p·z⁻¹)`. As a shelf ([`Shelf::new`]: `z ≤ p`,
/// `g = (1 − p)/(1 − z)`) it has unit gain at DC, falling monotonically to `g·(1 + z)/(1 + p)` at
/// Nyquist; as a low cut ([`Shelf::low_cut`]: `z > p`) it rises monotonically to unit gain at
/// Nyquist. Either way it is passive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shelf {
    /// Gain.
    pub g: f64,
    /// Zero.
    pub z: f64,
    /// Pole.
    pub p: f64,
}

impl Shelf {
    /// A shelf with pole `p` and zero `z ≤ p`, normalised to unit gain at DC.
    pub fn new(p: f64, z: f64) -> Self {
        Self {
            g: (1.0 - p) / (1.0 - z),
            z,
            p,
        }
    }

    /// A low cut with pole `p`: unit gain at Nyquist, rising monotonically from a loss of
    /// `dc_nepers` at DC (its zero above its pole), so it is passive. From
    /// `g·(1 + z)/(1 + p) = 1` and `g·(1 − z)/(1 − p) = e^(−dc)`:
    /// `z = (1 − E)/(1 + E)` with `E = e^(−dc)·(1 − p)/(1 + p)`.
    pub fn low_cut(p: f64, dc_nepers: f64) -> Self {
        let e = (-dc_nepers).exp() * (1.0 - p) / (1.0 + p);
        let z = (1.0 - e) / (1.0 + e);
        Self {
            g: (1.0 + p) / (1.0 + z),
            z,
            p,
        }
    }
}

/// A constant-Q loss: [`LOSS_SECTIONS`] first-order sections in cascade ([`design_constant_q`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantQLoss {
    /// The sections.
    pub sections: [Shelf; LOSS_SECTIONS],
}

impl Default for ConstantQLoss {
    fn default() -> Self {
        Self {
            sections: [Shelf {
                g: 1.0,
                z: 0.0,
                p: 0.0,
            }; LOSS_SECTIONS],
        }
    }
}

/// Loss (nepers, −ln|H|) of a DC-normalised shelf with pole `p` and zero `z` at cos ω = `c`.
#[inline]
fn shelf_nepers(p: f64, z: f64, c: f64) -> f64 {
    0.5 * ((1.0 - 2.0 * p * c + p * p).ln() - (1.0 - 2.0 * z * c + z * z).ln())
        + ((1.0 - z) / (1.0 - p)).ln()
}

impl ConstantQLoss {
    /// Loss (nepers, −ln|H|) at cos ω = `c`.
    pub fn nepers_at(&self, c: f64) -> f64 {
        // |H|² of each section, multiplied: one logarithm.
        let power: f64 = self
            .sections
            .iter()
            .map(|s| {
                s.g * s.g * (1.0 - 2.0 * s.z * c + s.z * s.z) / (1.0 - 2.0 * s.p * c + s.p * s.p)
            })
            .product();
        -0.5 * power.ln()
    }
    /// |H(e^{iω})| at `w` rad/sample.
    pub fn magnitude(&self, w: f64) -> f64 {
        (-self.nepers_at(w.cos())).exp()
    }
    /// Phase delay (samples) at `w` rad/sample (w > 0). A section's phase delay is
    /// (arg(1 − p·e^{−iω}) − arg(1 − z·e^{−iω}))/ω, −arg of its response over ω; the sections'
    /// arguments are summed by [`summed_args`], each section as the one factor
    /// (1 − p·e^{−iω})·conj(1 − z·e^{−iω}).
    pub fn phase_delay(&self, w: f64) -> f64 {
        let (c, s) = (w.cos(), w.sin());
        let factors = self.sections.map(|q| {
            let (pr, pi) = (1.0 - q.p * c, q.p * s);
            let (zr, zi) = (1.0 - q.z * c, q.z * s);
            (pr * zr + pi * zi, pi * zr - pr * zi)
        });
        summed_args(factors) / w
    }
}

/// The frequencies of one constant-Q fit: [`LOSS_FIT_POINTS`] log-spaced from the loop
/// fundamental `f_lo_hz` to [`LOSS_FIT_MAX_HZ`] (capped at 0.4·fs), with their [`Harmonics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitGrid {
    /// The points.
    pub points: [Harmonics; LOSS_FIT_POINTS],
}

impl FitGrid {
    /// The grid for a loop fundamental `f_lo_hz` at `fs_hz`.
    pub fn new(f_lo_hz: f64, fs_hz: f64) -> Self {
        let w_lo = (2.0 * PI * f_lo_hz / fs_hz).min(0.8 * PI);
        let w_hi =
            (2.0 * PI * LOSS_FIT_MAX_HZ.min(0.4 * fs_hz) / fs_hz).max((2.0 * w_lo).min(0.9 * PI));
        let step = (w_hi / w_lo).powf(1.0 / (LOSS_FIT_POINTS - 1) as f64);
        let mut w = w_lo;
        let points = core::array::from_fn(|_| {
            let h = Harmonics::of(w);
            w *= step;
            h
        });
        Self { points }
    }
    /// The lowest and highest points (rad/sample).
    fn span(&self) -> (f64, f64) {
        (self.points[0].w, self.points[LOSS_FIT_POINTS - 1].w)
    }
}

/// A constant-Q loss fitted to `goal[m]` (nepers, −ln|H|) at the points of `grid`, minimising
/// the error relative to `reference[m]` (the loss the segment should have before what other
/// filters take is divided out).
///
/// The log-magnitude of a constant-Q loss is linear in frequency, `ω·τ/(2Q)`; a rational filter
/// matches it only over a band. [`LOSS_SECTIONS`] shelves with poles at corners spread
/// geometrically over the band each add a smooth step of loss; their zeros are fitted by
/// Gauss–Newton: the first step, from the lossless start (where the loss is linear in the
/// zeros), then [`LOSS_FIT_ITERATIONS`] refinements, each kept only if it lowers the error.
/// Each shelf keeps `z ≤ p`, so the cascade is passive; a low cut last gives DC
/// [`DC_LOSS_FRACTION`] of the loss at the lowest point, its own loss divided out of the goal.
/// No allocation and no trigonometric call: about 160 logarithms per refinement. Compiled for
/// the x86-64 baseline and for AVX2 with FMA, chosen at run time like the voice's loop (its
/// divisions over the points run four to a vector; the same bits either way).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub fn design_constant_q(
    goal: &[f64; LOSS_FIT_POINTS],
    reference: &[f64; LOSS_FIT_POINTS],
    grid: &FitGrid,
) -> ConstantQLoss {
    const K: usize = FITTED_SECTIONS;
    const M: usize = LOSS_FIT_POINTS;
    let (w_lo, w_hi) = grid.span();
    let cosw: [f64; M] = core::array::from_fn(|m| grid.points[m].cos[1]);
    // Corners from half the lowest fitted frequency to 2.5 times the highest (capped below
    // Nyquist; at twice it the top partials at 48 kHz kept too little loss).
    let (c_lo, c_hi) = (0.5 * w_lo, (2.5 * w_hi).min(0.95 * PI));
    // The low cut, at the lowest corner, gives DC a share of the loss at the lowest point (the
    // loop fundamental); the shelves fit what is left.
    let low_cut = Shelf::low_cut((-c_lo).exp(), DC_LOSS_FRACTION * goal[0].max(0.0));
    let cut_dc = -(low_cut.g * (1.0 - low_cut.z) / (1.0 - low_cut.p)).ln();
    let goal: [f64; M] = core::array::from_fn(|m| {
        let cut = cut_dc + shelf_nepers(low_cut.p, low_cut.z, cosw[m]);
        (goal[m] - cut).max(0.0)
    });
    let weight: [f64; M] = reference.map(|r| 1.0 / r.max(1e-12));
    let p: [f64; K] = core::array::from_fn(|k| {
        let wc = c_lo * (c_hi / c_lo).powf(k as f64 / (K - 1) as f64);
        (-wc).exp()
    });
    // Residuals (weighted) at `z` and their sum of squares.
    let residuals = |z: &[f64; K]| -> ([f64; M], f64) {
        // The sections' losses add: one logarithm of their product per point. The product is
        // taken section by section over all the points at once (each point's factors in the
        // same order), so that the divisions run as vectors.
        let dc: f64 = (0..K)
            .map(|k| (1.0 - z[k]) / (1.0 - p[k]))
            .product::<f64>()
            .ln();
        let mut ratio = [1.0; M];
        for k in 0..K {
            for (x, &c) in ratio.iter_mut().zip(&cosw) {
                *x *= (1.0 - 2.0 * p[k] * c + p[k] * p[k]) / (1.0 - 2.0 * z[k] * c + z[k] * z[k]);
            }
        }
        let mut r = [0.0; M];
        let mut sum = 0.0;
        for m in 0..M {
            let l = 0.5 * ratio[m].ln() + dc;
            r[m] = (goal[m] - l) * weight[m];
            sum += r[m] * r[m];
        }
        (r, sum)
    };
    let step = |z: &[f64; K], r: &[f64; M]| -> Option<[f64; K]> {
        // The Jacobian, d(shelf_nepers)/dz = −(z − c)/(1 − 2zc + z²) − 1/(1 − z), section by
        // section over all the points (vector divisions), then the normal equations (symmetric)
        // summed point by point.
        let mut jacobian = [[0.0; M]; K];
        for (row, &zk) in jacobian.iter_mut().zip(z) {
            let dc = 1.0 / (1.0 - zk);
            for ((x, &c), &w) in row.iter_mut().zip(&cosw).zip(&weight) {
                *x = (-(zk - c) / (1.0 - 2.0 * zk * c + zk * zk) - dc) * w;
            }
        }
        let mut a = [[0.0; K]; K];
        let mut b = [0.0; K];
        for m in 0..M {
            let j: [f64; K] = core::array::from_fn(|k| jacobian[k][m]);
            for i in 0..K {
                b[i] += j[i] * r[m];
                for k in i..K {
                    a[i][k] += j[i] * j[k];
                }
            }
        }
        // The lower triangle is the upper one (each product the same bits either way round).
        for i in 1..K {
            for k in 0..i {
                a[i][k] = a[k][i];
            }
        }
        let dz = solve(a, b)?;
        Some(core::array::from_fn(|k| (z[k] + dz[k]).clamp(-0.95, p[k])))
    };
    // From the lossless start the residuals are the weighted goal itself.
    let lossless: [f64; M] = core::array::from_fn(|m| goal[m] * weight[m]);
    let mut z = step(&p, &lossless).unwrap_or(p);
    let (mut r, mut cost) = residuals(&z);
    for _ in 0..LOSS_FIT_ITERATIONS {
        let Some(trial) = step(&z, &r) else { break };
        let (r_trial, c_trial) = residuals(&trial);
        if !(c_trial < cost) {
            break;
        }
        (z, r, cost) = (trial, r_trial, c_trial);
    }
    let mut sections: [Shelf; LOSS_SECTIONS] = core::array::from_fn(|k| {
        if k < K {
            Shelf::new(p[k], z[k])
        } else {
            low_cut
        }
    });
    // Strictly passive even where the fit left no loss at all.
    sections[0].g *= 1.0 - 1e-9;
    ConstantQLoss { sections }
}

/// Solves `a·x = b` (Gaussian elimination, partial pivoting); `None` if singular.
fn solve<const K: usize>(mut a: [[f64; K]; K], mut b: [f64; K]) -> Option<[f64; K]> {
    let scale = (0..K).map(|i| a[i][i].abs()).fold(0.0, f64::max);
    if !(scale > 0.0) {
        return None;
    }
    for (i, row) in a.iter_mut().enumerate() {
        row[i] += 1e-12 * scale;
    }
    for i in 0..K {
        let piv = (i..K).max_by(|&r, &s| a[r][i].abs().total_cmp(&a[s][i].abs()))?;
        a.swap(i, piv);
        b.swap(i, piv);
        if a[i][i].abs() < 1e-300 {
            return None;
        }
        for r in i + 1..K {
            let f = a[r][i] / a[i][i];
            for c in i..K {
                a[r][c] -= f * a[i][c];
            }
            b[r] -= f * b[i];
        }
    }
    let mut x = [0.0; K];
    for i in (0..K).rev() {
        let s: f64 = (i + 1..K).map(|c| a[i][c] * x[c]).sum();
        x[i] = (b[i] - s) / a[i][i];
    }
    Some(x)
}

/// The coefficients of `L` [`ConstantQLoss`]es laid out lane by lane for
/// [`ConstantQLossState::tick_lanes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantQLossLanes<const L: usize> {
    g: [[f64; L]; LOSS_SECTIONS],
    /// g·z, the gain of the last input.
    gz: [[f64; L]; LOSS_SECTIONS],
    p: [[f64; L]; LOSS_SECTIONS],
}

impl<const L: usize> ConstantQLossLanes<L> {
    /// Lane `l` filters with `losses[l]`.
    pub fn new(losses: [&ConstantQLoss; L]) -> Self {
        let field = |f: fn(&Shelf) -> f64| {
            core::array::from_fn(|k| core::array::from_fn(|l| f(&losses[l].sections[k])))
        };
        Self {
            g: field(|s| s.g),
            gz: field(|s| s.g * s.z),
            p: field(|s| s.p),
        }
    }
}

/// The state of `S` first-order sections in `L` lanes: each section's last input and output.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FirstOrderLanes<const S: usize, const L: usize> {
    x1: [[f64; L]; S],
    y1: [[f64; L]; S],
}

impl<const S: usize, const L: usize> Default for FirstOrderLanes<S, L> {
    fn default() -> Self {
        Self {
            x1: [[0.0; L]; S],
            y1: [[0.0; L]; S],
        }
    }
}

impl<const S: usize, const L: usize> FirstOrderLanes<S, L> {
    fn flush(&mut self) {
        self.x1 = self.x1.map(|l| l.map(crate::flush));
        self.y1 = self.y1.map(|l| l.map(crate::flush));
    }

    fn add_to_lane(&mut self, lane: usize, other: &FirstOrderLanes<S, 1>) {
        for k in 0..S {
            self.x1[k][lane] += other.x1[k][0];
            self.y1[k][lane] += other.y1[k][0];
        }
    }
}

/// State of `L` [`ConstantQLoss`]es run as lanes (see [`BandLimitState`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConstantQLossState<const L: usize = 1> {
    s: FirstOrderLanes<LOSS_SECTIONS, L>,
}

impl<const L: usize> ConstantQLossState<L> {
    /// Filters one sample in every lane.
    #[inline(always)]
    pub fn tick_lanes(&mut self, c: &ConstantQLossLanes<L>, mut x: [f64; L]) -> [f64; L] {
        let st = &mut self.s;
        for k in 0..LOSS_SECTIONS {
            for l in 0..L {
                // g·(x − z·x1) + p·y1, the new input last (see `BandLimitState::tick_lanes`).
                let past = c.p[k][l] * st.y1[k][l] - c.gz[k][l] * st.x1[k][l];
                let y = c.g[k][l] * x[l] + past;
                st.x1[k][l] = x[l];
                st.y1[k][l] = y;
                x[l] = y;
            }
        }
        x
    }

    /// Flushes tiny states to zero (call at least every 64 samples).
    pub fn flush_states(&mut self) {
        self.s.flush();
    }

    /// Adds the state of a single filter to lane `lane` (see [`BandLimitState::add_to_lane`]).
    pub fn add_to_lane(&mut self, lane: usize, other: &ConstantQLossState) {
        self.s.add_to_lane(lane, &other.s);
    }
}

/// State of a one-pole lowpass.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OnePoleState {
    y1: f64,
}

impl OnePoleState {
    /// Filters one sample.
    #[inline(always)]
    pub fn tick(&mut self, c: &OnePole, x: f64) -> f64 {
        let y = c.b0 * x + c.p * self.y1;
        self.y1 = y;
        y
    }

    /// Flushes a tiny state to zero (call at least every 64 samples).
    pub fn flush_states(&mut self) {
        self.y1 = crate::flush(self.y1);
    }

    /// Adds the state of a second run of the same filter: the filter is linear, so the sum is
    /// the state after the sum of both inputs (as [`BandLimitState::add_to_lane`]).
    pub fn add_state(&mut self, other: &Self) {
        self.y1 += other.y1;
    }
}

/// State of `L` cascades of identical first-order allpasses run as lanes (see
/// [`BandLimitState`]), lane `l` with its own coefficient. A lane whose coefficient is 0 is
/// passed through unchanged, its state left at rest (an allpass of coefficient 0 would be a
/// one-sample delay per stage).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AllpassCascade<const L: usize = 1> {
    s: FirstOrderLanes<DISPERSION_STAGES, L>,
}

impl<const L: usize> AllpassCascade<L> {
    /// Filters one sample in every lane, lane `l` with coefficient `a[l]`.
    #[inline(always)]
    pub fn tick_lanes(&mut self, a: [f64; L], x: [f64; L]) -> [f64; L] {
        // Every lane runs the stages (vector arithmetic: no choice per stage and lane); a lane
        // whose coefficient is 0 then takes its input back and its state back to rest, which
        // is what it would hold had it been skipped (the stages of a rested lane give 0).
        let mut y = x;
        let st = &mut self.s;
        for s in 0..DISPERSION_STAGES {
            for l in 0..L {
                // a·(x − y1) + x1, the new input last (see `BandLimitState::tick_lanes`).
                let out = a[l] * y[l] + (st.x1[s][l] - a[l] * st.y1[s][l]);
                st.x1[s][l] = y[l];
                st.y1[s][l] = out;
                y[l] = out;
            }
        }
        for l in 0..L {
            if a[l] == 0.0 {
                y[l] = x[l];
                for s in 0..DISPERSION_STAGES {
                    st.x1[s][l] = 0.0;
                    st.y1[s][l] = 0.0;
                }
            }
        }
        y
    }

    /// Flushes tiny states to zero (call at least every 64 samples).
    pub fn flush_states(&mut self) {
        self.s.flush();
    }

    /// Adds the state of a single cascade to lane `lane` (see [`BandLimitState::add_to_lane`]).
    pub fn add_to_lane(&mut self, lane: usize, other: &AllpassCascade) {
        self.s.add_to_lane(lane, &other.s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cascade's drop in phase delay from `w0` to `wd` at coefficient `a`.
    fn drop_at(a: f64, w0: f64, wd: f64) -> f64 {
        DISPERSION_STAGES as f64 * (allpass_phase_delay(a, w0) - allpass_phase_delay(a, wd))
    }

    /// The coefficient by `n` halvings of the bracket on the drop alone.
    fn bisected(drop: f64, w0: f64, wd: f64, n: usize) -> f64 {
        let (mut lo, mut hi) = (DISPERSION_MIN_COEFF, 0.0);
        for _ in 0..n {
            let mid = 0.5 * (lo + hi);
            if drop_at(mid, w0, wd) > drop {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn the_dispersion_coefficient_is_the_bisections_and_its_root_exact() {
        let mut matched = 0;
        for fs in [44_100.0, 48_000.0, 96_000.0, 192_000.0] {
            let wd = 2.0 * PI * DISPERSION_FIT_HZ.min(fs / 8.0) / fs;
            for f0 in [30.0, 55.0, 146.8, 440.0, 1_000.0, 2_000.0] {
                let w0 = 2.0 * PI * f0 / fs;
                let most = drop_at(DISPERSION_MIN_COEFF, w0, wd);
                for fraction in [1e-5, 1e-3, 0.01, 0.1, 0.5, 0.9, 0.999, 1.5] {
                    let drop = fraction * most;
                    let a = design_dispersion(drop, w0, wd);
                    if drop <= 1e-6 {
                        assert_eq!(a, 0.0);
                    } else if fraction >= 1.0 {
                        assert_eq!(a, DISPERSION_MIN_COEFF);
                    } else {
                        let label = format!("fs {fs} f0 {f0} drop {drop}");
                        // Bit for bit the coefficient of halving on the drop alone.
                        let halved = bisected(drop, w0, wd, DISPERSION_BISECTIONS);
                        assert_eq!(a.to_bits(), halved.to_bits(), "{label}: {a} {halved}");
                        // The root is the exact coefficient.
                        let root = dispersion_root(drop, w0, wd);
                        let sure = bisected(drop, w0, wd, 60);
                        assert!((root - sure).abs() < DISPERSION_ROOT_TOLERANCE, "{label}");
                        let got = drop_at(root, w0, wd);
                        assert!((got / drop - 1.0).abs() < 1e-9, "{got} against {drop}");
                        matched += 1;
                    }
                }
            }
        }
        assert!(matched > 100, "{matched}");
        // A drop whose root lies on a midpoint of the halvings: compared by the drop there.
        let (w0, wd) = (0.02, 0.4);
        let mid = 0.5 * DISPERSION_MIN_COEFF;
        let on_midpoint = drop_at(mid, w0, wd);
        assert_eq!(
            design_dispersion(on_midpoint, w0, wd).to_bits(),
            bisected(on_midpoint, w0, wd, DISPERSION_BISECTIONS).to_bits()
        );
        // No dispersion asked for, or a fit frequency below f0: none given.
        assert_eq!(design_dispersion(0.0, 0.01, 0.4), 0.0);
        assert_eq!(design_dispersion(f64::NAN, 0.01, 0.4), 0.0);
        assert_eq!(design_dispersion(1.0, 0.4, 0.01), 0.0);
    }

    #[test]
    fn summed_arguments_are_the_sum_of_the_arctangents() {
        let one_by_one = |f: &[(f64, f64)]| f.iter().map(|&(re, im)| im.atan2(re)).sum::<f64>();
        // Small arguments, as filter sections have at f0: one arctangent of the product.
        let small = [
            (1.0, 0.01),
            (0.9, -0.02),
            (1.2, 0.3),
            (0.5, -0.1),
            (2.0, 0.05),
        ];
        assert!((summed_args(small) - one_by_one(&small)).abs() < 1e-15);
        // Arguments that sum past ±π/2 and past π (where a product's argument would wrap):
        // summed one by one.
        let large = [(0.1, 1.0), (0.2, 1.0), (-0.5, 0.3), (-1.0, 0.001)];
        assert_eq!(summed_args(large), one_by_one(&large));
        assert!(one_by_one(&large) > PI);
        let half = [(0.0, 1.0), (1.0, 1e-9)];
        assert_eq!(summed_args(half), one_by_one(&half));
        assert_eq!(summed_args([(-1.0, 0.0)]), PI);
        assert_eq!(summed_args::<0>([]), 0.0);
        assert!(summed_args([(f64::NAN, 0.0), (1.0, 0.0)]).is_nan());
    }

    #[test]
    fn filter_phase_delays_are_their_sections_summed() {
        // Shelves like the fitted losses (corners from near DC to near Nyquist, zeros just below
        // their poles), and one of each extreme.
        let shelf = |k: usize| {
            let p = (-0.002 * 700f64.powf(k as f64 / 5.0)).exp();
            Shelf::new(p, p - 0.02 * (1.0 - p))
        };
        let fitted = ConstantQLoss {
            sections: core::array::from_fn(shelf),
        };
        let mut extreme = fitted;
        extreme.sections[0] = Shelf::new(0.999, -0.9);
        extreme.sections[1] = Shelf::new(0.99, 0.5);
        for (loss, band) in [(fitted, 12_000.0), (extreme, 20_000.0)] {
            let band = BandLimit::new(band, 48_000.0);
            for w in [1e-3f64, 0.01, 0.05, 0.2, 0.5, 1.0, 2.0, 3.0, 3.1] {
                let (c, s) = (w.cos(), w.sin());
                let loss_sum: f64 = loss
                    .sections
                    .iter()
                    .map(|q| ((q.p * s).atan2(1.0 - q.p * c) - (q.z * s).atan2(1.0 - q.z * c)) / w)
                    .sum();
                let band_sum: f64 = band
                    .sections
                    .iter()
                    .map(|q| {
                        let (re, im) = q.response(w);
                        -im.atan2(re) / w
                    })
                    .sum();
                for (got, want) in [
                    (loss.phase_delay(w), loss_sum),
                    (band.phase_delay(w), band_sum),
                ] {
                    assert!(
                        (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                        "w {w}: {got} against {want}"
                    );
                }
            }
        }
    }
}
