//! Options shared by the subcommands: instrument presets and model names.

use crate::CliError;
use rosin::preset::Preset;
use rosin::FrictionModel;
use std::path::{Path, PathBuf};

/// The presets directory: `./presets` if it exists, else the one shipped with the sources.
pub fn default_preset_dir() -> PathBuf {
    let local = PathBuf::from("presets");
    if local.is_dir() {
        local
    } else {
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/presets"))
    }
}

/// Names of the presets in `dir` (file stems of `*.toml`), sorted.
pub fn preset_names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    names
}

/// Loads a preset given by name (looked up in `dir`) or by path (anything with a `/` or ending
/// in `.toml`).
pub fn load_preset(name_or_path: &str, dir: &Path) -> Result<Preset, CliError> {
    let path = if name_or_path.contains('/') || name_or_path.ends_with(".toml") {
        PathBuf::from(name_or_path)
    } else {
        let p = dir.join(format!("{name_or_path}.toml"));
        if !p.is_file() {
            return Err(CliError::input(format!(
                "unknown preset `{name_or_path}` (in {}; available: {})",
                dir.display(),
                preset_names(dir).join(", ")
            )));
        }
        p
    };
    Preset::load(&path).map_err(|e| CliError::input(e.to_string()))
}

/// `--model thermal|curve|both`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelChoice {
    /// The thermal friction model.
    Thermal,
    /// The friction-curve model.
    Curve,
    /// Both, thermal first.
    Both,
}

impl ModelChoice {
    /// The models selected.
    pub fn models(self) -> Vec<FrictionModel> {
        match self {
            ModelChoice::Thermal => vec![FrictionModel::Thermal],
            ModelChoice::Curve => vec![FrictionModel::Curve],
            ModelChoice::Both => FrictionModel::ALL.to_vec(),
        }
    }
}

/// Checks a finite value in `[lo, hi]` for option `name`.
pub fn check_option(name: &str, value: f64, lo: f64, hi: f64) -> Result<f64, CliError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(CliError::input(format!(
            "{name} {value} is outside [{lo}, {hi}]"
        )))
    }
}

/// Parses `LO,HI` for option `name`.
pub fn parse_range(name: &str, text: &str) -> Result<(f64, f64), CliError> {
    let parts: Vec<&str> = text.split(',').collect();
    let bad = || {
        CliError::input(format!(
            "{name} `{text}` must be two numbers LO,HI with 0 < LO < HI"
        ))
    };
    if parts.len() != 2 {
        return Err(bad());
    }
    let lo: f64 = parts[0].trim().parse().map_err(|_| bad())?;
    let hi: f64 = parts[1].trim().parse().map_err(|_| bad())?;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
        return Err(bad());
    }
    Ok((lo, hi))
}

/// Options shared by the figure subcommands (`waveforms`, `schelleng`).
#[derive(clap::Args, Debug)]
pub struct FigureArgs {
    /// Internal simulation rate (Hz); default: each model's default quality.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Instrument preset (name in the presets directory, or a path).
    #[arg(long, default_value = "cello-d")]
    pub preset: String,
    /// Output directory (created if needed).
    #[arg(long, default_value = "out")]
    pub out_dir: PathBuf,
}

impl FigureArgs {
    /// `--rate`, checked, if given.
    pub fn rate_override(&self) -> Result<Option<f64>, CliError> {
        self.rate
            .map(|r| check_option("--rate", r, 8_000.0, 1_600_000.0))
            .transpose()
    }

    /// The internal rate for `model`: `--rate`, else the model's default quality's.
    pub fn rate_hz(&self, model: FrictionModel) -> Result<f64, CliError> {
        Ok(self
            .rate_override()?
            .unwrap_or(rosin::Quality::default_for(model).target_rate_hz()))
    }

    /// The preset, from the presets directory or a path.
    pub fn load_preset(&self) -> Result<Preset, CliError> {
        load_preset(&self.preset, &default_preset_dir())
    }
}
