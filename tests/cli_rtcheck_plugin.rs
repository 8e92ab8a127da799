//! `rosin rt-check --through-plugin`: the real-time harness driving the bundled CLAP plugin
//! through clack-host. Builds the bundle first (`cargo xtask bundle rosin-plugin --release`, into
//! the target directory these tests are built in) when it is missing. Short runs with generous
//! bounds, as in `cli_rtcheck.rs`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Mutex;

/// The runs pin threads to the cores, and the bundle is built once: one test at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The target directory these tests are built in (`CARGO_TARGET_TMPDIR` is its `tmp`).
fn target_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("CARGO_TARGET_TMPDIR is inside the target directory")
        .to_path_buf()
}

/// The release CLAP bundle, built with `cargo xtask bundle rosin-plugin --release` if missing.
fn bundle() -> PathBuf {
    let target = target_dir();
    let clap = target.join("bundled").join("rosin.clap");
    if !clap.is_file() {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        eprintln!(
            "{} is missing: running `cargo xtask bundle rosin-plugin --release`",
            clap.display()
        );
        let status = Command::new(cargo)
            .args(["xtask", "bundle", "rosin-plugin", "--release"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("CARGO_TARGET_DIR", &target)
            .status()
            .expect("cargo runs");
        assert!(status.success(), "bundling the plugin failed: {status}");
        assert!(
            clap.is_file(),
            "the bundler did not write {}",
            clap.display()
        );
    }
    clap
}

/// Runs `rosin rt-check ARGS` in `dir`.
fn rt_check(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rosin"))
        .arg("rt-check")
        .args(args)
        .current_dir(dir)
        .output()
        .expect("rosin runs")
}

#[test]
fn plugin_meets_deadlines_with_live_control() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let clap = bundle();
    let path = clap.to_str().expect("a UTF-8 path");
    let o = rt_check(
        Path::new(env!("CARGO_MANIFEST_DIR")),
        &[
            "--through-plugin",
            path,
            "--voices",
            "8",
            "--seconds",
            "2",
            "--swap-every",
            "0.5",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON report");
    eprintln!("{r:#}");
    let num = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {r}"));
    // Same fields as the engine path, plus the plugin's.
    for key in [
        "sample_rate",
        "block",
        "voices",
        "model",
        "deadline_us",
        "p50_us",
        "p99_us",
        "p999_us",
        "max_us",
        "misses",
        "blocks",
        "realtime_priority",
        "max_voices",
        "cpu_load_percent",
        "pinned",
        "swaps",
        "commands",
        "meters",
        "faults",
        "peak",
        "through_plugin",
        "plugin_voice_capacity",
        "cpu_time",
        "speed",
    ] {
        assert!(r.get(key).is_some(), "{key} missing from {r}");
    }
    assert_eq!(r["through_plugin"], path);
    assert_eq!(r["model"], "thermal");
    assert_eq!(num("voices"), 8.0);
    let blocks = num("blocks");
    assert_eq!(blocks, (2.0f64 * 48_000.0 / 64.0).ceil(), "{r}");
    assert!(num("misses") <= 0.02 * blocks, "misses: {r}");
    assert!(num("p50_us") < 0.5 * num("deadline_us"), "p50: {r}");
    assert!(num("peak") > 1e-3, "the plugin is silent: {r}");
    assert_eq!(num("faults"), 0.0, "{r}");
    assert!(num("plugin_voice_capacity") >= 8.0, "{r}");
    // The blocks' CPU time and the machine's speed, measured as on the engine path.
    let cpu_p50 = r["cpu_time"]["p50_us"].as_f64().unwrap();
    assert!(
        cpu_p50 > 0.5 * num("p50_us") && cpu_p50 < num("p50_us") + 20.0,
        "{r}"
    );
    let ns = r["speed"]["before_ns_per_voice_sample"].as_f64().unwrap();
    assert!(ns > 5.0 && ns < 20_000.0, "{r}");
    // Swaps at 0.25, 0.75, 1.25 and 1.75 s: a friction-model change, an instrument change, a
    // state load, a friction-model change. Notes and retunings were delivered, every block was
    // metered.
    assert!(num("swaps") >= 3.0, "{r}");
    assert!(num("commands") >= 8.0, "{r}");
    assert!(num("meters") >= 0.99 * blocks, "{r}");
}

/// Flood blocks (4096 parameter values and 4096 note events each) through the plugin: delivered,
/// and the output stays finite and sounding. (CI runs the same under RealtimeSanitizer, which
/// is what shows that nothing allocates.) Without the plugin the option is an input error.
#[test]
fn flood_blocks_reach_the_plugin() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let clap = bundle();
    let path = clap.to_str().expect("a UTF-8 path");
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = rt_check(
        here,
        &[
            "--through-plugin",
            path,
            "--voices",
            "4",
            "--seconds",
            "1",
            "--swap-every",
            "0",
            "--flood-every",
            "0.2",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON report");
    // Floods at 0.05, 0.25, 0.45, 0.65 and 0.85 s.
    assert_eq!(r["floods"].as_u64(), Some(5), "{r}");
    assert_eq!(r["faults"].as_u64(), Some(0), "{r}");
    assert!(r["peak"].as_f64().unwrap() > 1e-3, "{r}");
    let o = rt_check(here, &["--flood-every", "0.2", "--seconds", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--through-plugin"));
}

#[test]
fn a_missing_bundle_is_an_input_error() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let empty = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
    // An explicit path, and the default (target/bundled/rosin.clap in the current directory).
    for (args, named) in [
        (
            &["--through-plugin", "no/such/rosin.clap", "--seconds", "1"][..],
            "no/such/rosin.clap",
        ),
        (
            &["--seconds", "1", "--through-plugin"][..],
            "target/bundled/rosin.clap",
        ),
    ] {
        let o = rt_check(empty.path(), args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(named), "{args:?}: {stderr}");
        assert!(
            stderr.contains("cargo xtask bundle rosin-plugin --release"),
            "{args:?}: {stderr}"
        );
    }
}
