//! A voice at the host rate: the bowed string at its internal rate, decimated to the host rate,
//! with the blow-up guard.
//!
//! The internal rate is the integer multiple `M = round(target/fs_host)` (at least 1) of the host
//! rate nearest the model's [`Quality`] target, so 44.1 kHz runs at 88.2 kHz, 48 kHz at 96 kHz,
//! 192 kHz natively (Normal quality). Host rates from [`MIN_HOST_RATE_HZ`] to
//! [`MAX_HOST_RATE_HZ`] are accepted; M is capped at [`MAX_OVERSAMPLING`].

use crate::bow::Frame;
use crate::config::{FrictionModel, Quality, VoiceConfig};
use crate::controls::Controls;
use crate::error::ConfigError;
use crate::intonation::SlipPeriodMeter;
use crate::pluck::Pluck;
use crate::resample::Decimator;
use crate::string::BowedString;
use crate::touch::Touch;

/// Lowest host rate accepted (Hz).
pub const MIN_HOST_RATE_HZ: f64 = 1_000.0;
/// Highest host rate accepted (Hz).
pub const MAX_HOST_RATE_HZ: f64 = 768_000.0;
/// Largest oversampling factor.
pub const MAX_OVERSAMPLING: usize = 96;
/// A bridge force beyond this (N) means the voice has blown up; it is reset and flagged.
pub const MAX_BRIDGE_FORCE_N: f64 = 1_000.0;

/// Oversampling factor for `quality` at host rate `host_rate_hz`.
pub fn oversampling_for(quality: Quality, host_rate_hz: f64) -> usize {
    let m = (quality.target_rate_hz() / host_rate_hz).round();
    (m.max(1.0) as usize).min(MAX_OVERSAMPLING)
}

/// One bowed string at the host rate.
#[derive(Debug, Clone)]
pub struct Voice {
    string: BowedString,
    decimator: Decimator,
    factor: usize,
    host_rate_hz: f64,
    faults: u64,
    last: Frame,
    meter: SlipPeriodMeter,
}

impl Voice {
    /// Builds a voice for `config` at `host_rate_hz`. Allocates (delay lines, tables, FIR) and
    /// writes all of its memory once: fresh zeroed allocations are pages the kernel maps on
    /// their first write, and a voice built off the audio thread and handed to it should not
    /// take those page faults there, as its delay lines fill.
    pub fn new(config: &VoiceConfig, host_rate_hz: f64) -> Result<Self, ConfigError> {
        if !(MIN_HOST_RATE_HZ..=MAX_HOST_RATE_HZ).contains(&host_rate_hz) {
            return Err(ConfigError::new(
                "sample_rate_hz",
                format!("{host_rate_hz} Hz is outside [{MIN_HOST_RATE_HZ}, {MAX_HOST_RATE_HZ}]"),
            ));
        }
        let factor = oversampling_for(config.quality(), host_rate_hz);
        let string = BowedString::new(config, host_rate_hz * factor as f64)?;
        let mut voice = Self {
            string,
            decimator: Decimator::new(factor),
            factor,
            host_rate_hz,
            faults: 0,
            last: Frame::default(),
            meter: SlipPeriodMeter::new(host_rate_hz * factor as f64),
        };
        voice.reset();
        Ok(voice)
    }

    /// Sets the controls (ramped; see [`BowedString::set_controls`]).
    pub fn set_controls(&mut self, controls: &Controls) {
        self.string.set_controls(controls);
    }

    /// The controls in force.
    pub fn controls(&self) -> &Controls {
        self.string.controls()
    }

    /// Switches the friction law (no allocation).
    pub fn set_model(&mut self, model: FrictionModel) {
        self.string.set_model(model);
    }

    /// Adds a velocity impulse at the bow (m/s): a pluck.
    pub fn excite(&mut self, velocity_m_per_s: f64) {
        self.string.excite(velocity_m_per_s);
    }

    /// Plucks the string at once: a pizzicato with the bow lifted (see
    /// [`BowedString::pluck`], [`crate::pluck`]). No allocation.
    pub fn pluck(&mut self, pluck: &Pluck) {
        self.string.pluck(pluck);
    }

    /// Puts a finger lightly on the string for a natural harmonic, or lifts it with `None` (see
    /// [`BowedString::set_touch`], [`crate::touch`]). No allocation.
    pub fn set_touch(&mut self, touch: Option<Touch>) {
        self.string.set_touch(touch);
    }

    /// The touch last set, `None` once lifted.
    pub fn touch(&self) -> Option<Touch> {
        self.string.touch()
    }

    /// Where the touching finger acts (fraction of the vibrating length from the bridge), `None`
    /// without one (see [`BowedString::touch_position_effective`]).
    pub fn touch_position_effective(&self) -> Option<f64> {
        self.string.touch_position_effective()
    }

