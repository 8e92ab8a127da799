//! Fractional delay line with third-order Lagrange interpolation.
//!
//! A Lagrange FIR is used rather than an allpass interpolator because its output stays smooth when
//! the delay changes every sample (a finger gliding along the string, a moving bow), with no
//! transients from recursive state. Storage is f32 (the state budget), arithmetic f64.
//!
//! ```
//! use rosin::delay::DelayLine;
//! let mut d = DelayLine::new(16.0);
//! for n in 0..10 { d.push(n as f64); }
//! // The sample pushed 3.5 steps ago, between 6 and 7 (the last push was 9).
//! assert!((d.read(3.5) - 6.5).abs() < 1e-6);
//! ```

/// Smallest delay (samples) [`DelayLine::read`] accepts: the interpolator's newest tap is then one
/// sample old, so the read never needs the sample being computed.
pub const MIN_DELAY_SAMPLES: f64 = 2.0;

/// A precomputed fractional read position: the age of the newest tap and four Lagrange weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tap {
    newest: usize,
    h: [f64; 4],
}

impl Default for Tap {
    fn default() -> Self {
        Self {
            newest: 1,
            h: [0.0, 1.0, 0.0, 0.0],
        }
    }
}

impl Tap {
    /// |H(e^{iω})| of the interpolator at `w` rad/sample: third-order Lagrange loses a little at
    /// high frequencies away from integer delays (at a fraction of ½, 4 % at 0.38·π).
    pub fn magnitude(&self, w: f64) -> f64 {
        self.magnitude_at(&crate::reflection::Harmonics::of(w))
    }
    /// [`Tap::magnitude`] at the frequency of `h`.
    pub fn magnitude_at(&self, h: &crate::reflection::Harmonics) -> f64 {
        let (mut re, mut im) = (0.0, 0.0);
        for (k, c) in self.h.iter().enumerate() {
            re += c * h.cos[k];
            im -= c * h.sin[k];
        }
        (re * re + im * im).sqrt()
    }
}

/// Samples at the start of the ring kept again after its end, so that the interpolator's four
/// taps are always four neighbours in memory, one slice, even where they wrap.
const MIRROR: usize = 3;

/// A ring buffer of past samples: a power-of-two ring, followed by a copy of its first three
/// samples (`MIRROR`).
#[derive(Debug, Clone, PartialEq)]
pub struct DelayLine {
    buf: Vec<f32>,
    mask: usize,
    write: usize,
    /// [`DelayLine::max_delay`], kept: it bounds every retap, on every sample of a glide, and
    /// converting the ring's length to f64 there each time costs a dozen instructions.
    max_delay: f64,
}

impl DelayLine {
    /// A line that can delay by up to `max_delay_samples`. Allocates.
    pub fn new(max_delay_samples: f64) -> Self {
        let len =
            (max_delay_samples.max(MIN_DELAY_SAMPLES).ceil() as usize + 4).next_power_of_two();
        assert!(
            len <= 1 << 31,
            "a delay line of {max_delay_samples} samples is beyond any string's"
        );
        Self {
            buf: vec![0.0; len + MIRROR],
            mask: len - 1,
            write: 0,
            max_delay: (len - 3) as f64,
        }
    }

    /// Largest delay (samples) that can be read.
    pub fn max_delay(&self) -> f64 {
        self.max_delay
    }

    /// Memory held (bytes).
    pub fn bytes(&self) -> usize {
        self.buf.len() * std::mem::size_of::<f32>()
    }

    /// Appends one sample (tiny values flushed to zero).
    #[inline]
    pub fn push(&mut self, x: f64) {
        self.store(self.write, crate::flush(x) as f32);
        self.write = (self.write + 1) & self.mask;
    }

    /// Writes ring position `i` (< the ring's length), and its copy after the end if it has one.
    #[inline(always)]
    fn store(&mut self, i: usize, x: f32) {
        self.buf[i] = x;
        if i < MIRROR {
            self.buf[self.mask + 1 + i] = x;
        }
    }

    /// The signal `delay` samples in the past (1 = the last push), clamped to
    /// `[MIN_DELAY_SAMPLES, max_delay]`.
    #[inline]
    pub fn read(&self, delay: f64) -> f64 {
        self.read_tap(&self.tap(delay))
    }

