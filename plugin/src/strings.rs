//! Building the strings: an instrument preset from `presets/` (compiled in) plus the parameters
//! that need new voices (quality, thermal contact), turned into [`MAX_VOICES`] voices for the
//! host rate. Allocates: runs in `activate` or on the builder thread of [`crate::handover`],
//! never on the audio thread.

use crate::params::{InstrumentChoice, RosinParams};
use crate::voices::{VoicePool, MAX_VOICES};
use nice_plug::prelude::Enum;
use rosin::preset::Preset;
use rosin::{ConfigError, Quality, Voice, VoiceConfig};
use std::path::Path;

/// Micrometres per metre.
const UM_PER_M: f64 = 1e6;

/// Every instrument preset compiled into the plugin: its choice, its path in the repository
/// (for error messages) and its text. A test checks that this covers `presets/*.toml`.
pub const INSTRUMENTS: [(InstrumentChoice, &str, &str); 4] = [
    (
        InstrumentChoice::CelloD,
        "presets/cello-d.toml",
        include_str!("../../presets/cello-d.toml"),
    ),
    (
        InstrumentChoice::CelloG,
        "presets/cello-g.toml",
        include_str!("../../presets/cello-g.toml"),
    ),
    (
        InstrumentChoice::ViolinD,
        "presets/violin-d.toml",
        include_str!("../../presets/violin-d.toml"),
    ),
    (
        InstrumentChoice::ViolinA,
        "presets/violin-a.toml",
        include_str!("../../presets/violin-a.toml"),
    ),
];

/// The path and text of `instrument`'s preset.
pub fn instrument_preset(instrument: InstrumentChoice) -> (&'static str, &'static str) {
    let (_, path, text) = INSTRUMENTS[instrument.to_index()];
    (path, text)
}

/// What the strings are built from; a change means new strings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuildKey {
    /// Host rate (Hz).
    pub sample_rate_hz: f64,
    /// The instrument preset.
    pub instrument: InstrumentChoice,
    /// Internal rate.
    pub quality: Quality,
    /// Contact radius at 1 N (m).
    pub contact_radius_at_1n_m: f64,
    /// Friction scale of the bow.
    pub mu_scale: f64,
}

impl BuildKey {
    /// The key for the current parameter values at `sample_rate_hz`. A non-finite contact
    /// value (a host may send NaN) reads as the parameter's default, so that keys always
    /// compare equal to themselves and a NaN never asks for new strings over and over.
    pub fn from_params(params: &RosinParams, sample_rate_hz: f64) -> Self {
        let contact = rosin::ContactConfig::default();
        let finite_or = |x: f64, default: f64| if x.is_finite() { x } else { default };
        Self {
            sample_rate_hz,
            instrument: params.instrument.value(),
            quality: params.quality.value().quality(),
            contact_radius_at_1n_m: finite_or(
                f64::from(params.advanced.contact_radius_um.value()) / UM_PER_M,
                contact.contact_radius_at_1n_m,
            ),
            mu_scale: finite_or(
                f64::from(params.advanced.mu_scale.value()),
                contact.mu_scale,
            ),
        }
    }

    /// Whether the parameters ask for other strings than these (sample rate aside).
    pub fn differs_from_params(&self, params: &RosinParams) -> bool {
        *self != Self::from_params(params, self.sample_rate_hz)
    }
}

/// The voice configuration for `key`: the instrument preset with the contact parameters of
/// `key`. Falls back to the preset's own contact if `key`'s values are refused by the engine.
pub fn voice_config(key: &BuildKey) -> Result<VoiceConfig, ConfigError> {
    let (path, text) = instrument_preset(key.instrument);
    let preset = Preset::from_toml_str(text, Path::new(path))
        .map_err(|e| ConfigError::new("preset", e.to_string()))?;
    let base = VoiceConfig {
        quality: Some(key.quality),
        ..preset.voice_config()
    };
    let mut config = base.clone();
    config.contact.contact_radius_at_1n_m = key.contact_radius_at_1n_m;
    config.contact.mu_scale = key.mu_scale;
    if config.validate().is_ok() {
        Ok(config)
    } else {
        Ok(base)
    }
}

