//! Chart helpers on plotters: PNG files written atomically, shared styles.

use crate::output::write_atomic_path;
use crate::CliError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Font family of every chart (DejaVu Sans on Debian through fontconfig).
pub const FONT: &str = "sans-serif";

/// Maps any plotting error to a CLI error naming the file.
pub fn plot_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> CliError + '_ {
    move |e| CliError::other(format!("{}: cannot draw: {e}", path.display()))
}

/// Draws a `width`×`height` PNG at `path` (atomically) with `draw`.
pub fn png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), CliError>,
) -> Result<(), CliError> {
    write_atomic_path(path, |tmp| {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err(path))?;
        draw(&root)?;
        root.present().map_err(plot_err(path))?;
        Ok(())
    })
}

/// Range of `values` with a 5 % margin (and a minimum span).
pub fn padded_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return 0.0..1.0;
    }
    let span = (hi - lo).max(1e-6);
    (lo - 0.05 * span)..(hi + 0.05 * span)
}
