//! Reference renders: what the engine played before changes made for speed that reorder its
//! arithmetic or approximate within a stated bound, but leave its physics alone, kept as WAV
//! files in `tests/golden/`, against what it plays now.
//!
//! A bit-identical check is the `tests/techniques.rs` hashes; this one allows the rounding of a
//! reordered sum or filter section to differ (about 1e-16 relative per operation, in f64) and
//! checks that the sound does not: for each model at its quality, a script with the bow's force, speed and
//! position gliding, the pitch gliding, the bow lifted, an impulse, a pluck and a touched
//! harmonic must match the reference within [`TOLERANCE`] of its peak, sample by sample.
//!
//! Run with `BLESS=1` to record the references again, only for a change meant to alter the sound
//! (and say why in the commit).

use rosin::{Controls, FrictionModel, Pluck, Quality, Touch, Voice, VoiceConfig};
use std::path::PathBuf;

const HOST_RATE_HZ: f64 = 48_000.0;
const BLOCK: usize = 64;
const BLOCKS: usize = 300;
/// Largest difference allowed from the reference, relative to its peak. Reordering the kernel
/// sums and filter sections (2026-12-24) left every f32 sample of the three renders identical;
/// refreshing the heat model's disc weights only once the force has moved by
/// `rosin::thermal::DISC_WEIGHT_TOLERANCE` (the same day; the force glides here) moved the thermal
/// renders by up to 1.7e-6 of the peak. The references were recorded again (the same day) when
/// each string's β refit threshold was spread over the pitches
/// (`rosin::waveguide::beta_refit_threshold`): the β glide here refits the losses at other
/// moments, which moved the renders by up to 2.7e-3 of the peak; and again when each string began
/// to check that threshold at every redesign check, not only at its retunes, and to retune at
/// a threshold of its own (`rosin::string::redesign_beta_threshold`): the thermal renders moved
/// by 4.7e-3 (draft) and 2.5e-3 (normal) of the peak, the friction curve's by 0.43 (its motion
/// under this script is that sensitive: see the DC loss below). Raising that disc-weight
/// tolerance from 1e-4 to 3e-4 (2026-12-24, later) moved the thermal renders by 2.5e-6 (draft)
/// and 4.5e-6 (normal) of the peak against these references. The tolerance is far below what
/// a change of the physics makes: 0.1 % on the DC loss (`rosin::reflection::DC_LOSS_FRACTION`)
/// moves the thermal renders by 7–8e-5 of the peak and the friction curve's by 0.36.
const TOLERANCE: f64 = 1e-5;

fn reference_path(model: FrictionModel, quality: Quality) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!(
        "tests/golden/render-{}-{}.wav",
        model.name(),
        format!("{quality:?}").to_lowercase()
    ))
}

/// The script, rendered at the host rate.
fn render(model: FrictionModel, quality: Quality) -> Vec<f32> {
    let config = VoiceConfig {
        model,
        quality: Some(quality),
        ..VoiceConfig::default()
    };
    let mut v = Voice::new(&config, HOST_RATE_HZ).unwrap();
    let mut out = vec![0.0f32; BLOCK * BLOCKS];
    for (b, block) in out.chunks_mut(BLOCK).enumerate() {
        let t = b as f64 / BLOCKS as f64;
        v.set_controls(&Controls {
            bow_force_n: 0.3 + 0.1 * (7.0 * t).sin(),
            bow_velocity_m_per_s: 0.05 + 0.01 * (5.0 * t).sin(),
            beta: 0.1 + 0.04 * (13.0 * t).sin(),
            f0_hz: 146.83 * (1.0 + 0.03 * (40.0 * t).sin()),
            bow_on: b < 200,
        });
        match b {
            225 => v.excite(0.01),
            240 => v.pluck(&Pluck::default()),
            270 => v.set_touch(Some(Touch {
                position: 0.5,
                resistance_kg_per_s: 1.0,
            })),
            _ => {}
        }
        v.process(block);
    }
    out
}

#[test]
fn renders_match_the_references() {
    let bless = std::env::var_os("BLESS").is_some();
    let cases = [
        (FrictionModel::Thermal, Quality::Draft),
        (FrictionModel::Thermal, Quality::Normal),
        (FrictionModel::Curve, Quality::High),
    ];
    for (model, quality) in cases {
        let got = render(model, quality);
        let path = reference_path(model, quality);
        if bless {
            let spec = hound::WavSpec {
                channels: 1,
                sample_rate: HOST_RATE_HZ as u32,
                bits_per_sample: 32,
                sample_format: hound::SampleFormat::Float,
            };
            let mut w = hound::WavWriter::create(&path, spec).unwrap();
            for &y in &got {
                w.write_sample(y).unwrap();
            }
            w.finalize().unwrap();
            eprintln!("blessed {}", path.display());
            continue;
        }
        let want: Vec<f32> = hound::WavReader::open(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (record it with BLESS=1)", path.display()))
            .into_samples::<f32>()
            .map(Result::unwrap)
            .collect();
        assert_eq!(want.len(), got.len(), "{}", path.display());
        let peak = want.iter().fold(0.0f64, |m, &y| m.max(f64::from(y).abs()));
        assert!(peak > 0.1, "the reference sounds ({peak} N)");
        let (worst, at) = want
            .iter()
            .zip(&got)
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).abs())
            .enumerate()
            .fold(
                (0.0, 0),
                |(m, i), (j, d)| if d > m { (d, j) } else { (m, i) },
            );
        eprintln!(
            "{} {quality:?}: largest difference {:.2e} of the peak ({peak:.3} N), at sample {at}",
            model.name(),
            worst / peak
        );
        assert!(
            worst <= TOLERANCE * peak,
            "{} {quality:?}: sample {at} differs by {:.2e} of the peak",
            model.name(),
            worst / peak
        );
    }
}
