//! The bowed string at the internal rate: waveguide + bow junction + friction model, one sample
//! per [`BowedString::tick`] (`physics.md` §3.8).
//!
//! Per sample: the incoming waves give the history velocity `v_h`; the friction law gives the
//! bow force on the string `f` (thermal: Coulomb at `μ(θ)` from the previous step; curve: the
//! hysteretic solve of [`crate::FrictionCurve::solve`]); the outgoing waves are
//! `v_out = v_in(other side) + f/(2·Z0)` (transverse) and `w_out = w_in(other side) + f/(2·Zt)`
//! (torsional); the heat `|f·Δv|` then updates the contact temperature.
//!
//! ```
//! use rosin::{BowedString, Controls, VoiceConfig};
//! let mut s = BowedString::new(&VoiceConfig::default(), 96_000.0).unwrap();
//! s.set_controls(&Controls { bow_force_n: 0.3, bow_velocity_m_per_s: 0.05, beta: 0.1,
//!     f0_hz: 146.8, bow_on: true });
//! let slips = (0..38_400).filter(|_| s.tick().contact.is_slipping()).count();
//! assert!(slips > 0);
//! ```

use crate::bow::{coulomb, ContactState, Frame};
use crate::config::{FrictionModel, StringConfig, VoiceConfig};
use crate::controls::{Controls, Ramp, DEFAULT_RAMP_S};
use crate::error::ConfigError;
use crate::friction_curve::{CurveMemory, FrictionCurve};
use crate::pluck::{Pluck, PluckWaves};
use crate::thermal::{ThermalCoefficients, ThermalContact};
use crate::touch::{damping_coefficient, Touch};
use crate::waveguide::{pitch_spread, Incoming, Waveguide};

/// Time between checks for a filter redesign while f0 or β move (s); the delays follow every
/// sample, so the pitch is always exact up to the filters' phase delays.
pub const DESIGN_INTERVAL_S: f64 = 1.0 / 1500.0;
/// A moving f0 triggers a redesign once it has moved this far (relative) from the design: the
/// loss and dispersion filters then lag the pitch by at most 1.7 cents, which moves their phase
/// delay at f0, and so the tuning, by well under 0.1 cent.
pub const REDESIGN_F0_RELATIVE: f64 = 1e-3;
/// While f0 or β move, the delay lengths are recomputed once the expected drift of the delays
/// since the last update reaches this many samples (at most 0.005 cent at 147 Hz, 0.07 cent at
/// 2 kHz); a fast glide updates them every sample, slow β automation every few samples.
pub const DELAY_UPDATE_SAMPLES: f64 = 1e-3;
/// The largest relative move of β from the design before a moving β triggers a redesign. β
/// only splits the loss and dispersion between the two segments (the loop's totals do not
/// depend on it), so a lag of 2 % is inaudible. Each string's own threshold lies between half
/// of this and this ([`redesign_beta_threshold`]).
pub const REDESIGN_BETA_RELATIVE: f64 = 2e-2;

/// The relative move of β that redesigns a string last designed at `f0_hz`: between half of
/// [`REDESIGN_BETA_RELATIVE`] and all of it, spread over the pitches as the loss refits are
/// ([`crate::waveguide::pitch_spread`]). With one threshold, voices that follow one bow-position
/// parameter from the same design (a chord, or every voice once β has held still) would all
/// retune in the same block, about a µs each.
pub fn redesign_beta_threshold(f0_hz: f64) -> f64 {
    0.5 * REDESIGN_BETA_RELATIVE * (1.0 + pitch_spread(f0_hz))
}

/// Internal samples between flushes of tiny filter and conduction states to zero. Between
/// flushes a state decays by at most ~1e-4 per sample, so from the 1e-30 threshold it stays far
/// above the f64 subnormal range (2.2e-308).
pub const FLUSH_INTERVAL: u32 = 64;
/// Lowest internal rate accepted (Hz).
pub const MIN_INTERNAL_RATE_HZ: f64 = 8_000.0;
/// Highest internal rate accepted (Hz).
pub const MAX_INTERNAL_RATE_HZ: f64 = 1_600_000.0;
/// Plucks whose first round trip can be under way at once (each lasts at most one period,
/// 33 ms at the lowest f0); a pluck beyond them goes into the lines whole (see
/// [`crate::pluck::PluckWaves`]).
pub const MAX_PENDING_PLUCKS: usize = 4;

