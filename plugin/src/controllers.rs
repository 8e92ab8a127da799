//! MIDI controller state of the 16 channels and the default controller map.
//!
//! # Default controller map
//!
//! Every mapping goes through [`rosin::expression`], as the MIDI-file renderer's does:
//!
//! | Source | Control | Mapping |
//! |---|---|---|
//! | CC2 (breath), CC11 (expression), whichever came last | bow velocity | [`expression::bow_velocity_m_per_s`], 0–0.5 m/s |
//! | channel pressure | bow force | [`expression::bow_force_n`], 0.01–3 N, logarithmic |
//! | CC74 (brightness) | bow position β | [`expression::beta`], 0.02–0.4, logarithmic |
//! | CC1 (modulation wheel) | vibrato depth | [`expression::vibrato_depth_cents`], 0–50 cents |
//! | CC64 ≥ 64 (sustain) | holds notes after their note-off | |
//! | CC120, CC123 | all sound off / all notes off on the channel | |
//! | pitch bend | pitch, ± the "Pitch-bend range" parameter | 14-bit, centre 0x2000 |
//! | polyphonic key pressure, MPE/CLAP per-note pressure | bow force of that note | as channel pressure |
//! | CLAP per-note brightness | bow position β of that note | as CC74 |
//! | CLAP per-note expression | bow velocity of that note | as CC11 |
//! | CLAP per-note tuning | pitch of that note (semitones) | |
//! | CLAP per-note volume | gain of that note | |
//! | CLAP polyphonic modulation | bow force, velocity, β of that voice | added to the controller position |
//!
//! A controller and its parameter share one controller position in [0, 1]. Whichever moved
//! last wins: a controller message overrides the parameter on its channel until the parameter is
//! moved again. Before any controller message the parameters are in force (their defaults are
//! the MIDI renderer's defaults). As in the renderer, channel or key pressure replaces the
//! velocity-scaled force of the automatic bow.

use rosin::expression;

/// Number of MIDI channels.
pub const CHANNELS: usize = 16;
/// Sustain pedal values at or above this (as a fraction of 127) hold notes.
pub const SUSTAIN_THRESHOLD: f32 = 64.0 / 127.0;
/// CC: all sound off.
pub const CC_ALL_SOUND_OFF: u8 = 120;
/// CC: all notes off.
pub const CC_ALL_NOTES_OFF: u8 = 123;
/// Full scale of a 14-bit pitch-bend message.
const BEND_FULL_SCALE: f64 = 16_383.0;
/// Centre of a 14-bit pitch-bend message (no bend).
const BEND_CENTRE: f64 = 8_192.0;

/// Controller positions in [0, 1] that override a parameter, `None` where the parameter rules.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Overrides {
    /// Bow force position (pressure).
    pub force: Option<f64>,
    /// Bow velocity position (CC2/CC11, per-note expression).
    pub velocity: Option<f64>,
    /// Bow position β position (CC74, per-note brightness).
    pub beta: Option<f64>,
    /// Vibrato depth position (CC1).
    pub vibrato: Option<f64>,
}

impl Overrides {
    /// Forgets the overrides of the parameters flagged in `moved`.
    pub fn release(&mut self, moved: &Moved) {
        if moved.force {
            self.force = None;
        }
        if moved.velocity {
            self.velocity = None;
        }
        if moved.beta {
            self.beta = None;
        }
        if moved.vibrato {
            self.vibrato = None;
        }
    }
}

/// Which controller-mapped parameters the user moved since the last block.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Moved {
    /// Bow force.
    pub force: bool,
    /// Bow velocity.
    pub velocity: bool,
    /// Bow position β.
    pub beta: bool,
    /// Vibrato depth.
    pub vibrato: bool,
}

impl Moved {
    /// Whether any parameter moved.
    pub fn any(&self) -> bool {
        self.force || self.velocity || self.beta || self.vibrato
    }
}

/// The state of one MIDI channel.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChannelState {
    /// Controller overrides of this channel.
    pub overrides: Overrides,
    /// Pitch bend, −1..1 of the bend range.
    pub bend: f64,
    /// Sustain pedal down.
    pub sustain: bool,
}

/// What a channel message asks of the voices, beyond updating the channel state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelAction {
    /// Nothing more.
    None,
    /// The sustain pedal went up: release the notes it held.
    PedalUp,
    /// End every note of the channel (CC120/CC123).
    AllNotesOff,
}