    /// Precomputes the interpolator for `delay` (clamped as in [`DelayLine::read`]).
    #[inline]
    pub fn tap(&self, delay: f64) -> Tap {
        let delay = delay.clamp(MIN_DELAY_SAMPLES, self.max_delay);
        // The whole samples through i32, which x86-64 converts to and from f64 with one
        // conversion instruction each way and a saturation check of a few more (usize takes
        // about a dozen; a line is far shorter than 2³¹ samples): the same index and fraction,
        // on every sample of a glide.
        let whole = delay as i32;
        let a = delay - f64::from(whole);
        let i = whole as usize;
        let am1 = a - 1.0;
        let am2 = a - 2.0;
        let ap1 = a + 1.0;
        // Third-order Lagrange weights for the taps at delays i−1, i, i+1, i+2.
        Tap {
            newest: i - 1,
            h: [
                -a * am1 * am2 / 6.0,
                ap1 * am1 * am2 * 0.5,
                -ap1 * a * am2 * 0.5,
                ap1 * a * am1 / 6.0,
            ],
        }
    }

    /// Reads through a precomputed interpolator.
    #[inline(always)]
    pub fn read_tap(&self, tap: &Tap) -> f64 {
        // The oldest of the four taps; the other three follow it in memory (the mirror). Through
        // u32 (a ring is far shorter than 2³² samples), so that the compiler knows `oldest + 4`
        // cannot overflow and checks only the slice's end: two instructions fewer a read.
        let oldest = (self.write.wrapping_sub(tap.newest + 3) & self.mask) as u32 as usize;
        let x = &self.buf[oldest..oldest + 4];
        let x = |age: usize| x[3 - age] as f64;
        tap.h[0] * x(0) + tap.h[1] * x(1) + tap.h[2] * x(2) + tap.h[3] * x(3)
    }

    /// Adds `x` to the sample pushed `age` steps ago (1 = the last push); used to excite the
    /// string.
    pub fn add_at(&mut self, age: usize, x: f64) {
        let i = self.write.wrapping_sub(age) & self.mask;
        self.store(i, self.buf[i] + x as f32);
    }

    /// The sample pushed `age` steps ago (1 = the last push), without interpolation; used by a
    /// junction that acts inside the line (a touching finger, [`crate::touch`]).
    #[inline(always)]
    pub fn at(&self, age: usize) -> f64 {
        self.buf[self.write.wrapping_sub(age) & self.mask] as f64
    }

    /// Replaces the sample pushed `age` steps ago (tiny values flushed to zero, as
    /// [`DelayLine::push`] does).
    #[inline(always)]
    pub fn set_at(&mut self, age: usize, x: f64) {
        let i = self.write.wrapping_sub(age) & self.mask;
        self.store(i, crate::flush(x) as f32);
    }

    /// Zeroes the contents.
    pub fn clear(&mut self) {
        self.buf.fill(0.0);
        self.write = 0;
    }

    /// Whether every stored sample is finite.
    pub fn is_finite(&self) -> bool {
        self.buf.iter().all(|x| x.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every read, across many wraps of a short ring and with samples changed in place at the
    /// ring's start (whose copies the mirror holds), sees the samples a plain history holds.
    #[test]
    fn reads_across_the_wrap_match_a_plain_history() {
        let mut d = DelayLine::new(5.0);
        let ring = d.mask + 1;
        assert_eq!(ring, 16);
        let mut history: Vec<f32> = Vec::new();
        for n in 0..200 {
            let x = (n as f64 * 0.37).sin() + n as f64;
            d.push(x);
            history.push(x as f32);
            if n >= 8 && n % 7 == 3 {
                // Change the sample pushed 2 steps ago, and add to the one 5 steps ago.
                d.set_at(2, -x);
                let i = history.len() - 2;
                history[i] = -x as f32;
                d.add_at(5, 0.5);
                let i = history.len() - 5;
                history[i] += 0.5f32;
            }
            let max = d.max_delay();
            assert_eq!(max, (ring - 3) as f64);
            let mut delay = MIN_DELAY_SAMPLES;
            while delay <= max.min(history.len() as f64 - 2.0) {
                let tap = d.tap(delay);
                let at = |age: usize| history[history.len() - age] as f64;
                let i = tap.newest;
                let expected = tap.h[0] * at(i)
                    + tap.h[1] * at(i + 1)
                    + tap.h[2] * at(i + 2)
                    + tap.h[3] * at(i + 3);
                assert_eq!(d.read_tap(&tap), expected, "n {n}, delay {delay}");
                assert_eq!(d.at(i), at(i));
                delay += 0.75;
            }
        }
    }
}
