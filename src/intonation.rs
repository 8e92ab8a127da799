//! Playing in tune by ear: the pitch a bowed note actually sounds, measured from its stick-slip
//! cycle, and the slow correction a player's finger makes to bring it to the note.
//!
//! A bowed string sounds slightly flat of the frequency its length and tension give, more so at
//! high bow force and small β: the sticking bow holds the Helmholtz corner back at each pass
//! (the "flattening effect"; McIntyre, Schumacher & Woodhouse 1983; Schoonderwaldt 2009 measured
//! it on a bowing machine). Rosin's strings show it too: at the plugin's default bowing the open
//! strings sound 7–11 cents flat and the top notes up to 26 (measured, `plugin/tests/instruments.rs`
//! with the correction off). A player does not hear a flat note and leave it: they tune the open
//! strings while bowing them and place the finger by ear, within a few tenths of a second. The
//! instruments do the same with [`Ear`]; the research commands (`rosin waveforms`,
//! `rosin schelleng`) never use it, so the paper's string keeps its flattening.
//!
//! **Measuring the pitch.** In Helmholtz motion the string slips under the bow once per period;
//! [`SlipPeriodMeter`] counts internal samples between slip onsets (stick → slip) over windows of
//! [`WINDOW_S`] (longer for a low note: at least [`WINDOW_INTERVALS`] periods). Only main slips
//! count: a slip shorter than half the longest of the previous window (at most a period) is a
//! secondary slip or a ripple, not the Helmholtz corner's pass. A window's period is the time from its first onset to its last over the number of
//! intervals, so its resolution is one sample over the number of periods in it (a 1.3 kHz note at
//! 96 kHz: 33 periods, 0.7 cent). The window counts only if the motion is periodic: one slip per
//! period (at least [`MIN_INTERVALS`] intervals, all within [`SPREAD`] of their mean, plus one
//! sample of onset jitter), or a pattern of two or three slips that repeats (multiple slipping
//! still has a pitch; light, fast bowing falls into it). Anything else (the attack, raucous
//! motion, a pizzicato with the bow off) gives no reading and leaves the correction alone.
//!
//! **Correcting.** [`Ear::hear`] takes each reading against the period the note should have and
//! moves the correction by [`GAIN`] of the error in cents, within ±[`MAX_CENTS`]; errors over
//! [`CAPTURE_CENTS`] are not this note (a glide in progress, a different motion) and are ignored.
//! Each reading is taken under the correction of the one before it (the correction moves at a
//! control update, a window lasts many), so the error falls to 1 − [`GAIN`] of itself per window:
//! with windows of 25 ms (or five periods of a low note) a 10-cent error is under 0.1 cent after
//! three windows, 0.1 s on a D3.

use crate::bow::ContactState;

/// Length of a measuring window (s).
pub const WINDOW_S: f64 = 0.025;
/// Fewest slip intervals in a window for a reading.
pub const MIN_INTERVALS: u32 = 4;
/// Slip intervals a window waits for (past [`WINDOW_S`]) before it closes.
pub const WINDOW_INTERVALS: u32 = 5;
/// Longest window, in [`WINDOW_S`].
pub const MAX_WINDOWS: u32 = 8;
/// Most slips per period the meter recognises as a repeating pattern.
pub const MAX_PATTERN: usize = 3;
/// Fewest periods of a pattern of two or more slips for a reading.
pub const MIN_PERIODS: usize = 3;
/// Intervals of a window kept for the pattern (the rest still count toward closing it).
const RECORDED: usize = 64;
/// Largest spread of the intervals in a window, as a fraction of their mean, for a reading.
/// Vibrato of ±20 cents moves the period by ±1.2 %.
pub const SPREAD: f64 = 0.03;
/// Share of the measured error corrected per reading.
pub const GAIN: f64 = 0.85;
/// Largest correction (cents).
pub const MAX_CENTS: f64 = 30.0;
/// Largest error (cents) taken as this note's.
pub const CAPTURE_CENTS: f64 = 60.0;

/// Cents per octave.
const CENTS_PER_OCTAVE: f64 = 1200.0;

/// The period of the stick-slip cycle, window by window (see the module docs). No allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct SlipPeriodMeter {
    window: u32,
    elapsed: u32,
    /// Samples seen.
    now: u64,
    sliding: bool,
    /// When the slip in progress began.
    slip_start: u64,
    /// When the last main slip began, `None` before the first (or after the bow lifted).
    last_onset: Option<u64>,
    /// A slip at least half this long (samples) is a main slip: the previous window's longest.
    main_slip: u64,
    longest_slip: u64,
    intervals: u32,
    /// The first [`RECORDED`] intervals of the window (samples).
    recorded: [u32; RECORDED],
    /// The smallest interval of the window.
    min: u64,
    reading: Option<f64>,
}