/// The 16 channels.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Channels {
    channels: [ChannelState; CHANNELS],
}

impl Channels {
    /// The state of `channel` (masked to 0–15).
    pub fn get(&self, channel: u8) -> &ChannelState {
        &self.channels[usize::from(channel) % CHANNELS]
    }

    fn get_mut(&mut self, channel: u8) -> &mut ChannelState {
        &mut self.channels[usize::from(channel) % CHANNELS]
    }

    /// Back to the power-on state.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Forgets the overrides of the parameters the user moved, on every channel.
    pub fn release(&mut self, moved: &Moved) {
        for c in &mut self.channels {
            c.overrides.release(moved);
        }
    }

    /// A control change; `value` in [0, 1] (7-bit value / 127).
    pub fn control_change(&mut self, channel: u8, cc: u8, value: f32) -> ChannelAction {
        let x = unit(value);
        let ch = self.get_mut(channel);
        match cc {
            expression::CC_BOW_VELOCITY_BREATH | expression::CC_BOW_VELOCITY_EXPRESSION => {
                ch.overrides.velocity = Some(x);
            }
            expression::CC_BETA => ch.overrides.beta = Some(x),
            expression::CC_VIBRATO_DEPTH => ch.overrides.vibrato = Some(x),
            expression::CC_SUSTAIN => {
                let down = value >= SUSTAIN_THRESHOLD;
                let was_down = std::mem::replace(&mut ch.sustain, down);
                if was_down && !down {
                    return ChannelAction::PedalUp;
                }
            }
            CC_ALL_SOUND_OFF | CC_ALL_NOTES_OFF => return ChannelAction::AllNotesOff,
            _ => {}
        }
        ChannelAction::None
    }

    /// Channel pressure in [0, 1] → bow force position.
    pub fn channel_pressure(&mut self, channel: u8, pressure: f32) {
        self.get_mut(channel).overrides.force = Some(unit(pressure));
    }

    /// Pitch bend as nice-plug reports it: the 14-bit value / 16383.
    pub fn pitch_bend(&mut self, channel: u8, value: f32) {
        self.get_mut(channel).bend = bend_from_unit(value);
    }
}

/// A controller value clamped to [0, 1] (non-finite → 0).
pub fn unit(value: f32) -> f64 {
    let v = f64::from(value);
    if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Pitch bend in −1..1 from nice-plug's [0, 1] value, quantised to the 14-bit message so that it
/// equals the MIDI renderer's `(raw − 0x2000) / 0x2000`.
pub fn bend_from_unit(value: f32) -> f64 {
    let raw = (unit(value) * BEND_FULL_SCALE).round();
    (raw - BEND_CENTRE) / BEND_CENTRE
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bend_matches_midi_encoding() {
        assert_eq!(bend_from_unit(0.0), -1.0);
        assert_eq!(bend_from_unit(8192.0 / 16383.0), 0.0);
        assert_eq!(bend_from_unit(1.0), 8191.0 / 8192.0);
        assert_eq!(bend_from_unit(f32::NAN), -1.0);
    }

    #[test]
    fn controllers_override_until_the_parameter_moves() {
        let mut c = Channels::default();
        assert_eq!(
            c.control_change(3, expression::CC_BETA, 1.0),
            ChannelAction::None
        );
        c.channel_pressure(3, 0.5);
        assert_eq!(c.get(3).overrides.beta, Some(1.0));
        assert_eq!(c.get(3).overrides.force, Some(0.5));
        assert_eq!(c.get(4).overrides.beta, None);
        c.release(&Moved {
            beta: true,
            ..Moved::default()
        });
        assert_eq!(c.get(3).overrides.beta, None);
        assert_eq!(c.get(3).overrides.force, Some(0.5));
    }

    #[test]
    fn sustain_pedal_up_is_reported_once() {
        let mut c = Channels::default();
        assert_eq!(c.control_change(0, 64, 1.0), ChannelAction::None);
        assert!(c.get(0).sustain);
        assert_eq!(c.control_change(0, 64, 0.0), ChannelAction::PedalUp);
        assert_eq!(c.control_change(0, 64, 0.0), ChannelAction::None);
        assert_eq!(c.control_change(0, 123, 0.0), ChannelAction::AllNotesOff);
    }
}
