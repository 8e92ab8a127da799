//! The string as a digital waveguide split at the bow (McIntyre, Schumacher & Woodhouse 1983;
//! `physics.md` §3.1–3.4).
//!
//! Four segments, each a round trip from the bow to a termination and back: transverse bridge
//! side (βL) and finger side ((1−β)L), and the same two for torsional waves, whose delays are
//! shorter by `c/c_t`. Each segment is a fractional delay, a band limit
//! ([`crate::config::StringConfig::band_limit_hz`]), a constant-Q loss filter, (transverse only) a stiffness dispersion
//! allpass, and the sign inversion of a rigid end.
//!
//! Tuning: the loop (bridge + finger round trips) has phase delay exactly `fs/f0` samples at f0,
//! filter phase delays included, so the free string sounds at f0 for any β. When β is so small
//! that the bridge segment would be shorter than its filters plus [`MIN_DELAY_SAMPLES`], the
//! bow is moved out to the smallest feasible β (reported by [`Waveguide::beta_effective`]); the
//! pitch is kept. Torsional segments are clamped the same way without moving the bow (their
//! exact tuning is not audible). Stopping the string (a new f0) keeps the tension, mass and
//! stiffness: the stopped length is `c/(2·f0)`.
//!
//! Playing techniques: a pluck ([`Waveguide::pluck`], [`crate::pluck`]) adds the waves of a
//! released finger shape to the transverse segments, in the lines and in the reflection filters'
//! states; a touching finger ([`Waveguide::set_touch_position`], [`crate::touch`]) is a junction
//! acting in place on two ages of the finger-side line. Neither costs anything while unused.

use crate::config::{StringConfig, BETA_MAX, F0_MIN_HZ};
use crate::delay::{DelayLine, Tap, MIN_DELAY_SAMPLES};
use crate::pluck::{Pluck, PluckShape, PluckWaves, PLUCK_MIN_WIDTH_SAMPLES};
use crate::reflection::{
    allpass_group_delay, allpass_phase_delay, design_constant_q, design_dispersion,
    stiff_phase_delay_s, AllpassCascade, BandLimit, BandLimitState, ConstantQLoss,
    ConstantQLossLanes, ConstantQLossState, FitGrid, DISPERSION_FIT_HZ, DISPERSION_STAGES,
    LOSS_FIT_POINTS,
};
use std::f64::consts::PI;

/// The loss filters are fitted again when f0 has moved by more than this fraction since their
/// last fit (a design for a nearby f0 keeps them and retunes only the delays and the
/// dispersion): the decay Q of every mode then stays within this fraction of its fitted value,
/// as a segment's loss per round trip scales with its length. 1 % is 17 cents: vibrato refits
/// now and then, a slow glide every 17 cents.
pub const LOSS_REFIT_RELATIVE: f64 = 0.01;
/// As [`LOSS_REFIT_RELATIVE`], for β: the loop's length, and so its total loss, does not change
/// with β, only the share of the bridge segment, which the finger segment's fit makes up for.
/// This is the least move that refits; each string waits for a move of its own between this
/// and twice it ([`beta_refit_threshold`]).
pub const LOSS_REFIT_BETA_RELATIVE: f64 = 0.05;

/// The relative move of β that refits the losses of a string last fitted at `f0_hz`: between
/// [`LOSS_REFIT_BETA_RELATIVE`] and twice it, spread over the pitches. All the voices of a
/// plugin follow one bow-position parameter, and with one threshold every sounding voice would
/// refit in the same block (24 µs each: 1.5 ms for 64 voices, over the deadline of a 64-sample
/// block); spread so, a chord's voices refit at different moments of the stroke. The spread is
/// a Weyl sequence in the pitch (the golden ratio's fractional part per semitone), so the
/// twelve notes of an octave get thresholds at least 0.28 % apart (`tests/glide.rs`); it
/// depends on nothing but the pitch, so renders stay reproducible. A refit that comes later is
/// harmless: moving the bow moves loss between the two segments while the loop's total, which
/// sets every mode's decay, stays put (the delays are retuned at every design either way).
pub fn beta_refit_threshold(f0_hz: f64) -> f64 {
    LOSS_REFIT_BETA_RELATIVE * (1.0 + pitch_spread(f0_hz))
}

/// Where in `[0, 1)` a string at `f0_hz` sits in the spread of the thresholds of β that redesign
/// it ([`beta_refit_threshold`], and the retunes' `rosin::string::redesign_beta_threshold`): the
/// fractional part of the golden ratio times the pitch in semitones.
pub fn pitch_spread(f0_hz: f64) -> f64 {
    let semitones = 12.0 * f0_hz.log2();
    (semitones * 0.618_033_988_749_894_8).rem_euclid(1.0)
}

