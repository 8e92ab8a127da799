//! Pizzicato: the string pulled aside by a finger and let go, so that it starts from the finger's
//! displaced shape at rest and rings down with its own losses.
//!
//! **The released shape.** Outside the finger the string is straight (a string under tension
//! carries no load there), inside it the finger's contact pressure `q(x)` bends it,
//! `T·y'' = −q(x)` (static equilibrium). So the shape is the triangle with its apex at the pluck
//! point `p·L` convolved with the normalised pressure distribution. The distribution is a raised
//! cosine over the finger's width `w` \[E\] (the smooth, compact shape commonly used for
//! excitations in finite-difference string models, Bilbao, *Numerical Sound Synthesis*, 2009
//! \[S\]). The displacement under the finger's centre is the [`Pluck::displacement_m`] asked for;
//! the straight parts aim at a slightly higher apex, `A = d/(1 − m·(w/L)/(p(1−p)))` with
//! `m = 1/8 − 1/(2π²)`, the raised cosine's half first moment \[D\].
//!
//! **Its sound.** Mode `n` starts with displacement amplitude
//! `a_n ∝ sin(nπp)/(n²·p(1−p)) · K(n·w/(2L))`, `K(x) = sin(πx)/(πx·(1 − x²))` the raised cosine's
//! transform \[D\]: the partials with a node at the pluck point are missing (Fletcher & Rossing,
//! *The Physics of Musical Instruments*, ch. 2, the plucked string \[S\]), and the finger's width
//! rolls the spectrum off, −6 dB at `x = 1`, i.e. at the frequency `c/w` (c the transverse wave
//! speed; 20 kHz for a 10 mm fingertip on the cello D, 5 kHz for 40 mm) \[D\]. The string's own
//! band limit ([`crate::config::StringConfig::band_limit_hz`], default 12 kHz, a wavelength
//! `c/12 kHz` = 1.8 cm on the cello D) smooths anything narrower.
//!
//! **In wave variables.** Released from rest, each of d'Alembert's travelling waves carries half
//! the displacement, `y = y0(x−ct)/2 + y0(x+ct)/2` (J. O. Smith, *Physical Audio Signal
//! Processing*, "The Ideal Plucked String" \[P\]); the waveguide carries velocity waves, so the
//! wave going toward the bridge is `+(c/2)·y0'(x)` and the one going toward the finger
//! `−(c/2)·y0'(x)` (they cancel: the string is at rest). With the fixed ends' images (the slope
//! extended evenly about both ends) the wave arriving at the bow `s` seconds after release is
//! `−(c/2)·y0'(βL − cs)` from the bridge side and `+(c/2)·y0'(βL + cs)` from the finger side, for
//! every `s` \[D\]. Each segment's round-trip line holds, at each age, the wave that will arrive
//! after the rest of the round trip, stored before the end's sign inversion
//! ([`crate::waveguide`]); the part already past the line's read point, inside the reflection
//! filters, enters as the state those filters would hold had it always been arriving (a fresh
//! copy of them run over it, its state added to theirs).
//!
//! **Where the losses act.** The waveguide lumps each segment's loss and stiffness dispersion at
//! its end. For a standing motion that does not matter (every wave crosses whole segments), but a
//! wave released next to the bow would reach it through the whole segment's filters where on the
//! string it travels a few millimetres, and the pluck's notches (the missing partials) fill in:
//! with everything in the lines, a pluck at ⅕ of the cello D with the bow split at β = 0.1 leaves
//! the 10th partial only 13 dB below the 11th, and with the split near the pluck point even the
//! 5th only 18 dB below the 6th \[X\]. So the wave arriving at `s` is split: the share `s/T`
//! (T the segment's round trip) goes through the line and its filters, the rest is added straight
//! to the wave arriving at the bow at `s` ([`PluckWaves`]). To first order in the loss and
//! dispersion each part of the shape then meets the share of them that its path covers, as on a
//! string whose losses are spread along it, and the notches are 35–50 dB deep whatever β \[X\].
//! With a finger touching the string ([`crate::touch`]) the finger side's direct share ends at
//! the finger, so every wave from beyond it crosses the finger's junction. Everything is added
//! to what the string already does (the string without the bow is linear), so a re-pluck adds to
//! the motion.
//!
//! **Torsion.** The finger pulls the string sideways through its axis, which applies no torque;
//! the torsional segments are left as they are \[E\].
//!
//! **Rate independence.** The shape is sampled from this continuous description at every internal
//! rate. A finger narrower than [`PLUCK_MIN_WIDTH_SAMPLES`] samples of wave travel (2·c/fs, 8.4 mm
//! for the cello D at 48 kHz, 2.1 mm at 192 kHz) is rendered at that width, which keeps the sampled
//! shape smooth and puts its roll-off (−6 dB at `c/w` = fs/2) above the band limit.
//!
//! ```
//! use rosin::pluck::{Pluck, PluckShape};
//! let pluck = Pluck { position: 0.2, displacement_m: 0.002, finger_width_m: 0.01 };
//! let shape = PluckShape::new(&pluck, 0.69, 0.0).unwrap();
//! assert!((shape.displacement_m(0.2) - 0.002).abs() < 1e-12); // under the finger
//! assert!(shape.displacement_m(0.0).abs() < 1e-15 && shape.displacement_m(1.0).abs() < 1e-15);
//! ```

