//! The instrument body: a parallel bank of passive second-order resonators that turns the force
//! on the bridge (N) into the radiated sound, designed at the host rate from a mode table
//! ([`crate::body_config`]).
//!
//! **What it models.** Each body mode k is a resonance at `f_k` with quality `Q_k`. Driven by the
//! bridge force F it gives the bridge velocity `Y_k·B_k(s)·F` and the sound pressure at 1 m
//! `R_k·B_k(s)·F`, where `B_k(s) = (ω_k/Q_k)·s / (s² + (ω_k/Q_k)·s + ω_k²)` is the unit-peak
//! band-pass of a mode's mobility, `Y_k` its peak mobility (m/(s·N)) and `R_k` its peak
//! radiativity (Pa/N). The joint admittance/radiativity model of Maestre et al. (2017), as
//! `/work/shared/body.md` §4 recommends: one pole set, two weight sets.
//!
//! **The sound output is the radiativity bank**, scaled by [`output_gain`] so that a bowed note
//! keeps about its bare level. The admittance bank (the bridge mobility) is designed with it and
//! evaluated by [`Body::mobility`], for the passivity checks and for coupling the strings to the
//! body later; it is not run on audio (the strings keep their rigid-bridge terminations, so the
//! body does not act back on them).
//!
//! **One body per instrument, on the sum of the strings.** The body does not act back on the
//! strings, and it is linear and time-invariant, so the body of a sum of bridge forces is the sum
//! of the bodies of each: one body on the mixed output of all voices is exact (up to rounding),
//! and costs one bank instead of one per voice.
//!
//! **Discretisation** (body.md §4). Matched-z poles `r = exp(−π f₀/(Q fs))`,
//! `θ = 2π f₀ √(1 − 1/(4Q²)) / fs` (the continuous-time poles mapped exactly, so each mode's
//! frequency and decay time are those of the table at every rate) and the numerator
//! `g (1 − z⁻²)`:
//!
//! ```text
//! H_k(z) = g_k (1 − z⁻²) / (1 − 2 r cos θ z⁻¹ + r² z⁻²)
//! Re H_k(e^{jω}) = 2 g_k (1 − r²) sin²ω / |(1 + r²) cos ω − 2 r cos θ + j (1 − r²) sin ω|² ≥ 0
//! ```
//!
//! so every section is positive-real for any stable pole pair, and a sum with `g_k ≥ 0` is
//! positive-real, i.e. passive (the construction of Bank & Karjalainen 2010: positive-real
//! sections with non-negative weights): the admittance bank, whose weights the table keeps
//! non-negative, is passive. The radiativity bank shares its poles, so it is stable at every
//! rate; its weights carry signs (a transfer function from force to pressure, which passivity
//! does not constrain; see [`crate::body_config`]). `g_k = W_k / |H_k⁰(e^{j2πf_k/fs})|` makes section k alone peak
//! at its table weight `W_k` at its table frequency; the weights are then refitted by least
//! squares so that the whole bank matches the continuous-time table (all modes, dropped ones
//! included) at and between the kept mode frequencies ([`crate::body_fit`]), the admittance
//! weights kept non-negative. Modes above [`MAX_MODE_FRACTION`] of
//! the sample rate are dropped. The shared factor `1 − z⁻²` is applied once to the input, so
//! each mode costs an all-pole recursion (2 multiplies) and one multiply-add into the output,
//! eight modes at a time with their states in registers across a block (25–30 ns per sample for
//! the shipped 53–58-mode bodies, `cargo bench --bench voice`).
//!
//! **Numbers.** Coefficients and state are `f64` (a 57 Hz mode at 192 kHz has `1 − r` near 10⁻⁵;
//! body.md asks for double state there). Every [`FLUSH_INTERVAL`] samples, states below
//! [`crate::FLUSH_THRESHOLD`] are flushed to zero, and a non-finite state resets the body (and
//! counts a fault); output samples are never NaN, infinite or subnormal. Nothing allocates after
//! [`Body::new`].
//!
//! ```
//! use rosin::body::Body;
//! use rosin::body_config::BodyConfig;
//! let mut body = Body::new(&BodyConfig::single_mode(500.0, 30.0), 48_000.0).unwrap();
//! let mut impulse = vec![0.0f32; 4800];
//! impulse[0] = 1.0;
//! let mut out = vec![0.0f32; 4800];
//! body.process(&impulse, &mut out);
//! assert!(out.iter().all(|y| y.is_finite()));
//! // The response peaks at the table weight times the output gain, at the mode frequency.
//! let peak = body.response(500.0).abs();
//! assert!((peak / body.output_gain() - 1.0).abs() < 1e-9);
//! ```

