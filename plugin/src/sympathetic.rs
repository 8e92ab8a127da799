//! Sympathetic strings: the open strings of the instrument that are not being played ring when
//! the bridge moves, so that a bowed note excites the open strings that share its partials (a D4
//! bowed on the cello's A string sets the open D ringing).
//!
//! The bowed strings drive the bridge and the bridge drives every other string at its end. Each
//! unplayed string is modelled as what it is at its bridge end for small motion: a lossy
//! transmission line, i.e. a delay loop of one period of its open pitch with the string's own
//! constant-Q loss ([`rosin::reflection::design_loss`] with the string preset's Q, so it rings as
//! long as the real string), fed by the bridge force of the bowed voices times a coupling, and
//! adding its own bridge force back to the output. Its partials are harmonic (the open string's
//! slight stiffness stretch is left out) and the loop is tuned to the open pitch including its
//! filter's phase delay. The coupling is a parameter (`Sympathetic`, 0 to 1): the share of the
//! bridge force that reaches the other strings, small on a real instrument because the bridge
//! is far stiffer than the strings (Woodhouse, "The acoustics of the violin: a review", 2014:
//! the bridge admittance is a few hundredths of the strings' 1/Z0). A string that is being
//! played, or that the bow stopped, does not ring open: its loop is damped while any voice
//! sounds on it.
//!
//! One loop per string, per plugin instance, at the host rate: two reads, a one-pole filter and a
//! write per sample each (not benchmarked on its own yet; a bowed voice runs a whole waveguide
//! with its friction solve at two to four times the host rate). Nothing allocates after
//! [`Sympathetic::new`]: [`Sympathetic::tune`] retunes the loops for new strings in place.

use rosin::config::F0_MIN_HZ;
use rosin::instrument::Instrument;
use rosin::reflection::{design_loss, OnePole, OnePoleState};

/// Most open strings.
pub const MAX_STRINGS: usize = crate::voices::MAX_STRINGS;
/// At full coupling, a partial of the bowed note that falls exactly on an open string's
/// fundamental makes that string ring, once steady, at this share of the partial's level \[D\]:
/// a loop of quality factor Q gains about Q/π at its fundamental, so the drive is this share ×
/// π/Q, and the ring's level does not depend on how long the string rings. Its n-th partial,
/// losing n times as much per period (constant Q), rings at about 1/n of that. (The share is a
/// judgement \[T\]: clearly audible, well below the bowed note, as on a real instrument.)
pub const FULL_RING_SHARE: f64 = 0.5;
/// Loop gain per period of a string that is being played (its open ring dies in a few periods).
const DAMPED_GAIN: f64 = 0.2;

/// One open string's loop.
#[derive(Debug, Clone)]
struct Loop {
    /// Circular delay buffer (host samples).
    buffer: Vec<f32>,
    /// Write position.
    pos: usize,
    /// Integer part of the delay (samples) and its fraction.
    whole: usize,
    frac: f64,
    /// Constant-Q loss per round trip.
    loss: OnePole,
    state: OnePoleState,
    /// Whether the string is in the instrument.
    on: bool,
    /// Drive per unit of coupling: [`FULL_RING_SHARE`] · π / Q.
    drive_gain: f64,
}

impl Loop {
    fn new(capacity: usize) -> Self {
        Self {
            buffer: vec![0.0; capacity],
            pos: 0,
            whole: 1,
            frac: 0.0,
            loss: OnePole::default(),
            state: OnePoleState::default(),
            on: false,
            drive_gain: 0.0,
        }
    }

    /// Tunes the loop to `f0_hz` with quality factor `q` at `fs` Hz.
    fn tune(&mut self, f0_hz: f64, q: f64, fs: f64) {
        self.loss = design_loss(1.0 / f0_hz, q, f0_hz, fs, |_| 1.0);
        let w0 = std::f64::consts::TAU * f0_hz / fs;
        // The loop is delay + loss filter + the linear interpolation's half-sample lag.
        let delay = (fs / f0_hz - self.loss.phase_delay(w0)).max(2.0);
        let max = (self.buffer.len() - 2) as f64;
        let delay = delay.min(max);
        self.whole = delay.floor() as usize;
        self.frac = delay - delay.floor();
        self.drive_gain = FULL_RING_SHARE * std::f64::consts::PI / q;
        self.on = true;
    }

    fn clear(&mut self) {
        self.buffer.fill(0.0);
        self.state = OnePoleState::default();
        self.pos = 0;
    }

