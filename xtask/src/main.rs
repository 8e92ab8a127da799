//! Bundler: `cargo xtask bundle rosin-plugin --release` builds the plugin and writes
//! `target/bundled/rosin.clap`, `target/bundled/rosin.vst3` (names from `bundler.toml`) and
//! `target/bundled/rosin-standalone`. nice-plug-xtask bundles only a binary named after the
//! package, so the standalone, which it builds, is copied into `bundled/` here, and the
//! `rosin-presets` binary it builds too is run to write the factory presets as VST3 preset files
//! into `target/bundled/presets/`.

use std::path::PathBuf;

fn main() -> nice_plug_xtask::Result<()> {
    nice_plug_xtask::main()?; // also changes to the workspace root
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("bundle")
        && args.iter().any(|a| a == "rosin-plugin")
    {
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map_or_else(|| PathBuf::from("target"), PathBuf::from);
        let profile = if args.iter().any(|a| a == "--release") {
            "release"
        } else {
            "debug"
        };
        let built = target.join(profile).join("rosin-standalone");
        if built.exists() {
            let bundled = target.join("bundled").join("rosin-standalone");
            std::fs::copy(&built, &bundled)?;
            eprintln!("Created a standalone binary at '{}'", bundled.display());
        }
        let presets = target.join(profile).join("rosin-presets");
        let out_dir = target.join("bundled").join("presets");
        let status = std::process::Command::new(&presets)
            .arg("--out-dir")
            .arg(&out_dir)
            .stdout(std::process::Stdio::null())
            .status()?;
        if !status.success() {
            let message = format!("{} failed ({status})", presets.display());
            return Err(std::io::Error::other(message).into());
        }
    }
    Ok(())
}