/// Room (samples) kept for the bridge segment's loss-filter delay when β is clamped (the
/// band-limit delay is added to it).
pub const BRIDGE_FILTER_ALLOWANCE_SAMPLES: f64 = 1.0;
/// Extra delay-line room (samples) beyond the longest nominal delay.
const CAPACITY_MARGIN_SAMPLES: f64 = 64.0;
/// A pluck's filter priming runs until the slowest filter pole has decayed by this factor
/// (twice over, for the cascades); the state left out is below 1e-24 of the wave's.
const PRIMING_DECAY: f64 = 1e-12;
/// Longest filter priming (samples); reached only by filters with a pole above 0.9995.
const PRIMING_MAX_SAMPLES: usize = 1 << 16;
/// Youngest age (samples) a touch junction may act on the returning wave at: the read
/// interpolator's newest tap is one sample younger than its delay's integer part, so two samples
/// younger than that is never read yet.
const TOUCH_READ_MARGIN_SAMPLES: f64 = 2.0;

/// One round trip bow → end → bow.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    line: DelayLine,
    delay_samples: f64,
    tap: Tap,
    loss: ConstantQLoss,
    dispersion_coeff: f64,
    filter_delay_samples: f64,
}

/// The band limit's group delay and loss (nepers) at the points of a loss fit's grid. They
/// depend only on the grid's lowest frequency (the loop's fundamental), so a refit for a new β
/// at the same pitch, the common one (β automated on a held note), reuses them: they are about
/// a fifth of a refit's work.
#[derive(Debug, Clone, PartialEq)]
struct BandAtGrid {
    f_lo_hz: f64,
    grid: FitGrid,
    group: [f64; LOSS_FIT_POINTS],
    nepers: [f64; LOSS_FIT_POINTS],
}

impl BandAtGrid {
    fn new(f_lo_hz: f64, fs: f64, band: &BandLimit) -> Self {
        let grid = FitGrid::new(f_lo_hz, fs);
        Self {
            f_lo_hz,
            grid,
            group: core::array::from_fn(|m| band.group_delay_at(&grid.points[m])),
            nepers: core::array::from_fn(|m| band.nepers_at(&grid.points[m])),
        }
    }

    /// A copy of `cache` for the grid from `f_lo_hz` at `fs` Hz, computed again if it holds
    /// another one (no allocation: the arrays are copied).
    fn cached(cache: &mut Option<Self>, f_lo_hz: f64, fs: f64, band: &BandLimit) -> Self {
        match cache {
            Some(c) if c.f_lo_hz == f_lo_hz => c.clone(),
            _ => cache.insert(Self::new(f_lo_hz, fs, band)).clone(),
        }
    }
}

/// The filter states of a primed segment ([`Segment::add_wave`]), to be added to its lane.
type Primed = (BandLimitState, ConstantQLossState, AllpassCascade);

/// Lanes of [`Filters`]: the transverse bridge and finger segments, the torsional ones.
const LANE_BRIDGE: usize = 0;
const LANE_FINGER: usize = 1;
/// The number of segments, each a lane of [`Filters`].
const LANES: usize = 4;
/// The transverse segments, the first lanes of [`Filters`]: only they have a dispersion
/// allpass (torsional waves are not dispersive).
const TRANSVERSE_LANES: usize = 2;

/// The reflection filters of the four segments (band limit, constant-Q loss, dispersion), run
/// together as four lanes of one filter so that each step is one vector operation; lane `l`
/// keeps segment `l`'s coefficients (refreshed by every design). Each lane computes exactly
/// what a filter of its own would, in the same order. The dispersion runs on the transverse
/// lanes alone: the torsional ones would only pass through a cascade of coefficient 0.
#[derive(Debug, Clone, PartialEq)]
struct Filters {
    band: BandLimitState<LANES>,
    loss: ConstantQLossState<LANES>,
    loss_coeffs: ConstantQLossLanes<LANES>,
    dispersion: AllpassCascade<TRANSVERSE_LANES>,
    dispersion_coeffs: [f64; TRANSVERSE_LANES],
}

impl Filters {
    fn new() -> Self {
        let lossless = ConstantQLoss::default();
        Self {
            band: BandLimitState::default(),
            loss: ConstantQLossState::default(),
            loss_coeffs: ConstantQLossLanes::new([&lossless; LANES]),
            dispersion: AllpassCascade::default(),
            dispersion_coeffs: [0.0; TRANSVERSE_LANES],
        }
    }

    /// The lanes' coefficients from the segments' (in lane order).
    fn set_coefficients(&mut self, segments: [&Segment; LANES]) {
        self.loss_coeffs = ConstantQLossLanes::new(segments.map(|s| &s.loss));
        self.dispersion_coeffs =
            [segments[LANE_BRIDGE], segments[LANE_FINGER]].map(|s| s.dispersion_coeff);
    }