/// One bowed string running at its own internal rate.
#[derive(Debug, Clone)]
pub struct BowedString {
    fs: f64,
    string: StringConfig,
    curve: FrictionCurve,
    model: FrictionModel,
    thermal_coeffs: ThermalCoefficients,
    thermal: ThermalContact,
    curve_memory: CurveMemory,
    waveguide: Waveguide,
    controls: Controls,
    snap_next: bool,
    ramp_len: u32,
    force: Ramp,
    velocity: Ramp,
    beta: Ramp,
    f0: Ramp,
    designed: (f64, f64),
    /// [`redesign_beta_threshold`] of the designed f0.
    designed_beta_threshold: f64,
    design_countdown: u32,
    design_interval: u32,
    delay_drift: f64,
    delays_stale: bool,
    loop_samples: f64,
    loop_per_hz: f64,
    flush_countdown: u32,
    load_slope: f64,
    inv_2z0: f64,
    inv_2zt: f64,
    two_z0: f64,
    excitation: f64,
    touch: Option<Touch>,
    touch_resistance: Ramp,
    touch_active: bool,
    plucks: [Option<PluckWaves>; MAX_PENDING_PLUCKS],
    plucks_pending: usize,
}

impl BowedString {
    /// Builds a string for `config` running at `internal_rate_hz`. Allocates.
    pub fn new(config: &VoiceConfig, internal_rate_hz: f64) -> Result<Self, ConfigError> {
        config.validate()?;
        if !(MIN_INTERNAL_RATE_HZ..=MAX_INTERNAL_RATE_HZ).contains(&internal_rate_hz) {
            return Err(ConfigError::new(
                "internal_rate_hz",
                format!("{internal_rate_hz} Hz is outside [{MIN_INTERNAL_RATE_HZ}, {MAX_INTERNAL_RATE_HZ}]"),
            ));
        }
        let h = 1.0 / internal_rate_hz;
        let thermal_coeffs = ThermalCoefficients::new(&config.curve, &config.contact, h)?;
        let thermal = ThermalContact::new(&thermal_coeffs);
        let s = &config.string;
        let z_e = s.bow_point_impedance_kg_per_s();
        let controls = Controls {
            f0_hz: s.f0_hz,
            ..Controls::default()
        };
        let mut string = Self {
            fs: internal_rate_hz,
            string: s.clone(),
            curve: config.curve,
            model: config.model,
            thermal_coeffs,
            thermal,
            curve_memory: CurveMemory::default(),
            waveguide: Waveguide::new(s, internal_rate_hz),
            controls,
            snap_next: true,
            ramp_len: (DEFAULT_RAMP_S * internal_rate_hz).round().max(1.0) as u32,
            force: Ramp::new(0.0),
            velocity: Ramp::new(0.0),
            beta: Ramp::new(controls.beta),
            f0: Ramp::new(controls.f0_hz),
            designed: (f64::NAN, f64::NAN),
            designed_beta_threshold: REDESIGN_BETA_RELATIVE,
            design_countdown: 0,
            design_interval: (DESIGN_INTERVAL_S * internal_rate_hz).round().max(1.0) as u32,
            delay_drift: 0.0,
            delays_stale: false,
            loop_samples: 0.0,
            loop_per_hz: 0.0,
            flush_countdown: FLUSH_INTERVAL,
            load_slope: 2.0 * z_e,
            inv_2z0: 0.5 / s.impedance_kg_per_s,
            inv_2zt: 0.5 / s.torsional_impedance_kg_per_s,
            two_z0: 2.0 * s.impedance_kg_per_s,
            excitation: 0.0,
            touch: None,
            touch_resistance: Ramp::new(0.0),
            touch_active: false,
            plucks: [None; MAX_PENDING_PLUCKS],
            plucks_pending: 0,
        };
        string.redesign();
        Ok(string)
    }

    /// Sets the controls; each moves to its new value over the ramp time. The first call after
    /// construction or [`BowedString::reset`] takes effect at once.
    pub fn set_controls(&mut self, controls: &Controls) {
        let c = controls.sanitized(&self.controls);
        self.controls = c;
        let len = if self.snap_next { 0 } else { self.ramp_len };
        self.snap_next = false;
        self.force.set(c.effective_force_n(), len);
        self.velocity.set(c.bow_velocity_m_per_s, len);
        self.beta.set(c.beta, len);
        self.f0.set(c.f0_hz, len);
        if len == 0 {
            self.redesign();
        }
    }

