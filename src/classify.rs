//! Classification of a bowed-string run into the paper's outcomes (W03 Figs. 4–5;
//! `physics.md` §5.4), from the solver's own stick/slip record, plus one outcome the paper's
//! list lacks: a string held stuck to the bow.
//!
//! The rules, in the order they are applied. P0 is the nominal period, β the bow position,
//! v_b the bow speed, Δv = v − v_b the sliding velocity, T the repetition time found in rule 5.
//!
//! 1. **Episodes.** Maximal runs of slipping samples. A stick interruption shorter than
//!    [`MICRO_FRACTION`]·P0 does not split a slip, and a slip shorter than that is ignored:
//!    these are the partial micro-slips that follow recapture (in this model mostly the
//!    torsional reflection from the bridge, 2βL/c_t after capture). A slip still running at the
//!    end of the record is incomplete and is not used.
//! 2. **Stuck.** No slip in the analysis window (the last [`WINDOW_PERIODS`] periods) and the
//!    string sticking for at least 1 − [`MICRO_FRACTION`] of it, with the bow moving: the string
//!    is dragged along with the bow (its displacement grows with the bow's until static friction
//!    gives way, if ever). Nothing oscillates, but nothing decays either: the bow never lets go.
//! 3. **Decaying.** No complete slip in the window (the bow slides over the string without
//!    recapture, or only micro-slips remain), or the AC part of the bow-point velocity below
//!    [`DECAY_RMS_FRACTION`] of the bow speed.
//! 4. **Which slips count** (depth criterion). The depth of a slip is its largest |Δv|. Only a
//!    slip at least [`RIPPLE_DEPTH_FRACTION`] as deep as the deepest slip of the window counts;
//!    a shallower one is a Schelleng ripple that touched the friction limit (see below).
//! 5. **Periodicity.** The smallest k (up to [`max_slips_per_repetition`], about 2/β) such that
//!    every onset-to-onset span over k slips equals the same T within ±[`PERIOD_TOLERANCE`]·P0,
//!    the pattern repeats at least [`MIN_REPETITIONS`] times after its first occurrence, it fills
//!    the window (no gap at either end longer than the pattern's longest onset-to-onset spacing
//!    plus the tolerance: a motion that stopped is not periodic), and T is ALF (rule 6) or a
//!    fraction of P0 (rule 7). The pattern is sought first over all complete slips, a position of
//!    it counting when its typical depth passes rule 4, then over the slips deep enough on their
//!    own. Without such a k the run is **raucous** (non-periodic, or periodic at a span unrelated
//!    to P0: 1.10 < T/P0 < 1.4, or between fractions).
//! 6. **ALF** when T ≥ [`ALF_FACTOR`]·P0 (anomalous low frequency).
//! 7. **Relation to P0.** Otherwise T is P0/m for a whole m ≥ 1: m·T within
//!    [[`HELMHOLTZ_LOW`], [`HELMHOLTZ_HIGH`]]·P0 (the upper margin allows the pitch flattening of
//!    heavy bowing). The motion then has m·k slips per nominal period.
//! 8. **Multiple slipping** when m·k ≥ 2: several slips per nominal period, whether each
//!    period's slips differ (double slipping at P0) or repeat every P0/m (the string vibrating in
//!    m segments). k is bounded by the physics, not by a fixed cap: a slip needs the corner's
//!    round trip to the bridge, about βP0, so a period holds up to about 1/β of them; the search
//!    goes to 2/β so that ALF patterns (T up to about 2 P0) are found as well.
//! 9. **Helmholtz** when m·k = 1, every counted slip of the window lasts a fraction of T within
//!    [β/2, 3β + w_L] (the slip-length tolerance below), and the bridge force has one
//!    dominant jump per period. One slip per period that is too long (near-continuous sliding,
//!    where the string rests and the bow slides over it while a pulse circulates) or too short
//!    (a slip cut short by a second corner), or two comparable bridge-force jumps (S-motion),
//!    is a Raman **higher type**: periodic at the nominal pitch, but not the Helmholtz motion.
//!
//! # Slip length of a Helmholtz motion
//!
//! In the Helmholtz motion the slip lasts exactly the corner's round trip from the bow to the
//! bridge and back, βP0. A real corner has width: it reaches the bow as a rising edge and returns
//! as a falling one. The string breaks away somewhere on the rising edge and is recaptured
//! somewhere on the falling edge (it slides on the plateau between them and cannot stick there),
//! so with edges of width w the slip lasts between β − w and β + w of the period.
//!
//! - The string's losses round every corner by at least `w_L` each period, whatever the friction
//!   does: the two reflections a corner meets in a period are each band-limited
//!   ([`crate::reflection::BandLimit`] at [`crate::reflection::BAND_LIMIT_HZ`]), and
//!   [`loss_rounding_periods`] measures the 10–90 % rise time of a step through both, at the
//!   run's rate, as a fraction of the period. With the default 12 kHz band limit (an
//!   eighth-order Butterworth per reflection, [`crate::config::StringConfig::band_limit_hz`];
//!   physics.md §3.3's 10 kHz two-pole filter before) it is 47–48 µs at 192 kHz and above,
//!   51 µs at 96 kHz and 59 µs at 48 kHz (the bilinear transform's phase warping at 0.25·fs):
//!   0.0070, 0.0075 and 0.0086 P0 at 146.8 Hz. The constant-Q loss adds a Lorentzian spread of
//!   only P0/(2Q) = 0.001 P0 at Q = 500 and is left out.
//! - **Upper bound 3β + w_L.** The friction law rounds the corner further (the thermal model
//!   more than the friction curve, W03 Figs. 2–3): its edges get a width w beyond the losses'.
//!   While w ≤ β the edges do not overlap and the slip has a plateau at the full step H = v_b/β.
//!   Wider, the falling edge starts before the rising one has finished, and the slip only reaches
//!   H·β/w (the peak of two ramps of width w, β apart). A corner is still the Helmholtz corner
//!   while its slip reaches at least half the step, twice what the largest ripple can (H/4, see
//!   below): w ≤ 2β. A rounder corner slides less than half the step for longer than 3β; it is
//!   no longer a corner but a slow swell (an under-bowed string slides for 0.955 of the period at
//!   β = 0.03, at about v_b, resting under the bow while a pulse circulates; for 0.87–0.90 at
//!   β = 0.265). With the losses' w_L on top, a
//!   Helmholtz slip lasts at most 3β + w_L of the period (with the 12 kHz band limit at 96 kHz,
//!   3.37β at β = 0.02 and 3.07β at β = 0.1 for the cello D; the thermal model's slips measure
//!   1.2–2.2β).
//! - **Lower bound β/2.** A slip shorter than βP0 ends before the corner is back: the string
//!   slid faster than the Helmholtz plateau and was recaptured early. The mean sliding speed of
//!   a slip of fraction s is exactly v_b/s (the bow-point velocity averages to zero over a
//!   period, and it is v_b while sticking), against the corner's step H = v_b/β. What can make
//!   the string slide faster than H is the friction curve's jump at breakaway (Friedlander's
//!   construction: the friction drops from μ_s·F toward the sliding branch and the string jumps
//!   by at most (μ_s − μ_d)·F/(2Z0)). Inside Schelleng's wedge F < F_max = 2·Z0·v_b/(β·(μ_s −
//!   μ_d)) (physics.md §5.1), so that jump is below v_b/β = H: the string slides at less than
//!   2H at any instant, on average too, so v_b/s < 2v_b/β and s > β/2. (Thermal friction has no
//!   such jump, μ following the contact temperature; its slips are longer than β.) A shorter
//!   slip needs more than the one corner: a higher type (the friction curve's one-slip motions of
//!   0.2–0.45 β at β ≥ 0.19 and 0.14–0.7 N, whose bridge force has four or five comparable humps
//!   per period, not a sawtooth). The friction curve's slips do get shorter than β in a Helmholtz
//!   motion: at β = 0.1 and 0.4 N its slip is 1.0β at 192 kHz and 0.74β at 768 kHz (a sharper
//!   jump, then a linear return), under a clean sawtooth at the bridge.
//!
//! Since the mean sliding speed is v_b/s, the bounds are also bounds on it, from
//! v_b/(3β + w_L) to 2v_b/β: a slip of 0.955 P0 at β = 0.03 slides at about v_b, the string
//! almost at rest under the bow, not at the Helmholtz v_b/β.
//!
//! # Secondary slips and Schelleng ripples
//!
//! While the string sticks, the bow holds the bow point like a clamp and reflects what arrives
//! from the bridge side. Schelleng ripples are that reflected part of the Helmholtz corner's
//! velocity step H, held back at breakaway or after recapture, trapped between the bow and the
//! bridge (they repeat every βP0, the bow–bridge round trip). For the motion to be a Helmholtz
//! motion the corner must pass the bow: what is transmitted exceeds what is reflected, so the
//! ripples carry less than H/2 between them, and since they are launched at two edges
//! (breakaway and recapture), a ripple carries less than H/4. A ripple makes the string slip
//! again only by carrying the bow-point velocity past what static friction holds; while it
//! slides, the string moves with what the ripple brings (thermal friction cannot drop at
//! breakaway: μ follows the contact temperature, which cannot jump), so its sliding velocity
//! stays below the ripple's amplitude, H/4. The main slip slides at the full step, H. So a slip
//! counts only if its depth is at least 1/4 of the deepest slip's ([`RIPPLE_DEPTH_FRACTION`]).
//! (With the friction curve the jump to the sliding branch can deepen a ripple's slip; the same
//! bound is kept.) A real double slip, a second corner, slides at a third or more of the main
//! slip's speed (the thermal model at β = 0.265, F = 0.02 N: 0.34).
//!
//! The transient length of a Helmholtz run is the number of nominal periods from the first slip
//! to the onset after which every counted slip is a Helmholtz slip (one per period, each span
//! within tolerance, each length within the bounds above).

