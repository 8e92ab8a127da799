//! `rosin waveforms`: the paper's Figs. 2 and 3. A string from rest, bowed at constant force,
//! velocity and position for 0.4 s; the last two periods of (a) string velocity at the bow,
//! (b) the velocity wave from bow to bridge, (c) the contact temperature (thermal model) and
//! (d) the friction coefficient against string velocity, with the steady-sliding curve dashed.

use crate::common::{check_option, FigureArgs, ModelChoice};
use crate::output::{ensure_dir, write_atomic};
use crate::plot::{padded_range, plot_err, png, FONT};
use crate::CliError;
use plotters::prelude::*;
use rosin::research::{self, RunSpec};
use rosin::{Frame, FrictionCurve, FrictionModel};
use std::io::Write;
use std::path::Path;

/// Arguments of `rosin waveforms`.
#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct Args {
    /// Friction model(s) to run.
    #[arg(long, value_enum, default_value = "both")]
    model: ModelChoice,
    /// Bow position β (fraction of the string length from the bridge).
    #[arg(long, default_value_t = 0.1)]
    beta: f64,
    /// Bow force (N).
    #[arg(long, default_value_t = 0.3)]
    force: f64,
    /// Bow velocity (m/s).
    #[arg(long, default_value_t = 0.05)]
    velocity: f64,
    /// Run length from rest (s).
    #[arg(long, default_value_t = 0.4)]
    duration: f64,
    #[command(flatten)]
    figure: FigureArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    let beta = check_option(
        "--beta",
        args.beta,
        rosin::config::BETA_MIN,
        rosin::config::BETA_MAX,
    )?;
    let force = check_option("--force", args.force, 0.0, rosin::controls::BOW_FORCE_MAX_N)?;
    let velocity = check_option("--velocity", args.velocity, -5.0, 5.0)?;
    let duration = check_option("--duration", args.duration, 0.05, 60.0)?;
    let preset = args.figure.load_preset()?;
    let out_dir = &args.figure.out_dir;
    ensure_dir(out_dir)?;
    let config = preset.voice_config();
    for model in args.model.models() {
        let rate = args.figure.rate_hz(model)?;
        let spec = RunSpec {
            model,
            beta,
            force_n: force,
            velocity_m_per_s: velocity,
            duration_s: duration,
            rate_hz: rate,
            onset_s: 0.0,
        };
        let out =
            research::run(&config, &spec, true).map_err(|e| CliError::input(e.to_string()))?;
        let keep = ((2.0 * out.period_samples).round() as usize).min(out.frames.len());
        let tail = &out.frames[out.frames.len() - keep..];
        let t0 = (out.frames.len() - keep) as f64 / rate;
        let name = model.name();
        write_csv(
            &out_dir.join(format!("waveforms-{name}.csv")),
            tail,
            t0,
            rate,
        )?;
        let png_path = out_dir.join(format!("waveforms-{name}.png"));
        draw(&png_path, model, tail, t0, rate, &config.curve, &spec)?;
        let heat = if model == FrictionModel::Thermal {
            describe(tail)
        } else {
            String::new()
        };
        eprintln!(
            "{name}: {}{heat} -> {}",
            out.classification.regime.name(),
            png_path.display()
        );
    }
    Ok(())
}

fn describe(tail: &[Frame]) -> String {
    let (lo, hi) = tail.iter().fold((f64::MAX, f64::MIN), |a, f| {
        (a.0.min(f.temperature_rise_k), a.1.max(f.temperature_rise_k))
    });
    format!(", θ {lo:.1}–{hi:.1} K over the last two periods")
}

fn write_csv(path: &Path, tail: &[Frame], t0: f64, rate: f64) -> Result<(), CliError> {
    write_atomic(path, |w| {
        let io = |e: std::io::Error| CliError::other(format!("{}: {e}", path.display()));
        writeln!(w, "time_s,v_string_m_per_s,v_out_bridge_m_per_s,temperature_rise_k,friction_coefficient,v_rel_m_per_s,friction_force_n,bridge_force_n,contact").map_err(io)?;
        for (i, f) in tail.iter().enumerate() {
            writeln!(
                w,
                "{:.8},{:.6},{:.6},{:.4},{:.5},{:.6},{:.6},{:.6},{:?}",
                t0 + i as f64 / rate,
                f.v_string_m_per_s,
                f.v_out_bridge_m_per_s,
                f.temperature_rise_k,
                f.friction_coefficient,
                f.v_rel_m_per_s,
                f.friction_force_n,
                f.bridge_force_n,
                f.contact
            )
            .map_err(io)?;
        }
        Ok(())
    })
}