    /// One sample: the drive in, the string's bridge force out.
    #[inline]
    fn tick(&mut self, drive: f64, damped: bool) -> f64 {
        let n = self.buffer.len();
        // `k` samples back from the write position (k < n), without a division.
        let back = |k: usize| {
            if self.pos >= k {
                self.pos - k
            } else {
                self.pos + n - k
            }
        };
        let read = |k: usize| f64::from(self.buffer[back(k)]);
        // Linear interpolation between the two samples around the delay.
        let delayed = (1.0 - self.frac) * read(self.whole) + self.frac * read(self.whole + 1);
        let mut fed = self.state.tick(&self.loss, delayed);
        if damped {
            fed *= DAMPED_GAIN;
        }
        let y = (fed + drive * self.drive_gain) as f32;
        // Flushed on the way in: the loop never holds a subnormal.
        self.buffer[self.pos] = if y.abs() < 1e-30 { 0.0 } else { y };
        self.pos = if self.pos + 1 == n { 0 } else { self.pos + 1 };
        fed
    }
}

/// The open strings of one plugin instance.
#[derive(Debug, Clone)]
pub struct Sympathetic {
    loops: Vec<Loop>,
    fs: f64,
    /// Whether the last block's ring was above [`SILENT`].
    ringing: bool,
    /// Whether the ring has fallen below [`SILENT`] and not been cleared yet.
    faded: bool,
}

/// A ring below this (N of bridge force: −80 dB re 1 N, as the voices' own silence after the
/// default gain) is silence: once no string is played, the loops are cleared there, so the
/// output ends in exact silence as the voices' does.
const SILENT: f64 = 1e-4;

impl Sympathetic {
    /// Loops for up to [`MAX_STRINGS`] strings down to [`F0_MIN_HZ`] at `fs` Hz, silent and
    /// untuned. Allocates.
    pub fn new(fs: f64) -> Self {
        let capacity = (fs / F0_MIN_HZ).ceil() as usize + 4;
        Self {
            loops: (0..MAX_STRINGS).map(|_| Loop::new(capacity)).collect(),
            fs,
            ringing: false,
            faded: false,
        }
    }

    /// Retunes the loops to `instrument`'s open strings and silences them. No allocation.
    pub fn tune(&mut self, instrument: &Instrument) {
        self.ringing = false;
        self.faded = false;
        for (k, l) in self.loops.iter_mut().enumerate() {
            l.clear();
            l.on = false;
            if let Some(s) = instrument.strings.get(k) {
                l.tune(s.open_hz(), s.preset.string.q_transverse, self.fs);
            }
        }
        // A lone string has no other strings to excite.
        if instrument.strings.len() < 2 {
            for l in &mut self.loops {
                l.on = false;
            }
        }
    }

    /// Silences every loop. No allocation.
    pub fn reset(&mut self) {
        for l in &mut self.loops {
            l.clear();
        }
        self.ringing = false;
        self.faded = false;
    }

    /// Whether the open strings still ring (as of the last block).
    pub fn is_ringing(&self) -> bool {
        self.ringing
    }