use crate::body_config::{BodyConfig, BodyError, ModeConfig};
use crate::body_fit::fit_weights;
use crate::{flush, FLUSH_THRESHOLD};
use std::f64::consts::{PI, TAU};

/// Modes above this fraction of the sample rate are dropped (body.md §4).
pub const MAX_MODE_FRACTION: f64 = 0.45;
/// Samples between flushes of the filter states.
pub const FLUSH_INTERVAL: usize = 64;
/// Lowest sample rate a body is designed for (Hz), as [`crate::voice::MIN_HOST_RATE_HZ`].
pub const MIN_RATE_HZ: f64 = crate::voice::MIN_HOST_RATE_HZ;
/// Highest sample rate a body is designed for (Hz), as [`crate::voice::MAX_HOST_RATE_HZ`].
pub const MAX_RATE_HZ: f64 = crate::voice::MAX_HOST_RATE_HZ;
/// Highest harmonic frequency of the level normalisation's sawtooth (Hz): the audible band.
pub const LEVEL_MAX_HZ: f64 = 20_000.0;
/// Semitones per octave (the level is averaged over every semitone of the range).
const SEMITONES_PER_OCTAVE: f64 = 12.0;
/// Modes stored together (a chunk of coefficients and states).
const LANES: usize = 4;
/// Modes processed together (two chunks: eight independent recursions in flight).
const GROUP: usize = 2 * LANES;

/// A complex number (the frequency responses).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl Complex {
    /// `re + j·im`.
    pub const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    /// Magnitude.
    pub fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    /// Phase (rad), in (−π, π].
    pub fn arg(self) -> f64 {
        self.im.atan2(self.re)
    }
    /// Magnitude in dB (20·log10), −∞ for zero.
    pub fn db(self) -> f64 {
        20.0 * self.abs().log10()
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn scale(self, k: f64) -> Self {
        Self::new(self.re * k, self.im * k)
    }
    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        Self::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
    /// `e^{jφ}`.
    fn cis(phi: f64) -> Self {
        Self::new(phi.cos(), phi.sin())
    }
}

/// Which weight of the modes a response uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weight {
    /// Peak mobility (m/(s·N)): the bridge admittance.
    Mobility,
    /// Peak radiativity (Pa/N at 1 m): the radiated sound.
    Radiativity,
}

impl Weight {
    fn of(self, m: &ModeConfig) -> f64 {
        match self {
            Weight::Mobility => m.mobility_m_per_s_n,
            Weight::Radiativity => m.radiativity_pa_per_n,
        }
    }
}

/// The continuous-time unit-peak band-pass `B(jω)` of a mode at `f0_hz` with quality `q`,
/// evaluated at `f_hz`: 1 at `f0_hz`, phase +90° below, −90° above.
pub fn mode_response(f0_hz: f64, q: f64, f_hz: f64) -> Complex {
    let (w0, w) = (TAU * f0_hz, TAU * f_hz);
    let num = Complex::new(0.0, w * w0 / q);
    num.div(Complex::new(w0 * w0 - w * w, w * w0 / q))
}

/// The continuous-time response of `modes` with `weight` at `f_hz`: the table's target.
pub fn target_response(modes: &[ModeConfig], weight: Weight, f_hz: f64) -> Complex {
    modes.iter().fold(Complex::default(), |acc, m| {
        acc.add(mode_response(m.f_hz, m.q, f_hz).scale(weight.of(m)))
    })
}

