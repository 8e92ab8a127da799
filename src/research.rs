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
use crate::classify::{classify_string, Classification};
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
    let record = Record {
        slipping: &mut slipping,
        v_string: &mut v_string,
        bridge: &mut bridge,
        frames: keep_frames.then_some(&mut frames),
    };
    record_run(&mut string, n, record);
    let period_samples = spec.rate_hz / f0;
    let beta = string.waveguide().beta_effective();
    let classification = classify_string(
        &slipping,
        &v_string,
        &bridge,
        period_samples,
        beta,
        spec.velocity_m_per_s,
        f0,
    );
    Ok(RunOutput {
        classification,
        period_samples,
        frames,
    })
}

/// Where [`record_run`] puts what it records.
struct Record<'a> {
    slipping: &'a mut Vec<bool>,
    v_string: &'a mut Vec<f64>,
    bridge: &'a mut Vec<f64>,
    frames: Option<&'a mut Vec<Frame>>,
}

/// Ticks `string` `n` times into `record`: compiled for the baseline and for AVX2 with FMA and
/// chosen at run time, like the voice's loop (see `crate::voice`; the same bits either way).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn record_run(string: &mut BowedString, n: usize, record: Record) {
    let Record {
        slipping,
        v_string,
        bridge,
        mut frames,
    } = record;
    for _ in 0..n {
        let f = string.tick();
        slipping.push(f.contact.is_slipping());
        v_string.push(f.v_string_m_per_s);
        bridge.push(f.bridge_force_n);
        if let Some(frames) = frames.as_deref_mut() {
            frames.push(f);
        }
    }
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

/// How many cells of a grid ended in each outcome, serialised as a map in the order of
/// [`Regime::ALL`](crate::classify::Regime::ALL).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClassCounts(pub [usize; crate::classify::Regime::ALL.len()]);

impl ClassCounts {
    /// Counts the outcomes of `cells`.
    pub fn of(cells: &[Cell]) -> Self {
        let mut counts = [0; crate::classify::Regime::ALL.len()];
        for c in cells {
            let k = crate::classify::Regime::ALL
                .iter()
                .position(|&r| r == c.classification.regime)
                .expect("every regime is listed in Regime::ALL");
            counts[k] += 1;
        }
        Self(counts)
    }
    /// Cells that ended in `regime`.
    pub fn get(&self, regime: crate::classify::Regime) -> usize {
        let k = crate::classify::Regime::ALL
            .iter()
            .position(|&r| r == regime)
            .expect("every regime is listed in Regime::ALL");
        self.0[k]
    }
}

impl serde::Serialize for ClassCounts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (regime, n) in crate::classify::Regime::ALL.iter().zip(self.0) {
            map.serialize_entry(regime.name(), &n)?;
        }
        map.end()
    }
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
    /// Cells of the Helmholtz region: the largest 4-connected set of Helmholtz cells, on which
    /// the edges are located.
    pub helmholtz_region_cells: usize,
    /// Runs per outcome.
    pub classes: ClassCounts,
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

/// The largest 4-connected set of Helmholtz cells of a grid, as a mask indexed
/// `[β index][force index]`: neighbours share a β column and adjacent forces, or a force row
/// and adjacent β. Of equally large sets the first met (β ascending, then force) is taken.
/// Cells whose β or force is not on the axes are left out.
pub fn helmholtz_region(betas: &[f64], forces: &[f64], cells: &[Cell]) -> Vec<Vec<bool>> {
    use crate::classify::Regime;
    let (nb, nf) = (betas.len(), forces.len());
    let mut helm = vec![vec![false; nf]; nb];
    for c in cells {
        if c.classification.regime != Regime::Helmholtz {
            continue;
        }
        let i = betas.iter().position(|&b| b == c.beta);
        let j = forces.iter().position(|&f| f == c.force_n);
        if let (Some(i), Some(j)) = (i, j) {
            helm[i][j] = true;
        }
    }
    let mut label = vec![vec![0usize; nf]; nb];
    let (mut best, mut best_size, mut next) = (0, 0, 1);
    for i0 in 0..nb {
        for j0 in 0..nf {
            if !helm[i0][j0] || label[i0][j0] != 0 {
                continue;
            }
            let mut stack = vec![(i0, j0)];
            label[i0][j0] = next;
            let mut size = 0;
            while let Some((i, j)) = stack.pop() {
                size += 1;
                let mut visit = |a: usize, b: usize| {
                    if helm[a][b] && label[a][b] == 0 {
                        label[a][b] = next;
                        stack.push((a, b));
                    }
                };
                if i > 0 {
                    visit(i - 1, j);
                }
                if i + 1 < nb {
                    visit(i + 1, j);
                }
                if j > 0 {
                    visit(i, j - 1);
                }
                if j + 1 < nf {
                    visit(i, j + 1);
                }
            }
            if size > best_size {
                (best, best_size) = (next, size);
            }
            next += 1;
        }
    }
    label
        .iter()
        .map(|row| row.iter().map(|&l| best != 0 && l == best).collect())
        .collect()
}