use serde::{Deserialize, Serialize};

/// Analysis window (nominal periods at the end of the run).
pub const WINDOW_PERIODS: f64 = 10.0;
/// Micro-slip and micro-stick threshold (fraction of P0).
pub const MICRO_FRACTION: f64 = 0.02;
/// AC RMS of the bow-point velocity below this fraction of |v_bow| counts as decaying.
pub const DECAY_RMS_FRACTION: f64 = 0.05;
/// Tolerance on spans between slip onsets (fraction of P0).
pub const PERIOD_TOLERANCE: f64 = 0.03;
/// Lowest repetition time (P0) accepted as the nominal pitch.
pub const HELMHOLTZ_LOW: f64 = 0.97;
/// Highest repetition time (P0) accepted as the nominal pitch: allows the pitch flattening of
/// heavy bowing.
pub const HELMHOLTZ_HIGH: f64 = 1.10;
/// Repetition time (P0) from which a periodic motion is ALF (half an octave low is √2 ≈ 1.41).
pub const ALF_FACTOR: f64 = 1.4;
/// A second bridge-force jump at least this fraction of the largest makes a higher type.
pub const HIGHER_TYPE_JUMP_RATIO: f64 = 0.5;
/// A slip counts only if its largest |Δv| is at least this fraction of the deepest slip's in
/// the window: a Schelleng ripple carries less than a quarter of the corner's step (module
/// docs).
pub const RIPPLE_DEPTH_FRACTION: f64 = 0.25;
/// Fewest repetitions of the slip pattern after its first occurrence, in the window, for it to
/// count as periodic (2k + 1 onsets for k slips per repetition).
pub const MIN_REPETITIONS: usize = 2;
/// Reflections a corner meets in one period (the bridge-side and the finger-side segment).
pub const REFLECTIONS_PER_PERIOD: usize = 2;