/// The output normalisation of a body (N/Pa): the radiativity bank times this gain keeps the
/// level of a bowed note about where the bare bridge force had it.
///
/// The bridge force of Helmholtz motion is close to a sawtooth (harmonic amplitudes `1/n`). For
/// every semitone of `level.octaves` octaves from `level.lowest_note_hz`, the power gain of the
/// continuous-time radiativity response on such a sawtooth (harmonics up to [`LEVEL_MAX_HZ`]) is
/// `Σ |R(n f₀)|²/n² / Σ 1/n²`; the gain returned is the inverse of the mean of these in dB. So
/// the note of median loudness keeps its level; notes near a strong mode come out louder, notes
/// between modes softer, as on the instrument. Computed from the whole table in continuous time:
/// the same gain at every sample rate.
pub fn output_gain(config: &BodyConfig) -> f64 {
    let modes = config.all_modes();
    let notes = (SEMITONES_PER_OCTAVE * config.level.octaves)
        .round()
        .max(0.0) as usize
        + 1;
    let mut sum_db = 0.0;
    for k in 0..notes {
        let f0 = config.level.lowest_note_hz * (k as f64 / SEMITONES_PER_OCTAVE).exp2();
        let harmonics = ((LEVEL_MAX_HZ / f0).floor() as usize).max(1);
        let (mut p_in, mut p_out) = (0.0, 0.0);
        for n in 1..=harmonics {
            let a2 = 1.0 / (n * n) as f64;
            p_in += a2;
            let r = target_response(&modes, Weight::Radiativity, n as f64 * f0).abs();
            p_out += a2 * r * r;
        }
        sum_db += 10.0 * (p_out / p_in).log10();
    }
    let mean_db = sum_db / notes as f64;
    10f64.powf(-mean_db / 20.0)
}

/// One mode designed at a sample rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Table frequency (Hz).
    pub f_hz: f64,
    /// Table Q.
    pub q: f64,
    /// Pole radius `r = exp(−π f/(Q fs))`, in (0, 1).
    pub pole_radius: f64,
    /// Pole angle `θ = 2π f √(1 − 1/(4Q²)) / fs` (rad).
    pub pole_angle_rad: f64,
    /// Denominator `1 + a1 z⁻¹ + a2 z⁻²`: `a1 = −2 r cos θ`.
    pub a1: f64,
    /// `a2 = r²`.
    pub a2: f64,
    /// Numerator gain of the admittance bank (m/(s·N)), ≥ 0.
    pub g_mobility: f64,
    /// Numerator gain of the radiativity bank (Pa/N), signed, before [`output_gain`].
    pub g_radiativity: f64,
}

impl Section {
    /// The section of `mode` at `sample_rate_hz`; `None` if the mode lies above
    /// [`MAX_MODE_FRACTION`] of the rate (dropped). The mode must be valid.
    pub fn design(mode: &ModeConfig, sample_rate_hz: f64) -> Option<Self> {
        if !(mode.f_hz < MAX_MODE_FRACTION * sample_rate_hz) {
            return None;
        }
        let r = (-PI * mode.f_hz / (mode.q * sample_rate_hz)).exp();
        let theta = TAU * mode.f_hz * (1.0 - 1.0 / (4.0 * mode.q * mode.q)).sqrt() / sample_rate_hz;
        let mut s = Self {
            f_hz: mode.f_hz,
            q: mode.q,
            pole_radius: r,
            pole_angle_rad: theta,
            a1: -2.0 * r * theta.cos(),
            a2: r * r,
            g_mobility: 0.0,
            g_radiativity: 0.0,
        };
        let peak = s.shape(mode.f_hz, sample_rate_hz).abs();
        s.g_mobility = mode.mobility_m_per_s_n / peak;
        s.g_radiativity = mode.radiativity_pa_per_n / peak;
        Some(s)
    }

