//! Rosin: a physically modelled bowed string with Woodhouse's thermal friction model.
//!
//! The string is a digital waveguide after McIntyre, Schumacher and Woodhouse (1983), split at the
//! bow into a bridge side and a finger side, with constant-Q damping, bending stiffness and
//! torsional waves (`physics.md` §3–4). The bow drives it through one of two friction laws:
//!
//! - [`FrictionModel::Thermal`]: Woodhouse's thermal model (W03; Smith & Woodhouse 2000). The
//!   friction coefficient is a function of the contact temperature, which is heated by sliding and
//!   cooled by conduction and by rosin flowing through the contact (`physics.md` §2.2–2.7).
//! - [`FrictionModel::Curve`]: the classic friction-curve model, friction a function of sliding
//!   speed, with the stick/slip hysteresis rule (`physics.md` §2.1, §3.5).
//!
//! The engine is pure Rust and real-time safe: constructors allocate, nothing else does.
//!
//! ```
//! use rosin::{Controls, FrictionModel, Voice, VoiceConfig};
//! let mut voice = Voice::new(&VoiceConfig::default(), 48_000.0).unwrap();
//! voice.set_controls(&Controls { bow_force_n: 0.3, bow_velocity_m_per_s: 0.05, beta: 0.1,
//!     f0_hz: 146.8, bow_on: true });
//! let mut out = vec![0.0f32; 4800];
//! voice.process(&mut out);
//! assert!(out.iter().all(|x| x.is_finite()));
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod body;
pub mod body_config;
pub mod body_fit;
#[cfg(feature = "presets")]
pub mod body_preset;
pub mod bow;
pub mod calibration;
pub mod classify;
pub mod config;
pub mod controls;
pub mod delay;
pub mod error;
pub mod expression;
pub mod friction_curve;
#[cfg(feature = "presets")]
pub mod instrument;
pub mod intonation;
pub mod kernel;
pub mod pluck;
#[cfg(feature = "presets")]
pub mod preset;
pub mod reflection;
pub mod resample;
pub mod research;
pub mod string;
pub mod thermal;
pub mod touch;
pub mod voice;
pub mod waveguide;

pub use bow::{ContactState, Frame};
pub use config::{
    CalibrationContact, ContactConfig, FrictionModel, Quality, StringConduction, StringConfig,
    VoiceConfig,
};
pub use controls::Controls;
pub use error::ConfigError;
pub use friction_curve::FrictionCurve;
pub use pluck::Pluck;
pub use string::BowedString;
pub use touch::Touch;
pub use voice::Voice;

/// Values smaller than this in magnitude are flushed to zero in every feedback state, so that
/// no state ever becomes subnormal (f32 subnormals start below 1.18e-38).
pub const FLUSH_THRESHOLD: f64 = 1e-30;

/// Flushes tiny magnitudes to exactly zero (denormal protection for feedback loops).
#[inline(always)]
pub fn flush(x: f64) -> f64 {
    if x.abs() < FLUSH_THRESHOLD {
        0.0
    } else {
        x
    }
}
