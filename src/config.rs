//! Plain SI configuration of a voice: the string, the bow contact, the friction model and the
//! internal rate. Every default carries its source; tags follow `physics.md` §0.1
//! (\[P\] primary, \[S\] secondary, \[D\] derived, \[E\] estimate).

use crate::error::{check_positive, check_range, ConfigError};
use crate::friction_curve::FrictionCurve;
use serde::{Deserialize, Serialize};

/// Lowest fundamental the engine accepts (Hz); delay lines are sized for it.
pub const F0_MIN_HZ: f64 = 30.0;
/// Highest fundamental the engine accepts (Hz): the violin's top E7 (2637 Hz) with room for
/// vibrato and a bend of two semitones (F#7, 2960 Hz).
pub const F0_MAX_HZ: f64 = 3000.0;
/// Largest bow position accepted (fraction of the string length from the bridge).
pub const BETA_MAX: f64 = 0.49;
/// Smallest bow position accepted; smaller requests are clamped (see [`crate::waveguide`]).
pub const BETA_MIN: f64 = 0.005;

/// The string: transverse and torsional waveguide data. Defaults are the "Dominant" cello D
/// string of `physics.md` §4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StringConfig {
    /// Open-string fundamental (Hz), 30–2000. Default 146.8 Hz, cello D \[P seed\].
    pub f0_hz: f64,
    /// Vibrating (open) length (m). Default 0.69 m, standard cello \[E\]; only the stopped length
    /// ratio and the stiffness terms depend on it.
    pub length_m: f64,
    /// Transverse characteristic impedance Z0 = sqrt(T·m) (kg/s). Default 0.55 \[P strad.rb\].
    pub impedance_kg_per_s: f64,
    /// Bending stiffness EI (N·m²). Default 3e-4 \[S, unverified\]. Zero disables dispersion.
    pub bending_stiffness_n_m2: f64,
    /// Transverse quality factor Q, constant over the overtones. Default 500 \[S\].
    pub q_transverse: f64,
    /// Torsional wave speed c_t (m/s). Default 1060 m/s \[P seed\].
    pub torsional_wave_speed_m_per_s: f64,
    /// Torsional impedance referred to the string surface, Zt (kg/s). Default 1.8 \[P strad.rb\].
    pub torsional_impedance_kg_per_s: f64,
    /// Torsional quality factor Q_t. Default 45 \[P seed, Woodhouse & Loach 1999\].
    pub q_torsional: f64,
    /// Torsional waves on or off (off: transverse waves only).
    pub torsion: bool,
    /// Cutoff (Hz) of the high-frequency loss at each end: an eighth-order Butterworth lowpass on
    /// every reflection ([`crate::reflection::BandLimit`]). Default
    /// [`crate::reflection::BAND_LIMIT_HZ`] \[E\]. The ends of a real string are not points
    /// (the bridge's crown and the nut or finger pad are a few millimetres wide, the bow hair
    /// ribbon about 10 mm), so reflections and bowing do not resolve the shortest wavelengths;
    /// physics.md §3.3 band-limits every reflection for the same reason, to make the motion
    /// the same at every internal rate. Set at or above 1.3× the highest partial whose decay
    /// should keep the set Q: its loss below that is divided out of the constant-Q fit.
    pub band_limit_hz: f64,
}

impl Default for StringConfig {
    fn default() -> Self {
        Self {
            f0_hz: 146.8,
            length_m: 0.69,
            impedance_kg_per_s: 0.55,
            bending_stiffness_n_m2: 3e-4,
            q_transverse: 500.0,
            torsional_wave_speed_m_per_s: 1060.0,
            torsional_impedance_kg_per_s: 1.8,
            q_torsional: 45.0,
            torsion: true,
            band_limit_hz: crate::reflection::BAND_LIMIT_HZ,
        }
    }
}