    /// The controls last set (after sanitising).
    pub fn controls(&self) -> &Controls {
        &self.controls
    }

    /// Sets the ramp time of control changes (s), at least one sample.
    pub fn set_ramp_time(&mut self, seconds: f64) {
        if seconds.is_finite() {
            self.ramp_len = (seconds.clamp(0.0, 1.0) * self.fs).round().max(1.0) as u32;
        }
    }

    /// Switches the friction law. No allocation; the contact temperature carries on.
    pub fn set_model(&mut self, model: FrictionModel) {
        self.model = model;
    }

    /// The friction law in use.
    pub fn model(&self) -> FrictionModel {
        self.model
    }

    /// Silences the string, cools the contact and returns the controls to their initial values;
    /// the next [`BowedString::set_controls`] takes effect without a ramp. Keeps the friction
    /// model and ramp time chosen with [`BowedString::set_model`] and
    /// [`BowedString::set_ramp_time`]; otherwise equivalent, bit for bit, to a fresh construction
    /// with the same configuration. No allocation.
    pub fn reset(&mut self) {
        self.waveguide.clear();
        self.thermal.reset(&self.thermal_coeffs);
        self.curve_memory = CurveMemory::default();
        self.excitation = 0.0;
        self.touch = None;
        self.touch_resistance.jump(0.0);
        self.touch_active = false;
        self.waveguide.set_touch_position(None);
        self.plucks = [None; MAX_PENDING_PLUCKS];
        self.plucks_pending = 0;
        self.snap_next = true;
        let c = Controls {
            f0_hz: self.string.f0_hz,
            ..Controls::default()
        };
        self.controls = c;
        self.force.jump(0.0);
        self.velocity.jump(0.0);
        self.beta.jump(c.beta);
        self.f0.jump(c.f0_hz);
        self.design_countdown = 0;
        self.delay_drift = 0.0;
        self.delays_stale = false;
        self.flush_countdown = FLUSH_INTERVAL;
        self.designed = (f64::NAN, f64::NAN);
        self.redesign();
    }

    /// Adds a velocity impulse (m/s) at the bow point on the next sample, as a pluck or strike.
    pub fn excite(&mut self, velocity_m_per_s: f64) {
        if velocity_m_per_s.is_finite() {
            self.excitation += velocity_m_per_s.clamp(-10.0, 10.0);
        }
    }

    /// Plucks the string ([`crate::pluck`]): releases it from the finger's displaced shape at
    /// `pluck.position` of the vibrating length, at once, on top of what it already does (a
    /// re-pluck adds to the motion). For a pizzicato, lift the bow (`bow_on: false`); with the bow
    /// on, the bow meets the released waves. Non-finite fields make it a no-op. No allocation;
    /// costs about one loop of samples.
    pub fn pluck(&mut self, pluck: &Pluck) {
        let free = self.plucks.iter().position(Option::is_none);
        if let Some(waves) = self.waveguide.pluck(pluck, free.is_some()) {
            if let Some(i) = free {
                self.plucks[i] = Some(waves);
                self.plucks_pending += 1;
            }
        }
    }

    /// Puts a finger lightly on the string (a natural harmonic, [`crate::touch`]) or lifts it
    /// (`None`). The finger's resistance ramps to its new value over the ramp time; its position
    /// moves at once. A touch with a non-finite field is ignored. No allocation.
    pub fn set_touch(&mut self, touch: Option<Touch>) {
        match touch {
            Some(t) => {
                let Some(t) = t.sanitized() else {
                    return;
                };
                self.waveguide.set_touch_position(Some(t.position));
                self.touch_resistance
                    .set(t.resistance_kg_per_s, self.ramp_len);
                self.touch = Some(t);
                self.touch_active = true;
            }
            None => {
                self.touch = None;
                self.touch_resistance.set(0.0, self.ramp_len);
            }
        }
    }

    /// The touch last set (after sanitising), `None` once lifted.
    pub fn touch(&self) -> Option<Touch> {
        self.touch
    }

    /// Where the finger's junction acts (fraction of the vibrating length from the bridge): the
    /// touch position, or its mirror image if it was too close to the bow (see [`crate::touch`]);
    /// `None` when no finger rests on the string.
    pub fn touch_position_effective(&self) -> Option<f64> {
        if self.touch_active {
            self.waveguide.touch_position_effective()
        } else {
            None
        }
    }