    /// `(1 − z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²)` at `f_hz` (the section without its gain).
    pub fn shape(&self, f_hz: f64, sample_rate_hz: f64) -> Complex {
        let z1 = Complex::cis(-TAU * f_hz / sample_rate_hz);
        let z2 = z1.mul(z1);
        let num = Complex::new(1.0 - z2.re, -z2.im);
        let den = Complex::new(
            1.0 + self.a1 * z1.re + self.a2 * z2.re,
            self.a1 * z1.im + self.a2 * z2.im,
        );
        num.div(den)
    }

    /// The gain of the bank of `weight`.
    pub fn gain(&self, weight: Weight) -> f64 {
        match weight {
            Weight::Mobility => self.g_mobility,
            Weight::Radiativity => self.g_radiativity,
        }
    }

    /// The magnitude of the poles, `r`.
    pub fn pole_magnitude(&self) -> f64 {
        // Recomputed from the coefficients: what the recursion actually runs.
        self.a2.sqrt()
    }
}

/// Refits the weights of `sections` (designed from `modes` at `sample_rate_hz`) so that the bank
/// matches the continuous-time table of all `modes` at every kept mode frequency and between
/// neighbours ([`crate::body_fit`]): the admittance bank in magnitude with its weights
/// non-negative, the radiativity bank in complex value. Allocates.
fn refit(sections: &mut [Section], modes: &[ModeConfig], sample_rate_hz: f64) {
    if sections.is_empty() {
        return;
    }
    let peaks: Vec<f64> = sections
        .iter()
        .map(|s| s.shape(s.f_hz, sample_rate_hz).abs())
        .collect();
    // The fit points: every kept mode frequency and the geometric midpoints between neighbours.
    let mut at: Vec<f64> = sections.iter().map(|s| s.f_hz).collect();
    at.sort_by(f64::total_cmp);
    let midpoints: Vec<f64> = at.windows(2).map(|w| (w[0] * w[1]).sqrt()).collect();
    at.extend(midpoints);
    let shapes: Vec<Vec<Complex>> = at
        .iter()
        .map(|&f| {
            sections
                .iter()
                .zip(&peaks)
                .map(|(col, &p)| col.shape(f, sample_rate_hz).scale(1.0 / p))
                .collect()
        })
        .collect();
    for weight in [Weight::Mobility, Weight::Radiativity] {
        let targets: Vec<Complex> = at
            .iter()
            .map(|&f| target_response(modes, weight, f))
            .collect();
        let table: Vec<f64> = sections
            .iter()
            .zip(&peaks)
            .map(|(s, &p)| p * s.gain(weight))
            .collect();
        let passive = weight == Weight::Mobility;
        let w = fit_weights(&shapes, &targets, &table, passive, passive);
        for ((s, &p), w) in sections.iter_mut().zip(&peaks).zip(w) {
            match weight {
                Weight::Mobility => s.g_mobility = w / p,
                Weight::Radiativity => s.g_radiativity = w / p,
            }
        }
    }
}

/// Four modes' coefficients and states, side by side.
#[derive(Debug, Clone, Copy, Default)]
struct Chunk {
    a1: [f64; LANES],
    a2: [f64; LANES],
    /// Radiativity gain times the output gain.
    g: [f64; LANES],
    w1: [f64; LANES],
    w2: [f64; LANES],
}

/// A body at one sample rate: coefficients and state. `process` and `reset` never allocate.
#[derive(Debug, Clone)]
pub struct Body {
    name: String,
    sample_rate_hz: f64,
    /// Every mode of the table, signature and drawn.
    modes: Vec<ModeConfig>,
    /// The modes kept at this rate.
    sections: Vec<Section>,
    output_gain: f64,
    chunks: Vec<Chunk>,
    /// The last two input samples (for the shared `1 − z⁻²`).
    x1: f64,
    x2: f64,
    since_flush: usize,
    faults: u64,
    /// Per-lane sums of one block (scratch of [`Body::run`]).
    acc: [[f64; GROUP]; FLUSH_INTERVAL],
}