    /// Back to silence, bit-identical to a new voice. No allocation.
    pub fn reset(&mut self) {
        self.string.reset();
        self.decimator.reset();
        self.last = Frame::default();
        self.meter.reset();
    }

    /// Renders `out.len()` host samples of bridge force (N).
    pub fn process(&mut self, out: &mut [f32]) {
        render(self, out, &mut []);
    }

    /// Renders like [`Voice::process`] and reports, per host sample, the frame of the last
    /// internal sample into `frames[i]` for every `i` that `frames` has (all of `out` is
    /// rendered either way).
    pub fn process_frames(&mut self, out: &mut [f32], frames: &mut [Frame]) {
        render(self, out, frames);
    }

    /// One host sample; with `AT_REST` the string is at rest in every control
    /// ([`BowedString::tick_at_rest`]).
    #[inline(always)]
    fn next_sample<const AT_REST: bool>(&mut self) -> f32 {
        for _ in 0..self.factor {
            self.last = if AT_REST {
                self.string.tick_at_rest()
            } else {
                self.string.tick()
            };
            self.meter.observe(self.last.contact);
            self.decimator.push(self.last.bridge_force_n);
        }
        let y = self.decimator.output();
        if !(y.abs() <= MAX_BRIDGE_FORCE_N) || !self.last.v_string_m_per_s.is_finite() {
            self.faults += 1;
            let controls = *self.string.controls();
            self.reset();
            self.string.set_controls(&controls);
            return 0.0;
        }
        let y = y as f32;
        if y.abs() < f32::MIN_POSITIVE {
            0.0
        } else {
            y
        }
    }

    /// The period (internal samples) of the stick-slip cycle over the last measuring window
    /// that found one slip per period, if one has since the last call ([`crate::intonation`]).
    pub fn take_slip_period(&mut self) -> Option<f64> {
        self.meter.take()
    }

    /// Number of times the voice blew up and was reset since construction.
    pub fn fault_count(&self) -> u64 {
        self.faults
    }

    /// The last internal frame.
    pub fn last_frame(&self) -> &Frame {
        &self.last
    }

    /// The string core.
    pub fn string(&self) -> &BowedString {
        &self.string
    }

    /// Host rate (Hz).
    pub fn host_rate_hz(&self) -> f64 {
        self.host_rate_hz
    }

    /// Internal rate (Hz).
    pub fn internal_rate_hz(&self) -> f64 {
        self.string.sample_rate_hz()
    }

    /// Oversampling factor.
    pub fn oversampling(&self) -> usize {
        self.factor
    }

    /// Output latency (host samples) of the decimator.
    pub fn latency_samples(&self) -> f64 {
        self.decimator.latency_internal_samples() as f64 / self.factor as f64
    }

    /// Total state memory of the voice (bytes): the struct plus its heap buffers.
    pub fn state_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.string.heap_bytes()
            + self.decimator.taps().len() * 3 * std::mem::size_of::<f32>()
    }
}

/// The voice's loop, compiled for the x86-64 baseline and again for AVX2 with FMA, the one
/// chosen at run time from what the CPU has (`multiversion`; detected once, then an indirect
/// call per block). The whole string is inlined into it, so its four filter lanes become one
/// 256-bit vector where the baseline takes two 128-bit ones. Rust never fuses a multiply and an
/// add by itself, so both builds do the same operations in the same order: the same bits
/// (`tests/reference.rs` holds the renders to references recorded with the baseline).
///
/// A string at rest in every control at the start of a block stays so through it (only the
/// setters between blocks move it), and then runs [`BowedString::tick_at_rest`]: the same
/// samples without the control logic that would do nothing. A blow-up's reset ends that, and
/// the block goes on the general way.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn render(voice: &mut Voice, out: &mut [f32], frames: &mut [Frame]) {
    let done = if voice.string.is_at_rest() {
        render_from::<true>(voice, out, frames, 0)
    } else {
        0
    };
    render_from::<false>(voice, out, frames, done);
}

/// Renders `out[from..]`, and with `AT_REST` stops after a sample that reset the voice; returns
/// where it stopped.
#[inline(always)]
fn render_from<const AT_REST: bool>(
    voice: &mut Voice,
    out: &mut [f32],
    frames: &mut [Frame],
    from: usize,
) -> usize {
    let faults = voice.faults;
    for i in from..out.len() {
        out[i] = voice.next_sample::<AT_REST>();
        if let Some(fr) = frames.get_mut(i) {
            *fr = voice.last;
        }
        if AT_REST && voice.faults != faults {
            return i + 1;
        }
    }
    out.len()
}