use std::f64::consts::PI;

/// Smallest distance of the pluck point from either end (fraction of the vibrating length).
pub const PLUCK_POSITION_MIN: f64 = 0.005;
/// Largest displacement magnitude accepted (m): the string's clearance above a fingerboard is a
/// few millimetres.
pub const PLUCK_DISPLACEMENT_MAX_M: f64 = 0.01;
/// Widest finger accepted (m); a width is also capped so that the finger fits between the pluck
/// point and the nearer end.
pub const PLUCK_FINGER_WIDTH_MAX_M: f64 = 0.05;
/// Narrowest finger rendered, in internal samples of wave travel (see the module docs).
pub const PLUCK_MIN_WIDTH_SAMPLES: f64 = 2.0;
/// Half first moment of the unit-width raised cosine, `∫₀^½ (1 + cos 2πu)·u du` \[D\].
const RAISED_COSINE_HALF_MOMENT: f64 = 0.125 - 0.5 / (PI * PI);

/// A finger pluck.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pluck {
    /// Where the finger plucks: fraction of the vibrating (stopped) length from the bridge,
    /// clamped to [[`PLUCK_POSITION_MIN`], 1 − [`PLUCK_POSITION_MIN`]].
    pub position: f64,
    /// Displacement of the string under the finger's centre at the release (m), signed (positive
    /// in the direction of positive bow velocity), clamped to ±[`PLUCK_DISPLACEMENT_MAX_M`].
    pub displacement_m: f64,
    /// Width of the finger's contact along the string (m), 0 to [`PLUCK_FINGER_WIDTH_MAX_M`]: a
    /// fingertip is about 10 mm, a plectrum 1–2 mm. Wider is darker (see the module docs).
    pub finger_width_m: f64,
}

impl Default for Pluck {
    /// A pizzicato at a fifth of the length, 2 mm deep, with a 10 mm fingertip.
    fn default() -> Self {
        Self {
            position: 0.2,
            displacement_m: 0.002,
            finger_width_m: 0.01,
        }
    }
}

/// The released shape of a pluck on a given vibrating length, in the coordinate `ξ = x/L`
/// (0 at the bridge, 1 at the finger or nut).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PluckShape {
    /// Pluck point p.
    position: f64,
    /// Finger width as a fraction of the length, > 0.
    width: f64,
    /// Apex of the straight parts A (m).
    apex_m: f64,
    /// Slope change across the finger, 1/(p(1−p)).
    kink: f64,
}

