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
    /// Bow onset (s): the bow velocity rises linearly from 0 over this time (force applied at
    /// once). 0 = abrupt start, as in the paper's runs from rest.
    pub onset_s: f64,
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
            onset_s: 0.0,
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
    let controls = Controls {
        bow_force_n: spec.force_n,
        bow_velocity_m_per_s: spec.velocity_m_per_s,
        beta: spec.beta,
        f0_hz: f0,
        bow_on: true,
    };
    if spec.onset_s > 0.0 {
        string.set_controls(&Controls {
            bow_velocity_m_per_s: 0.0,
            ..controls
        });
        string.set_ramp_time(spec.onset_s);
    }
    string.set_controls(&controls);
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

/// One cell of a Schelleng grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Bow position β.
    pub beta: f64,
    /// Bow force (N).
    pub force_n: f64,
    /// Outcome.
    pub classification: Classification,
}

/// Summary statistics of a Schelleng grid (the `summary.json` of `rosin schelleng`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GridSummary {
    /// Number of runs.
    pub runs: usize,
    /// Runs that ended in Helmholtz motion.
    pub helmholtz_cells: usize,
    /// `helmholtz_cells / runs`.
    pub helmholtz_fraction: f64,
    /// Median transient length of the Helmholtz runs (periods), if any.
    pub median_transient_periods: Option<f64>,
    /// Least-squares slope of log F against log β along the upper edge of the Helmholtz region.
    pub upper_boundary_slope: Option<f64>,
    /// Least-squares slope along the lower edge.
    pub lower_boundary_slope: Option<f64>,
    /// Located points (β, F) of the upper edge.
    #[serde(skip)]
    pub upper_edge: Vec<(f64, f64)>,
    /// Located points (β, F) of the lower edge.
    #[serde(skip)]
    pub lower_edge: Vec<(f64, f64)>,
}

/// Fewest β columns with a located edge for a slope fit.
pub const MIN_EDGE_POINTS: usize = 3;

/// Summarises `cells` of a grid with axes `betas` × `forces` (both ascending).
///
/// Edges: in each β column with Helmholtz cells, the upper edge lies between the highest
/// Helmholtz force and the next force above it (geometric midpoint), the lower edge between the
/// lowest Helmholtz force and the next below; an edge that runs off the grid is not located.
/// The slopes are least-squares fits of log F on log β over the located edges, `None` with
/// fewer than [`MIN_EDGE_POINTS`] columns.
pub fn summarise_grid(betas: &[f64], forces: &[f64], cells: &[Cell]) -> GridSummary {
    use crate::classify::Regime;
    let runs = cells.len();
    let is_h = |c: &Cell| c.classification.regime == Regime::Helmholtz;
    let helmholtz_cells = cells.iter().filter(|c| is_h(c)).count();
    let mut transients: Vec<f64> = cells
        .iter()
        .filter_map(|c| {
            if is_h(c) {
                c.classification.transient_periods
            } else {
                None
            }
        })
        .collect();
    transients.sort_by(|a, b| a.total_cmp(b));
    let median_transient_periods = if transients.is_empty() {
        None
    } else {
        let n = transients.len();
        Some(if n % 2 == 1 {
            transients[n / 2]
        } else {
            0.5 * (transients[n / 2 - 1] + transients[n / 2])
        })
    };
    let (mut upper, mut lower) = (Vec::new(), Vec::new());
    for &beta in betas {
        let helm: Vec<usize> = forces
            .iter()
            .enumerate()
            .filter(|(_, &f)| {
                cells
                    .iter()
                    .any(|c| c.beta == beta && c.force_n == f && is_h(c))
            })
            .map(|(i, _)| i)
            .collect();
        let (Some(&lo), Some(&hi)) = (helm.first(), helm.last()) else {
            continue;
        };
        if hi + 1 < forces.len() {
            upper.push((beta.ln(), 0.5 * (forces[hi].ln() + forces[hi + 1].ln())));
        }
        if lo > 0 {
            lower.push((beta.ln(), 0.5 * (forces[lo].ln() + forces[lo - 1].ln())));
        }
    }
    GridSummary {
        runs,
        helmholtz_cells,
        helmholtz_fraction: if runs > 0 {
            helmholtz_cells as f64 / runs as f64
        } else {
            0.0
        },
        median_transient_periods,
        upper_boundary_slope: slope(&upper),
        lower_boundary_slope: slope(&lower),
        upper_edge: upper.iter().map(|&(b, f)| (b.exp(), f.exp())).collect(),
        lower_edge: lower.iter().map(|&(b, f)| (b.exp(), f.exp())).collect(),
    }
}

/// Least-squares slope of y on x, `None` for fewer than [`MIN_EDGE_POINTS`] points or no spread.
pub fn slope(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < MIN_EDGE_POINTS {
        return None;
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}
