//! `rosin schelleng`: the paper's Figs. 4 and 5. A grid log-spaced in β and bow force, each run
//! from rest at constant bow velocity, classified from the solver's stick/slip record
//! ([`rosin::classify`]), with the transient length of every Helmholtz run.

use crate::common::{check_option, parse_range, FigureArgs, ModelChoice};
use crate::output::{ensure_dir, write_atomic};
use crate::plot::{plot_err, png, FONT};
use crate::CliError;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use plotters::prelude::*;
use rayon::prelude::*;
use rosin::classify::Regime;
use rosin::research::{self, log_space, summarise_grid, Cell, GridSummary, RunSpec};
use rosin::{FrictionModel, VoiceConfig};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// Arguments of `rosin schelleng`.
#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct Args {
    /// Friction model(s) to run.
    #[arg(long, value_enum, default_value = "both")]
    model: ModelChoice,
    /// Number of β values (log-spaced).
    #[arg(long, default_value_t = 30)]
    betas: usize,
    /// Number of force values (log-spaced).
    #[arg(long, default_value_t = 30)]
    forces: usize,
    /// β range LO,HI.
    #[arg(long, default_value = "0.02,0.4")]
    beta_range: String,
    /// Force range LO,HI (N).
    #[arg(long, default_value = "0.01,10")]
    force_range: String,
    /// Bow velocity (m/s).
    #[arg(long, default_value_t = 0.05)]
    velocity: f64,
    /// Run length of each point from rest (s).
    #[arg(long, default_value_t = 0.4)]
    duration: f64,
    /// Bow onset (s): the bow velocity rises linearly from 0 over this time; 0 = abrupt start.
    #[arg(long, default_value_t = 0.0)]
    onset: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    #[command(flatten)]
    figure: FigureArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    let (b_lo, b_hi) = parse_range("--beta-range", &args.beta_range)?;
    check_option(
        "--beta-range low end",
        b_lo,
        rosin::config::BETA_MIN,
        rosin::config::BETA_MAX,
    )?;
    check_option(
        "--beta-range high end",
        b_hi,
        rosin::config::BETA_MIN,
        rosin::config::BETA_MAX,
    )?;
    let (f_lo, f_hi) = parse_range("--force-range", &args.force_range)?;
    check_option(
        "--force-range high end",
        f_hi,
        0.0,
        rosin::controls::BOW_FORCE_MAX_N,
    )?;
    let velocity = check_option("--velocity", args.velocity, -5.0, 5.0)?;
    let duration = check_option("--duration", args.duration, 0.05, 10.0)?;
    let onset = check_option("--onset", args.onset, 0.0, duration)?;
    if args.betas == 0 || args.forces == 0 || args.betas * args.forces > 1_000_000 {
        return Err(CliError::input(
            "--betas and --forces must be at least 1 (and the grid at most 10^6 runs)",
        ));
    }
    // Checked before anything is written.
    args.figure.rate_override()?;
    let preset = args.figure.load_preset()?;
    let out_dir = &args.figure.out_dir;
    ensure_dir(out_dir)?;
    let config = preset.voice_config();
    let betas = log_space(b_lo, b_hi, args.betas);
    let forces = log_space(f_lo, f_hi, args.forces);
    let models = args.model.models();

    let mut tasks = Vec::with_capacity(models.len() * betas.len() * forces.len());
    for &model in &models {
        let rate_hz = args.figure.rate_hz(model)?;
        for &beta in &betas {
            for &force_n in &forces {
                tasks.push(RunSpec {
                    model,
                    beta,
                    force_n,
                    velocity_m_per_s: velocity,
                    duration_s: duration,
                    rate_hz,
                    onset_s: onset,
                });
            }
        }
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| CliError::other(format!("cannot start {jobs} worker threads: {e}")))?;
    let bar = ProgressBar::with_draw_target(Some(tasks.len() as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix("schelleng");
    let started = Instant::now();
    let results: Result<Vec<(FrictionModel, Cell)>, CliError> = pool.install(|| {
        tasks
            .par_iter()
            .map(|spec| {
                let out = research::run(&config, spec, false)
                    .map_err(|e| CliError::input(e.to_string()))?;
                bar.inc(1);
                Ok((
                    spec.model,
                    Cell {
                        beta: spec.beta,
                        force_n: spec.force_n,
                        classification: out.classification,
                    },
                ))
            })
            .collect()
    });
    bar.finish_and_clear();
    let results = results?;
    let elapsed = started.elapsed().as_secs_f64();

    let mut summaries = BTreeMap::new();
    for &model in &models {
        let cells: Vec<Cell> = results
            .iter()
            .filter(|(m, _)| *m == model)
            .map(|(_, c)| *c)
            .collect();
        let name = model.name();
        write_csv(&out_dir.join(format!("schelleng-{name}.csv")), &cells)?;
        let summary = summarise_grid(&betas, &forces, &cells);
        draw_diagram(
            &out_dir.join(format!("schelleng-{name}.png")),
            model,
            &betas,
            &forces,
            &cells,
            &summary,
            &config,
            velocity,
        )?;
        draw_transients(
            &out_dir.join(format!("transients-{name}.png")),
            model,
            &betas,
            &forces,
            &cells,
        )?;
        eprintln!(
            "{name}: {}/{} Helmholtz ({:.0} %), median transient {} periods, upper slope {}, lower slope {}",
            summary.helmholtz_cells,
            summary.runs,
            100.0 * summary.helmholtz_fraction,
            summary.median_transient_periods.map_or("-".into(), |t| format!("{t:.1}")),
            summary.upper_boundary_slope.map_or("-".into(), |s| format!("{s:.2}")),
            summary.lower_boundary_slope.map_or("-".into(), |s| format!("{s:.2}")),
        );
        summaries.insert(name.to_string(), summary);
    }
    let json_path = out_dir.join("summary.json");
    write_atomic(&json_path, |w| {
        serde_json::to_writer_pretty(&mut *w, &summaries)
            .map_err(|e| CliError::other(format!("{}: {e}", json_path.display())))?;
        writeln!(w).map_err(|e| CliError::other(format!("{}: {e}", json_path.display())))
    })?;
    eprintln!(
        "{} runs of {duration} s in {elapsed:.2} s on {jobs} threads -> {}",
        tasks.len(),
        out_dir.display()
    );
    Ok(())
}

fn write_csv(path: &Path, cells: &[Cell]) -> Result<(), CliError> {
    write_atomic(path, |w| {
        let io = |e: std::io::Error| CliError::other(format!("{}: {e}", path.display()));
        writeln!(w, "beta,force_n,class,transient_periods").map_err(io)?;
        for c in cells {
            let t = c
                .classification
                .transient_periods
                .map_or(String::new(), |t| format!("{t:.2}"));
            writeln!(
                w,
                "{:.6},{:.6},{},{t}",
                c.beta,
                c.force_n,
                c.classification.regime.name()
            )
            .map_err(io)?;
        }
        Ok(())
    })
}

/// Pixel half-size of the symbols.
const SYMBOL: i32 = 5;

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Draws the paper's symbol for `regime` centred on pixel `(x, y)` of `area`: square Helmholtz,
/// x multiple slip, dot decaying, + raucous, triangle ALF, star higher type.
fn draw_symbol(
    area: &Area<'_>,
    regime: Regime,
    (x, y): (i32, i32),
    path: &Path,
) -> Result<(), CliError> {
    let e = plot_err(path);
    let s = SYMBOL;
    match regime {
        Regime::Helmholtz => area.draw(&Rectangle::new(
            [(x - s, y - s), (x + s, y + s)],
            RGBColor(0, 0, 200).stroke_width(2),
        )),
        Regime::MultipleSlip => area
            .draw(&PathElement::new(
                vec![(x - s, y - s), (x + s, y + s)],
                RED.stroke_width(2),
            ))
            .and_then(|_| {
                area.draw(&PathElement::new(
                    vec![(x - s, y + s), (x + s, y - s)],
                    RED.stroke_width(2),
                ))
            }),
        Regime::Decaying => area.draw(&Circle::new((x, y), 2, BLACK.filled())),
        Regime::Raucous => area
            .draw(&PathElement::new(
                vec![(x - s, y), (x + s, y)],
                BLACK.stroke_width(2),
            ))
            .and_then(|_| {
                area.draw(&PathElement::new(
                    vec![(x, y - s), (x, y + s)],
                    BLACK.stroke_width(2),
                ))
            }),
        Regime::Alf => area.draw(&Polygon::new(
            vec![(x, y - s), (x + s, y + s), (x - s, y + s)],
            RGBColor(0, 140, 0).filled(),
        )),
        Regime::HigherType => {
            let pts: Vec<(i32, i32)> = (0..10)
                .map(|k| {
                    let r = if k % 2 == 0 {
                        s as f64 + 1.0
                    } else {
                        0.45 * s as f64
                    };
                    let a = std::f64::consts::PI * (k as f64 / 5.0 - 0.5);
                    (
                        x + (r * a.cos()).round() as i32,
                        y + (r * a.sin()).round() as i32,
                    )
                })
                .collect();
            area.draw(&Polygon::new(pts, RGBColor(200, 120, 0).filled()))
        }
    }
    .map_err(e)
}

fn axis_ranges(betas: &[f64], forces: &[f64]) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let pad = |lo: f64, hi: f64, n: usize| {
        let step = if n > 1 {
            (hi / lo).powf(0.5 / (n - 1) as f64)
        } else {
            1.5
        };
        (lo / step)..(hi * step)
    };
    (
        pad(betas[0], betas[betas.len() - 1], betas.len()),
        pad(forces[0], forces[forces.len() - 1], forces.len()),
    )
}

