use rosin::pluck::Pluck;
use rosin::{Voice, VoiceConfig};
fn main() {
    let fs = 48_000.0;
    for position in [0.1, 0.3, 0.5] {
        let cfg = VoiceConfig::default();
        let mut v = Voice::new(&cfg, fs).unwrap();
        let mut pre = vec![0.0f32; 4800];
        v.process(&mut pre);
        v.pluck(&Pluck { position, ..Pluck::default() });
        let m = |x: &[f32]| x.iter().map(|&y| y as f64).sum::<f64>() / x.len() as f64;
        for s in [0.5, 2.0, 5.0, 10.0, 20.0] {
            let mut t = vec![0.0f32; (0.5 * fs) as usize];
            v.process(&mut t);
            let mx = t.iter().fold(0.0f32, |a, y| a.max(y.abs()));
            println!("pluck at {position}: after ~{s} s: mean {:.3e} max {:.3e}", m(&t), mx);
            let mut skip = vec![0.0f32; ((s * 0.6) * fs) as usize];
            v.process(&mut skip);
        }
    }
}