impl Body {
    /// Designs `config` at `sample_rate_hz` ([`MIN_RATE_HZ`]–[`MAX_RATE_HZ`]). Refuses an
    /// invalid table, naming the field. Allocates.
    pub fn new(config: &BodyConfig, sample_rate_hz: f64) -> Result<Self, BodyError> {
        config.validate()?;
        if !(sample_rate_hz.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&sample_rate_hz)) {
            return Err(BodyError {
                field: "sample_rate_hz".into(),
                reason: format!("{sample_rate_hz} Hz is outside [{MIN_RATE_HZ}, {MAX_RATE_HZ}] Hz"),
            });
        }
        let modes = config.all_modes();
        let sections: Vec<Section> = modes
            .iter()
            .filter_map(|m| Section::design(m, sample_rate_hz))
            .collect();
        for (i, s) in sections.iter().enumerate() {
            if !(s.pole_magnitude() < 1.0) {
                return Err(BodyError {
                    field: format!("mode[{i}]"),
                    reason: format!(
                        "pole of magnitude {} at {sample_rate_hz} Hz is not inside the unit \
                         circle (unstable)",
                        s.pole_magnitude()
                    ),
                });
            }
        }
        let mut sections = sections;
        refit(&mut sections, &modes, sample_rate_hz);
        let output_gain = output_gain(config);
        // Whole groups (unused lanes have zero coefficients and weights, and stay silent).
        let groups = sections.len().div_ceil(GROUP);
        let mut chunks = vec![Chunk::default(); groups * (GROUP / LANES)];
        for (i, s) in sections.iter().enumerate() {
            let c = &mut chunks[i / LANES];
            c.a1[i % LANES] = s.a1;
            c.a2[i % LANES] = s.a2;
            c.g[i % LANES] = s.g_radiativity * output_gain;
        }
        Ok(Self {
            name: config.name.clone(),
            sample_rate_hz,
            modes,
            sections,
            output_gain,
            chunks,
            x1: 0.0,
            x2: 0.0,
            since_flush: 0,
            faults: 0,
            acc: [[0.0; GROUP]; FLUSH_INTERVAL],
        })
    }

    /// The table's display name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The rate it was designed for (Hz).
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// Every mode of the table, signature modes first, then the drawn ones.
    pub fn modes(&self) -> &[ModeConfig] {
        &self.modes
    }

    /// The sections kept at this rate (modes below [`MAX_MODE_FRACTION`] · fs), in table order.
    pub fn sections(&self) -> &[Section] {
        &self.sections
    }

    /// The output normalisation ([`output_gain`], N/Pa).
    pub fn output_gain(&self) -> f64 {
        self.output_gain
    }

    /// How many times a non-finite state reset the body.
    pub fn fault_count(&self) -> u64 {
        self.faults
    }

    /// The response of the output (what [`Body::process`] computes) at `f_hz`:
    /// `output_gain · Σ g_rad,k H_k(e^{jω})`.
    pub fn response(&self, f_hz: f64) -> Complex {
        self.bank(Weight::Radiativity, f_hz).scale(self.output_gain)
    }

    /// The bridge mobility of the admittance bank at `f_hz` (m/(s·N)): `Σ g_mob,k H_k(e^{jω})`.
    pub fn mobility(&self, f_hz: f64) -> Complex {
        self.bank(Weight::Mobility, f_hz)
    }

    fn bank(&self, weight: Weight, f_hz: f64) -> Complex {
        self.sections.iter().fold(Complex::default(), |acc, s| {
            acc.add(s.shape(f_hz, self.sample_rate_hz).scale(s.gain(weight)))
        })
    }

    /// Silence: clears every state (no allocation).
    pub fn reset(&mut self) {
        for c in &mut self.chunks {
            c.w1 = [0.0; LANES];
            c.w2 = [0.0; LANES];
        }
        self.x1 = 0.0;
        self.x2 = 0.0;
        self.since_flush = 0;
    }

    /// One sample: bridge force (N) in, sound out (output-gain scaled). The same as
    /// [`Body::process`] one sample at a time, bit for bit (and slower).
    pub fn process_sample(&mut self, x: f64) -> f64 {
        let mut y = [x];
        self.process_f64(&mut y);
        y[0]
    }

    /// Runs the body on `block` in place (bridge force in N, sound out), in `f64`.
    pub fn process_f64(&mut self, block: &mut [f64]) {
        process_bank(self, block);
    }

    /// Runs the body on `input` (bridge force, N) into `output` (sound, output-gain scaled);
    /// both the same length (the shorter one sets it).
    pub fn process(&mut self, input: &[f32], output: &mut [f32]) {
        let mut block = [0.0f64; FLUSH_INTERVAL];
        for (x, y) in input
            .chunks(FLUSH_INTERVAL)
            .zip(output.chunks_mut(FLUSH_INTERVAL))
        {
            let n = x.len().min(y.len());
            for (b, &v) in block.iter_mut().zip(&x[..n]) {
                *b = f64::from(v);
            }
            self.process_f64(&mut block[..n]);
            for (v, &b) in y[..n].iter_mut().zip(&block[..n]) {
                *v = to_f32(b);
            }
        }
    }

    /// Runs the body on `block` in place.
    pub fn process_in_place(&mut self, block: &mut [f32]) {
        let mut buffer = [0.0f64; FLUSH_INTERVAL];
        for chunk in block.chunks_mut(FLUSH_INTERVAL) {
            let n = chunk.len();
            for (b, &v) in buffer.iter_mut().zip(chunk.iter()) {
                *b = f64::from(v);
            }
            self.process_f64(&mut buffer[..n]);
            for (v, &b) in chunk.iter_mut().zip(&buffer[..n]) {
                *v = to_f32(b);
            }
        }
    }

    /// The bank on at most [`FLUSH_INTERVAL`] samples in place. The shared `1 − z⁻²` first; then
    /// the modes [`GROUP`] lanes at a time, each group's states kept in registers across the
    /// block (the lanes are independent, so the recursions overlap instead of waiting on each
    /// other), each lane summed into its own accumulator; the lanes are added up per sample at
    /// the end, in the same order whatever the block length.
    #[inline(always)]
    fn run(&mut self, block: &mut [f64]) {
        let n = block.len();
        debug_assert!(n <= FLUSH_INTERVAL);
        let mut u = [0.0f64; FLUSH_INTERVAL];
        for (u, x) in u.iter_mut().zip(block.iter()) {
            let x = if x.is_finite() { *x } else { 0.0 };
            *u = x - self.x2;
            self.x2 = self.x1;
            self.x1 = x;
        }
        let acc = &mut self.acc[..n];
        for a in acc.iter_mut() {
            *a = [0.0; GROUP];
        }
        for pair in self.chunks.chunks_exact_mut(GROUP / LANES) {
            let (lo, hi) = pair.split_at_mut(1);
            let (c0, c1) = (&mut lo[0], &mut hi[0]);
            let a1 = join(c0.a1, c1.a1);
            let a2 = join(c0.a2, c1.a2);
            let g = join(c0.g, c1.g);
            let mut w1 = join(c0.w1, c1.w1);
            let mut w2 = join(c0.w2, c1.w2);
            for (a, &u) in acc.iter_mut().zip(&u[..n]) {
                for l in 0..GROUP {
                    let w = u - a1[l] * w1[l] - a2[l] * w2[l];
                    w2[l] = w1[l];
                    w1[l] = w;
                    a[l] += g[l] * w;
                }
            }
            (c0.w1, c1.w1) = split(w1);
            (c0.w2, c1.w2) = split(w2);
        }
        for (y, a) in block.iter_mut().zip(acc.iter()) {
            let s = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
            *y = if s.is_finite() { s } else { 0.0 };
        }
    }

    /// Flushes tiny states to zero; resets the body if a state is not finite.
    fn flush_states(&mut self) {
        let mut finite = true;
        for c in &mut self.chunks {
            for l in 0..LANES {
                // Both states of a section together: zeroing one alone is an impulse into a
                // low resonator (`1 − r` near 10⁻⁵), which would ring back above the threshold.
                if c.w1[l].abs() < FLUSH_THRESHOLD && c.w2[l].abs() < FLUSH_THRESHOLD {
                    c.w1[l] = 0.0;
                    c.w2[l] = 0.0;
                }
                finite &= (c.w1[l] + c.w2[l]).is_finite();
            }
        }
        self.x1 = flush(self.x1);
        self.x2 = flush(self.x2);
        if !finite {
            self.reset();
            self.faults += 1;
        }
    }
}