    /// The waves `x` read from the four lines, reflected (before the ends' sign inversion).
    #[inline(always)]
    fn tick(&mut self, band: &BandLimit, x: [f64; LANES]) -> [f64; LANES] {
        let y = self.band.tick_lanes(band, x);
        let y = self.loss.tick_lanes(&self.loss_coeffs, y);
        let d = self
            .dispersion
            .tick_lanes(self.dispersion_coeffs, [y[LANE_BRIDGE], y[LANE_FINGER]]);
        [d[0], d[1], y[2], y[3]]
    }

    /// Adds a primed segment's filter states to lane `lane`, a transverse one.
    fn add_to_lane(&mut self, lane: usize, (b, l, d): &Primed) {
        debug_assert!(
            lane < TRANSVERSE_LANES,
            "only transverse segments are primed"
        );
        self.band.add_to_lane(lane, b);
        self.loss.add_to_lane(lane, l);
        self.dispersion.add_to_lane(lane, d);
    }

    fn flush_states(&mut self) {
        self.band.flush_states();
        self.loss.flush_states();
        self.dispersion.flush_states();
    }

    /// Silences every lane (the coefficients stay).
    fn clear(&mut self) {
        self.band = BandLimitState::default();
        self.loss = ConstantQLossState::default();
        self.dispersion = AllpassCascade::default();
    }
}

impl Segment {
    /// Sets the filters' delay at the loop fundamental `w0` (rad/sample) for a round trip of
    /// `total` samples with dispersion coefficient `a` (dropped if the segment is too short to
    /// hold it), and the read position that goes with it.
    /// `band_delay` is the band limit's phase delay at `w0` (the same for every segment, so
    /// computed once per design: arctangents are most of a retune's cost).
    fn place_filters(&mut self, band_delay: f64, total: f64, mut a: f64, w0: f64) {
        let stages = DISPERSION_STAGES as f64;
        let fixed_delay = self.loss.phase_delay(w0) + band_delay;
        let dispersion_delay = stages * allpass_phase_delay(a, w0);
        if total - fixed_delay - dispersion_delay < MIN_DELAY_SAMPLES {
            a = 0.0; // too short for its dispersion: degrade to a dispersionless segment
        }
        self.dispersion_coeff = a;
        self.filter_delay_samples = fixed_delay + if a != 0.0 { dispersion_delay } else { 0.0 };
        self.tap = self.line.tap(
            (total - self.filter_delay_samples).clamp(MIN_DELAY_SAMPLES, self.line.max_delay()),
        );
    }

    fn new(max_delay_samples: f64) -> Self {
        Self {
            line: DelayLine::new(max_delay_samples + CAPACITY_MARGIN_SAMPLES),
            delay_samples: MIN_DELAY_SAMPLES,
            tap: Tap::default(),
            loss: ConstantQLoss::default(),
            dispersion_coeff: 0.0,
            filter_delay_samples: 0.0,
        }
    }

    /// The wave the line delivers to this segment's filters at this sample.
    #[inline(always)]
    fn read(&self) -> f64 {
        self.line.read_tap(&self.tap)
    }

    /// The round trip in force (samples): the line's delay plus the filters' phase delay at f0.
    fn round_trip_samples(&self) -> f64 {
        self.delay_samples + self.filter_delay_samples
    }

    /// Adds a wave to the segment's state: `wave(s)` is the wave (m/s) that is to arrive at the
    /// bow `s` samples from the next one, stored as the line stores it (before the end's sign
    /// inversion). The line gets every age its read can still reach; the part already past the
    /// read point enters as the state the filters would hold had `wave` always been arriving
    /// (a fresh copy of them run over it, returned for its state to be added to theirs). No
    /// allocation.
    fn add_wave(&mut self, band: &BandLimit, wave: impl Fn(f64) -> f64) -> Primed {
        let total = self.round_trip_samples();
        let oldest = (self.delay_samples as usize + 2).min(self.line.max_delay() as usize + 2);
        for age in 1..=oldest {
            self.line.add_at(age, wave(total - age as f64));
        }
        let band_pole = band
            .sections
            .iter()
            .map(|s| s.a[1].max(0.0).sqrt())
            .fold(0.0, f64::max);
        let loss_pole = self.loss.sections.iter().map(|s| s.p).fold(0.0, f64::max);
        let slowest = band_pole
            .max(loss_pole)
            .max(self.dispersion_coeff.abs())
            .clamp(1e-3, 1.0 - 1e-12);
        let tail = 2.0 * PRIMING_DECAY.ln() / slowest.ln();
        let priming =
            ((self.filter_delay_samples.max(0.0) + tail).ceil() as usize).min(PRIMING_MAX_SAMPLES);
        let (mut b, mut l, mut d) = (
            BandLimitState::default(),
            ConstantQLossState::default(),
            AllpassCascade::default(),
        );
        let loss = ConstantQLossLanes::new([&self.loss]);
        for m in (1..=priming).rev() {
            // The sample the read took m samples ago: it arrives filter_delay − m from now.
            let y = b.tick(band, wave(self.filter_delay_samples - m as f64));
            let y = l.tick_lanes(&loss, [y]);
            d.tick_lanes([self.dispersion_coeff], y);
        }
        (b, l, d)
    }