impl StringConfig {
    /// Transverse wave speed c = 2·L·f0 (m/s) \[D\].
    pub fn wave_speed_m_per_s(&self) -> f64 {
        2.0 * self.length_m * self.f0_hz
    }
    /// Tension T = Z0·c (N) \[D\]; 111 N for the cello D.
    pub fn tension_n(&self) -> f64 {
        self.impedance_kg_per_s * self.wave_speed_m_per_s()
    }
    /// Mass per unit length m = Z0/c (kg/m) \[D\]; 2.71e-3 kg/m for the cello D.
    pub fn mass_per_length_kg_per_m(&self) -> f64 {
        self.impedance_kg_per_s / self.wave_speed_m_per_s()
    }
    /// Combined bow-point impedance Z_e with 1/Z_e = 1/Z0 + 1/Zt (kg/s) \[D\]; 0.421 for the cello D.
    pub fn bow_point_impedance_kg_per_s(&self) -> f64 {
        if self.torsion {
            1.0 / (1.0 / self.impedance_kg_per_s + 1.0 / self.torsional_impedance_kg_per_s)
        } else {
            self.impedance_kg_per_s
        }
    }
    /// Checks every field; names the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("string.f0_hz", self.f0_hz, F0_MIN_HZ, F0_MAX_HZ)?;
        check_positive("string.length_m", self.length_m, 10.0)?;
        check_positive("string.impedance_kg_per_s", self.impedance_kg_per_s, 100.0)?;
        check_range(
            "string.bending_stiffness_n_m2",
            self.bending_stiffness_n_m2,
            0.0,
            1.0,
        )?;
        check_range("string.q_transverse", self.q_transverse, 5.0, 1e5)?;
        check_positive(
            "string.torsional_wave_speed_m_per_s",
            self.torsional_wave_speed_m_per_s,
            1e5,
        )?;
        if self.torsional_wave_speed_m_per_s < self.wave_speed_m_per_s() {
            return Err(ConfigError::new(
                "string.torsional_wave_speed_m_per_s",
                format!(
                    "{} m/s is below the transverse wave speed {:.1} m/s; torsional waves are faster on real strings",
                    self.torsional_wave_speed_m_per_s,
                    self.wave_speed_m_per_s()
                ),
            ));
        }
        check_positive(
            "string.torsional_impedance_kg_per_s",
            self.torsional_impedance_kg_per_s,
            1000.0,
        )?;
        check_range("string.q_torsional", self.q_torsional, 2.0, 1e5)?;
        check_range("string.band_limit_hz", self.band_limit_hz, 2_000.0, 1e6)?;
        Ok(())
    }
}

/// Thermal material of one side of the contact (a solid half-space).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Density ρ (kg/m³).
    pub density_kg_per_m3: f64,
    /// Specific heat c (J/(kg·K)).
    pub specific_heat_j_per_kg_k: f64,
    /// Thermal conductivity K (W/(m·K)).
    pub conductivity_w_per_m_k: f64,
}

impl Material {
    /// Thermal effusivity e = sqrt(K·ρ·c) (W·s^½/(m²·K)) \[D\].
    pub fn effusivity(&self) -> f64 {
        (self.conductivity_w_per_m_k * self.density_kg_per_m3 * self.specific_heat_j_per_kg_k)
            .sqrt()
    }
    fn validate(&self, field: &'static str) -> Result<(), ConfigError> {
        check_positive(field, self.density_kg_per_m3, 1e5)?;
        check_positive(field, self.specific_heat_j_per_kg_k, 1e5)?;
        check_positive(field, self.conductivity_w_per_m_k, 1e4)
    }
}

