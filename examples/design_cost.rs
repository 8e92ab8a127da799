use rosin::config::StringConfig;
use rosin::waveguide::Waveguide;
use std::time::Instant;
fn main() {
    for fs in [48_000.0, 96_000.0, 192_000.0] {
        let mut wg = Waveguide::new(&StringConfig::default(), fs);
        let n = 400;
        for (what, step) in [("retune (0.1 % steps)", 0.001), ("refit (5 % steps)", 0.05)] {
            let t = Instant::now();
            for i in 0..n {
                wg.design(146.8 * (1.0 + step * (i % 10) as f64), 0.1);
            }
            println!("fs {fs}: {what}: {:.1} us", t.elapsed().as_secs_f64() * 1e6 / n as f64);
        }
    }
}