/// [`Body::process_f64`]: compiled for the baseline and for AVX2 with FMA and chosen at run
/// time, like the voice's loop (see `crate::voice`; the same bits either way).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn process_bank(body: &mut Body, block: &mut [f64]) {
    let mut done = 0;
    while done < block.len() {
        let len = (FLUSH_INTERVAL - body.since_flush).min(block.len() - done);
        body.run(&mut block[done..done + len]);
        done += len;
        body.since_flush += len;
        if body.since_flush >= FLUSH_INTERVAL {
            body.since_flush = 0;
            body.flush_states();
        }
    }
}

/// Two chunks' lanes side by side.
#[inline(always)]
fn join(a: [f64; LANES], b: [f64; LANES]) -> [f64; GROUP] {
    let mut out = [0.0; GROUP];
    out[..LANES].copy_from_slice(&a);
    out[LANES..].copy_from_slice(&b);
    out
}

/// A group's lanes back into two chunks.
#[inline(always)]
fn split(x: [f64; GROUP]) -> ([f64; LANES], [f64; LANES]) {
    let mut a = [0.0; LANES];
    let mut b = [0.0; LANES];
    a.copy_from_slice(&x[..LANES]);
    b.copy_from_slice(&x[LANES..]);
    (a, b)
}

/// `x` as `f32`, subnormal results flushed to zero.
#[inline]
fn to_f32(x: f64) -> f32 {
    let y = x as f32;
    if y.abs() < f32::MIN_POSITIVE {
        0.0
    } else {
        y
    }
}