/// The figures' name for `model`.
fn model_label(model: FrictionModel) -> &'static str {
    match model {
        FrictionModel::Thermal => "thermal",
        FrictionModel::Curve => "friction-curve",
    }
}

/// The chart of both figures: β and force on log axes.
type BetaForceChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A β–force chart on `root`, titled, with log axes padded around the grid and the mesh drawn:
/// what both figures draw on. `margin_right` leaves room for a legend.
fn beta_force_chart<'a, 'b>(
    root: &'a Area<'b>,
    title: &str,
    betas: &[f64],
    forces: &[f64],
    margin_right: u32,
    path: &Path,
) -> Result<BetaForceChart<'a, 'b>, CliError> {
    let e = plot_err(path);
    let (xr, yr) = axis_ranges(betas, forces);
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 20))
        .margin(16)
        .margin_right(margin_right)
        .x_label_area_size(60)
        .y_label_area_size(64)
        .build_cartesian_2d(xr.log_scale(), yr.log_scale())
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("bow position β")
        .y_desc("bow force (N)")
        .x_label_formatter(&|x| format!("{x:.2}"))
        .y_label_formatter(&|y| format!("{y:.2}"))
        .draw()
        .map_err(&e)?;
    Ok(chart)
}

#[allow(clippy::too_many_arguments)]
fn draw_diagram(
    path: &Path,
    model: FrictionModel,
    betas: &[f64],
    forces: &[f64],
    cells: &[Cell],
    summary: &GridSummary,
    config: &VoiceConfig,
    velocity: f64,
) -> Result<(), CliError> {
    let title = format!(
        "Schelleng diagram, {} model (v = {velocity} m/s, from rest)",
        model_label(model)
    );
    png(path, (1100, 780), |root| {
        let e = plot_err(path);
        let (xr, yr) = axis_ranges(betas, forces);
        let mut chart = beta_force_chart(root, &title, betas, forces, 230, path)?;
        // Schelleng's limits have slopes −1 (maximum force) and −2 (minimum force). As in the
        // paper only the slopes mean anything: each guide passes through the geometric centre of
        // the located edge points (or, with no edge located, Schelleng's formulas of physics.md
        // §5.1 for this string and bow speed).
        let z0 = config.string.impedance_kg_per_s;
        let dmu = config.curve.static_mu() - config.curve.dynamic_mu;
        let r_bridge = 2.0 * config.string.q_transverse * z0 / std::f64::consts::PI;
        let centre = |edge: &[(f64, f64)], p: f64, fallback: f64| -> f64 {
            // Returns the constant c of F = c·β^p through the centroid (in logs) of the edge.
            if edge.is_empty() {
                return fallback;
            }
            let n = edge.len() as f64;
            let lb = edge.iter().map(|e| e.0.ln()).sum::<f64>() / n;
            let lf = edge.iter().map(|e| e.1.ln()).sum::<f64>() / n;
            (lf - p * lb).exp()
        };
        let c_max = centre(&summary.upper_edge, -1.0, 2.0 * z0 * velocity.abs() / dmu);
        let c_min = centre(
            &summary.lower_edge,
            -2.0,
            z0 * z0 * velocity.abs() / (2.0 * r_bridge * dmu),
        );
        for (c, p, label) in [
            (c_max, -1.0, "slope −1 (Schelleng's F_max)"),
            (c_min, -2.0, "slope −2 (Schelleng's F_min)"),
        ] {
            let pts: Vec<(f64, f64)> = (0..=50)
                .map(|i| xr.start * (xr.end / xr.start).powf(i as f64 / 50.0))
                .map(|b| (b, c * b.powf(p)))
                .filter(|q| q.1 >= yr.start && q.1 <= yr.end)
                .collect();
            chart
                .draw_series(DashedLineSeries::new(
                    pts,
                    8,
                    5,
                    RGBColor(90, 90, 90).stroke_width(2),
                ))
                .map_err(&e)?
                .label(label)
                .legend(|(x, y)| {
                    PathElement::new(
                        vec![(x, y), (x + 20, y)],
                        RGBColor(90, 90, 90).stroke_width(2),
                    )
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(&e)?;
        for c in cells {
            draw_symbol(
                root,
                c.classification.regime,
                chart.backend_coord(&(c.beta, c.force_n)),
                path,
            )?;
        }
        // Legend of the outcomes, right of the plot.
        let (w, _) = root.dim_in_pixel();
        let x0 = w as i32 - 200;
        root.draw(&Rectangle::new(
            [(x0 - 14, 56), (w as i32 - 24, 56 + 22 * 6 + 8)],
            WHITE.mix(0.9).filled(),
        ))
        .map_err(&e)?;
        root.draw(&Rectangle::new(
            [(x0 - 14, 56), (w as i32 - 24, 56 + 22 * 6 + 8)],
            BLACK,
        ))
        .map_err(&e)?;
        for (k, regime) in Regime::ALL.into_iter().enumerate() {
            let y = 70 + 22 * k as i32;
            draw_symbol(root, regime, (x0, y), path)?;
            let n = cells
                .iter()
                .filter(|c| c.classification.regime == regime)
                .count();
            root.draw(&Text::new(
                format!("{} ({n})", regime.name().replace('_', " ")),
                (x0 + 14, y - 7),
                (FONT, 14),
            ))
            .map_err(&e)?;
        }
        let slopes = format!(
            "Helmholtz {}/{}; fitted edge slopes: upper {}, lower {}",
            summary.helmholtz_cells,
            summary.runs,
            summary
                .upper_boundary_slope
                .map_or("n/a".into(), |s| format!("{s:.2}")),
            summary
                .lower_boundary_slope
                .map_or("n/a".into(), |s| format!("{s:.2}"))
        );
        root.draw(&Text::new(slopes, (90, 730), (FONT, 14)))
            .map_err(&e)?;
        Ok(())
    })
}

/// Colour for a transient of `t` periods on a 0–`max` scale (blue short → red long).
fn transient_colour(t: f64, max: f64) -> RGBColor {
    let x = (t / max).clamp(0.0, 1.0);
    RGBColor(
        (255.0 * x) as u8,
        (80.0 * (1.0 - (2.0 * x - 1.0).abs())) as u8,
        (255.0 * (1.0 - x)) as u8,
    )
}

fn draw_transients(
    path: &Path,
    model: FrictionModel,
    betas: &[f64],
    forces: &[f64],
    cells: &[Cell],
) -> Result<(), CliError> {
    let title = format!("Transient length (periods), {} model", model_label(model));
    let max = cells
        .iter()
        .filter_map(|c| c.classification.transient_periods)
        .fold(10.0f64, f64::max)
        .ceil();
    png(path, (900, 790), |root| {
        let e = plot_err(path);
        let mut chart = beta_force_chart(root, &title, betas, forces, 16, path)?;
        chart
            .draw_series(cells.iter().filter_map(|c| {
                let t = c.classification.transient_periods?;
                let s = SYMBOL + 1;
                Some(
                    EmptyElement::at((c.beta, c.force_n))
                        + Rectangle::new([(-s, -s), (s, s)], transient_colour(t, max).filled())
                        + Text::new(
                            format!("{t:.0}"),
                            (-s + 1, -4),
                            (FONT, 9).into_font().color(&WHITE),
                        ),
                )
            }))
            .map_err(&e)?;
        chart
            .draw_series(
                cells
                    .iter()
                    .filter(|c| c.classification.transient_periods.is_none())
                    .map(|c| Circle::new((c.beta, c.force_n), 1, RGBColor(160, 160, 160).filled())),
            )
            .map_err(&e)?;
        root.draw(&Text::new(
            format!("colour: 0 (blue) to {max:.0} (red) periods from the first slip to steady Helmholtz motion; grey dots: not Helmholtz"),
            (60, 765),
            (FONT, 13),
        ))
        .map_err(&e)?;
        Ok(())
    })
}
