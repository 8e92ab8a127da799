// WIP probe: the weird events one at a time on a silent, lifted string.
use rosin::{Controls, Pluck, Touch, Voice, VoiceConfig};
fn main() {
    let weird = [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e300, -1e-300, 0.003, 0.01];
    for which in 0..4 {
        for &w in &weird {
            let cfg = VoiceConfig::default();
            let mut v = Voice::new(&cfg, 48_000.0).unwrap();
            v.set_controls(&Controls { f0_hz: 146.8, beta: 0.1, ..Controls::default() });
            match which {
                0 => v.pluck(&Pluck { position: w, displacement_m: w, finger_width_m: w }),
                1 => v.pluck(&Pluck { displacement_m: w, ..Pluck::default() }),
                2 => v.set_touch(Some(Touch { position: w, resistance_kg_per_s: w })),
                _ => { v.pluck(&Pluck::default()); v.set_touch(Some(Touch { position: 0.4, resistance_kg_per_s: w })) }
            }
            let mut out = vec![0.0f32; 10 * 48_000];
            v.process(&mut out);
            let m = |x: &[f32]| x.iter().map(|&y| y as f64).sum::<f64>() / x.len() as f64;
            let mx = |x: &[f32]| x.iter().fold(0.0f32, |a, y| a.max(y.abs()));
            println!("call {which} w {w:e}: first 0.5 s mean {:+.3e} max {:.3e}; at 10 s mean {:+.3e} max {:.3e}",
                m(&out[..24000]), mx(&out[..24000]), m(&out[out.len()-4800..]), mx(&out[out.len()-4800..]));
        }
    }
}
