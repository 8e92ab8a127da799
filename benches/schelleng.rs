//! Wall time of a two-model 30 × 30 Schelleng run of 0.4 s per point on all cores, the job of
//! `rosin schelleng` with its defaults (without the plots). Run with
//! `cargo bench --bench schelleng`; prints the median and the spread of three runs.

use rayon::prelude::*;
use rosin::research::{log_space, run, RunSpec};
use rosin::{FrictionModel, VoiceConfig};
use std::time::Instant;

fn grid_once(config: &VoiceConfig) -> (f64, usize) {
    let betas = log_space(0.02, 0.4, 30);
    let forces = log_space(0.01, 10.0, 30);
    let mut specs = Vec::new();
    for model in FrictionModel::ALL {
        for &beta in &betas {
            for &force in &forces {
                specs.push(RunSpec::paper(model, beta, force));
            }
        }
    }
    let t = Instant::now();
    let helmholtz = specs
        .par_iter()
        .filter(|s| {
            run(config, s, false).expect("valid").classification.regime
                == rosin::classify::Regime::Helmholtz
        })
        .count();
    (t.elapsed().as_secs_f64(), helmholtz)
}

fn main() {
    // `cargo bench` passes `--bench`; any other argument is ignored.
    let config = VoiceConfig::default();
    let mut times: Vec<f64> = (0..3)
        .map(|i| {
            let (t, h) = grid_once(&config);
            eprintln!("run {}: {t:.2} s ({h} Helmholtz cells of 1800)", i + 1);
            t
        })
        .collect();
    times.sort_by(|a, b| a.total_cmp(b));
    println!(
        "schelleng 2 models x 30 x 30 x 0.4 s on {} threads: median {:.2} s (min {:.2}, max {:.2})",
        rayon::current_num_threads(),
        times[1],
        times[0],
        times[2]
    );
}
