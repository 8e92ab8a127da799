//! Band-limited decimation from the internal rate to the host rate.
//!
//! A linear-phase FIR lowpass (Kaiser-windowed sinc, [`TAPS_PER_FACTOR`]·M + 1 taps for an
//! integer factor M, Kaiser β = [`KAISER_BETA`], about 70 dB stopband) evaluated once per host
//! sample over the last internal samples. The cutoff sits at [`CUTOFF`] of the host Nyquist
//! frequency, so the passband reaches about 0.39·fs_host (18.8 kHz at 48 kHz) and aliasing is
//! confined to the top few percent of the host band. Latency: (taps − 1)/2 internal samples.
//!
//! ```
//! use rosin::resample::Decimator;
//! let mut d = Decimator::new(2);
//! let mut y = 0.0;
//! for _ in 0..200 { d.push(1.0); d.push(1.0); y = d.output(); }
//! assert!((y - 1.0).abs() < 1e-6); // unit DC gain
//! ```

use std::f64::consts::PI;

/// FIR length per unit of decimation factor.
pub const TAPS_PER_FACTOR: usize = 32;
/// Kaiser window shape.
pub const KAISER_BETA: f64 = 7.0;
/// Cutoff as a fraction of the host Nyquist frequency.
pub const CUTOFF: f64 = 0.92;

/// Zeroth-order modified Bessel function of the first kind (power series).
fn bessel_i0(x: f64) -> f64 {
    let mut sum = 1.0;
    let mut term = 1.0;
    let q = 0.25 * x * x;
    for k in 1..64 {
        term *= q / (k * k) as f64;
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    sum
}

/// An integer-factor decimator.
#[derive(Debug, Clone, PartialEq)]
pub struct Decimator {
    factor: usize,
    taps: Vec<f32>,
    history: Vec<f32>,
    pos: usize,
}

impl Decimator {
    /// A decimator by `factor` (1 = pass-through). Allocates.
    pub fn new(factor: usize) -> Self {
        let factor = factor.max(1);
        let taps = if factor == 1 {
            vec![1.0]
        } else {
            let n = TAPS_PER_FACTOR * factor + 1;
            let fc = CUTOFF * 0.5 / factor as f64; // cycles per internal sample
            let mid = (n - 1) as f64 / 2.0;
            let i0b = bessel_i0(KAISER_BETA);
            let raw: Vec<f64> = (0..n)
                .map(|i| {
                    let t = i as f64 - mid;
                    let sinc = if t == 0.0 {
                        2.0 * fc
                    } else {
                        (2.0 * PI * fc * t).sin() / (PI * t)
                    };
                    let r = t / mid;
                    sinc * bessel_i0(KAISER_BETA * (1.0 - r * r).max(0.0).sqrt()) / i0b
                })
                .collect();
            let sum: f64 = raw.iter().sum();
            raw.iter().map(|x| (x / sum) as f32).collect()
        };
        let len = taps.len();
        Self {
            factor,
            taps,
            history: vec![0.0; 2 * len],
            pos: 0,
        }
    }

    /// Decimation factor.
    pub fn factor(&self) -> usize {
        self.factor
    }

    /// Group delay (internal samples).
    pub fn latency_internal_samples(&self) -> usize {
        (self.taps.len() - 1) / 2
    }

    /// The FIR taps.
    pub fn taps(&self) -> &[f32] {
        &self.taps
    }

    /// Appends one internal-rate sample.
    #[inline(always)]
    pub fn push(&mut self, x: f64) {
        let len = self.taps.len();
        let x = crate::flush(x) as f32;
        if self.factor == 1 {
            // The pass-through keeps only the newest sample, which is all its output reads.
            self.history[0] = x;
            return;
        }
        // Each sample is stored twice so the newest `len` samples are always contiguous.
        self.history[self.pos] = x;
        self.history[self.pos + len] = x;
        self.pos += 1;
        if self.pos == len {
            self.pos = 0;
        }
    }

    /// The filtered signal at the newest sample. Always inlined, so that the voice's AVX2 build
    /// (`crate::voice`) runs it eight lanes wide.
    #[inline(always)]
    pub fn output(&self) -> f64 {
        if self.factor == 1 {
            return self.history[0] as f64;
        }
        let len = self.taps.len();
        let window = &self.history[self.pos..self.pos + len];
        // Taps are symmetric, so oldest-first order needs no reversal.
        let mut acc = [0.0f32; 8];
        let chunks = window.chunks_exact(8).zip(self.taps.chunks_exact(8));
        for (w, t) in chunks {
            for k in 0..8 {
                acc[k] += w[k] * t[k];
            }
        }
        let tail = len - len % 8;
        let mut sum: f32 = acc.iter().sum();
        for i in tail..len {
            sum += window[i] * self.taps[i];
        }
        sum as f64
    }

    /// Clears the history.
    pub fn reset(&mut self) {
        self.history.fill(0.0);
        self.pos = 0;
    }
}