// The flush threshold must leave the states far above the f64 subnormals after a block.
const _: () = assert!(FLUSH_THRESHOLD > 1e-200);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_section_peaks_at_its_weight_at_its_frequency_and_is_positive_real() {
        let body = BodyConfig::single_mode(440.0, 25.0);
        for fs in [22_050.0, 48_000.0, 192_000.0] {
            let s = Section::design(&body.modes[0], fs).unwrap();
            let h = s.shape(440.0, fs).scale(s.g_radiativity);
            assert!((h.abs() - 1.0).abs() < 1e-12);
            for i in 1..2000 {
                let f = fs / 2.0 * i as f64 / 2000.0;
                assert!(s.shape(f, fs).re >= -1e-15, "{fs} {f}");
            }
        }
    }

    #[test]
    fn modes_above_the_limit_are_dropped() {
        let m = &BodyConfig::single_mode(10_000.0, 20.0).modes[0];
        assert!(Section::design(m, 22_050.0).is_none());
        assert!(Section::design(m, 44_100.0).is_some());
    }

    #[test]
    fn the_continuous_mode_has_unit_peak_and_quadrature_skirts() {
        let h = mode_response(300.0, 20.0, 300.0);
        assert!((h.re - 1.0).abs() < 1e-12 && h.im.abs() < 1e-12);
        assert!(mode_response(300.0, 20.0, 100.0).arg() > 1.4);
        assert!(mode_response(300.0, 20.0, 900.0).arg() < -1.4);
    }

    #[test]
    fn a_nan_input_is_ignored_and_a_reset_silences() {
        let mut body = Body::new(&BodyConfig::single_mode(300.0, 20.0), 48_000.0).unwrap();
        let mut out = [0.0f32; 256];
        let mut input = [0.0f32; 256];
        input[0] = 1.0;
        input[1] = f32::NAN;
        body.process(&input, &mut out);
        assert!(out.iter().all(|y| y.is_finite()));
        assert!(out.iter().any(|&y| y != 0.0));
        body.reset();
        body.process(&[0.0; 256], &mut out);
        assert!(out.iter().all(|&y| y == 0.0));
    }
}