/// Summarises `cells` of a grid with axes `betas` × `forces` (both ascending).
///
/// Edges are located on the Helmholtz region ([`helmholtz_region`]), not on isolated
/// Helmholtz cells: in each β column the region reaches, the upper edge lies between the
/// region's highest force and the next force above it (geometric midpoint), the lower edge
/// between its lowest force and the next below; an edge that runs off the grid is not located.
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
    let region = helmholtz_region(betas, forces, cells);
    let (mut upper, mut lower) = (Vec::new(), Vec::new());
    for (&beta, column) in betas.iter().zip(&region) {
        let (Some(lo), Some(hi)) = (
            column.iter().position(|&h| h),
            column.iter().rposition(|&h| h),
        ) else {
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
        helmholtz_region_cells: region.iter().flatten().filter(|&&h| h).count(),
        classes: ClassCounts::of(cells),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::{Classification, Regime};

    fn cell(beta: f64, force_n: f64, regime: Regime) -> Cell {
        Cell {
            beta,
            force_n,
            classification: Classification {
                regime,
                slips_per_period: usize::from(regime == Regime::Helmholtz),
                period_ratio: None,
                transient_periods: (regime == Regime::Helmholtz).then_some(10.0),
                slip_fraction: None,
            },
        }
    }

    /// A grid from a picture: rows from the highest force down, columns β ascending; `H` is
    /// Helmholtz, anything else raucous.
    fn grid(rows: &[&str]) -> (Vec<f64>, Vec<f64>, Vec<Cell>) {
        let nb = rows[0].len();
        let nf = rows.len();
        let betas = log_space(0.02, 0.4, nb);
        let forces = log_space(0.01, 10.0, nf);
        let mut cells = Vec::new();
        for (i, &b) in betas.iter().enumerate() {
            for (j, &f) in forces.iter().enumerate() {
                let h = rows[nf - 1 - j].as_bytes()[i] == b'H';
                cells.push(cell(
                    b,
                    f,
                    if h {
                        Regime::Helmholtz
                    } else {
                        Regime::Raucous
                    },
                ));
            }
        }
        (betas, forces, cells)
    }

    #[test]
    fn edges_come_from_the_connected_region_not_from_stray_cells() {
        // A wedge with one stray Helmholtz cell far above it (column 1) and one below it
        // (column 4), neither touching the wedge.
        let (betas, forces, cells) = grid(&[
            "......", ".H....", "......", "HH....", "HHHH..", ".HHHHH", "..HHHH", "....H.",
            "......", "....H.",
        ]);
        let region = helmholtz_region(&betas, &forces, &cells);
        let s = summarise_grid(&betas, &forces, &cells);
        assert_eq!(s.helmholtz_cells, 18);
        assert_eq!(s.helmholtz_region_cells, 16);
        assert!(!region[1][8], "the stray cell above is not in the region");
        assert!(!region[4][0], "the stray cell below is not in the region");
        // Column 1's region reaches force 6: its upper edge lies between forces 6 and 7, not
        // above the stray cell at force 8.
        let upper1 = s
            .upper_edge
            .iter()
            .find(|e| (e.0 / betas[1] - 1.0).abs() < 1e-12)
            .unwrap()
            .1;
        assert!(
            (upper1 / (forces[6] * forces[7]).sqrt() - 1.0).abs() < 1e-12,
            "{upper1}"
        );
        // Column 4's region reaches down to force 2: its lower edge lies between forces 1 and
        // 2 (the stray cell at force 0 would have put it off the grid).
        let lower4 = s
            .lower_edge
            .iter()
            .find(|e| (e.0 / betas[4] - 1.0).abs() < 1e-12)
            .unwrap()
            .1;
        assert!(
            (lower4 / (forces[1] * forces[2]).sqrt() - 1.0).abs() < 1e-12,
            "{lower4}"
        );
        assert_eq!(s.upper_edge.len(), 6);
        assert_eq!(s.lower_edge.len(), 6);
        assert_eq!(s.classes.get(Regime::Helmholtz), 18);
        assert_eq!(s.classes.get(Regime::Raucous), 42);
    }

    #[test]
    fn the_largest_of_two_regions_is_the_region() {
        let (betas, forces, cells) = grid(&["HH..H", "HH..H", "....H", "....H", "....H"]);
        let region = helmholtz_region(&betas, &forces, &cells);
        let s = summarise_grid(&betas, &forces, &cells);
        assert_eq!(s.helmholtz_region_cells, 5);
        assert!(region[4].iter().all(|&h| h));
        assert!(!region[0][4]);
        // Only column 4 has a region: its edges run off the grid both ways.
        assert!(s.upper_edge.is_empty() && s.lower_edge.is_empty());
        assert_eq!(s.upper_boundary_slope, None);
    }

    #[test]
    fn no_helmholtz_cell_means_no_region() {
        let (betas, forces, cells) = grid(&["...", "..."]);
        let s = summarise_grid(&betas, &forces, &cells);
        assert_eq!(s.helmholtz_region_cells, 0);
        assert!(s.upper_edge.is_empty() && s.lower_edge.is_empty());
    }
}
