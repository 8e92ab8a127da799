//! Research runs as in the paper (W03 §2–3): a string from rest bowed with constant force,
//! velocity and position, recorded per internal sample and classified (Figs. 2–5).
//!
//! ```
//! use rosin::research::{RunSpec, run};
//! use rosin::{FrictionModel, VoiceConfig, classify::Regime};
//! let spec = RunSpec { duration_s: 0.4, ..RunSpec::paper(FrictionModel::Thermal, 0.1, 0.3) };
//! let out = run(&VoiceConfig::default(), &spec, false).unwrap();
//! assert_eq!(out.classification.regime, Regime::Helmholtz);
//! ```

use crate::bow::Frame;
use crate::classify::{classify, Classification};
use crate::config::{FrictionModel, Quality, VoiceConfig};
use crate::controls::Controls;
use crate::error::ConfigError;
use crate::string::BowedString;

/// The paper's run length (s): 59 periods at 147 Hz.
pub const PAPER_DURATION_S: f64 = 0.4;
/// The paper's bow speed (m/s) \[S\].
pub const PAPER_VELOCITY_M_PER_S: f64 = 0.05;

/// One run from rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSpec {
    /// Friction model.
    pub model: FrictionModel,
    /// Bow position β.
    pub beta: f64,
    /// Bow force (N).
    pub force_n: f64,
    /// Bow velocity (m/s).
    pub velocity_m_per_s: f64,
    /// Run length (s).
    pub duration_s: f64,
    /// Internal rate (Hz).
    pub rate_hz: f64,
}

impl RunSpec {
    /// The paper's conditions (0.4 s, 0.05 m/s) at the model's default internal rate.
    pub fn paper(model: FrictionModel, beta: f64, force_n: f64) -> Self {
        Self {
            model,
            beta,
            force_n,
            velocity_m_per_s: PAPER_VELOCITY_M_PER_S,
            duration_s: PAPER_DURATION_S,
            rate_hz: Quality::default_for(model).target_rate_hz(),
        }
    }
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutput {
    /// The outcome and transient length.
    pub classification: Classification,
    /// Nominal period (samples at the run's rate).
    pub period_samples: f64,
    /// Every frame, if asked for.
    pub frames: Vec<Frame>,
}

/// Runs `spec` on the string of `config` (its model is replaced by the spec's). Keeps the
/// frames if `keep_frames`. Allocates.
pub fn run(
    config: &VoiceConfig,
    spec: &RunSpec,
    keep_frames: bool,
) -> Result<RunOutput, ConfigError> {
    let config = VoiceConfig {
        model: spec.model,
        ..config.clone()
    };
    let mut string = BowedString::new(&config, spec.rate_hz)?;
    let f0 = config.string.f0_hz;
    string.set_controls(&Controls {
        bow_force_n: spec.force_n,
        bow_velocity_m_per_s: spec.velocity_m_per_s,
        beta: spec.beta,
        f0_hz: f0,
        bow_on: true,
    });
    let n = (spec.duration_s * spec.rate_hz).round() as usize;
    let mut slipping = Vec::with_capacity(n);
    let mut v_string = Vec::with_capacity(n);
    let mut bridge = Vec::with_capacity(n);
    let mut frames = Vec::with_capacity(if keep_frames { n } else { 0 });
    for _ in 0..n {
        let f = string.tick();
        slipping.push(f.contact.is_slipping());
        v_string.push(f.v_string_m_per_s);
        bridge.push(f.bridge_force_n);
        if keep_frames {
            frames.push(f);
        }
    }
    let period_samples = spec.rate_hz / f0;
    let beta = string.waveguide().beta_effective();
    let classification = classify(
        &slipping,
        &v_string,
        &bridge,
        period_samples,
        beta,
        spec.velocity_m_per_s,
    );
    Ok(RunOutput {
        classification,
        period_samples,
        frames,
    })
}

/// `n` values log-spaced from `lo` to `hi` inclusive.
pub fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![lo],
        _ => (0..n)
            .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
            .collect(),
    }
}