/// The corner rounding w_L of the string's losses, in periods: the 10–90 % rise time of a unit
/// step through the band limits of the [`REFLECTIONS_PER_PERIOD`] reflections a corner meets in
/// one period ([`crate::reflection::BandLimit`] at the default
/// [`crate::reflection::BAND_LIMIT_HZ`], at the run's rate `period_samples · f0_hz`), divided by the period. Computed from the filter itself
/// (crossings interpolated between samples); capped at one period.
pub fn loss_rounding_periods(period_samples: f64, f0_hz: f64) -> f64 {
    use crate::reflection::{BandLimit, BandLimitState, BAND_LIMIT_HZ};
    let band = BandLimit::new(BAND_LIMIT_HZ, period_samples * f0_hz);
    let mut states = [BandLimitState::default(); REFLECTIONS_PER_PERIOD];
    let crossing = |prev: f64, y: f64, i: usize, level: f64| {
        (i as f64 - 1.0) + (level - prev) / (y - prev).max(f64::MIN_POSITIVE)
    };
    let (mut prev, mut t10) = (0.0, None);
    for i in 0..=(period_samples.ceil() as usize) {
        let y = states.iter_mut().fold(1.0, |x, s| s.tick(&band, x));
        if t10.is_none() && y >= 0.1 {
            t10 = Some(crossing(prev, y, i, 0.1));
        }
        if let (Some(t10), true) = (t10, y >= 0.9) {
            return (crossing(prev, y, i, 0.9) - t10) / period_samples;
        }
        prev = y;
    }
    1.0
}

/// The range of slip fractions (slip length over the period) of a Helmholtz slip at bow
/// position `beta`, with loss rounding `rounding` (periods): `[β/2, 3β + w_L]`.
pub fn helmholtz_slip_fraction_range(beta: f64, rounding: f64) -> (f64, f64) {
    (0.5 * beta, 3.0 * beta + rounding)
}

/// Most slips per repetition searched for at bow position `beta`: 2/β (rounded up), since a
/// slip takes about βP0 and ALF repetitions last up to about 2 P0.
pub fn max_slips_per_repetition(beta: f64) -> usize {
    (2.0 / beta.max(1e-3)).ceil() as usize
}

/// The outcome of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// One slip per period at the nominal pitch, lasting about βP0 (square).
    Helmholtz,
    /// Several slips per nominal period (x).
    MultipleSlip,
    /// No sustained oscillation (dot).
    Decaying,
    /// Non-periodic, raucous motion (+).
    Raucous,
    /// Anomalous low frequency: periodic well below the nominal pitch (triangle).
    Alf,
    /// Periodic Raman higher type at the nominal pitch, such as S-motion (star).
    HigherType,
    /// The string held stuck to the bow for the whole analysis window, dragged along with it
    /// (not in the paper's list).
    Stuck,
}

