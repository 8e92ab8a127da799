//! The heat model's lanes (`ThermalContact<N>`, the form a group of voices on one string runs)
//! compute, lane by lane, the bits one contact alone computes: four lanes fed what four bowed
//! voices at different pitches feed their contacts, with the bow force moving, lifted and set
//! down again, against four single contacts fed the same.

use rosin::config::{StringConduction, VoiceConfig};
use rosin::thermal::{ThermalCoefficients, ThermalContact};
use rosin::{Controls, Voice};

const HOST_RATE_HZ: f64 = 48_000.0;
const LANES: usize = 4;
/// D, E, F♯ and G on the cello D string (Hz).
const PITCHES_HZ: [f64; LANES] = [146.83, 164.81, 185.0, 196.0];

/// What each voice's contact was fed, sample by sample: (heat W, sliding speed m/s, force N).
type Inputs = Vec<[(f64, f64, f64); LANES]>;

/// Bow force of voice `lane` in block `block`: it swells and fades at a pace of its own, and
/// the bow is lifted for a while (force 0) and set down again.
fn force_n(lane: usize, block: usize) -> f64 {
    let t = block as f64 / 40.0 + lane as f64;
    if (block + 13 * lane) % 150 < 20 {
        0.0
    } else {
        0.3 + 0.25 * (t * (1.0 + 0.3 * lane as f64)).sin()
    }
}

/// Four voices bowed for `blocks` blocks of 64 samples; their contacts' inputs, and the
/// coefficients they share (the draft quality runs at the host rate, so each host sample's frame
/// is an internal sample's).
fn record(config: &VoiceConfig, blocks: usize) -> (Inputs, ThermalCoefficients) {
    let mut voices: Vec<Voice> = (0..LANES)
        .map(|_| Voice::new(config, HOST_RATE_HZ).expect("valid config"))
        .collect();
    assert_eq!(
        voices[0].oversampling(),
        1,
        "the frames must be internal samples"
    );
    let mut inputs = vec![[(0.0, 0.0, 0.0); LANES]; blocks * 64];
    let mut out = [0.0f32; 64];
    let mut frames = [rosin::Frame::default(); 64];
    for block in 0..blocks {
        for (lane, voice) in voices.iter_mut().enumerate() {
            voice.set_controls(&Controls {
                bow_force_n: force_n(lane, block),
                bow_velocity_m_per_s: 0.05 + 0.03 * lane as f64,
                beta: 0.1,
                f0_hz: PITCHES_HZ[lane],
                bow_on: true,
            });
            voice.process_frames(&mut out, &mut frames);
            for (i, f) in frames.iter().enumerate() {
                inputs[block * 64 + i][lane] = (
                    (f.friction_force_n * f.v_rel_m_per_s).abs(),
                    f.v_rel_m_per_s.abs(),
                    f.bow_force_n,
                );
            }
        }
    }
    let slipping = inputs.iter().flatten().filter(|(_, u, _)| *u > 0.0).count();
    let lifted = inputs
        .iter()
        .flatten()
        .filter(|(_, _, f)| *f == 0.0)
        .count();
    assert!(
        slipping > inputs.len() / 10 && lifted > 0,
        "the inputs must slip, stick and lift: {slipping} slipping, {lifted} lifted"
    );
    let coeffs = voices[0].string().thermal_coefficients().clone();
    (inputs, coeffs)
}

fn lanes_match_single_contacts(config: &VoiceConfig) {
    let (inputs, coeffs) = record(config, 600);
    let mut single: Vec<ThermalContact> =
        (0..LANES).map(|_| ThermalContact::new(&coeffs)).collect();
    let mut lanes = ThermalContact::<LANES>::new_lanes(&coeffs);
    for (n, sample) in inputs.iter().enumerate() {
        if n % 64 == 63 {
            // As the string flushes its states.
            single.iter_mut().for_each(|c| c.flush_states());
            lanes.flush_states();
        }
        let theta = lanes.step_lanes(
            &coeffs,
            sample.map(|(h, _, _)| h),
            sample.map(|(_, u, _)| u),
            sample.map(|(_, _, f)| f),
        );
        let mu = lanes.mu_lanes(&coeffs);
        for (lane, c) in single.iter_mut().enumerate() {
            let (h, u, f) = sample[lane];
            let alone = c.step(&coeffs, h, u, f);
            assert_eq!(
                theta[lane].to_bits(),
                alone.to_bits(),
                "sample {n}, lane {lane}: θ {} in the lanes, {alone} alone",
                theta[lane]
            );
            assert_eq!(
                mu[lane].to_bits(),
                c.mu(&coeffs).to_bits(),
                "sample {n}, lane {lane}: μ"
            );
        }
    }
    let hottest = lanes
        .temperature_rise_lanes()
        .into_iter()
        .fold(0.0f64, f64::max);
    assert!(
        hottest > 1.0,
        "the contacts must have warmed: θ {hottest} K"
    );
}

#[test]
fn the_heat_models_lanes_compute_what_single_contacts_compute() {
    lanes_match_single_contacts(&VoiceConfig {
        quality: Some(rosin::config::Quality::Draft),
        ..VoiceConfig::default()
    });
}

#[test]
fn so_do_they_with_the_one_dimensional_string_side() {
    let mut config = VoiceConfig {
        quality: Some(rosin::config::Quality::Draft),
        ..VoiceConfig::default()
    };
    config.contact.string_conduction = StringConduction::OneDimensional;
    lanes_match_single_contacts(&config);
}