impl PluckShape {
    /// The shape of `pluck` on a vibrating length `length_m`, with fingers narrower than
    /// `min_width_m` widened to it. `None` when there is nothing to pluck (zero displacement) or a
    /// field is not finite.
    pub fn new(pluck: &Pluck, length_m: f64, min_width_m: f64) -> Option<Self> {
        let finite = pluck.position.is_finite()
            && pluck.displacement_m.is_finite()
            && pluck.finger_width_m.is_finite();
        if !finite || pluck.displacement_m == 0.0 || !(length_m > 0.0) {
            return None;
        }
        let p = pluck
            .position
            .clamp(PLUCK_POSITION_MIN, 1.0 - PLUCK_POSITION_MIN);
        let width_m = pluck
            .finger_width_m
            .clamp(0.0, PLUCK_FINGER_WIDTH_MAX_M)
            .max(min_width_m.max(0.0));
        let width = (width_m / length_m).min(2.0 * p.min(1.0 - p));
        let kink = 1.0 / (p * (1.0 - p));
        let d = pluck
            .displacement_m
            .clamp(-PLUCK_DISPLACEMENT_MAX_M, PLUCK_DISPLACEMENT_MAX_M);
        // The denominator stays above 0.7 for every width that fits (worst: p = ½, w = L).
        let apex_m = d / (1.0 - RAISED_COSINE_HALF_MOMENT * width * kink);
        Some(Self {
            position: p,
            width,
            apex_m,
            kink,
        })
    }

    /// The pluck point (fraction of the length from the bridge) after clamping.
    pub fn position(&self) -> f64 {
        self.position
    }

    /// The finger width in force, as a fraction of the length.
    pub fn width(&self) -> f64 {
        self.width
    }

    /// Slope of the released string, `dy/dξ = L·dy/dx` (m), at any `ξ`: inside [0, 1] the
    /// string's, outside it the fixed ends' images (even about both ends, period 2).
    #[inline]
    pub fn slope_m(&self, xi: f64) -> f64 {
        let r = xi.rem_euclid(2.0);
        let xi = if r > 1.0 { 2.0 - r } else { r };
        self.apex_m
            * (1.0 / self.position - self.kink * self.step((xi - self.position) / self.width))
    }

    /// Displacement of the released string (m) at `ξ` in [0, 1].
    pub fn displacement_m(&self, xi: f64) -> f64 {
        let u = (xi - self.position) / self.width;
        self.apex_m * (xi / self.position - self.width * self.kink * ramp_integral(u))
    }

    /// The raised cosine's cumulative distribution over `u` (in widths from its centre).
    #[inline]
    fn step(&self, u: f64) -> f64 {
        if u <= -0.5 {
            0.0
        } else if u >= 0.5 {
            1.0
        } else {
            u + 0.5 + (2.0 * PI * u).sin() / (2.0 * PI)
        }
    }
}

/// The waves of a released pluck at the bow point of a waveguide, and how they enter it.
///
/// `arrival_*(s)` is the wave (m/s) arriving at the bow `s` samples after the release from each
/// side, for every `s` (the fixed ends' images included). Of the wave arriving at `s`, the share
/// [`PluckWaves::line_share`] goes into the segment's line, so that it reaches the bow through the
/// segment's lumped reflection filters, and the rest is injected directly at the bow when it
/// arrives ([`PluckWaves::next_direct`]), bypassing them. The share rises from 0 for the wave next
/// to the bow to 1 for the wave that has the whole round trip to travel, so each part of the
/// released shape meets, to first order, the share of the segment's loss and dispersion that its
/// path covers, as on a string whose losses are spread along it (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PluckWaves {
    shape: PluckShape,
    f0_hz: f64,
    beta: f64,
    travel: f64,
    bridge_share_end: f64,
    finger_share_end: f64,
    direct: bool,
    tick: u32,
}

impl PluckWaves {
    /// The waves of `shape` on a string sounding `f0_hz`, split at `beta`, with `travel` the
    /// fraction of the length a wave crosses per sample (2/loop). Of the wave arriving at `s`,
    /// the share `s/bridge_share_end` (bridge side) or `s/finger_share_end` (finger side), at most
    /// 1, goes through the line; `direct = false` sends everything through the lines.
    pub fn new(
        shape: PluckShape,
        f0_hz: f64,
        beta: f64,
        travel: f64,
        bridge_share_end: f64,
        finger_share_end: f64,
        direct: bool,
    ) -> Self {
        Self {
            shape,
            f0_hz,
            beta,
            travel,
            bridge_share_end: bridge_share_end.max(1.0),
            finger_share_end: finger_share_end.max(1.0),
            direct,
            tick: 0,
        }
    }