impl Regime {
    /// All outcomes: the paper's six in its order, then [`Regime::Stuck`].
    pub const ALL: [Regime; 7] = [
        Regime::Helmholtz,
        Regime::MultipleSlip,
        Regime::Decaying,
        Regime::Raucous,
        Regime::Alf,
        Regime::HigherType,
        Regime::Stuck,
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
            Regime::Stuck => "stuck",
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
    /// Slips per nominal period (m·k for a repetition of k slips every P0/m); for ALF, slips
    /// per repetition; 0 when not periodic.
    pub slips_per_period: usize,
    /// Repetition time in nominal periods, when periodic.
    pub period_ratio: Option<f64>,
    /// Transient length in nominal periods (Helmholtz runs only).
    pub transient_periods: Option<f64>,
    /// Median slip length over the repetition time, when periodic with one slip per repetition.
    pub slip_fraction: Option<f64>,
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

/// Largest |v − v_bow| over an episode (m/s).
fn depth(e: &Episode, v_string: &[f64], v_bow: f64) -> f64 {
    v_string[e.start..e.start + e.len]
        .iter()
        .map(|v| (v - v_bow).abs())
        .fold(0.0, f64::max)
}

/// Median of a non-empty list.
fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.total_cmp(b));
    xs[xs.len() / 2]
}

/// The whole m ≥ 1 for which a repetition of `ratio` nominal periods is P0/m (rule 7), if any.
fn fraction_of_period(ratio: f64, beta: f64) -> Option<usize> {
    (1..=max_slips_per_repetition(beta))
        .find(|&m| (HELMHOLTZ_LOW..=HELMHOLTZ_HIGH).contains(&(ratio * m as f64)))
}

/// The smallest k such that the slips repeat every k (rule 5 of the module docs) with a
/// repetition that is ALF or P0/m (rules 6–7); returns `(k, median span, m)`, with m `None`
/// for ALF. `window` is the analysis window `(first index, end)`, the end being one past the
/// last sample or the onset of a slip cut off by the end of the record. A looser k that happens
/// to fit the ±3 % tolerance at an unrelated span (e.g. 2 slips every 0.4 P0 of a motion with
/// 5 slips per period) does not hide the true one.
fn repetition(
    slips: &[Episode],
    period_samples: f64,
    beta: f64,
    window: (usize, usize),
) -> Option<(usize, f64, Option<usize>)> {
    let tol = PERIOD_TOLERANCE * period_samples;
    let (start, end) = window;
    // Pattern sizes that repeat at a span unrelated to P0: their multiples repeat too, at
    // multiples of that span, and say nothing new.
    let mut unrelated: Vec<usize> = Vec::new();
    for k in 1..=max_slips_per_repetition(beta) {
        if slips.len() < k * MIN_REPETITIONS + 1 {
            break;
        }
        if unrelated.iter().any(|u| k % u == 0) {
            continue;
        }
        let spans: Vec<f64> = slips
            .windows(k + 1)
            .map(|w| (w[k].start - w[0].start) as f64)
            .collect();
        let span = median(spans.clone());
        if !spans.iter().all(|s| (s - span).abs() <= tol) {
            continue;
        }
        // The pattern fills the window: neither end leaves a gap longer than the longest
        // onset-to-onset spacing of the pattern itself.
        let spacing = slips
            .windows(2)
            .map(|w| (w[1].start - w[0].start) as f64)
            .fold(0.0, f64::max);
        let (first, last) = (slips[0].start, slips[slips.len() - 1].start);
        if (first - start) as f64 > spacing + tol || (end - last) as f64 > spacing + tol {
            continue;
        }
        let ratio = span / period_samples;
        if ratio >= ALF_FACTOR {
            return Some((k, span, None));
        }
        if let Some(m) = fraction_of_period(ratio, beta) {
            return Some((k, span, Some(m)));
        }
        unrelated.push(k);
    }
    None
}