fn draw(
    path: &Path,
    model: FrictionModel,
    tail: &[Frame],
    t0: f64,
    rate: f64,
    curve: &FrictionCurve,
    spec: &RunSpec,
) -> Result<(), CliError> {
    let thermal = model == FrictionModel::Thermal;
    let size = if thermal { (1100, 800) } else { (1500, 420) };
    let title = format!(
        "{} model: β = {}, F = {} N, v = {} m/s, last two periods after {} s from rest",
        if thermal { "Thermal" } else { "Friction-curve" },
        spec.beta,
        spec.force_n,
        spec.velocity_m_per_s,
        spec.duration_s
    );
    png(path, size, |root| {
        let e = plot_err(path);
        let root = root.titled(&title, (FONT, 20)).map_err(&e)?;
        let panels = if thermal {
            root.split_evenly((2, 2))
        } else {
            root.split_evenly((1, 3))
        };
        let t_ms: Vec<f64> = (0..tail.len())
            .map(|i| 1e3 * (t0 + i as f64 / rate))
            .collect();
        let t_range = t_ms[0]..t_ms[t_ms.len() - 1];
        let series = |area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
                      label: &str,
                      y_desc: &str,
                      values: Vec<f64>,
                      colour: RGBColor|
         -> Result<(), CliError> {
            let mut chart = ChartBuilder::on(area)
                .caption(label, (FONT, 16))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(t_range.clone(), padded_range(values.iter().copied()))
                .map_err(&e)?;
            chart
                .configure_mesh()
                .x_desc("time (ms)")
                .y_desc(y_desc)
                .draw()
                .map_err(&e)?;
            chart
                .draw_series(LineSeries::new(
                    t_ms.iter().copied().zip(values),
                    colour.stroke_width(2),
                ))
                .map_err(&e)?;
            Ok(())
        };
        series(
            &panels[0],
            "(a) string velocity at the bow",
            "v (m/s)",
            tail.iter().map(|f| f.v_string_m_per_s).collect(),
            BLUE,
        )?;
        series(
            &panels[1],
            "(b) velocity wave from bow to bridge",
            "v_out (m/s)",
            tail.iter().map(|f| f.v_out_bridge_m_per_s).collect(),
            RGBColor(0, 120, 0),
        )?;
        let mu_panel = if thermal {
            series(
                &panels[2],
                "(c) contact temperature rise",
                "θ (K)",
                tail.iter().map(|f| f.temperature_rise_k).collect(),
                RED,
            )?;
            &panels[3]
        } else {
            &panels[2]
        };
        // Friction coefficient against string velocity, steady curve dashed.
        let v_bow = spec.velocity_m_per_s;
        let v_range = padded_range(tail.iter().map(|f| f.v_string_m_per_s).chain([v_bow]));
        let steady: Vec<(f64, f64)> = (0..=400)
            .map(|i| v_range.start + (v_range.end - v_range.start) * i as f64 / 400.0)
            .filter(|&v| v <= v_bow)
            .map(|v| (v, curve.mu(v - v_bow)))
            .collect();
        let mu_range = padded_range(
            tail.iter()
                .map(|f| f.friction_coefficient)
                .chain(steady.iter().map(|p| p.1)),
        );
        let mut chart = ChartBuilder::on(mu_panel)
            .caption(
                if thermal {
                    "(d) friction coefficient vs string velocity"
                } else {
                    "(c) friction coefficient vs string velocity"
                },
                (FONT, 16),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(v_range, 0.0..mu_range.end)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("v (m/s)")
            .y_desc("μ")
            .draw()
            .map_err(&e)?;
        chart
            .draw_series(DashedLineSeries::new(steady, 6, 4, BLACK.stroke_width(1)))
            .map_err(&e)?
            .label("steady curve")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        let points: Vec<(f64, f64)> = tail
            .iter()
            .map(|f| (f.v_string_m_per_s, f.friction_coefficient))
            .collect();
        if thermal {
            chart
                .draw_series(LineSeries::new(points, RED.stroke_width(2)))
                .map_err(&e)?
        } else {
            chart
                .draw_series(points.into_iter().map(|p| Circle::new(p, 2, RED.filled())))
                .map_err(&e)?
        }
        .label("simulation")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(&e)?;
        Ok(())
    })
}
