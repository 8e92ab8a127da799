//! Instrument presets: string and bow data in TOML files (`presets/*.toml`), SI units, versioned.
//!
//! ```toml
//! schema_version = 1
//! name = "Dominant cello D"
//! [string]
//! f0_hz = 146.8
//! length_m = 0.69
//! impedance_kg_per_s = 0.55
//! bending_stiffness_n_m2 = 3e-4
//! q_transverse = 500.0
//! torsional_wave_speed_m_per_s = 1060.0
//! torsional_impedance_kg_per_s = 1.8
//! q_torsional = 45.0
//! torsion = true
//! band_limit_hz = 12000.0
//! [bow.curve]
//! dynamic_mu = 0.35
//! [bow.contact]
//! contact_radius_at_1n_m = 250e-6
//! ```
//! A `[string]` table gives every field of [`crate::StringConfig`]: a string's data come whole
//! from one source, so a missing field is an error, not a silent borrowing from the cello D
//! (a preset without the table is the default cello D string). Missing fields of the bow tables
//! take the defaults of [`crate::FrictionCurve`] and [`crate::ContactConfig`]. Unknown fields are
//! errors, and every value is checked ([`crate::VoiceConfig::validate`]: finite, positive where
//! physics says so, in range), the error naming the file and the field.

use crate::config::{ContactConfig, StringConfig, VoiceConfig};
use crate::friction_curve::FrictionCurve;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// The schema version this build reads and writes.
pub const SCHEMA_VERSION: u32 = 1;

/// The bow: friction curve and thermal contact.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BowPreset {
    /// Steady-sliding friction curve.
    pub curve: FrictionCurve,
    /// Thermal contact parameters.
    pub contact: ContactConfig,
}

/// An instrument preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// Must equal [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Display name.
    pub name: String,
    /// Free-text description and sources.
    #[serde(default)]
    pub description: String,
    /// The string.
    #[serde(default)]
    pub string: StringConfig,
    /// The bow.
    #[serde(default)]
    pub bow: BowPreset,
}

impl Default for Preset {
    fn default() -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            name: "Dominant cello D".into(),
            description: String::new(),
            string: StringConfig::default(),
            bow: BowPreset::default(),
        }
    }
}

/// A preset that could not be read: the file, the field (if known) and why.
#[derive(Debug, Clone, PartialEq)]
pub struct PresetError {
    /// The file (or `<string>` for text parsed directly).
    pub path: PathBuf,
    /// The offending field, dotted, if known.
    pub field: Option<String>,
    /// Why it was refused.
    pub reason: String,
}

impl fmt::Display for PresetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.field {
            Some(field) => write!(
                f,
                "{}: field `{}`: {}",
                self.path.display(),
                field,
                self.reason
            ),
            None => write!(f, "{}: {}", self.path.display(), self.reason),
        }
    }
}

impl std::error::Error for PresetError {}

/// The fields of [`StringConfig`] that a `[string]` table in `text` leaves out (in the struct's
/// order), `None` when the table is absent or complete. `text` must already parse as a preset.
fn missing_string_fields(text: &str) -> Option<Vec<String>> {
    let table: toml::Table = toml::from_str(text).ok()?;
    let given = table.get("string")?.as_table()?;
    let all = toml::to_string(&StringConfig::default()).expect("a string config serialises");
    let missing: Vec<String> = all
        .lines()
        .filter_map(|line| line.split_once(" = ").map(|(key, _)| key.trim()))
        .filter(|key| !given.contains_key(*key))
        .map(str::to_string)
        .collect();
    (!missing.is_empty()).then_some(missing)
}

impl Preset {
    /// Parses and validates preset text; `path` is used in errors only.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, PresetError> {
        let err = |field: Option<String>, reason: String| PresetError {
            path: path.to_path_buf(),
            field,
            reason,
        };
        let preset: Preset = toml::from_str(text).map_err(|e| {
            let reason = e.message().to_string();
            let location = e
                .span()
                .map(|s| {
                    let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                    format!(" (line {line})")
                })
                .unwrap_or_default();
            let field = reason.split('`').nth(1).map(str::to_string);
            err(field, format!("{reason}{location}"))
        })?;
        if preset.schema_version != SCHEMA_VERSION {
            return Err(err(
                Some("schema_version".into()),
                format!(
                    "version {} is not supported (this build reads version {SCHEMA_VERSION})",
                    preset.schema_version
                ),
            ));
        }
        if let Some(missing) = missing_string_fields(text) {
            return Err(err(
                Some(format!("string.{}", missing[0])),
                format!(
                    "missing from the [string] table (it must give every field of the string; missing: {})",
                    missing.join(", ")
                ),
            ));
        }
        preset
            .voice_config()
            .validate()
            .map_err(|e| err(Some(e.field.to_string()), e.reason))?;
        Ok(preset)
    }

    /// Reads and validates a preset file.
    pub fn load(path: &Path) -> Result<Self, PresetError> {
        let text = std::fs::read_to_string(path).map_err(|e| PresetError {
            path: path.to_path_buf(),
            field: None,
            reason: format!("cannot read: {e}"),
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Serialises to TOML.
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).expect("a preset always serialises")
    }

    /// The voice configuration of this preset (thermal model, default quality).
    pub fn voice_config(&self) -> VoiceConfig {
        VoiceConfig {
            string: self.string.clone(),
            curve: self.bow.curve,
            contact: self.bow.contact.clone(),
            ..VoiceConfig::default()
        }
    }
}
