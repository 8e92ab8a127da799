//! rate_probe with a relative force perturbation: `rate_probe2 curve BETA BAND RATES EPS`
//! prints each class at F and at F·(1+EPS), and the agreement counts between adjacent rates.
use rosin::research::{run, RunSpec};
use rosin::{FrictionModel, VoiceConfig};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let model = if args[1] == "curve" { FrictionModel::Curve } else { FrictionModel::Thermal };
    let beta: f64 = args[2].parse().unwrap();
    let band: f64 = args[3].parse().unwrap();
    let rates: Vec<f64> = args[4].split(',').map(|r| r.parse().unwrap()).collect();
    let eps: f64 = args.get(5).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let mut cfg = VoiceConfig::default();
    cfg.string.band_limit_hz = band;
    if let Ok(q) = std::env::var("PROBE_Q") { cfg.string.q_transverse = q.parse().unwrap(); }
    print!("{:>7}", "F");
    for &r in &rates { print!(" {:>14}", r / 1000.0); if eps != 0.0 { print!(" {:>14}", "(pert)"); } }
    println!();
    let mut cls: Vec<Vec<String>> = vec![vec![]; rates.len()];
    for i in 0..14 {
        let f = 0.05 * (40.0f64).powf(i as f64 / 13.0);
        print!("{f:7.3}");
        for (ri, &rate) in rates.iter().enumerate() {
            let fs: Vec<f64> = if eps != 0.0 { vec![f, f * (1.0 + eps)] } else { vec![f] };
            for (k, ff) in fs.iter().enumerate() {
                let spec = RunSpec { model, beta, force_n: *ff, velocity_m_per_s: 0.05, duration_s: std::env::var("PROBE_T").map(|s| s.parse().unwrap()).unwrap_or(0.4), rate_hz: rate, onset_s: 0.0 };
                let o = run(&cfg, &spec, false).unwrap();
                let c = format!("{}{}", o.classification.regime.name(), o.classification.slips_per_period);
                print!(" {:>14}", c);
                if k == 0 { cls[ri].push(c); }
            }
        }
        println!();
    }
    for ri in 1..rates.len() {
        let agree = (0..14).filter(|&i| cls[ri][i] == cls[ri - 1][i]).count();
        println!("{} vs {} kHz: {agree} of 14", rates[ri - 1] / 1e3, rates[ri] / 1e3);
    }
}
