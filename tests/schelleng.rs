//! The Schelleng wedge (W03 Figs. 4–5; physics.md §5, §10.6) on the default 30 × 30 grid, β 0.02–0.4,
//! F 0.01–10 N, v = 0.05 m/s, 0.4 s from rest: the Helmholtz region's edges follow Schelleng's
//! slopes (−1 upper, −2 lower) and the thermal model's region is the larger one.

mod common;

use common::classify_runs;
use rosin::research::{log_space, summarise_grid, Cell, GridSummary, RunSpec};
use rosin::{FrictionModel, VoiceConfig};

fn grid(model: FrictionModel) -> GridSummary {
    let betas = log_space(0.02, 0.4, 30);
    let forces = log_space(0.01, 10.0, 30);
    let specs: Vec<RunSpec> = betas
        .iter()
        .flat_map(|&b| forces.iter().map(move |&f| RunSpec::paper(model, b, f)))
        .collect();
    let cells: Vec<Cell> = specs
        .iter()
        .zip(classify_runs(&VoiceConfig::default(), &specs))
        .map(|(spec, classification)| Cell {
            beta: spec.beta,
            force_n: spec.force_n,
            classification,
        })
        .collect();
    summarise_grid(&betas, &forces, &cells)
}

#[test]
fn schelleng_wedge_slopes_and_the_larger_thermal_region() {
    let thermal = grid(FrictionModel::Thermal);
    let curve = grid(FrictionModel::Curve);
    eprintln!("thermal {thermal:?}\ncurve {curve:?}");
    let upper = thermal
        .upper_boundary_slope
        .expect("thermal upper edge located");
    let lower = thermal
        .lower_boundary_slope
        .expect("thermal lower edge located");
    assert!(
        (-1.6..=-0.6).contains(&upper),
        "thermal upper edge slope {upper:.2}, Schelleng −1"
    );
    assert!(
        (-2.5..=-1.4).contains(&lower),
        "thermal lower edge slope {lower:.2}, Schelleng −2"
    );
    let curve_lower = curve
        .lower_boundary_slope
        .expect("curve lower edge located");
    assert!(
        (-2.5..=-1.4).contains(&curve_lower),
        "curve lower edge slope {curve_lower:.2}"
    );
    // The wedge spans the β range: its edges are located in at least half the columns.
    assert!(
        thermal.lower_edge.len() >= 15,
        "lower edge in only {} columns",
        thermal.lower_edge.len()
    );
    assert!(
        thermal.helmholtz_cells > curve.helmholtz_cells,
        "thermal {} vs curve {} Helmholtz cells",
        thermal.helmholtz_cells,
        curve.helmholtz_cells
    );
}
