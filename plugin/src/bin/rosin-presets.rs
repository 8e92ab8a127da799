//! `rosin-presets`: writes the factory presets (`presets/factory/*.toml`, compiled in) as VST3
//! preset files, one `<name>.vstpreset` per preset, for a VST3 host's preset browser.
//! `cargo xtask bundle rosin-plugin --release` runs it into `target/bundled/presets/`.
//!
//! ```text
//! rosin-presets --out-dir ~/.vst3/presets/Rosin/Rosin
//! ```

use clap::Parser;
use nice_plug::prelude::Vst3Plugin;
use rosin_plugin::factory::{factory_presets, state_bytes, vstpreset};
use rosin_plugin::Rosin;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Writes Rosin's factory presets as VST3 preset files (.vstpreset). A VST3 host lists them
/// when they are in its preset folder for the plugin: on Linux ~/.vst3/presets/Rosin/Rosin/
/// (this user) or /usr/share/vst3/presets/Rosin/Rosin/ (everyone).
#[derive(Parser)]
#[command(version)]
struct Args {
    /// Folder to write into (created if missing). Existing files of the same names are
    /// replaced; other files are left alone.
    #[arg(long, default_value = "target/bundled/presets")]
    out_dir: PathBuf,
}

/// Writes `bytes` to `path` through a temporary file in the same folder, so that a failed write
/// leaves any earlier file intact.
fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("vstpreset.tmp");
    let mut file = std::fs::File::create(&tmp)?;
    file.write_all(bytes)?;
    file.sync_all()?;
    std::fs::rename(&tmp, path)
}

fn run(args: &Args) -> Result<(), String> {
    let presets = factory_presets()?;
    std::fs::create_dir_all(&args.out_dir)
        .map_err(|e| format!("{}: cannot create: {e}", args.out_dir.display()))?;
    for preset in &presets {
        let state = preset.state()?;
        let bytes = vstpreset(&Rosin::VST3_CLASS_ID, &state_bytes(&state));
        let path = args.out_dir.join(preset.file_name());
        write_atomic(&path, &bytes)
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        println!("{}", path.display());
    }
    eprintln!(
        "{} factory presets written to {}",
        presets.len(),
        args.out_dir.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
