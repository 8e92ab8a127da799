//! Output files are written to a temporary file beside the target and renamed into place, so a
//! failed or interrupted command never leaves a truncated file and never clobbers a good one.

use crate::CliError;
use std::io::Write;
use std::path::Path;

/// Writes `path` atomically: `fill` writes the contents into a temporary file in the same
/// directory, which is then renamed over `path`.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<&mut std::fs::File>) -> Result<(), CliError>,
) -> Result<(), CliError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".rosin-")
        .suffix(".part")
        .tempfile_in(dir)
        .map_err(|e| CliError::input(format!("{}: cannot write here: {e}", path.display())))?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        fill(&mut w)?;
        w.flush()
            .map_err(|e| CliError::other(format!("{}: {e}", path.display())))?;
    }
    persist(tmp, path)
}

/// Renames the finished temporary file over `path`, with ordinary file permissions (temporary
/// files are created private).
fn persist(tmp: tempfile::NamedTempFile, path: &Path) -> Result<(), CliError> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(path)
        .map_err(|e| CliError::input(format!("{}: cannot write: {}", path.display(), e.error)))?;
    Ok(())
}

/// Creates `dir` (and parents) or fails with an input error naming it.
pub fn ensure_dir(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| {
        CliError::input(format!(
            "{}: cannot create output directory: {e}",
            dir.display()
        ))
    })
}

/// Like [`write_atomic`] for writers that need a file name (the PNG encoder picks its format from
/// the extension): `fill` writes to a temporary path with the same extension, renamed over
/// `path` when it succeeds.
pub fn write_atomic_path(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), CliError>,
) -> Result<(), CliError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let suffix = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(".rosin-")
        .suffix(&suffix)
        .tempfile_in(dir)
        .map_err(|e| CliError::input(format!("{}: cannot write here: {e}", path.display())))?;
    fill(tmp.path())?;
    persist(tmp, path)
}