    fn redesign(&mut self) {
        let key = (self.f0.value(), self.beta.value());
        if key != self.designed {
            self.waveguide.design(key.0, key.1);
            self.designed = key;
            self.designed_beta_threshold = redesign_beta_threshold(key.0);
            // Loop length (samples) and its sensitivity to f0 (samples per Hz), for the drift.
            self.loop_samples = self.fs / key.0;
            self.loop_per_hz = self.loop_samples / key.0;
        }
    }

    /// Advances one internal sample and reports it.
    #[inline(always)]
    pub fn tick(&mut self) -> Frame {
        self.tick_as::<false>()
    }

    /// Whether the string is at rest in every control: no ramp moving, the filters and delays
    /// designed for the controls in force, no pluck under way, no finger on the string and no
    /// impulse waiting. Nothing but [`BowedString::set_controls`] and the other setters changes
    /// that, so a string at rest before a block stays at rest through it
    /// ([`BowedString::tick_at_rest`]).
    #[inline]
    pub fn is_at_rest(&self) -> bool {
        !(self.force.is_moving()
            || self.velocity.is_moving()
            || self.beta.is_moving()
            || self.f0.is_moving()
            || self.delays_stale
            || self.plucks_pending > 0
            || self.touch_active
            || self.excitation != 0.0)
            && self.designed == (self.f0.value(), self.beta.value())
    }

    /// [`BowedString::tick`] for a string [`BowedString::is_at_rest`]: the same sample, bit for
    /// bit, without the checks of the controls, plucks and touch that cannot fire (some 6 % of a
    /// steady voice's instructions). Call it only while [`BowedString::is_at_rest`] holds.
    #[inline(always)]
    pub fn tick_at_rest(&mut self) -> Frame {
        debug_assert!(
            self.is_at_rest(),
            "tick_at_rest on a string whose controls move"
        );
        self.tick_as::<true>()
    }

    /// Follows moving f0 and β: the delays every sample or so, a redesign when they have moved
    /// far enough from the design (see [`DESIGN_INTERVAL_S`]).
    #[inline(always)]
    fn follow_controls(&mut self) {
        if self.beta.is_moving() || self.f0.is_moving() {
            self.delay_drift += self.loop_samples * self.beta.step().abs()
                + self.loop_per_hz * self.f0.step().abs();
            let (beta, f0) = (self.beta.advance(), self.f0.advance());
            let mut updated = false;
            if self.design_countdown == 0 {
                self.design_countdown = self.design_interval;
                let (df, db) = (f0 / self.designed.0 - 1.0, beta / self.designed.1 - 1.0);
                if !(df.abs() <= REDESIGN_F0_RELATIVE && db.abs() <= self.designed_beta_threshold)
                    || self.waveguide.losses_due(f0, beta)
                {
                    self.redesign();
                    updated = true;
                }
            }
            if !updated && self.delay_drift >= DELAY_UPDATE_SAMPLES {
                self.waveguide.set_delays(f0, beta);
                updated = true;
            }
            if updated {
                self.delay_drift = 0.0;
            }
            self.delays_stale = !updated;
            self.design_countdown -= 1;
        } else if self.designed != (self.f0.value(), self.beta.value()) {
            self.redesign();
            self.delay_drift = 0.0;
            self.delays_stale = false;
        } else if self.delays_stale {
            self.waveguide
                .set_delays(self.f0.value(), self.beta.value());
            self.delay_drift = 0.0;
            self.delays_stale = false;
        }
    }

