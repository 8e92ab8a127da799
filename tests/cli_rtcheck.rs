//! Smoke runs of the real-time harness (`rosin rt-check`): short, with generous bounds, so a
//! regression that breaks real-time behaviour or the hand-over fails CI. The figures in the
//! README come from long runs, not from here.

use std::process::Command;
use std::sync::Mutex;

/// The runs pin threads to the cores: one at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn rt_check(args: &[&str]) -> serde_json::Value {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let o = Command::new(env!("CARGO_BIN_EXE_rosin"))
        .arg("rt-check")
        .args(args)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("JSON report")
}

#[test]
fn harness_meets_deadlines_with_live_control() {
    let r = rt_check(&["--seconds", "2", "--voices", "8"]);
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
        "pinned",
        "pinning",
        "wakeup",
    ] {
        assert!(r.get(key).is_some(), "missing {key}: {r}");
    }
    assert_eq!(r["sample_rate"], 48_000.0);
    assert_eq!(r["block"], 64);
    assert_eq!(r["model"], "thermal");
    assert!(r["max_voices"].is_null());
    let blocks = r["blocks"].as_u64().unwrap();
    assert_eq!(blocks, 1500);
    let deadline = r["deadline_us"].as_f64().unwrap();
    assert!((deadline - 1333.333).abs() < 0.01);
    let p50 = r["p50_us"].as_f64().unwrap();
    assert!(
        p50 > 0.0 && p50 < 0.5 * deadline,
        "p50 {p50} µs of {deadline} µs for 8 voices"
    );
    assert!(r["misses"].as_u64().unwrap() <= blocks / 50, "{r}");
    assert_eq!(r["faults"], 0);
    assert!(
        r["swaps"].as_u64().unwrap() >= 1,
        "no instrument swap completed: {r}"
    );
    assert!(r["commands"].as_u64().unwrap() > 50);
    assert!(r["meters"].as_u64().unwrap() >= blocks * 9 / 10);
    // The pinning is described (how, or why not), and the wake-up lateness is measured apart
    // from the block times.
    let pinning = r["pinning"].as_str().unwrap();
    assert_eq!(
        r["pinned"].as_bool().unwrap(),
        !pinning.starts_with("no"),
        "{r}"
    );
    let wakeup = &r["wakeup"];
    assert!(wakeup["count"].as_u64().unwrap() > blocks / 2, "{r}");
    assert!(wakeup["p50_us"].as_f64().unwrap() <= wakeup["max_us"].as_f64().unwrap());
    assert!(r["trials_per_step"].is_null());
    // The blocks' CPU time: the audio thread runs its blocks, so their CPU time is most of
    // their wall-clock time (it can exceed it by the clock reads, a few µs) and no block's
    // exceeds its wall time by more than that.
    let cpu = &r["cpu_time"];
    let (cpu_p50, cpu_max) = (
        cpu["p50_us"].as_f64().unwrap(),
        cpu["max_us"].as_f64().unwrap(),
    );
    assert!(cpu_p50 > 0.5 * p50 && cpu_p50 < p50 + 20.0, "{r}");
    assert!(cpu_max <= r["max_us"].as_f64().unwrap() + 20.0, "{r}");
    // The machine's speed, from one voice rendered alone before and after: a plausible cost
    // per voice-sample (the quiet machine's bench gives about 90 ns).
    for key in ["before_ns_per_voice_sample", "after_ns_per_voice_sample"] {
        let ns = r["speed"][key].as_f64().unwrap();
        assert!(ns > 5.0 && ns < 20_000.0, "{key} {ns}: {r}");
    }
}

#[test]
fn find_max_reports_a_voice_count() {
    let r = rt_check(&[
        "--seconds",
        "0.3",
        "--find-max",
        "--model",
        "curve",
        "--block",
        "128",
    ]);
    let max = r["max_voices"]
        .as_u64()
        .expect("max_voices set with --find-max");
    // The count depends on the machine and on what else runs (5–14 seen for this run on the
    // 2-core development VM): a smoke bound, plus the search's own criterion for the count it
    // reports.
    assert!(max >= 2, "only {max} voices meet half the deadline: {r}");
    let half = r["deadline_us"].as_f64().unwrap() / 2.0;
    assert!(r["p999_us"].as_f64().unwrap() <= half, "{r}");
    assert_eq!(r["voices"], max);
    // Each count was judged on three runs (the default), the report being the median one.
    assert_eq!(r["trials_per_step"], 3);
    assert_eq!(r["model"], "curve");
    assert_eq!(r["block"], 128);
}

#[test]
fn bad_options_exit_2() {
    for args in [
        ["--block", "0"],
        ["--voices", "0"],
        ["--sample-rate", "100"],
        ["--seconds", "nan"],
        ["--trials", "0"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_rosin"))
            .arg("rt-check")
            .args(args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(args[0]),
            "{args:?}"
        );
    }
}