    /// A touching finger's junction ([`crate::touch`]) at the ages `outgoing` and `returning`
    /// of the line, with coefficient `k`. The line stores the returning wave before the end's
    /// sign inversion.
    #[inline]
    fn damp(&mut self, outgoing: usize, returning: usize, k: f64) {
        let v_a = self.line.at(outgoing);
        let v_b = -self.line.at(returning);
        let (out_a, out_b) = crate::touch::scatter(k, v_a, v_b);
        self.line.set_at(outgoing, out_a);
        self.line.set_at(returning, -out_b);
    }

    fn set_total_delay(&mut self, total_samples: f64) {
        self.delay_samples = (total_samples - self.filter_delay_samples)
            .clamp(MIN_DELAY_SAMPLES, self.line.max_delay());
        self.tap = self.line.tap(self.delay_samples);
    }

    fn clear(&mut self) {
        self.line.clear();
    }

    /// Loss filter coefficients.
    pub fn loss(&self) -> ConstantQLoss {
        self.loss
    }

    /// Dispersion allpass coefficient (0 = none).
    pub fn dispersion_coeff(&self) -> f64 {
        self.dispersion_coeff
    }

    /// Current delay-line length (samples), excluding filter delays.
    pub fn delay_samples(&self) -> f64 {
        self.delay_samples
    }

    fn is_finite(&self) -> bool {
        self.line.is_finite() && self.delay_samples.is_finite()
    }
}

/// Waves arriving back at the bow at one sample (m/s; torsional ones as surface velocity).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Incoming {
    /// Transverse wave from the bridge side.
    pub v_in_bridge: f64,
    /// Transverse wave from the finger side.
    pub v_in_finger: f64,
    /// Torsional wave from the bridge side.
    pub w_in_bridge: f64,
    /// Torsional wave from the finger side.
    pub w_in_finger: f64,
}

impl Incoming {
    /// History velocity v_h: the bow-point velocity with no bow force.
    #[inline]
    pub fn v_history(&self) -> f64 {
        self.v_in_bridge + self.v_in_finger + self.w_in_bridge + self.w_in_finger
    }
}

/// The constant-Q losses of a bridge-side segment and its finger-side partner, on the fit
/// `grid` of the loop fundamental: each segment's loss is `ω·τ_g(ω)/(2Q)` nepers per round trip
/// (τ_g its round-trip group delay in samples at point m, `bridge_group[m]`, `finger_group[m]`),
/// the loss at its end (`end[m]`: band limit and the delay line's interpolator) divided out.
/// Where the bridge segment is too short to hold its end's loss (near the top of the fit at
/// small β), the excess, and the bridge fit's residual, come off the finger segment's loss, so
/// that the loop, and with it every mode of the free string, keeps the set Q.
fn design_pair(
    grid: &FitGrid,
    bridge_group: &[f64; LOSS_FIT_POINTS],
    finger_group: &[f64; LOSS_FIT_POINTS],
    end: (&[f64; LOSS_FIT_POINTS], &[f64; LOSS_FIT_POINTS]),
    q: f64,
) -> (ConstantQLoss, ConstantQLoss) {
    let nepers = |group: &[f64; LOSS_FIT_POINTS]| -> [f64; LOSS_FIT_POINTS] {
        core::array::from_fn(|m| grid.points[m].w * group[m] / (2.0 * q))
    };
    let (bridge_nepers, finger_nepers) = (nepers(bridge_group), nepers(finger_group));
    let goal: [f64; LOSS_FIT_POINTS] = core::array::from_fn(|m| bridge_nepers[m] - end.0[m]);
    let bridge = design_constant_q(&goal, &bridge_nepers, grid);
    let goal: [f64; LOSS_FIT_POINTS] = core::array::from_fn(|m| {
        bridge_nepers[m] + finger_nepers[m]
            - end.0[m]
            - end.1[m]
            - bridge.nepers_at(grid.points[m].cos[1])
    });
    let finger = design_constant_q(&goal, &finger_nepers, grid);
    (bridge, finger)
}

/// The four segments and the tuning logic.
#[derive(Debug, Clone, PartialEq)]
pub struct Waveguide {
    fs: f64,
    tension_n: f64,
    mass_kg_per_m: f64,
    ei_n_m2: f64,
    wave_speed: f64,
    q: f64,
    q_torsional: f64,
    torsion_ratio: f64,
    torsion: bool,
    band: BandLimit,
    bridge: Segment,
    finger: Segment,
    tors_bridge: Segment,
    tors_finger: Segment,
    /// The segments' reflection filters, in lanes.
    filters: Filters,
    beta_effective: f64,
    min_bridge_samples: f64,
    loop_samples: f64,
    touch_position: Option<f64>,
    touch_ages: Option<(usize, usize)>,
    touch_effective: f64,
    /// Whether a design has placed the read positions (a first design makes two passes).
    designed_once: bool,
    /// What the loss filters were last fitted for.
    loss_fit: Option<LossFit>,
    /// The band limit on the last transverse and torsional fit grids.
    band_at_fit: Option<BandAtGrid>,
    band_at_torsional_fit: Option<BandAtGrid>,
    /// The string's own f0, designed for at construction and after [`Waveguide::clear`].
    initial_f0_hz: f64,
}

