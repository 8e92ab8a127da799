//! Classification of a bowed-string run into the paper's outcomes (W03 Figs. 4–5;
//! `physics.md` §5.4), from the solver's own stick/slip record.
//!
//! 1. **Episodes.** Maximal runs of slipping samples. A stick interruption shorter than
//!    [`MICRO_FRACTION`] of the nominal period P0 does not split a slip, and a slip shorter than
//!    that is ignored: these are the partial micro-slips that follow recapture (in this model,
//!    mostly the torsional reflection from the bridge, which returns 2βL/c_t after capture).
//! 2. **Decaying.** No episode in the analysis window (the last [`WINDOW_PERIODS`] periods), or
//!    the AC part of the bow-point velocity below [`DECAY_RMS_FRACTION`] of the bow speed.
//! 3. **Periodicity.** The smallest k ≤ [`MAX_SLIPS`] such that every onset-to-onset span over k
//!    episodes in the window equals the same repetition time T within ±[`PERIOD_TOLERANCE`]·P0.
//! 4. **Helmholtz** when k = 1 and T is within [`HELMHOLTZ_LOW`, `HELMHOLTZ_HIGH`]·P0, unless the
//!    bridge force has two comparable jumps per period: then a Raman **higher type** (S-motion).
//! 5. **Multiple slipping** when k ≥ 2 and T is in the Helmholtz band.
//! 6. **ALF** when T ≥ [`ALF_FACTOR`]·P0 (anomalous low frequency).
//! 7. Otherwise **raucous** (non-periodic).
//!
//! The transient length of a Helmholtz run is the number of nominal periods from the first slip
//! to the onset after which every episode is a Helmholtz slip (one per period, each span within
//! tolerance).

use serde::{Deserialize, Serialize};

/// Analysis window (nominal periods at the end of the run).
pub const WINDOW_PERIODS: f64 = 10.0;
/// Micro-slip and micro-stick threshold (fraction of P0).
pub const MICRO_FRACTION: f64 = 0.02;
/// AC RMS of the bow-point velocity below this fraction of |v_bow| counts as decaying.
pub const DECAY_RMS_FRACTION: f64 = 0.05;
/// Tolerance on spans between onsets (fraction of P0).
pub const PERIOD_TOLERANCE: f64 = 0.03;
/// Most slips per period recognised as multiple slipping.
pub const MAX_SLIPS: usize = 6;
/// Lowest repetition time (P0) accepted as the nominal pitch.
pub const HELMHOLTZ_LOW: f64 = 0.97;
/// Highest repetition time (P0) accepted as the nominal pitch: allows the pitch flattening of
/// heavy bowing.
pub const HELMHOLTZ_HIGH: f64 = 1.10;
/// Repetition time (P0) from which a periodic motion is ALF (half an octave low is √2 ≈ 1.41).
pub const ALF_FACTOR: f64 = 1.4;
/// A second bridge-force jump at least this fraction of the largest makes a higher type.
pub const HIGHER_TYPE_JUMP_RATIO: f64 = 0.5;

/// The outcome of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// One slip per period at the nominal pitch (square).
    Helmholtz,
    /// Several slips per period (x).
    MultipleSlip,
    /// No sustained oscillation (dot).
    Decaying,
    /// Non-periodic, raucous motion (+).
    Raucous,
    /// Anomalous low frequency: periodic well below the nominal pitch (triangle).
    Alf,
    /// Periodic Raman higher type such as S-motion (star).
    HigherType,
}

impl Regime {
    /// All outcomes in the paper's order.
    pub const ALL: [Regime; 6] = [
        Regime::Helmholtz,
        Regime::MultipleSlip,
        Regime::Decaying,
        Regime::Raucous,
        Regime::Alf,
        Regime::HigherType,
    ];
    /// Snake-case name, as written in CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Regime::Helmholtz => "helmholtz",
            Regime::MultipleSlip => "multiple_slip",
            Regime::Decaying => "decaying",
            Regime::Raucous => "raucous",
            Regime::Alf => "alf",
            Regime::HigherType => "higher_type",
        }
    }
    /// Parses [`Regime::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// The result of [`classify`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Classification {
    /// The outcome.
    pub regime: Regime,
    /// Slips per repetition (k), 0 when decaying or raucous.
    pub slips_per_period: usize,
    /// Repetition time in nominal periods, when periodic.
    pub period_ratio: Option<f64>,
    /// Transient length in nominal periods (Helmholtz runs only).
    pub transient_periods: Option<f64>,
}

/// A slip episode: first sample and length (samples).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Episode {
    /// Index of the first slipping sample.
    pub start: usize,
    /// Number of samples (including merged micro-sticks).
    pub len: usize,
}

/// Slip episodes of a stick/slip record, with micro-sticks merged and micro-slips dropped.
pub fn episodes(slipping: &[bool], period_samples: f64) -> Vec<Episode> {
    let micro = (MICRO_FRACTION * period_samples).ceil() as usize;
    let mut raw: Vec<Episode> = Vec::new();
    let mut i = 0;
    while i < slipping.len() {
        if slipping[i] {
            let start = i;
            while i < slipping.len() && slipping[i] {
                i += 1;
            }
            match raw.last_mut() {
                Some(last) if start - (last.start + last.len) < micro => last.len = i - last.start,
                _ => raw.push(Episode {
                    start,
                    len: i - start,
                }),
            }
        } else {
            i += 1;
        }
    }
    raw.retain(|e| e.len >= micro);
    raw
}