/// A set of [`MAX_VOICES`] silent voices and the key they were built for.
#[derive(Debug)]
pub struct Strings {
    /// What they were built from.
    pub key: BuildKey,
    /// The voices, all silent.
    pub voices: Vec<Voice>,
}

/// Builds the voices for `key`. Allocates.
pub fn build_strings(key: &BuildKey) -> Result<Strings, ConfigError> {
    let config = voice_config(key)?;
    let voices = (0..MAX_VOICES)
        .map(|_| Voice::new(&config, key.sample_rate_hz))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Strings { key: *key, voices })
}

/// Builds the pool of [`MAX_VOICES`] voices for `key`. Allocates.
pub fn build_pool(key: &BuildKey) -> Result<VoicePool, ConfigError> {
    Ok(VoicePool::new(
        build_strings(key)?.voices,
        key.sample_rate_hz,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_preset_builds_at_the_extreme_rates() {
        for rate in [1_000.0, 44_100.0, 768_000.0] {
            let key = BuildKey {
                sample_rate_hz: rate,
                instrument: InstrumentChoice::CelloD,
                quality: Quality::Draft,
                contact_radius_at_1n_m: 250e-6,
                mu_scale: 1.0,
            };
            let pool = build_pool(&key).unwrap();
            assert_eq!(pool.active_count(), 0);
        }
    }

    #[test]
    fn refused_contact_falls_back_to_the_preset() {
        let key = BuildKey {
            sample_rate_hz: 48_000.0,
            instrument: InstrumentChoice::CelloG,
            quality: Quality::Draft,
            contact_radius_at_1n_m: f64::NAN,
            mu_scale: 1.0,
        };
        let c = voice_config(&key).unwrap();
        assert_eq!(c.contact.contact_radius_at_1n_m, 250e-6);
    }

    #[test]
    fn every_instrument_preset_is_compiled_in_once_and_reads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../presets");
        let mut files: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .map(|p| format!("presets/{}", p.file_name().unwrap().to_string_lossy()))
            .collect();
        files.sort();
        let mut listed: Vec<String> = INSTRUMENTS.iter().map(|(_, p, _)| p.to_string()).collect();
        listed.sort();
        assert_eq!(
            files, listed,
            "presets/*.toml and strings::INSTRUMENTS differ"
        );
        for (i, (choice, path, text)) in INSTRUMENTS.iter().enumerate() {
            assert_eq!(choice.to_index(), i, "{path} is listed out of order");
            let on_disk = std::fs::read_to_string(dir.join("..").join(path)).unwrap();
            assert_eq!(&on_disk, text);
            Preset::from_toml_str(text, Path::new(path)).unwrap();
        }
        assert_eq!(INSTRUMENTS.len(), InstrumentChoice::variants().len());
    }

    #[test]
    fn the_instrument_changes_the_string() {
        let key = |instrument| BuildKey {
            sample_rate_hz: 48_000.0,
            instrument,
            quality: Quality::Draft,
            contact_radius_at_1n_m: 250e-6,
            mu_scale: 1.0,
        };
        let d = voice_config(&key(InstrumentChoice::CelloD)).unwrap();
        let g = voice_config(&key(InstrumentChoice::CelloG)).unwrap();
        assert_eq!(d.string.f0_hz, 146.8);
        assert_eq!(g.string.f0_hz, 98.0);
        assert!(g.string.impedance_kg_per_s > d.string.impedance_kg_per_s);
    }

    #[test]
    fn a_nan_contact_value_gives_a_key_equal_to_itself() {
        use nice_plug::prelude::Params;
        // The wrappers drop non-finite host values, so a NaN can only be planted through
        // nice-plug's internal setter.
        let params = RosinParams::default();
        for (id, ptr, _) in params.param_map() {
            if id == "contact_radius" || id == "mu_scale" {
                // SAFETY: `ptr` points into `params`, alive here.
                unsafe { ptr._internal_set_normalized_value(f32::NAN) };
            }
        }
        assert!(params.advanced.contact_radius_um.value().is_nan());
        let key = BuildKey::from_params(&params, 48_000.0);
        assert_eq!(
            key, key,
            "a NaN would ask the builder for new strings every poll"
        );
        assert!(!key.differs_from_params(&params));
        assert_eq!(key.contact_radius_at_1n_m, 250e-6);
    }
}
