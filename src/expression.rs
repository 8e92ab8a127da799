//! Controller mappings shared by every front end (plugin, MIDI-file renderer, standalone): how
//! a normalised controller value in [0, 1] becomes an SI control, and the default MIDI
//! controller map. Keeping them here makes a MIDI file render exactly as the plugin plays it.
//!
//! ```
//! use rosin::expression::{bow_force_n, unit_from_bow_force_n};
//! let f = bow_force_n(0.5);
//! assert!((unit_from_bow_force_n(f) - 0.5).abs() < 1e-12);
//! ```

/// Bow-force range of a controller (N), mapped logarithmically.
pub const BOW_FORCE_RANGE_N: (f64, f64) = (0.01, 3.0);
/// Bow-speed range of a controller (m/s), mapped linearly from 0.
pub const BOW_VELOCITY_MAX_M_PER_S: f64 = 0.5;
/// Bow-position range of a controller (fraction of the string from the bridge), logarithmic.
pub const BETA_RANGE: (f64, f64) = (0.02, 0.4);
/// Largest vibrato depth of a controller (cents).
pub const VIBRATO_DEPTH_MAX_CENTS: f64 = 50.0;

/// MIDI CC: modulation wheel → vibrato depth.
pub const CC_VIBRATO_DEPTH: u8 = 1;
/// MIDI CC: breath controller → bow velocity.
pub const CC_BOW_VELOCITY_BREATH: u8 = 2;
/// MIDI CC: expression → bow velocity.
pub const CC_BOW_VELOCITY_EXPRESSION: u8 = 11;
/// MIDI CC: sustain pedal (≥ 64 holds notes after their note-off).
pub const CC_SUSTAIN: u8 = 64;
/// MIDI CC: "brightness" (MPE timbre, CC74) → bow position β.
pub const CC_BETA: u8 = 74;

/// Bow force of the automatic bow at [`REFERENCE_NOTE_VELOCITY`] (N): the paper's operating point.
pub const AUTO_BOW_FORCE_N: f64 = 0.3;
/// Bow speed of the automatic bow (m/s): the paper's 0.05 m/s.
pub const AUTO_BOW_VELOCITY_M_PER_S: f64 = 0.05;
/// Bow position of the automatic bow: the paper's β = 0.1.
pub const AUTO_BOW_BETA: f64 = 0.1;
/// Note velocity at which the automatic bow presses with [`AUTO_BOW_FORCE_N`].
pub const REFERENCE_NOTE_VELOCITY: f64 = 100.0;
/// Pitch-bend range until changed (semitones): the General MIDI default.
pub const DEFAULT_BEND_RANGE_SEMITONES: f64 = 2.0;
/// Rate of the controller vibrato (Hz) \[E\]: the middle of string players' 4.5–7 Hz.
pub const VIBRATO_RATE_HZ: f64 = 5.5;

/// Bow force (N) of the automatic bow for MIDI note velocity `velocity` (1–127): proportional,
/// [`AUTO_BOW_FORCE_N`] at [`REFERENCE_NOTE_VELOCITY`].
pub fn auto_bow_force_n(velocity: u8) -> f64 {
    (AUTO_BOW_FORCE_N * f64::from(velocity.min(127)) / REFERENCE_NOTE_VELOCITY)
        .clamp(0.0, crate::controls::BOW_FORCE_MAX_N)
}

fn log_map(x: f64, (lo, hi): (f64, f64)) -> f64 {
    lo * (hi / lo).powf(x.clamp(0.0, 1.0))
}

fn log_unmap(v: f64, (lo, hi): (f64, f64)) -> f64 {
    ((v.clamp(lo, hi) / lo).ln() / (hi / lo).ln()).clamp(0.0, 1.0)
}

/// Bow force (N) for controller value `x` ∈ [0, 1] (logarithmic, 0.01–3 N).
pub fn bow_force_n(x: f64) -> f64 {
    log_map(x, BOW_FORCE_RANGE_N)
}

/// Inverse of [`bow_force_n`].
pub fn unit_from_bow_force_n(force_n: f64) -> f64 {
    log_unmap(force_n, BOW_FORCE_RANGE_N)
}

/// Bow speed (m/s, ≥ 0) for controller value `x` ∈ [0, 1] (linear, 0–0.5 m/s).
pub fn bow_velocity_m_per_s(x: f64) -> f64 {
    x.clamp(0.0, 1.0) * BOW_VELOCITY_MAX_M_PER_S
}

/// Inverse of [`bow_velocity_m_per_s`] (sign ignored).
pub fn unit_from_bow_velocity(v: f64) -> f64 {
    (v.abs() / BOW_VELOCITY_MAX_M_PER_S).clamp(0.0, 1.0)
}

/// Bow position β for controller value `x` ∈ [0, 1] (logarithmic, 0.02–0.4).
pub fn beta(x: f64) -> f64 {
    log_map(x, BETA_RANGE)
}

/// Inverse of [`beta`].
pub fn unit_from_beta(beta: f64) -> f64 {
    log_unmap(beta, BETA_RANGE)
}

/// Vibrato depth (cents) for controller value `x` ∈ [0, 1].
pub fn vibrato_depth_cents(x: f64) -> f64 {
    x.clamp(0.0, 1.0) * VIBRATO_DEPTH_MAX_CENTS
}

/// Fundamental (Hz) of MIDI note `note` (A4 = 69 = 440 Hz) bent by `bend_semitones`.
pub fn note_to_f0_hz(note: f64, bend_semitones: f64) -> f64 {
    440.0 * 2f64.powf((note + bend_semitones - 69.0) / 12.0)
}

/// The fundamental (Hz) of a note name in scientific pitch notation (`"D3"`, `"F#4"`, `"Bb2"`;
/// A4 = 440 Hz, equal temperament), or `None` if `name` is not one. Octaves −1 to 9.
///
/// ```
/// use rosin::expression::note_name_to_hz;
/// assert!((note_name_to_hz("A4").unwrap() - 440.0).abs() < 1e-9);
/// assert!((note_name_to_hz("D3").unwrap() - 146.832).abs() < 1e-3);
/// assert_eq!(note_name_to_hz("H2"), None);
/// ```
pub fn note_name_to_hz(name: &str) -> Option<f64> {
    let mut chars = name.trim().chars();
    let semitone: i32 = match chars.next()?.to_ascii_uppercase() {
        'C' => 0,
        'D' => 2,
        'E' => 4,
        'F' => 5,
        'G' => 7,
        'A' => 9,
        'B' => 11,
        _ => return None,
    };
    let rest = chars.as_str();
    let (accidental, octave) = if let Some(r) = rest.strip_prefix(['#', '♯']) {
        (1, r)
    } else if let Some(r) = rest.strip_prefix(['b', '♭']) {
        (-1, r)
    } else {
        (0, rest)
    };
    let octave: i32 = octave.parse().ok().filter(|o| (-1..=9).contains(o))?;
    // MIDI key: C−1 is key 0, twelve semitones per octave.
    let key = (octave + 1) * 12 + semitone + accidental;
    Some(note_to_f0_hz(f64::from(key), 0.0))
}

/// 7-bit controller value to [0, 1].
pub fn unit_from_7bit(value: u8) -> f64 {
    f64::from(value.min(127)) / 127.0
}