/// What the loss filters were last fitted for, and the move of β that fits them again.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LossFit {
    f0_hz: f64,
    beta: f64,
    /// [`beta_refit_threshold`] of `f0_hz`.
    beta_threshold: f64,
}

impl LossFit {
    /// Whether f0 or β has moved past its refit threshold.
    #[inline]
    fn is_due(&self, f0_hz: f64, beta: f64) -> bool {
        (f0_hz / self.f0_hz - 1.0).abs() > LOSS_REFIT_RELATIVE
            || (beta / self.beta - 1.0).abs() > self.beta_threshold
    }
}

impl Waveguide {
    /// Builds the waveguide for `string` at `fs` Hz, sized for f0 down to [`F0_MIN_HZ`].
    /// Allocates. Call [`Waveguide::design`] before use.
    pub fn new(string: &StringConfig, fs: f64) -> Self {
        let longest = fs / F0_MIN_HZ;
        let ratio = string.wave_speed_m_per_s() / string.torsional_wave_speed_m_per_s;
        let mut wg = Self {
            fs,
            tension_n: string.tension_n(),
            mass_kg_per_m: string.mass_per_length_kg_per_m(),
            ei_n_m2: string.bending_stiffness_n_m2,
            wave_speed: string.wave_speed_m_per_s(),
            q: string.q_transverse,
            q_torsional: string.q_torsional,
            torsion_ratio: ratio,
            torsion: string.torsion,
            band: BandLimit::new(string.band_limit_hz, fs),
            bridge: Segment::new(longest * BETA_MAX),
            finger: Segment::new(longest),
            tors_bridge: Segment::new(if string.torsion {
                longest * BETA_MAX * ratio
            } else {
                0.0
            }),
            tors_finger: Segment::new(if string.torsion { longest * ratio } else { 0.0 }),
            filters: Filters::new(),
            beta_effective: 0.1,
            min_bridge_samples: MIN_DELAY_SAMPLES,
            loop_samples: fs / string.f0_hz,
            touch_position: None,
            touch_ages: None,
            touch_effective: 0.0,
            designed_once: false,
            loss_fit: None,
            band_at_fit: None,
            band_at_torsional_fit: None,
            initial_f0_hz: string.f0_hz,
        };
        wg.design(string.f0_hz, 0.1);
        wg
    }

    /// Recomputes the filters for fundamental `f0_hz` and bow position `beta`, and sets the delays.
    /// No allocation. Costs one to two µs (the arctangents of the filters' phase delays at f0 and
    /// of the dispersion allpass's design), and some tens of µs when the loss filters are fitted
    /// again ([`LOSS_REFIT_RELATIVE`]).
    pub fn design(&mut self, f0_hz: f64, beta: f64) {
        let fs = self.fs;
        let loop_samples = fs / f0_hz;
        let w0 = 2.0 * PI * f0_hz / fs;
        let stopped_length = self.wave_speed / (2.0 * f0_hz);
        let fit_hz = DISPERSION_FIT_HZ.min(fs / 8.0);
        let wd = 2.0 * PI * fit_hz / fs;
        let band_delay = self.band.phase_delay(w0);
        self.min_bridge_samples = MIN_DELAY_SAMPLES + BRIDGE_FILTER_ALLOWANCE_SAMPLES + band_delay;
        let beta = self.feasible_beta(beta, loop_samples);
        let band = self.band;
        let mut coeffs = [0.0; 2];
        for (a, fraction) in coeffs.iter_mut().zip([beta, 1.0 - beta]) {
            let length = fraction * stopped_length;
            let p = |w: f64| {
                stiff_phase_delay_s(
                    w * fs,
                    length,
                    self.tension_n,
                    self.mass_kg_per_m,
                    self.ei_n_m2,
                ) * fs
            };
            *a = if self.ei_n_m2 > 0.0 && wd > 1.5 * w0 {
                design_dispersion(p(w0) - p(wd), w0, wd)
            } else {
                0.0
            };
        }
        let (tb, tf) = (beta * loop_samples, (1.0 - beta) * loop_samples);
        let (ab, af) = (coeffs[0], coeffs[1]);
        // The loss filters are fitted again only when f0 or β has moved enough to matter (see
        // [`LOSS_REFIT_RELATIVE`]); every design retunes the delays and the dispersion.
        let refit = self.refit_due(f0_hz, beta);
        if refit {
            self.loss_fit = Some(LossFit {
                f0_hz,
                beta,
                beta_threshold: beta_refit_threshold(f0_hz),
            });
            self.fit_losses(f0_hz, beta, (ab, af), band_delay);
        }
        for (seg, total, a) in [(&mut self.bridge, tb, ab), (&mut self.finger, tf, af)] {
            seg.place_filters(band_delay, total, a, w0);
        }
        if self.torsion {
            let wt = 2.0 * PI * (f0_hz / self.torsion_ratio) / fs;
            let band_delay = band.phase_delay(wt);
            if refit {
                self.fit_torsional_losses(f0_hz, beta, band_delay);
            }
            for seg in [&mut self.tors_bridge, &mut self.tors_finger] {
                seg.filter_delay_samples = seg.loss.phase_delay(wt) + band_delay;
            }
        }
        self.filters.set_coefficients([
            &self.bridge,
            &self.finger,
            &self.tors_bridge,
            &self.tors_finger,
        ]);
        self.set_delays(f0_hz, beta);
    }