impl SlipPeriodMeter {
    /// A meter at `sample_rate_hz` (the rate the contact states come at).
    pub fn new(sample_rate_hz: f64) -> Self {
        let window = (WINDOW_S * sample_rate_hz)
            .round()
            .clamp(1.0, f64::from(u32::MAX)) as u32;
        Self {
            window,
            elapsed: 0,
            now: 0,
            sliding: false,
            slip_start: 0,
            last_onset: None,
            main_slip: 0,
            longest_slip: 0,
            intervals: 0,
            recorded: [0; RECORDED],
            min: u64::MAX,
            reading: None,
        }
    }

    /// Back to no reading, no slip seen.
    pub fn reset(&mut self) {
        let window = self.window;
        *self = Self {
            window,
            ..Self::new(1.0)
        };
    }

    /// One sample's contact state.
    #[inline]
    pub fn observe(&mut self, contact: ContactState) {
        let sliding = matches!(contact, ContactState::Slip | ContactState::NotConverged);
        if contact == ContactState::Lifted {
            self.last_onset = None;
        } else if sliding && !self.sliding {
            self.slip_start = self.now;
        } else if !sliding && self.sliding {
            self.slip_ended();
        }
        self.sliding = sliding;
        self.now += 1;
        self.elapsed += 1;
        // A window is long enough once it holds [`WINDOW_INTERVALS`] periods (a low note's take
        // longer than [`WINDOW_S`]), or [`MAX_WINDOWS`] windows pass without them.
        if self.elapsed >= self.window
            && (self.intervals >= WINDOW_INTERVALS || self.elapsed >= MAX_WINDOWS * self.window)
        {
            self.close_window();
        }
    }

    /// A slip has ended: if it was a main slip (not a brief secondary one), its onset ends a
    /// period.
    fn slip_ended(&mut self) {
        let duration = self.now - self.slip_start;
        self.longest_slip = self.longest_slip.max(duration);
        if 2 * duration < self.main_slip {
            return;
        }
        if let Some(last) = self.last_onset {
            let interval = self.slip_start - last;
            if let Some(slot) = self.recorded.get_mut(self.intervals as usize) {
                *slot = u32::try_from(interval).unwrap_or(u32::MAX);
            }
            self.intervals += 1;
            self.min = self.min.min(interval);
        }
        self.last_onset = Some(self.slip_start);
    }

    fn close_window(&mut self) {
        if self.intervals >= MIN_INTERVALS {
            let n = (self.intervals as usize).min(RECORDED);
            self.reading = period_of(&self.recorded[..n]).or(self.reading);
        }
        // No slip lasts longer than a period: the attack's long sliding does not set the bar.
        self.main_slip = if self.intervals > 0 {
            self.longest_slip.min(self.min)
        } else {
            0
        };
        self.longest_slip = 0;
        self.elapsed = 0;
        self.intervals = 0;
        self.min = u64::MAX;
    }

    /// The period (samples) of the last window that gave a reading since the last call.
    pub fn take(&mut self) -> Option<f64> {
        self.reading.take()
    }
}

/// The period of a window's slip intervals: the smallest pattern of `k` ≤ [`MAX_PATTERN`]
/// intervals that repeats (every sum of `k` consecutive intervals, at least [`MIN_PERIODS`] of
/// them, within [`SPREAD`] of their mean, plus one sample of jitter per slip), as the mean of
/// those sums; `None` if there is none. One slip per period is `k` = 1; a periodic motion with
/// two or three slips per period (multiple slipping) still has a pitch, its period.
fn period_of(intervals: &[u32]) -> Option<f64> {
    (1..=MAX_PATTERN).find_map(|k| {
        let sums = || {
            intervals
                .chunks_exact(k)
                .map(|c| c.iter().map(|&x| f64::from(x)).sum::<f64>())
        };
        let groups = intervals.len() / k;
        let needed = if k == 1 {
            MIN_INTERVALS as usize
        } else {
            MIN_PERIODS
        };
        if groups < needed {
            return None;
        }
        let mean = sums().sum::<f64>() / groups as f64;
        let (lo, hi) = sums().fold((f64::INFINITY, 0.0f64), |(lo, hi), s| {
            (lo.min(s), hi.max(s))
        });
        (hi - lo <= SPREAD * mean + k as f64).then_some(mean)
    })
}