    /// One sample; with `AT_REST` the string is known to be at rest in every control, and the
    /// control, pluck and touch logic, which would do nothing, is left out.
    #[inline(always)]
    fn tick_as<const AT_REST: bool>(&mut self) -> Frame {
        self.flush_countdown -= 1;
        if self.flush_countdown == 0 {
            self.flush_countdown = FLUSH_INTERVAL;
            self.waveguide.flush_states();
            self.thermal.flush_states();
        }
        let (force, v_bow) = if AT_REST {
            (self.force.value(), self.velocity.value())
        } else {
            (self.force.advance(), self.velocity.advance())
        };
        if !AT_REST {
            self.follow_controls();
        }

        let mut incoming = self.waveguide.incoming();
        if !AT_REST && self.plucks_pending > 0 {
            self.inject_plucks(&mut incoming);
        }
        let v_h = incoming.v_history();
        let d = v_bow - v_h;
        let (friction_force_n, contact, mu_used) = if force > 0.0 {
            match self.model {
                FrictionModel::Thermal => {
                    let mu = self.thermal.mu(&self.thermal_coeffs);
                    let (f, s) = coulomb(d, self.load_slope, force, mu);
                    (f, s, mu)
                }
                FrictionModel::Curve => {
                    let (f, s) =
                        self.curve
                            .solve(d, self.load_slope, force, &mut self.curve_memory);
                    (f, s, f.abs() / force)
                }
            }
        } else {
            self.curve_memory.stuck = true;
            (0.0, ContactState::Lifted, 0.0)
        };
        let v_string = if contact == ContactState::Stick {
            v_bow
        } else {
            v_h + friction_force_n / self.load_slope
        };
        let v_rel = if contact == ContactState::Stick {
            0.0
        } else {
            v_string - v_bow
        };
        let transverse = friction_force_n * self.inv_2z0 + self.excitation;
        let torsional = friction_force_n * self.inv_2zt;
        self.excitation = 0.0;
        let v_out_bridge = incoming.v_in_finger + transverse;
        self.waveguide.push(
            v_out_bridge,
            incoming.v_in_bridge + transverse,
            incoming.w_in_finger + torsional,
            incoming.w_in_bridge + torsional,
        );
        if !AT_REST && self.touch_active {
            self.touch_tick();
        }
        let temperature_rise_k = if self.model == FrictionModel::Thermal {
            let heat = (friction_force_n * v_rel).abs();
            self.thermal
                .step(&self.thermal_coeffs, heat, v_rel.abs(), force)
        } else {
            0.0
        };
        Frame {
            bridge_force_n: self.two_z0 * v_out_bridge,
            v_string_m_per_s: v_string,
            v_out_bridge_m_per_s: v_out_bridge,
            v_rel_m_per_s: v_rel,
            temperature_rise_k,
            friction_coefficient: mu_used,
            friction_force_n,
            v_bow_m_per_s: v_bow,
            bow_force_n: force,
            contact,
        }
    }

    /// Adds the directly injected share of the plucks under way to the arriving waves.
    #[inline]
    fn inject_plucks(&mut self, incoming: &mut Incoming) {
        for slot in self.plucks.iter_mut() {
            if let Some(waves) = slot {
                match waves.next_direct() {
                    Some((bridge, finger)) => {
                        incoming.v_in_bridge += bridge;
                        incoming.v_in_finger += finger;
                    }
                    None => {
                        *slot = None;
                        self.plucks_pending -= 1;
                    }
                }
            }
        }
    }

    /// One sample of the touching finger: its junction, and its removal once lifted.
    #[inline]
    fn touch_tick(&mut self) {
        let resistance = self.touch_resistance.advance();
        self.waveguide
            .damp_touch(damping_coefficient(resistance, 0.5 * self.two_z0));
        if resistance == 0.0 && !self.touch_resistance.is_moving() && self.touch.is_none() {
            self.touch_active = false;
            self.waveguide.set_touch_position(None);
        }
    }

    /// Internal sample rate (Hz).
    pub fn sample_rate_hz(&self) -> f64 {
        self.fs
    }

    /// Load-line slope 2·Z_e (kg/s).
    pub fn load_slope_kg_per_s(&self) -> f64 {
        self.load_slope
    }

    /// The waveguide (for inspection).
    pub fn waveguide(&self) -> &Waveguide {
        &self.waveguide
    }

    /// The thermal coefficients (calibration, kernel).
    pub fn thermal_coefficients(&self) -> &ThermalCoefficients {
        &self.thermal_coeffs
    }

    /// Current contact temperature rise (K).
    pub fn temperature_rise_k(&self) -> f64 {
        self.thermal.temperature_rise_k()
    }

    /// The string configuration.
    pub fn string_config(&self) -> &StringConfig {
        &self.string
    }

    /// Bytes of heap state the voice reads: its delay lines and the calibration table (shared
    /// by the strings of one contact, [`crate::calibration::ThermalCalibration::shared`], and
    /// counted in full).
    pub fn heap_bytes(&self) -> usize {
        self.waveguide.delay_bytes() + crate::calibration::TABLE_LEN * std::mem::size_of::<f64>()
    }

    /// Whether all state is finite.
    pub fn is_finite(&self) -> bool {
        self.waveguide.is_finite() && self.thermal.is_finite()
    }
}