    /// Adds the open strings' sound to `mix` (the bowed voices' bridge force), each driven by
    /// `mix` × `coupling` (0–1, see [`FULL_RING_SHARE`]); `played(k)` tells whether string `k`
    /// has a voice sounding (then its open ring is damped). No allocation.
    pub fn process(&mut self, mix: &mut [f32], coupling: f64, played: impl Fn(usize) -> bool) {
        let c = if coupling.is_finite() {
            coupling.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut damped = [false; MAX_STRINGS];
        for (k, d) in damped.iter_mut().enumerate() {
            *d = played(k);
        }
        if !self.loops.iter().any(|l| l.on) {
            return;
        }
        let mut loudest = 0.0f64;
        for x in mix.iter_mut() {
            let drive = f64::from(*x) * c;
            let mut ring = 0.0;
            for (l, &d) in self.loops.iter_mut().zip(&damped) {
                if l.on {
                    ring += l.tick(drive, d);
                }
            }
            loudest = loudest.max(ring.abs());
            *x += ring as f32;
        }
        let was_ringing = self.ringing;
        self.ringing = loudest > SILENT;
        self.faded = (self.faded || was_ringing) && !self.ringing;
        if self.faded && !damped.iter().any(|&d| d) {
            // The ring has faded out and no string is played (a string that was, when the ring
            // fell below silence, has stopped since): cleared once (a clear is a few thousand
            // writes), until it rings and fades again.
            for l in &mut self.loops {
                l.clear();
            }
            self.faded = false;
        }
        for l in &mut self.loops {
            l.state.flush_states();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::InstrumentChoice;

    const FS: f64 = 48_000.0;

    fn cello() -> Sympathetic {
        let mut s = Sympathetic::new(FS);
        s.tune(&crate::strings::instrument(InstrumentChoice::Cello).unwrap());
        s
    }

    /// `seconds` of a sine at `hz` (amplitude 0.1), then `tail` seconds of silence, through the
    /// open strings; returns the added sound (output minus input).
    fn ring(s: &mut Sympathetic, hz: f64, seconds: f64, tail: f64, played: usize) -> Vec<f32> {
        let n = (seconds * FS) as usize;
        let total = n + (tail * FS) as usize;
        let mut out = Vec::with_capacity(total);
        for start in (0..total).step_by(64) {
            let len = 64.min(total - start);
            let input: Vec<f32> = (start..start + len)
                .map(|i| {
                    if i < n {
                        (0.1 * (std::f64::consts::TAU * hz * i as f64 / FS).sin()) as f32
                    } else {
                        0.0
                    }
                })
                .collect();
            let mut mix = input.clone();
            s.process(&mut mix, 1.0, |k| k == played);
            out.extend(mix.iter().zip(&input).map(|(y, x)| y - x));
        }
        out
    }

    #[test]
    fn the_ring_ends_in_silence_once_the_last_played_string_stops() {
        // The ring fades below silence while the D string is still played; it is cleared once
        // that string stops, not left to decay for ever.
        let mut s = cello();
        let held = ring(&mut s, 293.66, 1.0, 20.0, 2);
        assert!(held[held.len() - 64..].iter().any(|&y| y != 0.0));
        assert!(!s.is_ringing());
        // Cleared after the first block without a played string.
        let after = ring(&mut s, 0.0, 0.0, 0.01, usize::MAX);
        assert!(
            after[64..].iter().all(|&y| y == 0.0),
            "{:e}",
            after[after.len() - 1]
        );
        // And rings again when driven.
        let again = ring(&mut s, 293.66, 0.5, 0.0, usize::MAX);
        assert!(rms(&again) > 1e-3);
    }

    fn rms(x: &[f32]) -> f64 {
        (x.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn a_bowed_partial_on_an_open_string_sets_it_ringing_in_tune() {
        // D4 (293.66 Hz): the open D string's second partial. It keeps ringing after the drive.
        let mut s = cello();
        let out = ring(&mut s, 293.66, 1.0, 1.0, usize::MAX);
        let after = &out[(1.1 * FS) as usize..(1.6 * FS) as usize];
        let unrelated = ring(&mut cello(), 277.18, 1.0, 1.0, usize::MAX);
        let after_unrelated = &unrelated[(1.1 * FS) as usize..(1.6 * FS) as usize];
        assert!(
            rms(after) > 10.0 * rms(after_unrelated),
            "D4 rings the open strings ({:.2e}), C#4 hardly ({:.2e})",
            rms(after),
            rms(after_unrelated)
        );
        // The ring sits below the drive (0.1 peak, 0.071 rms), as on an instrument.
        assert!(rms(after) < 0.05, "{}", rms(after));
        // Its pitch is the open D's second partial: count zero crossings over 0.5 s.
        let crossings = after
            .windows(2)
            .filter(|w| w[0] <= 0.0 && w[1] > 0.0)
            .count();
        let hz = crossings as f64 / 0.5;
        assert!((hz - 293.6).abs() < 4.0, "{hz} Hz");
    }

    #[test]
    fn a_played_string_does_not_ring_open_and_no_coupling_changes_nothing() {
        // The D string played (index 2): D3 drives only the others, whose partials miss it
        // (the G's third partial is 294 Hz, though: D4 still rings the G string a little).
        let free = rms(&ring(&mut cello(), 146.83, 1.0, 0.5, usize::MAX)[(1.1 * FS) as usize..]);
        let played = rms(&ring(&mut cello(), 146.83, 1.0, 0.5, 2)[(1.1 * FS) as usize..]);
        assert!(played < 0.2 * free, "played {played:.2e}, free {free:.2e}");
        let mut s = cello();
        let mut mix: Vec<f32> = (0..4096).map(|i| (i as f32 * 0.01).sin()).collect();
        let before = mix.clone();
        s.process(&mut mix, 0.0, |_| false);
        assert!(mix.iter().zip(&before).all(|(a, b)| a == b));
        // A single string has no others.
        let mut lone = Sympathetic::new(FS);
        lone.tune(&crate::strings::instrument(InstrumentChoice::CelloD).unwrap());
        lone.process(&mut mix, 1.0, |_| false);
        assert!(mix.iter().zip(&before).all(|(a, b)| a == b));
    }
}