    /// Whether a design for `f0_hz` and `beta` would fit the losses again: whether either has
    /// moved past its threshold ([`LOSS_REFIT_RELATIVE`], [`beta_refit_threshold`]) since the
    /// last fit. A moving control asks this at every check for a redesign, so that each
    /// string refits at its own threshold rather than at the next retune. Cheap (two
    /// divisions); β is taken as a design would place it, from the last design's shortest
    /// bridge segment.
    #[inline]
    pub fn losses_due(&self, f0_hz: f64, beta: f64) -> bool {
        self.refit_due(f0_hz, self.feasible_beta(beta, self.fs / f0_hz))
    }

    /// Whether the losses are due a fit for `f0_hz` and a feasible `beta`.
    #[inline]
    fn refit_due(&self, f0_hz: f64, beta: f64) -> bool {
        self.loss_fit.is_none_or(|fit| fit.is_due(f0_hz, beta))
    }

    /// Fits the transverse segments' constant-Q losses for `f0_hz` and `beta` (the segments'
    /// dispersion coefficients `(ab, af)`, the band limit's phase delay `band_delay` at f0); see
    /// [`design_pair`].
    fn fit_losses(&mut self, f0_hz: f64, beta: f64, (ab, af): (f64, f64), band_delay: f64) {
        let fs = self.fs;
        let band = self.band;
        let stages = DISPERSION_STAGES as f64;
        let loop_samples = fs / f0_hz;
        let w0 = 2.0 * PI * f0_hz / fs;
        // Each segment's round-trip group delay (samples) with its band limit and allpass: the
        // loss per round trip that gives every mode the set Q is ω·τ_g(ω)/(2Q).
        let BandAtGrid {
            grid,
            group: band_group,
            nepers: band_nepers,
            ..
        } = BandAtGrid::cached(&mut self.band_at_fit, f0_hz, fs, &band);
        let fixed_w0 = |a: f64| band_delay + stages * allpass_phase_delay(a, w0);
        let (tb, tf) = (beta * loop_samples, (1.0 - beta) * loop_samples);
        let group = |total: f64, a: f64| -> [f64; LOSS_FIT_POINTS] {
            let line = total - fixed_w0(a);
            core::array::from_fn(|m| {
                let h = &grid.points[m];
                line + band_group[m] + stages * allpass_group_delay(a, h.cos[1])
            })
        };
        let (bridge_group, finger_group) = (group(tb, ab), group(tf, af));
        // The delay lines' Lagrange interpolators lose a little at high frequencies (a few per
        // cent at 9 kHz at 48 kHz, nothing that matters at 96 kHz and above): divided out too,
        // at the read positions of the last design (a first design makes two passes to place
        // them; later fits follow small steps of f0 or β, which move them little).
        let passes = if self.designed_once { 1 } else { 2 };
        self.designed_once = true;
        for _ in 0..passes {
            let end = |tap: &Tap| -> [f64; LOSS_FIT_POINTS] {
                core::array::from_fn(|m| band_nepers[m] - tap.magnitude_at(&grid.points[m]).ln())
            };
            let (end_bridge, end_finger) = (end(&self.bridge.tap), end(&self.finger.tap));
            let (bridge_loss, finger_loss) = design_pair(
                &grid,
                &bridge_group,
                &finger_group,
                (&end_bridge, &end_finger),
                self.q,
            );
            self.bridge.loss = bridge_loss;
            self.finger.loss = finger_loss;
            for (seg, total, a) in [(&mut self.bridge, tb, ab), (&mut self.finger, tf, af)] {
                seg.place_filters(band_delay, total, a, w0);
            }
        }
    }