/// The bow–string contact of the thermal model: geometry and materials (`physics.md` §2.4,
/// "W03 Table I", all \[S\] unless noted).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Contact radius at a normal force of 1 N (m); the area is π·a1²·F, so the radius is
    /// a1·sqrt(F). Default 250 µm \[S; supported by the §2.6 calibration, X\].
    pub contact_radius_at_1n_m: f64,
    /// Thickness δ of the sheared rosin layer (m). Default 1 µm \[S\].
    pub layer_thickness_m: f64,
    /// The rosin layer (storage and convection). Default 1010 kg/m³, 250 J/(kg·K), 0.113 W/(m·K)
    /// \[S\]; only ρ·c enters the heat balance.
    pub rosin: Material,
    /// The stationary side (the string). Default 3000 kg/m³, 1000 J/(kg·K), 1.4 W/(m·K) \[S\].
    pub string_side: Material,
    /// The side swept through the contact (the bow). Default 600, 1680, 0.2 \[S\].
    pub bow_side: Material,
    /// The moving perspex cylinder of the calibration rig (PMMA handbook values: 1190 kg/m³,
    /// 1470 J/(kg·K), 0.19 W/(m·K), effusivity ≈ 577) \[E\].
    pub rig_moving_side: Material,
    /// Normal force of the steady-sliding calibration (N): the force of the measurement behind
    /// the paper's Fig. 1. Default 1 N \[X, §2.6: the force at which W03's calibration is
    /// reproduced\]. The thermal model's steady friction depends on the force (the contact
    /// radius grows like sqrt(F)), so steady sliding reproduces Fig. 1 exactly at this force only.
    pub calibration_force_n: f64,
    /// Which contact the steady-sliding calibration simulates. Default
    /// [`CalibrationContact::Bowing`].
    pub calibration: CalibrationContact,
    /// How heat conducts into the string. Default [`StringConduction::Disc`].
    pub string_conduction: StringConduction,
    /// Area-to-load ratio of the bow contact relative to the rig: μ_bow(θ) = scale·μ_rig(θ)
    /// (`physics.md` §2.2). Default 1.
    pub mu_scale: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            contact_radius_at_1n_m: 250e-6,
            layer_thickness_m: 1e-6,
            rosin: Material {
                density_kg_per_m3: 1010.0,
                specific_heat_j_per_kg_k: 250.0,
                conductivity_w_per_m_k: 0.113,
            },
            string_side: Material {
                density_kg_per_m3: 3000.0,
                specific_heat_j_per_kg_k: 1000.0,
                conductivity_w_per_m_k: 1.4,
            },
            bow_side: Material {
                density_kg_per_m3: 600.0,
                specific_heat_j_per_kg_k: 1680.0,
                conductivity_w_per_m_k: 0.2,
            },
            rig_moving_side: Material {
                density_kg_per_m3: 1190.0,
                specific_heat_j_per_kg_k: 1470.0,
                conductivity_w_per_m_k: 0.19,
            },
            calibration_force_n: 1.0,
            calibration: CalibrationContact::Bowing,
            string_conduction: StringConduction::Disc,
            mu_scale: 1.0,
        }
    }
}

/// The contact whose steady sliding converts the measured friction curve (Fig. 1) into μ(θ)
/// (`physics.md` §2.6; `crate::calibration`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationContact {
    /// The bowing contact itself (bow side swept at the sliding speed, steady spreading into
    /// the string), at [`ContactConfig::calibration_force_n`]: steady sliding of the bowing
    /// model then reproduces Fig. 1 at that force, so the thermal model and the friction-curve
    /// model share their steady friction and differ only in their dynamics.
    Bowing,
    /// W03's procedure: the perspex rig (moving side [`ContactConfig::rig_moving_side`], 1-D
    /// stationary side, so no steady conduction into it). Reproduces W03's Fig. 3.
    Rig,
}

/// Conduction from the contact patch into the string (the stationary side).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StringConduction {
    /// A uniformly heated disc of the contact radius on a half-space: 1-D at times short
    /// against a²/D, steady 3-D spreading (conductance (3π/8)·K/a) at long ones
    /// (`crate::kernel::ConductionKernel::disc_weights`).
    Disc,
    /// A 1-D half-space (W03's heat model as reconstructed): no steady state; the contact keeps
    /// warming for as long as the bow is drawn.
    OneDimensional,
}

