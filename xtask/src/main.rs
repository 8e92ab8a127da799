//! Bundler: `cargo xtask bundle rosin-plugin --release` builds the plugin and writes
//! `target/bundled/rosin.clap` and `target/bundled/rosin.vst3` (names from `bundler.toml`).

fn main() -> nice_plug_xtask::Result<()> {
    nice_plug_xtask::main()
}