/// A player's ear: the pitch correction (cents) that brings the bowed note to its target.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ear {
    cents: f64,
    /// Sum of log2 of the note's frequency at each [`Ear::aim`] since the last reading, and
    /// their number.
    aim_sum: f64,
    aims: u32,
}

impl Ear {
    /// The correction now (cents, positive sharpens).
    pub fn cents(&self) -> f64 {
        self.cents
    }

    /// The factor on the stopped frequency.
    pub fn factor(&self) -> f64 {
        (self.cents / CENTS_PER_OCTAVE).exp2()
    }

    /// Forgets the correction (a new note).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The note's frequency now (Hz, before the correction), at every control update: a
    /// reading is compared with the mean over its window, so that vibrato and glides, which the
    /// reading averages, do not read as errors.
    pub fn aim(&mut self, note_hz: f64) {
        if note_hz > 0.0 && note_hz.is_finite() {
            self.aim_sum += note_hz.log2();
            self.aims += 1;
        }
    }

    /// Takes a reading of the sounding period (`period_samples` at `sample_rate_hz`) against
    /// the note's mean frequency since the last reading.
    pub fn hear(&mut self, period_samples: f64, sample_rate_hz: f64) {
        if self.aims == 0 {
            return;
        }
        let note_hz = (self.aim_sum / f64::from(self.aims)).exp2();
        self.aim_sum = 0.0;
        self.aims = 0;
        let sounding_hz = sample_rate_hz / period_samples;
        // Positive when the note sounds flat: the correction sharpens.
        let error = CENTS_PER_OCTAVE * (note_hz / sounding_hz).log2();
        if error.is_finite() && error.abs() <= CAPTURE_CENTS {
            self.cents = (self.cents + GAIN * error).clamp(-MAX_CENTS, MAX_CENTS);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feeds `periods` of one slip of `slip` samples per `period` samples.
    fn feed(m: &mut SlipPeriodMeter, periods: usize, period: impl Fn(usize) -> u32, slip: u32) {
        for k in 0..periods {
            for i in 0..period(k) {
                m.observe(if i < slip {
                    ContactState::Slip
                } else {
                    ContactState::Stick
                });
            }
        }
    }

    #[test]
    fn a_steady_cycle_reads_its_period_and_irregular_motion_none() {
        // 1 kHz at 48 kHz: a window holds 2400 samples; periods of 48 and 49 alternate.
        let mut m = SlipPeriodMeter::new(48_000.0);
        feed(&mut m, 100, |k| 48 + (k % 2) as u32, 5);
        let p = m.take().expect("a reading");
        assert!((p - 48.5).abs() < 0.05, "{p}");
        assert_eq!(m.take(), None, "taken");
        // Two slips of equal length per period of 100, 40 and 60 apart: the period is 100.
        let mut m = SlipPeriodMeter::new(48_000.0);
        feed(&mut m, 100, |k| if k % 2 == 0 { 40 } else { 60 }, 5);
        let p = m.take().expect("a reading");
        assert!((p - 100.0).abs() < 0.05, "{p}");
        // Intervals with no pattern: no reading.
        let mut m = SlipPeriodMeter::new(48_000.0);
        feed(&mut m, 100, |k| 40 + ((k * 37) % 23) as u32, 5);
        assert_eq!(m.take(), None);
        // The bow lifted: nothing.
        let mut m = SlipPeriodMeter::new(48_000.0);
        for _ in 0..10_000 {
            m.observe(ContactState::Lifted);
        }
        assert_eq!(m.take(), None);
    }

    #[test]
    fn the_ear_converges_on_the_note_and_ignores_other_pitches() {
        let mut ear = Ear::default();
        let rate = 96_000.0;
        // The string sounds 10 cents flat of its stopped frequency; the note has vibrato of
        // ±20 cents, which the reading averages.
        let note = 440.0;
        let flat = (10.0 / CENTS_PER_OCTAVE).exp2();
        for _ in 0..6 {
            for i in 0..64 {
                let phase = std::f64::consts::TAU * f64::from(i) / 64.0;
                ear.aim(note * (20.0 * phase.sin() / CENTS_PER_OCTAVE).exp2());
            }
            let sounding_period = rate / note * flat / ear.factor();
            ear.hear(sounding_period, rate);
        }
        assert!((ear.cents() - 10.0).abs() < 0.1, "{}", ear.cents());
        // A reading a semitone off is another note: ignored; so is one with no aim.
        let before = ear.cents();
        ear.aim(note);
        ear.hear(rate / note * 1.06, rate);
        assert_eq!(ear.cents(), before);
        ear.hear(rate / note * 1.01, rate);
        assert_eq!(ear.cents(), before);
        ear.reset();
        assert_eq!(ear.cents(), 0.0);
    }
}
