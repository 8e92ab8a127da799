//! Stopping the string while it sounds: f0 glides and jumps make no click, and the voice's
//! state stays within its memory budget (issue 2: at most 256 KiB per voice).

mod common;

use rosin::{Controls, FrictionModel, Voice, VoiceConfig};

/// Largest sample-to-sample step of `x`.
fn max_step(x: &[f32]) -> f32 {
    x.windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f32::max)
}

fn bowed_voice(model: FrictionModel) -> (Voice, Controls) {
    let mut v = Voice::new(
        &VoiceConfig {
            model,
            ..VoiceConfig::default()
        },
        48_000.0,
    )
    .unwrap();
    let c = common::bowed(0.3, 0.1);
    v.set_controls(&c);
    let mut warm = vec![0.0f32; 24_000];
    v.process(&mut warm);
    (v, c)
}

#[test]
fn glides_and_finger_jumps_do_not_click() {
    for model in FrictionModel::ALL {
        let (mut v, c) = bowed_voice(model);
        let mut steady = vec![0.0f32; 9_600];
        v.process(&mut steady);
        let reference = max_step(&steady);
        // A glide up a fifth over 0.5 s, set every 64-sample block, and back down.
        let mut glide = vec![0.0f32; 48_000];
        for (k, block) in glide.chunks_mut(64).enumerate() {
            let x = k as f64 / 375.0; // 0 → 2 over the second
            let semitones = 7.0 * if x < 1.0 { x } else { 2.0 - x };
            v.set_controls(&Controls {
                f0_hz: c.f0_hz * 2f64.powf(semitones / 12.0),
                ..c
            });
            v.process(block);
        }
        // A finger put down at once: a whole tone up in one block (ramped over 1.33 ms).
        v.set_controls(&Controls {
            f0_hz: c.f0_hz * 2f64.powf(2.0 / 12.0),
            ..c
        });
        let mut jump = vec![0.0f32; 4_800];
        v.process(&mut jump);
        assert!(glide.iter().chain(&jump).all(|x| x.is_finite()));
        let (g, j) = (max_step(&glide), max_step(&jump));
        eprintln!(
            "{}: max step steady {reference:.4}, glide {g:.4}, jump {j:.4}",
            model.name()
        );
        assert!(
            g < 1.5 * reference,
            "{}: glide step {g} vs steady {reference}",
            model.name()
        );
        assert!(
            j < 1.5 * reference,
            "{}: jump step {j} vs steady {reference}",
            model.name()
        );
        assert_eq!(v.fault_count(), 0);
    }
}

#[test]
fn voice_state_fits_in_256_kib() {
    for model in FrictionModel::ALL {
        for rate in [44_100.0, 48_000.0, 96_000.0, 192_000.0] {
            let v = Voice::new(
                &VoiceConfig {
                    model,
                    ..VoiceConfig::default()
                },
                rate,
            )
            .unwrap();
            let bytes = v.state_bytes();
            eprintln!("{} at {rate} Hz: {bytes} bytes", model.name());
            assert!(
                bytes <= 256 * 1024,
                "{} at {rate} Hz: {bytes} bytes",
                model.name()
            );
        }
    }
}

#[test]
fn the_voices_of_a_chord_refit_their_losses_at_different_moments_of_a_bow_move() {
    // All voices follow one bow-position parameter; each refits its losses once β has moved by
    // its own threshold, so that they do not all refit in one block (24 µs each).
    use rosin::waveguide::{beta_refit_threshold, LOSS_REFIT_BETA_RELATIVE};
    let mut t: Vec<f64> = (0..12)
        .map(|n| beta_refit_threshold(146.83 * (n as f64 / 12.0).exp2()))
        .collect();
    for &x in &t {
        assert!(
            (LOSS_REFIT_BETA_RELATIVE..2.0 * LOSS_REFIT_BETA_RELATIVE).contains(&x),
            "{x}"
        );
    }
    t.sort_by(f64::total_cmp);
    let closest = t.windows(2).map(|w| w[1] - w[0]).fold(f64::MAX, f64::min);
    // The twelve notes of an octave: no two thresholds within 0.25 % of each other (spaced
    // evenly over the 5 % range they would be 0.42 % apart).
    assert!(closest > 0.0025, "{t:?}");
}

#[test]
fn a_chord_following_one_bow_move_refits_and_retunes_a_few_voices_at_a_time() {
    // Twelve voices of an octave, bowed from one design at β = 0.1, follow one bow-position
    // parameter up by 30 % over 2 s. Each must refit its losses at its own threshold and retune
    // at its own, not at a move shared by all: a refit costs about 10 µs and a retune about 1
    // µs, per voice. Before each string checked its refit threshold at every redesign check,
    // refits came only with the (shared) 2 % retunes, and five or more voices refitted in one
    // block; with one retune threshold all twelve retuned together. Refits show as a change of
    // the bridge segment's loss filter, retunes as one of its dispersion coefficient alone.
    let config = VoiceConfig::default();
    let mut voices: Vec<Voice> = (0..12)
        .map(|_| Voice::new(&config, 48_000.0).unwrap())
        .collect();
    let f0 = |n: usize| 146.83 * (n as f64 / 12.0).exp2();
    let controls = |n: usize, beta: f64| Controls {
        f0_hz: f0(n),
        beta,
        ..common::bowed(0.3, 0.1)
    };
    let mut out = [0.0f32; 64];
    for (n, v) in voices.iter_mut().enumerate() {
        v.set_controls(&controls(n, 0.1));
        v.process(&mut out);
    }
    let blocks = 1500; // 2 s
    let (mut most_refits, mut most_retunes) = (0, 0);
    let mut refits = [0u32; 12];
    for b in 1..=blocks {
        let beta = 0.1 * (1.0 + 0.3 * b as f64 / blocks as f64);
        let (mut refits_now, mut retunes_now) = (0, 0);
        for (n, v) in voices.iter_mut().enumerate() {
            let seg = |v: &Voice| {
                let s = v.string().waveguide().segments()[0];
                (s.loss(), s.dispersion_coeff())
            };
            let before = seg(v);
            v.set_controls(&controls(n, beta));
            v.process(&mut out);
            let after = seg(v);
            if after.0 != before.0 {
                refits_now += 1;
                refits[n] += 1;
            } else if after.1 != before.1 {
                retunes_now += 1;
            }
        }
        most_refits = most_refits.max(refits_now);
        most_retunes = most_retunes.max(retunes_now);
    }
    // β moves 30 %: every voice refits two to five times (thresholds 5–10 %).
    assert!(refits.iter().all(|&r| (2..=5).contains(&r)), "{refits:?}");
    assert!(
        most_refits <= 2,
        "{most_refits} voices refitted in one block"
    );
    assert!(
        most_retunes <= 3,
        "{most_retunes} voices retuned in one block"
    );
}
