//! The automatic bow stroke: a level in [0, 1] that scales bow force and bow speed, rising
//! linearly over the attack and falling linearly over the release.
//!
//! ```
//! use rosin_plugin::envelope::BowEnvelope;
//! let mut env = BowEnvelope::default();
//! env.start(0.1);
//! env.advance(0.05);
//! assert!((env.level() - 0.5).abs() < 1e-12);
//! env.release(0.1);
//! env.advance(1.0);
//! assert!(env.is_off());
//! ```

/// Where the stroke is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    /// Bow lifted, level 0.
    Off,
    /// Rising at this rate (1/s).
    Attack(f64),
    /// Full level while the note is held.
    Hold,
    /// Falling at this rate (1/s).
    Release(f64),
}

/// The stroke of one voice. No allocation; times in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BowEnvelope {
    level: f64,
    stage: Stage,
}

impl Default for BowEnvelope {
    fn default() -> Self {
        Self {
            level: 0.0,
            stage: Stage::Off,
        }
    }
}

/// Rate (1/s) that covers the full range in `time_s`, or `None` for a jump.
fn rate(time_s: f64) -> Option<f64> {
    (time_s.is_finite() && time_s > 0.0).then(|| 1.0 / time_s)
}

impl BowEnvelope {
    /// Starts a stroke from the current level, reaching full level `attack_s` after a start
    /// from rest (0 or non-finite: at once).
    pub fn start(&mut self, attack_s: f64) {
        match rate(attack_s) {
            Some(r) if self.level < 1.0 => self.stage = Stage::Attack(r),
            _ => {
                self.level = 1.0;
                self.stage = Stage::Hold;
            }
        }
    }

    /// Lifts the bow: the level falls to 0 in `release_s` from full level (0 or non-finite: at
    /// once).
    pub fn release(&mut self, release_s: f64) {
        match rate(release_s) {
            Some(r) if self.level > 0.0 => self.stage = Stage::Release(r),
            _ => {
                self.level = 0.0;
                self.stage = Stage::Off;
            }
        }
    }

    /// Advances by `dt_s` seconds and returns the new level.
    pub fn advance(&mut self, dt_s: f64) -> f64 {
        let dt = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        match self.stage {
            Stage::Attack(r) => {
                self.level += r * dt;
                if self.level >= 1.0 {
                    self.level = 1.0;
                    self.stage = Stage::Hold;
                }
            }
            Stage::Release(r) => {
                self.level -= r * dt;
                if self.level <= 0.0 {
                    self.level = 0.0;
                    self.stage = Stage::Off;
                }
            }
            Stage::Off | Stage::Hold => {}
        }
        self.level
    }

    /// Current level in [0, 1].
    pub fn level(&self) -> f64 {
        self.level
    }

    /// Whether the bow is lifted (released to 0 or never started).
    pub fn is_off(&self) -> bool {
        self.stage == Stage::Off
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attack_hold_release() {
        let mut e = BowEnvelope::default();
        assert!(e.is_off());
        e.start(0.2);
        assert!(!e.is_off());
        e.advance(0.1);
        assert!((e.level() - 0.5).abs() < 1e-12);
        e.advance(0.5);
        assert_eq!(e.level(), 1.0);
        e.release(0.4);
        e.advance(0.2);
        assert!((e.level() - 0.5).abs() < 1e-12);
        // A new stroke during the release rises from where it is.
        e.start(0.2);
        e.advance(0.05);
        assert!((e.level() - 0.75).abs() < 1e-12);
        e.release(0.0);
        assert!(e.is_off());
        assert_eq!(e.level(), 0.0);
    }

    #[test]
    fn zero_and_bad_times_jump() {
        let mut e = BowEnvelope::default();
        e.start(f64::NAN);
        assert_eq!(e.level(), 1.0);
        e.advance(f64::INFINITY);
        assert_eq!(e.level(), 1.0);
        e.release(-1.0);
        assert!(e.is_off());
    }
}