/// The periodic pattern of a window's complete slips and which of them count (rules 4–5):
/// `(counted slips, slips counted per repetition, repetition time in samples, m)` with the
/// repetition P0/m, or m `None` for ALF.
///
/// If all the slips repeat every k, a position of the pattern counts when its median depth
/// reaches [`RIPPLE_DEPTH_FRACTION`] of the deepest position's (judging positions, not single
/// slips, keeps a secondary slip that slowly deepens or fades near the threshold from making
/// the run look aperiodic). Otherwise the slips at least that fraction as deep as the deepest
/// slip must repeat on their own.
fn pattern(
    complete: &[Episode],
    depths: &[f64],
    period_samples: f64,
    beta: f64,
    window: (usize, usize),
) -> Option<(Vec<Episode>, usize, f64, Option<usize>)> {
    if let Some((k_all, span, m)) = repetition(complete, period_samples, beta, window) {
        let typical: Vec<f64> = (0..k_all)
            .map(|j| median(depths.iter().skip(j).step_by(k_all).copied().collect()))
            .collect();
        let main = typical.iter().copied().fold(0.0, f64::max);
        let counted: Vec<bool> = typical
            .iter()
            .map(|&d| d >= RIPPLE_DEPTH_FRACTION * main)
            .collect();
        let k = counted.iter().filter(|&&c| c).count();
        let slips = complete
            .iter()
            .enumerate()
            .filter(|(i, _)| counted[i % k_all])
            .map(|(_, e)| *e)
            .collect();
        return Some((slips, k, span, m));
    }
    let deepest = depths.iter().copied().fold(0.0, f64::max);
    let deep: Vec<Episode> = complete
        .iter()
        .zip(depths)
        .filter(|(_, &d)| d >= RIPPLE_DEPTH_FRACTION * deepest)
        .map(|(e, _)| *e)
        .collect();
    let (k, span, m) = repetition(&deep, period_samples, beta, window)?;
    Some((deep, k, span, m))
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

/// Classifies a run of the default string (the cello D, 146.8 Hz: its loss rounding sets the
/// Helmholtz slip-length tolerance) from its per-sample record: stick/slip state, bow-point
/// velocity (m/s) and bridge force (N), with the nominal period in samples, the bow position β
/// and the bow speed (m/s). See [`classify_string`] for any other string.
pub fn classify(
    slipping: &[bool],
    v_string: &[f64],
    bridge_force: &[f64],
    period_samples: f64,
    beta: f64,
    v_bow: f64,
) -> Classification {
    classify_string(
        slipping,
        v_string,
        bridge_force,
        period_samples,
        beta,
        v_bow,
        crate::config::StringConfig::default().f0_hz,
    )
}

/// [`classify`] for a string of fundamental `f0_hz` (which sets the loss rounding w_L of the
/// Helmholtz slip-length tolerance, [`loss_rounding_periods`]).
pub fn classify_string(
    slipping: &[bool],
    v_string: &[f64],
    bridge_force: &[f64],
    period_samples: f64,
    beta: f64,
    v_bow: f64,
    f0_hz: f64,
) -> Classification {
    let n = slipping.len();
    let window = ((WINDOW_PERIODS * period_samples) as usize).min(n);
    let start = n - window;
    let all = episodes(slipping, period_samples);
    let none = Classification {
        regime: Regime::Decaying,
        slips_per_period: 0,
        period_ratio: None,
        transient_periods: None,
        slip_fraction: None,
    };

    // Rule 2: stuck.
    let touches_window = all.iter().any(|e| e.start + e.len > start);
    let sticking = slipping[start..].iter().filter(|&&s| !s).count();
    if v_bow != 0.0
        && window > 0
        && !touches_window
        && sticking as f64 >= (1.0 - MICRO_FRACTION) * window as f64
    {
        return Classification {
            regime: Regime::Stuck,
            ..none
        };
    }

    // Rule 3: decaying.
    let complete: Vec<Episode> = all
        .iter()
        .copied()
        .filter(|e| e.start >= start && e.start + e.len < n)
        .collect();
    let v = &v_string[start..];
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    let rms =
        (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / v.len().max(1) as f64).sqrt();
    if complete.is_empty() || rms < DECAY_RMS_FRACTION * v_bow.abs() {
        return none;
    }

    // Rules 4 and 5: the slips that count, and their repetition.
    let depths: Vec<f64> = complete.iter().map(|e| depth(e, v_string, v_bow)).collect();
    let deepest = depths.iter().copied().fold(0.0, f64::max);
    // The window ends at the onset of a slip still running at the end of the record, if any.
    let end = all
        .last()
        .filter(|e| e.start + e.len >= n && e.start >= start)
        .map_or(n, |e| e.start);
    let Some((slips, k, span, m)) = pattern(&complete, &depths, period_samples, beta, (start, end))
    else {
        return Classification {
            regime: Regime::Raucous,
            ..none
        };
    };
    let ratio = span / period_samples;
    let slip_fraction =
        (k == 1).then(|| median(slips.iter().map(|e| e.len as f64 / span).collect()));
    let periodic = Classification {
        slips_per_period: k,
        period_ratio: Some(ratio),
        slip_fraction,
        ..none
    };
    // Rule 6: ALF (rule 7, the repetition is P0/m otherwise, is checked by `repetition`).
    let Some(m) = m else {
        return Classification {
            regime: Regime::Alf,
            ..periodic
        };
    };
    // Rule 8: multiple slipping.
    if m * k >= 2 {
        return Classification {
            regime: Regime::MultipleSlip,
            slips_per_period: m * k,
            ..periodic
        };
    }
    // Rule 9: Helmholtz or a higher type.
    let (lo, hi) =
        helmholtz_slip_fraction_range(beta, loss_rounding_periods(period_samples, f0_hz));
    let helmholtz_slip = |e: &Episode| (lo..=hi).contains(&(e.len as f64 / span));
    if !slips.iter().all(helmholtz_slip)
        || jump_ratio(&bridge_force[start..], span, beta) >= HIGHER_TYPE_JUMP_RATIO
    {
        return Classification {
            regime: Regime::HigherType,
            ..periodic
        };
    }
    // Transient: walk back from the end while the counted slips stay Helmholtz slips.
    let tol = PERIOD_TOLERANCE * period_samples;
    let counted: Vec<Episode> = all
        .iter()
        .copied()
        .filter(|e| {
            e.start + e.len < n && depth(e, v_string, v_bow) >= RIPPLE_DEPTH_FRACTION * deepest
        })
        .collect();
    let mut j = counted.len() - 1;
    while j > 0
        && helmholtz_slip(&counted[j - 1])
        && ((counted[j].start - counted[j - 1].start) as f64 - span).abs() <= tol
    {
        j -= 1;
    }
    let transient = (counted[j].start - all[0].start) as f64 / period_samples;
    Classification {
        regime: Regime::Helmholtz,
        transient_periods: Some(transient),
        ..periodic
    }
}

#[cfg(test)]
mod tests {
    //! Synthetic records built to be each class: the bow-point velocity is v_b while sticking
    //! and dips by the slip's depth (a triangle) while slipping; the bridge force is a sawtooth
    //! that rises through the repetition and drops at the main slip's onset.

    use super::*;

    /// Samples per nominal period of the synthetic records.
    const P: usize = 1000;
    /// Bow speed (m/s).
    const VB: f64 = 0.05;

    /// One slip of a repeating pattern: onset and length (fractions of the pattern's span),
    /// depth (m/s).
    #[derive(Clone, Copy)]
    struct Slip {
        onset: f64,
        len: f64,
        depth: f64,
    }

    fn slip(onset: f64, len: f64, depth: f64) -> Slip {
        Slip { onset, len, depth }
    }

    struct Record {
        slipping: Vec<bool>,
        v: Vec<f64>,
        bridge: Vec<f64>,
    }

    impl Record {
        fn new() -> Self {
            Record {
                slipping: Vec::new(),
                v: Vec::new(),
                bridge: Vec::new(),
            }
        }
        /// Appends `count` repetitions, each `span` nominal periods long, of `pattern`
        /// (`depth_at(r, i)` may change slip i's depth in repetition r).
        fn repeat(
            mut self,
            count: usize,
            span: f64,
            pattern: &[Slip],
            depth_at: impl Fn(usize, usize) -> f64,
        ) -> Self {
            let n = (span * P as f64).round() as usize;
            for r in 0..count {
                for t in 0..n {
                    let x = t as f64 / n as f64;
                    let mut state = (false, VB);
                    for (i, s) in pattern.iter().enumerate() {
                        if x >= s.onset && x < s.onset + s.len {
                            let u = (x - s.onset) / s.len;
                            let tri = 1.0 - (2.0 * u - 1.0).abs();
                            let d = depth_at(r, i) * s.depth;
                            state = (true, VB - d * tri.max(0.05));
                        }
                    }
                    self.slipping.push(state.0);
                    self.v.push(state.1);
                    // Sawtooth: falls from 1 to −1 over a corner's width after the main slip's
                    // onset, then rises back through the rest of the repetition.
                    const CORNER: f64 = 0.01;
                    let since = (x - pattern[0].onset).rem_euclid(1.0);
                    let f = if since < CORNER {
                        1.0 - 2.0 * since / CORNER
                    } else {
                        -1.0 + 2.0 * (since - CORNER) / (1.0 - CORNER)
                    };
                    self.bridge.push(f);
                }
            }
            self
        }
        fn steady(self, count: usize, span: f64, pattern: &[Slip]) -> Self {
            self.repeat(count, span, pattern, |_, _| 1.0)
        }
        fn classify(&self, beta: f64) -> Classification {
            classify(&self.slipping, &self.v, &self.bridge, P as f64, beta, VB)
        }
    }

    /// A Helmholtz slip of fraction `s` (onset at 0), sliding at the mean speed v_b/s.
    fn helmholtz(s: f64) -> Slip {
        slip(0.0, s, 2.0 * VB / s)
    }

    #[test]
    fn a_helmholtz_motion_with_rounded_corners_is_helmholtz() {
        // β = 0.1 with the thermal model's 1.45β slip (physics.md §6).
        let c = Record::new()
            .steady(40, 1.0, &[helmholtz(0.145)])
            .classify(0.1);
        assert_eq!(c.regime, Regime::Helmholtz, "{c:?}");
        assert_eq!(c.slips_per_period, 1);
        assert!((c.period_ratio.unwrap() - 1.0).abs() < 1e-9);
        assert!((c.slip_fraction.unwrap() - 0.145).abs() < 0.002);
        assert_eq!(c.transient_periods, Some(0.0));
    }

    #[test]
    fn the_slip_length_bounds_are_half_beta_and_three_beta_plus_the_loss_rounding() {
        let w = loss_rounding_periods(P as f64, 146.8);
        // A rise time: the same at any rate, in periods proportional to f0, and a few tens of
        // microseconds for a band limit of 10-20 kHz.
        let fine = loss_rounding_periods(4.0 * P as f64, 146.8);
        assert!(
            (fine / w - 1.0).abs() < 0.05,
            "w_L {w} vs {fine} at 4x the rate"
        );
        let violin_e = loss_rounding_periods(P as f64 * 146.8 / 659.3, 659.3);
        assert!(
            (violin_e / w - 659.3 / 146.8).abs() < 0.3,
            "{violin_e} vs {w}"
        );
        let rise_s = w / 146.8;
        assert!((20e-6..150e-6).contains(&rise_s), "rise time {rise_s} s");
        let (lo, hi) = helmholtz_slip_fraction_range(0.1, w);
        assert_eq!(lo, 0.05);
        assert!((hi - (0.3 + w)).abs() < 1e-12);
        for (s, expect) in [
            (lo + 0.003, Regime::Helmholtz),
            (lo - 0.003, Regime::HigherType),
            (hi - 0.003, Regime::Helmholtz),
            (hi + 0.003, Regime::HigherType),
        ] {
            let c = Record::new().steady(40, 1.0, &[helmholtz(s)]).classify(0.1);
            assert_eq!(c.regime, expect, "slip fraction {s}: {c:?}");
        }
    }

    #[test]
    fn near_continuous_sliding_is_not_helmholtz() {
        // β = 0.03 sliding 0.955 of each period at about v_b, as the thermal model does at
        // 0.108 N and 384 kHz.
        let c = Record::new()
            .steady(40, 1.0, &[slip(0.0, 0.955, 3.0 * VB)])
            .classify(0.03);
        assert_eq!(c.regime, Regime::HigherType, "{c:?}");
        assert!(c.slip_fraction.unwrap() > 0.9);
    }

    #[test]
    fn a_slip_cut_short_by_a_second_corner_is_a_higher_type() {
        // β = 0.265 with a slip of 0.3β, as the friction curve does at 0.35-0.7 N.
        let c = Record::new()
            .steady(40, 1.0, &[slip(0.0, 0.08, 10.0 * VB)])
            .classify(0.265);
        assert_eq!(c.regime, Regime::HigherType, "{c:?}");
    }

    #[test]
    fn a_ripple_that_touches_the_friction_limit_is_not_a_second_slip() {
        let main = helmholtz(0.3);
        for depth in [0.02, 0.05, 0.09, 0.2] {
            let ripple = slip(0.34, 0.03, depth * main.depth);
            let c = Record::new()
                .steady(40, 1.0, &[main, ripple])
                .classify(0.265);
            assert_eq!(c.regime, Regime::Helmholtz, "ripple {depth}: {c:?}");
        }
        // A second slip a third as deep as the main one is double slipping.
        let second = slip(0.55, 0.25, 0.34 * main.depth);
        let c = Record::new()
            .steady(40, 1.0, &[main, second])
            .classify(0.265);
        assert_eq!(c.regime, Regime::MultipleSlip, "{c:?}");
        assert_eq!(c.slips_per_period, 2);
    }

    #[test]
    fn a_secondary_slip_fading_through_the_threshold_keeps_the_run_periodic() {
        let main = helmholtz(0.3);
        let second = slip(0.55, 0.25, main.depth);
        // Depth 0.32 of the main slip, fading to 0.22 over the run.
        let c = Record::new()
            .repeat(40, 1.0, &[main, second], |r, i| {
                if i == 1 {
                    0.32 - 0.1 * r as f64 / 39.0
                } else {
                    1.0
                }
            })
            .classify(0.265);
        assert_ne!(c.regime, Regime::Raucous, "{c:?}");
    }

    #[test]
    fn nine_slips_per_period_are_multiple_slipping() {
        // β = 0.05: slips every 0.09-0.16 P0 lasting 1.2β, as the friction curve does at
        // 0.02 N (more than the six a fixed cap allowed).
        let onsets = [0.0, 0.158, 0.258, 0.358, 0.459, 0.555, 0.652, 0.752, 0.841];
        let pattern: Vec<Slip> = onsets
            .iter()
            .enumerate()
            .map(|(i, &o)| slip(o, 0.06, VB * (2.0 + 0.2 * (i % 3) as f64)))
            .collect();
        let c = Record::new().steady(40, 1.0, &pattern).classify(0.05);
        assert_eq!(c.regime, Regime::MultipleSlip, "{c:?}");
        assert_eq!(c.slips_per_period, 9);
        assert!((c.period_ratio.unwrap() - 1.0).abs() < 0.01);
    }

    #[test]
    fn motion_at_a_half_or_a_third_of_the_period_is_multiple_slipping() {
        for (m, beta) in [(2usize, 0.13), (3, 0.16)] {
            let span = 1.0 / m as f64;
            let c = Record::new()
                .steady(40 * m, span, &[slip(0.0, 0.3, 5.0 * VB)])
                .classify(beta);
            assert_eq!(c.regime, Regime::MultipleSlip, "P0/{m}: {c:?}");
            assert_eq!(c.slips_per_period, m);
            assert!((c.period_ratio.unwrap() - span).abs() < 0.01, "{c:?}");
        }
    }

    #[test]
    fn a_string_held_for_the_whole_window_is_stuck() {
        let n = 40 * P;
        let stuck = Record {
            slipping: vec![false; n],
            v: vec![VB; n],
            bridge: (0..n).map(|i| i as f64 * 1e-5).collect(),
        };
        assert_eq!(stuck.classify(0.4).regime, Regime::Stuck);
        // The same record with a bow at rest: nothing happens at all.
        let c = classify(
            &stuck.slipping,
            &vec![0.0; n],
            &stuck.bridge,
            P as f64,
            0.4,
            0.0,
        );
        assert_eq!(c.regime, Regime::Decaying);
        // Slipping in the window, even once, is not stuck.
        let mut once = Record::new().steady(30, 1.0, &[helmholtz(0.1)]).steady(
            1,
            6.0,
            &[slip(0.5, 0.02, 5.0 * VB)],
        );
        once.slipping.extend(vec![false; 4 * P]);
        once.v.extend(vec![VB; 4 * P]);
        once.bridge.extend(vec![0.0; 4 * P]);
        assert_ne!(once.classify(0.1).regime, Regime::Stuck);
    }

    #[test]
    fn continuous_sliding_and_dying_oscillation_are_decaying() {
        let n = 40 * P;
        // The bow slides over a string at rest.
        let c = classify(
            &vec![true; n],
            &vec![0.0; n],
            &vec![0.0; n],
            P as f64,
            0.1,
            VB,
        );
        assert_eq!(c.regime, Regime::Decaying);
        // Slips with a bow-point velocity that hardly moves.
        let mut faint = Record::new().steady(40, 1.0, &[slip(0.0, 0.12, 0.02 * VB)]);
        faint.v.iter_mut().for_each(|v| *v = VB + (*v - VB) * 0.1);
        assert_eq!(faint.classify(0.1).regime, Regime::Decaying);
    }

    #[test]
    fn regular_slips_well_below_the_pitch_are_alf() {
        let c = Record::new()
            .steady(25, 1.6, &[helmholtz(0.1)])
            .classify(0.1);
        assert_eq!(c.regime, Regime::Alf, "{c:?}");
        assert!((c.period_ratio.unwrap() - 1.6).abs() < 0.01);
    }

    #[test]
    fn irregular_slips_are_raucous() {
        // Spans drawn from a fixed pseudo-random sequence between 0.6 and 1.4 P0.
        let mut rec = Record::new();
        let mut x: u32 = 12345;
        for _ in 0..40 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            let span = 0.6 + 0.8 * f64::from(x >> 16 & 0x7fff) / 32768.0;
            rec = rec.steady(1, span, &[helmholtz(0.12 / span)]);
        }
        assert_eq!(rec.classify(0.1).regime, Regime::Raucous);
        // A span unrelated to P0 (1.2 P0: neither the pitch nor ALF) is raucous too.
        let c = Record::new()
            .steady(30, 1.2, &[helmholtz(0.1)])
            .classify(0.1);
        assert_eq!(c.regime, Regime::Raucous, "{c:?}");
    }

    #[test]
    fn two_comparable_bridge_force_jumps_make_a_higher_type() {
        let mut rec = Record::new().steady(40, 1.0, &[helmholtz(0.12)]);
        // S-motion-like bridge force: a square wave, two equal jumps per period.
        for (i, f) in rec.bridge.iter_mut().enumerate() {
            *f = if (i % P) < P / 2 { 1.0 } else { -1.0 };
        }
        assert_eq!(rec.classify(0.1).regime, Regime::HigherType);
    }

    #[test]
    fn the_transient_runs_from_the_first_slip_to_steady_helmholtz_motion() {
        let main = helmholtz(0.13);
        let second = slip(0.5, 0.1, main.depth);
        let c = Record::new()
            .steady(20, 1.0, &[main, second])
            .steady(30, 1.0, &[main])
            .classify(0.1);
        assert_eq!(c.regime, Regime::Helmholtz, "{c:?}");
        assert!((c.transient_periods.unwrap() - 20.0).abs() < 0.01, "{c:?}");
    }

    #[test]
    fn a_slip_cut_off_by_the_end_of_the_record_is_not_judged() {
        let mut rec = Record::new().steady(40, 1.0, &[helmholtz(0.13)]);
        rec.slipping.extend(vec![true; P / 2]);
        rec.v.extend(vec![VB - 0.2; P / 2]);
        rec.bridge.extend(vec![0.0; P / 2]);
        // The last slip has lasted 0.5 P0 so far, far beyond 3β + w_L: it is not over.
        assert_eq!(rec.classify(0.1).regime, Regime::Helmholtz);
    }

    #[test]
    fn every_outcome_has_a_unique_name() {
        for r in Regime::ALL {
            assert_eq!(Regime::from_name(r.name()), Some(r));
        }
        assert_eq!(Regime::from_name("stuck"), Some(Regime::Stuck));
        assert_eq!(Regime::from_name("held"), None);
    }
}