    /// Wave (m/s) arriving at the bow from the bridge side `s` samples after the release:
    /// `−(c/2)·y0'(βL − c·t) = −f0·dy0/dξ(β − travel·s)`.
    #[inline]
    pub fn arrival_bridge(&self, s: f64) -> f64 {
        -self.f0_hz * self.shape.slope_m(self.beta - self.travel * s)
    }

    /// Wave (m/s) arriving at the bow from the finger side `s` samples after the release:
    /// `+f0·dy0/dξ(β + travel·s)`.
    #[inline]
    pub fn arrival_finger(&self, s: f64) -> f64 {
        self.f0_hz * self.shape.slope_m(self.beta + self.travel * s)
    }

    /// The share of the wave arriving at `s` that goes through the line, in [0, 1], for the
    /// bridge side (`bridge = true`) or the finger side.
    #[inline]
    pub fn line_share(&self, bridge: bool, s: f64) -> f64 {
        if !self.direct {
            return 1.0;
        }
        let end = if bridge {
            self.bridge_share_end
        } else {
            self.finger_share_end
        };
        (s / end).clamp(0.0, 1.0)
    }

    /// The directly injected waves (bridge side, finger side) of the next sample, `None` once the
    /// whole round trip has arrived.
    #[inline]
    pub fn next_direct(&mut self) -> Option<(f64, f64)> {
        let s = self.tick as f64;
        if !self.direct || s >= self.bridge_share_end.max(self.finger_share_end) {
            return None;
        }
        self.tick += 1;
        Some((
            (1.0 - self.line_share(true, s)) * self.arrival_bridge(s),
            (1.0 - self.line_share(false, s)) * self.arrival_finger(s),
        ))
    }
}

/// `∫_{−∞}^{u}` of the raised cosine's cumulative distribution \[D\].
fn ramp_integral(u: f64) -> f64 {
    if u <= -0.5 {
        0.0
    } else if u >= 0.5 {
        u
    } else {
        0.5 * (u + 0.5) * (u + 0.5) - ((2.0 * PI * u).cos() + 1.0) / (4.0 * PI * PI)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slope_integrates_to_the_displacement_and_the_finger_holds_its_depth() {
        for &(p, w) in &[(0.2, 0.01), (0.5, 0.05), (0.03, 0.04), (0.9, 0.002)] {
            let pluck = Pluck {
                position: p,
                displacement_m: -0.003,
                finger_width_m: w,
            };
            let s = PluckShape::new(&pluck, 0.69, 0.0).unwrap();
            assert!((s.displacement_m(s.position()) + 0.003).abs() < 1e-12);
            // Trapezoidal integral of the slope from the bridge.
            let n = 20_000;
            let mut y = 0.0;
            for i in 0..n {
                let (a, b) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
                y += 0.5 * (s.slope_m(a) + s.slope_m(b)) / n as f64;
                if i % 997 == 0 {
                    assert!((y - s.displacement_m(b)).abs() < 1e-8, "p {p} w {w} at {b}");
                }
            }
            assert!(y.abs() < 1e-8, "the string ends at the nut: {y}");
            // The images: even about both ends.
            assert!((s.slope_m(-0.1) - s.slope_m(0.1)).abs() < 1e-12);
            assert!((s.slope_m(1.1) - s.slope_m(0.9)).abs() < 1e-12);
            assert!((s.slope_m(2.3) - s.slope_m(0.3)).abs() < 1e-12);
        }
    }

    #[test]
    fn nothing_to_pluck_and_clamps() {
        let zero = Pluck {
            displacement_m: 0.0,
            ..Pluck::default()
        };
        assert!(PluckShape::new(&zero, 0.69, 0.0).is_none());
        let nan = Pluck {
            position: f64::NAN,
            ..Pluck::default()
        };
        assert!(PluckShape::new(&nan, 0.69, 0.0).is_none());
        let wide = Pluck {
            position: 0.01,
            finger_width_m: 1.0,
            ..Pluck::default()
        };
        let s = PluckShape::new(&wide, 0.69, 0.0).unwrap();
        assert!(s.width() <= 0.02 + 1e-15);
    }
}