/// Smallest k such that all spans `onsets[i+k] − onsets[i]` agree within the tolerance;
/// returns `(k, median span)`.
fn repetition(onsets: &[usize], period_samples: f64) -> Option<(usize, f64)> {
    let tol = PERIOD_TOLERANCE * period_samples;
    for k in 1..=MAX_SLIPS {
        if onsets.len() < k + 2 {
            break;
        }
        let mut spans: Vec<f64> = onsets
            .windows(k + 1)
            .map(|w| (w[k] - w[0]) as f64)
            .collect();
        spans.sort_by(|a, b| a.total_cmp(b));
        let median = spans[spans.len() / 2];
        if spans.iter().all(|s| (s - median).abs() <= tol) {
            return Some((k, median));
        }
    }
    None
}

/// Ratio of the second-largest to the largest bridge-force jump per period. The bridge force is
/// first averaged over one bridge-side round trip (`w = β·P0` samples), which removes the
/// Schelleng ripples (they repeat at exactly that period) and turns every corner into a ramp of
/// length w; a jump is then the change over [`MICRO_FRACTION`]·P0, and the second jump must lie
/// more than `w` plus 10 % of a period away from the first (modulo the period). The sawtooth's
/// own slope scores about β relative to its corner, below [`HIGHER_TYPE_JUMP_RATIO`].
fn jump_ratio(bridge_force: &[f64], period_samples: f64, beta: f64) -> f64 {
    let w = ((beta * period_samples).round() as usize).max(1);
    let span = ((MICRO_FRACTION * period_samples).round() as usize).max(1);
    if bridge_force.len() <= w + span + 2 {
        return 0.0;
    }
    let mut smooth = Vec::with_capacity(bridge_force.len() - w + 1);
    let mut acc: f64 = bridge_force[..w].iter().sum();
    smooth.push(acc / w as f64);
    for i in w..bridge_force.len() {
        acc += bridge_force[i] - bridge_force[i - w];
        smooth.push(acc / w as f64);
    }
    let jumps: Vec<f64> = (span..smooth.len())
        .map(|i| (smooth[i] - smooth[i - span]).abs())
        .collect();
    let Some((imax, &jmax)) = jumps.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return 0.0;
    };
    if jmax <= 0.0 {
        return 0.0;
    }
    let p = (period_samples.round() as usize).max(1);
    let guard = w + span + p / 10;
    if 2 * guard >= p {
        return 0.0; // no room for a second corner at this β
    }
    let second = jumps
        .iter()
        .enumerate()
        .filter(|(i, _)| {
            let d = i.abs_diff(imax) % p;
            d > guard && p - d > guard
        })
        .map(|(_, &j)| j)
        .fold(0.0, f64::max);
    second / jmax
}

/// Classifies a run from its per-sample record: stick/slip state, bow-point velocity (m/s) and
/// bridge force (N), with the nominal period in samples, the bow position β and the bow speed
/// (m/s).
pub fn classify(
    slipping: &[bool],
    v_string: &[f64],
    bridge_force: &[f64],
    period_samples: f64,
    beta: f64,
    v_bow: f64,
) -> Classification {
    let n = slipping.len();
    let window = ((WINDOW_PERIODS * period_samples) as usize).min(n);
    let start = n - window;
    let all = episodes(slipping, period_samples);
    let in_window: Vec<usize> = all
        .iter()
        .filter(|e| e.start >= start)
        .map(|e| e.start)
        .collect();
    let none = Classification {
        regime: Regime::Decaying,
        slips_per_period: 0,
        period_ratio: None,
        transient_periods: None,
    };

    let v = &v_string[start..];
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    let rms =
        (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / v.len().max(1) as f64).sqrt();
    if in_window.is_empty() || rms < DECAY_RMS_FRACTION * v_bow.abs() {
        return none;
    }
    let Some((k, span)) = repetition(&in_window, period_samples) else {
        return Classification {
            regime: Regime::Raucous,
            ..none
        };
    };
    let ratio = span / period_samples;
    let periodic = Classification {
        slips_per_period: k,
        period_ratio: Some(ratio),
        ..none
    };
    if ratio >= ALF_FACTOR {
        return Classification {
            regime: Regime::Alf,
            ..periodic
        };
    }
    if !(HELMHOLTZ_LOW..=HELMHOLTZ_HIGH).contains(&ratio) {
        return Classification {
            regime: Regime::Raucous,
            ..periodic
        };
    }
    if k >= 2 {
        return Classification {
            regime: Regime::MultipleSlip,
            ..periodic
        };
    }
    if jump_ratio(&bridge_force[start..], span, beta) >= HIGHER_TYPE_JUMP_RATIO {
        return Classification {
            regime: Regime::HigherType,
            ..periodic
        };
    }
    // Transient: walk back from the end while spans stay Helmholtz.
    let tol = PERIOD_TOLERANCE * period_samples;
    let onsets: Vec<usize> = all.iter().map(|e| e.start).collect();
    let mut j = onsets.len() - 1;
    while j > 0 && ((onsets[j] - onsets[j - 1]) as f64 - span).abs() <= tol {
        j -= 1;
    }
    let transient = (onsets[j] - onsets[0]) as f64 / period_samples;
    Classification {
        regime: Regime::Helmholtz,
        transient_periods: Some(transient),
        ..periodic
    }
}