    /// Fits the torsional segments' constant-Q losses for `f0_hz` and `beta` (the band limit's
    /// phase delay `band_delay` at the torsional f0).
    fn fit_torsional_losses(&mut self, f0_hz: f64, beta: f64, band_delay: f64) {
        let fs = self.fs;
        let band = self.band;
        let ft = f0_hz / self.torsion_ratio;
        let torsional_loop = fs / f0_hz * self.torsion_ratio;
        let (tb, tf) = (beta * torsional_loop, (1.0 - beta) * torsional_loop);
        let BandAtGrid {
            grid,
            group: band_group,
            nepers: band_nepers,
            ..
        } = BandAtGrid::cached(&mut self.band_at_torsional_fit, ft, fs, &band);
        let group = |total: f64| -> [f64; LOSS_FIT_POINTS] {
            let line = total - band_delay;
            core::array::from_fn(|m| line + band_group[m])
        };
        let (bridge_loss, finger_loss) = design_pair(
            &grid,
            &group(tb),
            &group(tf),
            (&band_nepers, &band_nepers),
            self.q_torsional,
        );
        self.tors_bridge.loss = bridge_loss;
        self.tors_finger.loss = finger_loss;
    }

    /// Smallest β whose bridge segment fits its filters (see the module docs).
    fn feasible_beta(&self, beta: f64, loop_samples: f64) -> f64 {
        beta.max(self.min_bridge_samples / loop_samples)
            .min(BETA_MAX)
    }

    /// Sets the delay lengths for `f0_hz` and `beta` using the current filters (cheap: call per
    /// sample while a control moves).
    #[inline]
    pub fn set_delays(&mut self, f0_hz: f64, beta: f64) {
        let loop_samples = self.fs / f0_hz;
        let beta = self.feasible_beta(beta, loop_samples);
        self.beta_effective = beta;
        let bridge_total = beta * loop_samples;
        let finger_total = loop_samples - bridge_total;
        self.bridge.set_total_delay(bridge_total);
        self.finger.set_total_delay(finger_total);
        if self.torsion {
            self.tors_bridge
                .set_total_delay(bridge_total * self.torsion_ratio);
            self.tors_finger
                .set_total_delay(finger_total * self.torsion_ratio);
        }
        self.loop_samples = loop_samples;
        if self.touch_position.is_some() {
            self.place_touch();
        }
    }

    /// Releases the string from a finger's displaced shape ([`crate::pluck`]), on top of its
    /// present motion. The transverse segments' lines and filters get their share of the released
    /// waves; the rest, to be injected at the bow over the next round trip, is returned (`direct`;
    /// with `direct = false` everything goes into the lines and `None` is returned). The
    /// torsional segments get nothing. `None` too when there is nothing to pluck. No allocation;
    /// costs about one loop of samples (a few µs).
    pub fn pluck(&mut self, pluck: &Pluck, direct: bool) -> Option<PluckWaves> {
        let f0 = self.fs / self.loop_samples;
        let length_m = self.wave_speed / (2.0 * f0);
        // ξ travelled per sample: the length is crossed in half a loop.
        let travel = 2.0 / self.loop_samples;
        let min_width_m = PLUCK_MIN_WIDTH_SAMPLES * travel * length_m;
        let shape = PluckShape::new(pluck, length_m, min_width_m)?;
        // With a finger on the string, only the wave between the bow and the finger reaches the
        // bow without crossing it; the rest goes through the line and the junction.
        let finger_end = match self.touch_ages {
            Some(_) => (self.touch_effective - self.beta_effective) * 0.5 * self.loop_samples,
            None => self.finger.round_trip_samples(),
        };
        let waves = PluckWaves::new(
            shape,
            f0,
            self.beta_effective,
            travel,
            self.bridge.round_trip_samples(),
            finger_end,
            direct,
        );
        let band = self.band;
        // The lines store the arriving waves before the end's sign inversion.
        let primed = self.bridge.add_wave(&band, |s| {
            -waves.line_share(true, s) * waves.arrival_bridge(s)
        });
        self.filters.add_to_lane(LANE_BRIDGE, &primed);
        let primed = self.finger.add_wave(&band, |s| {
            -waves.line_share(false, s) * waves.arrival_finger(s)
        });
        self.filters.add_to_lane(LANE_FINGER, &primed);
        direct.then_some(waves)
    }

    /// Puts a touching finger ([`crate::touch`]) at `position` (fraction of the vibrating length
    /// from the bridge) or takes it away (`None`). Only places it; the damping is applied by
    /// [`Waveguide::damp_touch`]. No allocation.
    pub fn set_touch_position(&mut self, position: Option<f64>) {
        self.touch_position = position.filter(|p| p.is_finite());
        self.touch_ages = None;
        if self.touch_position.is_some() {
            self.place_touch();
        }
    }

    /// Where the finger's junction acts (fraction of the vibrating length from the bridge), or
    /// `None` without a finger or when the finger segment is too short to hold one.
    pub fn touch_position_effective(&self) -> Option<f64> {
        self.touch_ages.map(|_| self.touch_effective)
    }

