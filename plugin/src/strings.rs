//! Building the strings: the bundled preset plus the parameters that need a rebuild (quality,
//! thermal contact), turned into a [`VoicePool`] for the host rate. Runs in `activate`, off the
//! audio thread.

use crate::params::RosinParams;
use crate::voices::{VoicePool, MAX_VOICES};
use rosin::preset::Preset;
use rosin::{ConfigError, Quality, Voice, VoiceConfig};
use std::path::Path;

/// The instrument preset compiled into the plugin (the Dominant cello D string).
pub const PRESET_TOML: &str = include_str!("../../presets/cello-d.toml");
/// Its path in the repository, for error messages.
const PRESET_PATH: &str = "presets/cello-d.toml";
/// Micrometres per metre.
const UM_PER_M: f64 = 1e6;

/// What the strings are built from; a change means a rebuild.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuildKey {
    /// Host rate (Hz).
    pub sample_rate_hz: f64,
    /// Internal rate.
    pub quality: Quality,
    /// Contact radius at 1 N (m).
    pub contact_radius_at_1n_m: f64,
    /// Friction scale of the bow.
    pub mu_scale: f64,
}

impl BuildKey {
    /// The key for the current parameter values at `sample_rate_hz`.
    pub fn from_params(params: &RosinParams, sample_rate_hz: f64) -> Self {
        Self {
            sample_rate_hz,
            quality: params.quality.value().quality(),
            contact_radius_at_1n_m: f64::from(params.advanced.contact_radius_um.value()) / UM_PER_M,
            mu_scale: f64::from(params.advanced.mu_scale.value()),
        }
    }

    /// Whether the parameters ask for other strings than these (sample rate aside).
    pub fn differs_from_params(&self, params: &RosinParams) -> bool {
        *self != Self::from_params(params, self.sample_rate_hz)
    }
}

/// The voice configuration for `key`: the bundled preset with the contact parameters of `key`.
/// Falls back to the preset's own contact if `key`'s values are refused by the engine.
pub fn voice_config(key: &BuildKey) -> Result<VoiceConfig, ConfigError> {
    let preset = Preset::from_toml_str(PRESET_TOML, Path::new(PRESET_PATH))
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

/// Builds the pool of [`MAX_VOICES`] voices for `key`. Allocates.
pub fn build_pool(key: &BuildKey) -> Result<VoicePool, ConfigError> {
    let config = voice_config(key)?;
    let voices = (0..MAX_VOICES)
        .map(|_| Voice::new(&config, key.sample_rate_hz))
        .collect::<Result<Vec<_>, _>>()?;
    let mut pool = VoicePool::new(voices, key.sample_rate_hz);
    pool.set_model(config.model);
    Ok(pool)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_preset_builds_at_the_extreme_rates() {
        for rate in [1_000.0, 44_100.0, 768_000.0] {
            let key = BuildKey {
                sample_rate_hz: rate,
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
            quality: Quality::Draft,
            contact_radius_at_1n_m: f64::NAN,
            mu_scale: 1.0,
        };
        let c = voice_config(&key).unwrap();
        assert_eq!(c.contact.contact_radius_at_1n_m, 250e-6);
    }
}
