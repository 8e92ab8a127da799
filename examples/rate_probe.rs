use rosin::research::{run, RunSpec};
use rosin::{FrictionModel, VoiceConfig};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let model = if args[1] == "curve" { FrictionModel::Curve } else { FrictionModel::Thermal };
    let beta: f64 = args[2].parse().unwrap();
    let band: f64 = args[3].parse().unwrap();
    let mut cfg = VoiceConfig::default();
    cfg.string.band_limit_hz = band;
    let rates: Vec<f64> = args[4].split(",").map(|r| r.parse().unwrap()).collect();
    print!("{:>7}", "F");
    for &r in &rates { print!(" {:>14}", r / 1000.0); }
    println!();
    for i in 0..14 {
        let f = 0.05 * (40.0f64).powf(i as f64 / 13.0);
        print!("{f:7.3}");
        for &rate in &rates {
            let spec = RunSpec { model, beta, force_n: f, velocity_m_per_s: 0.05, duration_s: 0.4, rate_hz: rate, onset_s: 0.0 };
            let o = run(&cfg, &spec, false).unwrap();
            print!(" {:>14}", format!("{}{}", o.classification.regime.name(), o.classification.slips_per_period));
        }
        println!();
    }
}