    /// The two ages of the finger-side line at which the finger's junction acts.
    fn place_touch(&mut self) {
        self.touch_ages = None;
        let Some(position) = self.touch_position else {
            return;
        };
        let seg = &self.finger;
        let total = seg.round_trip_samples();
        let newest_unread = seg.delay_samples.floor() - TOUCH_READ_MARGIN_SAMPLES;
        // The returning wave must still be in the line (age ≤ newest_unread), and after the
        // outgoing one.
        let lo = (total - newest_unread).max(1.0).ceil();
        let hi = (0.5 * (total - 1.0)).floor();
        if !(lo <= hi) {
            return;
        }
        let half_loop = 0.5 * self.loop_samples;
        let ages = |position: f64| (position - self.beta_effective) * half_loop;
        let mut outgoing = ages(position);
        if outgoing < lo {
            // Too close to the bow (or on its bridge side): the mirror image 1 − position has the
            // same modes and dampings (see `crate::touch`).
            let mirrored = ages(1.0 - position);
            if (lo..=hi).contains(&mirrored) {
                outgoing = mirrored;
            }
        }
        let outgoing = outgoing.clamp(lo, hi);
        let t1 = outgoing.round();
        let t2 = (total - outgoing).round().max(t1 + 1.0).min(newest_unread);
        if t2 > t1 {
            self.touch_ages = Some((t1 as usize, t2 as usize));
            self.touch_effective = self.beta_effective + outgoing / half_loop;
        }
    }

    /// Applies the touching finger's junction with coefficient `k` (see
    /// [`crate::touch::damping_coefficient`]); call once per sample after [`Waveguide::push`].
    #[inline]
    pub fn damp_touch(&mut self, k: f64) {
        if let Some((outgoing, returning)) = self.touch_ages {
            self.finger.damp(outgoing, returning, k);
        }
    }

    /// The bow position in force after the feasibility clamp.
    pub fn beta_effective(&self) -> f64 {
        self.beta_effective
    }

    /// Reads the four incoming waves for this sample.
    #[inline(always)]
    pub fn incoming(&mut self) -> Incoming {
        // Without torsion the torsional lanes filter silence (their lines hold nothing).
        let (tb, tf) = if self.torsion {
            (self.tors_bridge.read(), self.tors_finger.read())
        } else {
            (0.0, 0.0)
        };
        let y = self
            .filters
            .tick(&self.band, [self.bridge.read(), self.finger.read(), tb, tf]);
        let (w_in_bridge, w_in_finger) = if self.torsion {
            (-y[2], -y[3])
        } else {
            (0.0, 0.0)
        };
        Incoming {
            v_in_bridge: -y[0],
            v_in_finger: -y[1],
            w_in_bridge,
            w_in_finger,
        }
    }

    /// Writes the outgoing waves of this sample: `v_out_*` transverse, `w_out_*` torsional.
    #[inline(always)]
    pub fn push(
        &mut self,
        v_out_bridge: f64,
        v_out_finger: f64,
        w_out_bridge: f64,
        w_out_finger: f64,
    ) {
        self.bridge.line.push(v_out_bridge);
        self.finger.line.push(v_out_finger);
        if self.torsion {
            self.tors_bridge.line.push(w_out_bridge);
            self.tors_finger.line.push(w_out_finger);
        }
    }

    /// Flushes tiny filter states to zero; call at least every 64 samples (denormal guard).
    pub fn flush_states(&mut self) {
        self.filters.flush_states();
    }

    /// Silences the string and designs it for its own f0 again, as a new waveguide is.
    pub fn clear(&mut self) {
        for s in [
            &mut self.bridge,
            &mut self.finger,
            &mut self.tors_bridge,
            &mut self.tors_finger,
        ] {
            s.clear();
            s.tap = Tap::default();
        }
        self.filters.clear();
        // The loss fit starts from where a new waveguide's does, so that a cleared string
        // designs exactly as a new one (a fit depends on the read positions of the last).
        self.designed_once = false;
        self.loss_fit = None;
        self.band_at_fit = None;
        self.band_at_torsional_fit = None;
        self.design(self.initial_f0_hz, 0.1);
    }

    /// The segments: transverse bridge, transverse finger, torsional bridge, torsional finger.
    pub fn segments(&self) -> [&Segment; 4] {
        [
            &self.bridge,
            &self.finger,
            &self.tors_bridge,
            &self.tors_finger,
        ]
    }

    /// Whether torsional waves are simulated.
    pub fn has_torsion(&self) -> bool {
        self.torsion
    }

    /// Sample rate (Hz).
    pub fn sample_rate_hz(&self) -> f64 {
        self.fs
    }

    /// State memory (bytes) held by the delay lines.
    pub fn delay_bytes(&self) -> usize {
        self.segments().iter().map(|s| s.line.bytes()).sum()
    }

    /// Whether every stored wave is finite.
    pub fn is_finite(&self) -> bool {
        self.segments().iter().all(|s| s.is_finite())
    }
}
