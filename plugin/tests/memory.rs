//! Instance memory (the target: under 32 MiB per instance), counted by a global allocator
//! around the plugin hosted in-process through its CLAP entry: the heap the instance holds once
//! activated and playing 16 notes, for every quality at 48 kHz and at the extreme host rates,
//! and the peak while new strings are being handed over (old, new and in-flight voices at once).
//! Memory is deterministic, so it is asserted; `--nocapture` prints the figures.
//!
//! Release builds only (the README's test command): in debug builds nice-plug's
//! `assert_process_allocs` installs its own global allocator, which aborts on any allocation in
//! `process`, and a binary has one.
#![cfg(not(debug_assertions))]

mod counting;
mod host;

use counting::{live, peak, reset_peak};
use host::{Ev, Session};
use std::time::{Duration, Instant};

/// The counters are global: one test at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The limit per instance.
const LIMIT_BYTES: usize = 32 << 20;
/// Bytes per MiB.
const MIB: f64 = (1 << 20) as f64;

/// Sixteen notes (D3 up), held.
fn sixteen_notes() -> Vec<(usize, Ev)> {
    (0..16)
        .map(|i| (0, Ev::On(i, 0, 50 + i as i16, 0.8)))
        .collect()
}

/// An instance activated at `rate` with quality `quality` ("Draft", "Normal", "High"), playing
/// 16 notes; returns it and the bytes it holds.
fn playing(rate: f64, quality: &str) -> (Session, usize) {
    let before = live();
    let mut s = Session::new(rate, 512);
    let q = s.param("Quality");
    let value = s.text_to_value(q.id, quality).expect("a quality");
    s.render(512, 512, &[(0, Ev::Param(q.id, value))]);
    // The re-activation builds the strings of that quality at once.
    s.activate(rate, 512);
    s.render(4096, 512, &sixteen_notes());
    let held = live() - before;
    (s, held)
}

#[test]
fn an_instance_stays_under_32_mib() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    for (rate, quality) in [
        (48_000.0, "Draft"),
        (48_000.0, "Normal"),
        (48_000.0, "High"),
        (44_100.0, "High"),
        (192_000.0, "High"),
        (768_000.0, "High"),
        (1_000.0, "High"),
    ] {
        let (s, held) = playing(rate, quality);
        eprintln!(
            "{quality} at {rate} Hz, 16 notes: {:.2} MiB",
            held as f64 / MIB
        );
        assert!(held < LIMIT_BYTES, "{quality} at {rate} Hz: {held} bytes");
        drop(s);
    }
}

#[test]
fn a_hand_over_stays_under_32_mib_at_its_peak() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let rate = 48_000.0;
    let (mut s, held) = playing(rate, "High");
    let instrument = s.param("Instrument");
    reset_peak();
    let base = live() - held;
    // Change the instrument and play on until the output shows the fade (an exact zero).
    let (out, _) = s.render(512, 512, &[(0, Ev::Param(instrument.id, 1.0))]);
    let mut swapped = out.contains(&0.0);
    let start = Instant::now();
    while !swapped {
        assert!(start.elapsed() < Duration::from_secs(20), "no hand-over");
        std::thread::sleep(Duration::from_millis(2));
        let (out, _) = s.render(512, 512, &[]);
        swapped = out.contains(&0.0);
    }
    // The old strings go back to the builder thread, which frees them on one of its polls
    // (every 10 ms; later on a loaded machine): wait for that, bounded, playing on meanwhile.
    let freed = |live: usize| live < held + held / 4;
    let start = Instant::now();
    let mut after = live() - base;
    while !freed(after) && start.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(5));
        s.render(512, 512, &[]);
        after = live() - base;
    }
    let peak = peak() - base;
    eprintln!(
        "hand-over at high quality, 48 kHz: {:.2} MiB before, peak {:.2} MiB, {:.2} MiB after",
        held as f64 / MIB,
        peak as f64 / MIB,
        after as f64 / MIB
    );
    assert!(peak < LIMIT_BYTES, "{peak} bytes at the peak");
    // The old strings were freed: the instance holds what it held before, give or take.
    assert!(
        freed(after),
        "{after} bytes 20 s after the hand-over, {held} before"
    );
}
