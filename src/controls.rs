//! Player controls of a voice and their per-sample ramps.
//!
//! Controls are set per block; each moves to its new value along a linear ramp of fixed length
//! ([`DEFAULT_RAMP_S`]), counted in internal samples, so the result does not depend on how the
//! host cuts its buffers. Non-finite values are ignored (the previous value is kept) and every
//! value is clamped to a safe range.

use crate::config::{BETA_MAX, BETA_MIN, F0_MAX_HZ, F0_MIN_HZ};

/// Largest bow force accepted (N).
pub const BOW_FORCE_MAX_N: f64 = 20.0;
/// Largest bow speed accepted (m/s), either direction.
pub const BOW_VELOCITY_MAX_M_PER_S: f64 = 5.0;
/// Ramp time of a control change (s): one 64-sample block at 48 kHz.
pub const DEFAULT_RAMP_S: f64 = 64.0 / 48_000.0;

/// What the player does with the bow and the finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controls {
    /// Normal bow force (N), ≥ 0, at most [`BOW_FORCE_MAX_N`].
    pub bow_force_n: f64,
    /// Bow velocity (m/s), signed: the sign is the bow direction (a bow change reverses it).
    pub bow_velocity_m_per_s: f64,
    /// Bow position: distance from the bridge as a fraction of the vibrating length, in
    /// [`BETA_MIN`, `BETA_MAX`].
    pub beta: f64,
    /// Sounding fundamental (Hz), 30–2000: the finger stops the string at the matching length.
    pub f0_hz: f64,
    /// Bow on the string. Off is the same as zero force.
    pub bow_on: bool,
}

impl Default for Controls {
    fn default() -> Self {
        Self {
            bow_force_n: 0.0,
            bow_velocity_m_per_s: 0.0,
            beta: 0.1,
            f0_hz: 146.8,
            bow_on: false,
        }
    }
}

impl Controls {
    /// Replaces non-finite fields by those of `previous` and clamps to the safe ranges.
    pub fn sanitized(&self, previous: &Controls) -> Controls {
        let pick = |x: f64, old: f64| if x.is_finite() { x } else { old };
        Controls {
            bow_force_n: pick(self.bow_force_n, previous.bow_force_n).clamp(0.0, BOW_FORCE_MAX_N),
            bow_velocity_m_per_s: pick(self.bow_velocity_m_per_s, previous.bow_velocity_m_per_s)
                .clamp(-BOW_VELOCITY_MAX_M_PER_S, BOW_VELOCITY_MAX_M_PER_S),
            beta: pick(self.beta, previous.beta).clamp(BETA_MIN, BETA_MAX),
            f0_hz: pick(self.f0_hz, previous.f0_hz).clamp(F0_MIN_HZ, F0_MAX_HZ),
            bow_on: self.bow_on,
        }
    }

    /// The force the bow actually applies (0 when lifted).
    pub fn effective_force_n(&self) -> f64 {
        if self.bow_on {
            self.bow_force_n
        } else {
            0.0
        }
    }
}

/// A value moving linearly to its target.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ramp {
    value: f64,
    target: f64,
    step: f64,
    remaining: u32,
}

impl Ramp {
    /// A ramp resting at `value`.
    pub fn new(value: f64) -> Self {
        Self {
            value,
            target: value,
            step: 0.0,
            remaining: 0,
        }
    }
    /// Heads for `target` over `len` steps (0 or 1 = jump).
    #[inline]
    pub fn set(&mut self, target: f64, len: u32) {
        if target == self.target {
            return;
        }
        self.target = target;
        if len <= 1 {
            self.jump(target);
        } else {
            self.step = (target - self.value) / len as f64;
            self.remaining = len;
        }
    }
    /// Jumps to `value`.
    pub fn jump(&mut self, value: f64) {
        *self = Self::new(value);
    }
    /// Advances one step and returns the new value.
    #[inline]
    pub fn advance(&mut self) -> f64 {
        if self.remaining > 0 {
            self.remaining -= 1;
            self.value = if self.remaining == 0 {
                self.target
            } else {
                self.value + self.step
            };
        }
        self.value
    }
    /// Current value.
    #[inline]
    pub fn value(&self) -> f64 {
        self.value
    }
    /// Change per step while moving (0 at rest).
    #[inline]
    pub fn step(&self) -> f64 {
        if self.remaining > 0 {
            self.step
        } else {
            0.0
        }
    }
    /// Whether the value is still moving.
    #[inline]
    pub fn is_moving(&self) -> bool {
        self.remaining > 0
    }
}
