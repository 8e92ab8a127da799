//! A small golden classification grid (4 β × 4 forces, both models, the paper's 0.4 s runs
//! from rest). Any change to the physics or the classifier that moves a cell shows up here.
//! Run with `BLESS=1` to accept a deliberate change (and say why in the commit).

use rosin::research::{log_space, run, RunSpec};
use rosin::{FrictionModel, VoiceConfig};
use std::fmt::Write;
use std::path::Path;

const GOLDEN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/golden/schelleng-4x4.txt"
);

fn grid() -> String {
    let mut out = String::from("# model beta force_n class transient_periods\n");
    for model in FrictionModel::ALL {
        for beta in log_space(0.05, 0.3, 4) {
            for force in log_space(0.05, 1.0, 4) {
                let r = run(
                    &VoiceConfig::default(),
                    &RunSpec::paper(model, beta, force),
                    false,
                )
                .unwrap();
                let c = r.classification;
                let t = c
                    .transient_periods
                    .map_or("-".to_string(), |t| format!("{t:.0}"));
                writeln!(
                    out,
                    "{} {beta:.4} {force:.4} {} {t}",
                    model.name(),
                    c.regime.name()
                )
                .unwrap();
            }
        }
    }
    out
}

#[test]
fn golden_classification_grid() {
    let got = grid();
    if std::env::var_os("BLESS").is_some() {
        std::fs::write(GOLDEN, &got).unwrap();
        eprintln!("blessed {GOLDEN}");
        return;
    }
    let want =
        std::fs::read_to_string(Path::new(GOLDEN)).expect("golden file missing: run with BLESS=1");
    if got != want {
        let diff: Vec<String> = want
            .lines()
            .zip(got.lines())
            .filter(|(a, b)| a != b)
            .map(|(a, b)| format!("  want {a}\n  got  {b}"))
            .collect();
        panic!(
            "classification grid changed (BLESS=1 to accept):\n{}",
            diff.join("\n")
        );
    }
}