impl ContactConfig {
    /// Heat capacity per unit area of the sheared layer, ρ_r·c_r·δ (J/(m²·K)) \[D\].
    pub fn layer_heat_capacity_j_per_m2_k(&self) -> f64 {
        self.rosin.density_kg_per_m3 * self.rosin.specific_heat_j_per_kg_k * self.layer_thickness_m
    }
    /// Checks every field; names the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "bow.contact.contact_radius_at_1n_m",
            self.contact_radius_at_1n_m,
            1e-6,
            1e-2,
        )?;
        check_range(
            "bow.contact.layer_thickness_m",
            self.layer_thickness_m,
            1e-9,
            1e-3,
        )?;
        self.rosin.validate("bow.contact.rosin")?;
        self.string_side.validate("bow.contact.string_side")?;
        self.bow_side.validate("bow.contact.bow_side")?;
        self.rig_moving_side
            .validate("bow.contact.rig_moving_side")?;
        check_range(
            "bow.contact.calibration_force_n",
            self.calibration_force_n,
            1e-3,
            100.0,
        )?;
        check_range("bow.contact.mu_scale", self.mu_scale, 0.1, 10.0)
    }
}

/// Which friction law drives the string.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionModel {
    /// Woodhouse's thermal model: μ set by the contact temperature.
    Thermal,
    /// The classic friction-curve model: μ set by the sliding speed, with hysteresis.
    Curve,
}

impl FrictionModel {
    /// Both models, thermal first.
    pub const ALL: [FrictionModel; 2] = [FrictionModel::Thermal, FrictionModel::Curve];
    /// Lower-case name (`thermal`, `curve`).
    pub fn name(self) -> &'static str {
        match self {
            FrictionModel::Thermal => "thermal",
            FrictionModel::Curve => "curve",
        }
    }
}

/// Internal simulation rate: the string runs at an integer multiple of the host rate close to
/// this target, and is decimated to the host rate with a band-limited FIR.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Quality {
    /// About 48 kHz internal (h ≈ 21 µs, the paper's thermal step).
    Draft,
    /// About 96 kHz internal (h ≈ 10 µs).
    Normal,
    /// About 192 kHz internal (h ≈ 5 µs, the paper's friction-curve step).
    High,
    /// About 384 kHz internal: the reference for convergence tests.
    Reference,
}

impl Quality {
    /// Target internal rate (Hz).
    pub fn target_rate_hz(self) -> f64 {
        match self {
            Quality::Draft => 48_000.0,
            Quality::Normal => 96_000.0,
            Quality::High => 192_000.0,
            Quality::Reference => 384_000.0,
        }
    }
    /// The default quality of each model, shown to have converged by `tests/convergence.rs`.
    pub fn default_for(model: FrictionModel) -> Self {
        match model {
            // W03 ran the thermal model at h ≈ 20 µs and the friction curve at ≈ 5 µs (§3.7).
            FrictionModel::Thermal => Quality::Draft,
            FrictionModel::Curve => Quality::High,
        }
    }
}

/// Everything needed to build a voice.
#[derive(Debug, Clone, PartialEq)]
pub struct VoiceConfig {
    /// The string.
    pub string: StringConfig,
    /// The steady-sliding friction curve (both models: the thermal model is calibrated from it).
    pub curve: FrictionCurve,
    /// The thermal contact.
    pub contact: ContactConfig,
    /// The friction model the voice starts with (switchable at run time without allocation).
    pub model: FrictionModel,
    /// Internal rate; `None` uses [`Quality::default_for`] the model.
    pub quality: Option<Quality>,
}

impl Default for VoiceConfig {
    fn default() -> Self {
        Self {
            string: StringConfig::default(),
            curve: FrictionCurve::default(),
            contact: ContactConfig::default(),
            model: FrictionModel::Thermal,
            quality: None,
        }
    }
}

impl VoiceConfig {
    /// The quality in force.
    pub fn quality(&self) -> Quality {
        self.quality.unwrap_or(Quality::default_for(self.model))
    }
    /// Checks the whole configuration.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.string.validate()?;
        self.curve.validate()?;
        self.contact.validate()?;
        crate::calibration::check_monotonic(&self.curve, &self.contact)
    }
}
