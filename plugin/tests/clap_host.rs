//! The plugin hosted in-process through its real CLAP entry (nice-plug's CLAP wrapper) with
//! clack-host, checking what the community's CLAP validator checks (`/work/shared/testing.md`):
//! descriptor and scan time, sample rates from 1 kHz to 768 kHz, block sizes from 1 to 16384,
//! finite and never subnormal output, tuning, fuzzed parameter events, text round trips,
//! inconsistent and wildcard note events, state rejection and reproducibility, determinism,
//! reset and re-activation. The plugin has no audio input, so in-place processing does not apply;
//! nice-plug offers 32-bit audio only.
//!
//! Run with `cargo test -p rosin-plugin --release` (the debug build also works, slowly, and then
//! also aborts on any allocation in `process`).

mod host;

use clack_host::events::event_types::NoteExpressionType;
use host::{cents, check_samples, peak, peak_frequency, Ev, Rng, Session};
use std::time::{Duration, Instant};

/// MIDI key of the cello D string.
const D3: i16 = 50;
/// Its frequency (Hz), A4 = 440 Hz.
const D3_HZ: f64 = 146.832_383_7;
/// The reference note velocity of the automatic bow (100 of 127).
const VELOCITY: f64 = 100.0 / 127.0;
/// Largest tuning error accepted (cents).
const MAX_CENTS: f64 = 10.0;

fn on(id: i32, key: i16) -> Ev {
    Ev::On(id, 0, key, VELOCITY)
}

fn off(id: i32, key: i16) -> Ev {
    Ev::Off(id, 0, key)
}

fn seconds(rate: f64, s: f64) -> usize {
    (rate * s).round() as usize
}

#[test]
fn descriptor_and_scan_time() {
    let start = Instant::now();
    let entry = host::entry();
    let factory = entry.get_plugin_factory().expect("a plugin factory");
    let descriptors: Vec<_> = factory.plugin_descriptors().collect();
    assert_eq!(descriptors.len(), 1);
    let d = &descriptors[0];
    let id = d.id().unwrap().to_str().unwrap().to_string();
    let name = d.name().unwrap().to_str().unwrap().to_string();
    let features: Vec<String> = d
        .features()
        .map(|f| f.to_str().unwrap().to_string())
        .collect();
    let scan = start.elapsed();
    // Timing is reported, not asserted (benchmarks measure; tests check behaviour).
    eprintln!("scan (entry init + factory + descriptor): {scan:?}");
    assert_eq!(id, "org.rosin.bowed-string");
    assert_eq!(name, "Rosin");
    assert!(d.vendor().is_some() && d.version().is_some());
    assert!(features.iter().any(|f| f == "instrument"), "{features:?}");
    // The same descriptor every time.
    let again = host::rosin_plugin_id();
    assert_eq!(again, id);

    // The same through dlopen of the built library, as a host scanning `rosin.clap` does.
    let path = host::cdylib_path();
    let start = Instant::now();
    // SAFETY: the file is this build's plugin library, a valid CLAP entry.
    let loaded = unsafe { clack_host::prelude::PluginEntry::load(&path) }.expect("dlopen");
    let factory = loaded.get_plugin_factory().expect("a plugin factory");
    let loaded_id = factory
        .plugin_descriptors()
        .next()
        .unwrap()
        .id()
        .unwrap()
        .to_owned();
    let dl_scan = start.elapsed();
    eprintln!("scan by dlopen (load + entry init + descriptor): {dl_scan:?}");
    assert_eq!(loaded_id.to_str().unwrap(), id);

    let start = Instant::now();
    let session = Session::new(48_000.0, 512);
    eprintln!("instantiate + activate at 48 kHz: {:?}", start.elapsed());
    drop(session);
}

#[test]
fn plays_at_every_rate_and_after_reactivation() {
    for rate in [1_000.0, 44_100.0, 48_000.0, 96_000.0, 768_000.0] {
        let mut s = Session::new(rate, 4096);
        for round in 0..2 {
            let n = seconds(rate, 0.3);
            let (out, _) = s.render(n, 4096.min(n), &[(0, on(1, D3)), (n / 2, off(1, D3))]);
            let p = peak(&out[n / 4..]);
            assert!(p > 1e-3, "{rate} Hz, round {round}: peak {p}");
            s.activate(rate, 4096);
        }
    }
}

/// Events of a short phrase at 48 kHz: two notes, a parameter change, a note-off.
fn phrase(s: &mut Session) -> Vec<(usize, Ev)> {
    let force = s.param("Bow force").id;
    let beta = s.param("Bow position").id;
    vec![
        (0, on(1, D3)),
        (3_001, on(2, 57)),
        (10_000, Ev::Param(force, 0.8)),
        (14_321, Ev::Param(beta, 0.2)),
        (20_000, off(1, D3)),
        (30_017, Ev::Midi([0xB0, 11, 90])),
    ]
}

#[test]
fn host_block_size_does_not_change_the_output() {
    let total = 40_000;
    let mut reference = None;
    let mut rng = Rng(0x5eed);
    for block in [1usize, 64, 512, 16_384, 0] {
        let mut s = Session::new(48_000.0, 16_384);
        let events = phrase(&mut s);
        let (out, ended) = if block == 0 {
            s.render_with(total, &mut |_| rng.range(1, 3000), &events)
        } else {
            s.render(total, block, &events)
        };
        assert!(peak(&out) > 1e-2);
        match &reference {
            None => reference = Some((out, ended)),
            Some((r, e)) => {
                let first = r
                    .iter()
                    .zip(&out)
                    .position(|(a, b)| a.to_bits() != b.to_bits());
                assert_eq!(
                    first, None,
                    "block {block}: first difference at sample {first:?}"
                );
                assert_eq!(e, &ended, "block {block}");
            }
        }
    }
}

#[test]
fn a_played_note_is_in_tune() {
    for rate in [44_100.0, 48_000.0, 96_000.0] {
        let mut s = Session::new(rate, 1024);
        let n = seconds(rate, 2.0);
        let (out, _) = s.render(n, 1024, &[(0, on(1, D3))]);
        let steady = &out[n / 2..];
        let f = peak_frequency(steady, rate, 130.0, 165.0);
        let c = cents(f, D3_HZ);
        eprintln!("{rate} Hz: D3 sounds at {f:.3} Hz ({c:+.2} cents)");
        assert!(c.abs() < MAX_CENTS, "{rate} Hz: {f} Hz is {c} cents off");
    }
}

#[test]
fn legato_glides_to_the_new_pitch() {
    let rate = 48_000.0;
    let mut s = Session::new(rate, 1024);
    let mode = s.param("Voice mode");
    let a3 = 57;
    let a3_hz = 220.0;
    let events = [
        (0, Ev::Param(mode.id, mode.max)),
        (0, on(1, D3)),
        (seconds(rate, 0.5), on(2, a3)),
    ];
    let n = seconds(rate, 2.0);
    let (out, ended) = s.render(n, 1024, &events);
    assert!(ended.is_empty(), "legato keeps both notes alive: {ended:?}");
    let f = peak_frequency(&out[n / 2..], rate, 200.0, 240.0);
    let c = cents(f, a3_hz);
    eprintln!("legato D3 → A3: {f:.3} Hz ({c:+.2} cents)");
    assert!(c.abs() < MAX_CENTS, "{f} Hz");
    // Releasing the new note returns to the held one (its note ends, the voice goes on).
    let (_, ended) = s.render(1024, 1024, &[(0, off(2, a3))]);
    assert_eq!(ended.len(), 1);
    assert_eq!(ended[0].1, 2);
}

#[test]
fn fuzzed_parameter_events_keep_the_output_finite() {
    let rate = 48_000.0;
    let mut s = Session::new(rate, 2048);
    let params = s.params();
    let mut rng = Rng(42);
    let specials = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        -1.0,
        2.0,
        -0.0,
        1e300,
    ];
    let mut events = vec![(0, on(1, D3)), (0, on(2, 57)), (100, on(-1, 62))];
    let mut t = 200;
    while t < seconds(rate, 0.6) {
        let p = &params[rng.range(0, params.len() - 1)];
        let v = match rng.range(0, 4) {
            0 => p.min,
            1 => p.max,
            2 => specials[rng.range(0, specials.len() - 1)],
            _ => p.min + rng.unit() * (p.max - p.min),
        };
        // Never touch the quality and contact (they only request a restart).
        let ev = match rng.range(0, 3) {
            0 => Ev::Mod(p.id, 1, v - p.min),
            1 => Ev::Mod(p.id, -1, rng.unit() - 0.5),
            _ => Ev::Param(p.id, v),
        };
        events.push((t, ev));
        t += rng.range(1, 200);
    }
    let n = seconds(rate, 0.8);
    let mut sizes = Rng(7);
    let (out, _) = s.render_with(n, &mut |_| sizes.range(1, 2048), &events);
    check_samples(&out, "fuzzed");
    // Every parameter to NaN, then back to its default: the string must still sound.
    let mut events: Vec<_> = params
        .iter()
        .map(|p| (0, Ev::Param(p.id, f64::NAN)))
        .collect();
    events.extend(params.iter().map(|p| (100, Ev::Param(p.id, p.default))));
    events.push((200, on(3, D3)));
    let n = seconds(rate, 0.5);
    let (out, _) = s.render(n, 512, &events);
    assert!(peak(&out[n / 2..]) > 1e-3, "plays after NaN parameters");
}

/// Whether `text` shows a negative zero ("-0", "-0.00 dB", ...).
fn is_negative_zero_text(text: &str) -> bool {
    text.strip_prefix('-').is_some_and(|rest| {
        let digits: String = rest
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        !digits.is_empty() && digits.chars().all(|c| c == '0' || c == '.')
    })
}

#[test]
fn parameter_infos_and_text_round_trips() {
    let mut s = Session::new(48_000.0, 512);
    let params = s.params();
    assert!(params.len() >= 16, "{} parameters", params.len());
    let mut names: Vec<_> = params.iter().map(|p| p.name.clone()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), params.len(), "unique names");
    let mut ids: Vec<_> = params.iter().map(|p| p.id.get()).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), params.len(), "unique ids");
    use clack_extensions::params::ParamInfoFlags as F;
    let mut rng = Rng(99);
    for p in &params {
        assert!(
            p.flags.contains(F::IS_AUTOMATABLE),
            "{} automatable",
            p.name
        );
        assert!(
            p.min <= p.default && p.default <= p.max,
            "{} default",
            p.name
        );
        assert_eq!(
            s.value(p.id),
            Some(p.default),
            "{} starts at its default",
            p.name
        );
        let stepped = p.flags.contains(F::IS_STEPPED);
        let mut values = vec![p.min, p.max, p.default, -0.0, 0.0];
        for _ in 0..40 {
            let v = p.min + rng.unit() * (p.max - p.min);
            values.push(if stepped { v.round() } else { v });
        }
        for v in values {
            let text = s
                .value_to_text(p.id, v)
                .unwrap_or_else(|| panic!("{}: no text for {v}", p.name));
            assert!(!is_negative_zero_text(&text), "{}: {v} → {text:?}", p.name);
            let back = s
                .text_to_value(p.id, &text)
                .unwrap_or_else(|| panic!("{}: {text:?} does not parse", p.name));
            assert!(
                back >= p.min && back <= p.max,
                "{}: {text:?} → {back}",
                p.name
            );
            let again = s.value_to_text(p.id, back).unwrap();
            assert_eq!(
                again, text,
                "{}: {v} → {text:?} → {back} → {again:?}",
                p.name
            );
        }
        assert_eq!(
            s.value_to_text(p.id, -0.0),
            s.value_to_text(p.id, 0.0),
            "{}: -0.0 prints as 0.0",
            p.name
        );
        for garbage in ["", "abc", "NaN", "inf", "--1", "1e999"] {
            if let Some(v) = s.text_to_value(p.id, garbage) {
                assert!(
                    v.is_finite() && v >= p.min && v <= p.max,
                    "{}: {garbage:?} → {v}",
                    p.name
                );
            }
        }
    }
    // Units are in the display text.
    let force = s.param("Bow force");
    assert_eq!(s.value_to_text(force.id, force.default).unwrap(), "0.300 N");
    let velocity = s.param("Bow velocity");
    assert_eq!(
        s.value_to_text(velocity.id, velocity.default).unwrap(),
        "0.0500 m/s"
    );
    let gain = s.param("Output gain");
    assert!(s
        .value_to_text(gain.id, gain.default)
        .unwrap()
        .ends_with(" dB"));
    let radius = s.param("Contact radius");
    assert_eq!(radius.module, "Advanced");
    assert_eq!(
        s.value_to_text(radius.id, radius.default).unwrap(),
        "250 µm"
    );
    for name in ["Bow force", "Bow velocity", "Bow position"] {
        let p = s.param(name);
        assert!(
            p.flags.contains(F::IS_MODULATABLE_PER_NOTE_ID),
            "{name} poly-modulatable"
        );
    }
}

#[test]
fn inconsistent_and_wildcard_note_events() {
    let rate = 48_000.0;
    let mut s = Session::new(rate, 1024);
    // Note-offs and chokes of notes that never started.
    let (out, ended) = s.render(
        4096,
        1024,
        &[
            (0, off(5, 60)),
            (10, Ev::Off(-1, -1, -1)),
            (20, Ev::Choke(-1, -1, -1)),
            (30, Ev::Off(9, 3, 70)),
        ],
    );
    assert_eq!(peak(&out), 0.0);
    assert!(ended.is_empty(), "{ended:?}");

    // Duplicate ids, wildcard ids and channels, MIDI 1.0 and note expressions.
    let events = [
        (0, on(1, D3)),
        (100, on(1, D3)),
        (200, Ev::On(2, 1, D3, 0.5)),
        (300, on(-1, 52)),
        (400, Ev::On(3, -1, 55, 1.0)),
        (500, Ev::Midi([0x90, 59, 100])),
        (600, Ev::Midi([0xB0, 1, 127])),
        (700, Ev::Midi([0xB0, 74, 20])),
        (800, Ev::Midi([0xB0, 2, 60])),
        (900, Ev::Midi([0xE0, 0x7F, 0x7F])),
        (1000, Ev::Midi([0xD0, 90, 0])),
        (1100, Ev::Midi([0xA0, 59, 127])),
        (1200, Ev::Expr(NoteExpressionType::Tuning, 1, 0, D3, 200.0)),
        (
            1300,
            Ev::Expr(NoteExpressionType::Brightness, 1, 0, D3, f64::NAN),
        ),
        (
            1400,
            Ev::Expr(NoteExpressionType::Pressure, -1, -1, -1, 1.0),
        ),
        (1500, Ev::Expr(NoteExpressionType::Volume, 2, 1, D3, 4.0)),
        (
            1600,
            Ev::Expr(NoteExpressionType::Expression, 3, -1, 55, -3.0),
        ),
        (1700, Ev::Midi([0xB0, 64, 127])),
        (5000, Ev::Off(-1, -1, -1)),
        (6000, Ev::Midi([0xB0, 64, 0])),
        (20_000, Ev::Midi([0xB0, 123, 0])),
    ];
    let (out, mut ended) = s.render(seconds(rate, 1.0), 1024, &events);
    assert!(peak(&out) > 1e-3);
    // Whatever still rings is choked with full wildcards.
    let (_, more) = s.render(1024, 1024, &[(0, Ev::Choke(-1, -1, -1))]);
    ended.extend(more);
    // Six note-ons (one of them a duplicate that re-bows the same string): six ends.
    assert_eq!(ended.len(), 6, "{ended:?}");
    let (out, ended) = s.render(4096, 1024, &[]);
    assert_eq!(peak(&out), 0.0, "silent after the choke");
    assert!(ended.is_empty());
}

#[test]
fn released_notes_ring_and_end() {
    let rate = 48_000.0;
    let mut s = Session::new(rate, 2048);
    // The bare strings: the body's own tail after the last voice is tested in tests/body.rs,
    // and the open strings (which ring on for seconds) are kept quiet.
    let body = s.param("Body");
    let sympathetic = s.param("Sympathetic strings");
    s.render(2048, 2048, &[(0, Ev::Param(sympathetic.id, 0.0))]);
    s.activate(rate, 2048);
    let (_, ended) = s.render(
        seconds(rate, 0.5),
        2048,
        &[
            (0, Ev::Param(body.id, body.max)),
            (0, on(1, D3)),
            (0, on(2, 57)),
            (seconds(rate, 0.3), off(1, D3)),
        ],
    );
    assert!(ended.is_empty(), "a released string rings on");
    let (out, ended) = s.render(seconds(rate, 12.0), 2048, &[(0, off(2, 57))]);
    let ids: Vec<i32> = ended.iter().map(|e| e.1).collect();
    assert_eq!(ids.len(), 2, "both notes end once silent: {ended:?}");
    assert!(ids.contains(&1) && ids.contains(&2));
    let last = ended.iter().map(|e| e.0).max().unwrap();
    assert!(
        out[last..].iter().all(|&x| x == 0.0),
        "silence after the last voice ends"
    );
}

#[test]
fn garbage_state_is_rejected() {
    let mut s = Session::new(48_000.0, 512);
    let good = s.save(4096);
    let mut rng = Rng(1234);
    let mut cases: Vec<Vec<u8>> = vec![
        Vec::new(),
        vec![0],
        u64::MAX.to_le_bytes().to_vec(),
        [100u64.to_le_bytes().as_slice(), b"{\"version\":"].concat(),
        [8u64.to_le_bytes().as_slice(), b"not json"].concat(),
        [2u64.to_le_bytes().as_slice(), b"[]"].concat(),
        good[..good.len() / 2].to_vec(),
        good[8..].to_vec(),
    ];
    for len in [1usize, 7, 8, 9, 64, 1000] {
        cases.push((0..len).map(|_| rng.next_u64() as u8).collect());
    }
    for (i, bytes) in cases.iter().enumerate() {
        assert!(!s.load(bytes, 5), "garbage state {i} was accepted");
    }
    // Well-formed JSON of the wrong shape must not break anything either.
    let json = std::str::from_utf8(&good[8..]).unwrap().to_string();
    for mangled in [
        json.replacen(
            "\"params\":{",
            "\"params\":{\"force\":true,\"nonexistent\":1.0,",
            1,
        ),
        json.replace("\"F32\":", "\"I32\":"),
    ] {
        let bytes = [
            (mangled.len() as u64).to_le_bytes().as_slice(),
            mangled.as_bytes(),
        ]
        .concat();
        let _ = s.load(&bytes, 3);
    }
    assert!(s.load(&good, 1), "the good state still loads");
    let (out, _) = s.render(9600, 512, &[(0, on(1, D3))]);
    assert!(peak(&out) > 1e-3, "plays after garbage states");
}

#[test]
fn state_save_load_save_is_identical() {
    let mut a = Session::new(48_000.0, 512);
    let params = a.params();
    let mut rng = Rng(77);
    let events: Vec<_> = params
        .iter()
        .map(|p| {
            let v = p.min + rng.unit() * (p.max - p.min);
            let stepped = p
                .flags
                .contains(clack_extensions::params::ParamInfoFlags::IS_STEPPED);
            (0, Ev::Param(p.id, if stepped { v.round() } else { v }))
        })
        .collect();
    a.render(512, 512, &events);
    let first = a.save(7);
    assert_eq!(a.save(1), first, "saving twice gives the same bytes");
    let mut b = Session::new(48_000.0, 512);
    assert!(b.load(&first, 3));
    let second = b.save(4096);
    assert_eq!(first, second, "save → load → save is bit-identical");
    for p in &params {
        assert_eq!(a.value(p.id), b.value(p.id), "{}", p.name);
    }
}

/// Sets every parameter the phrase touches back to its default (parameters are host state,
/// kept across reset and re-activation).
fn restore_defaults(s: &mut Session) {
    let events: Vec<_> = ["Bow force", "Bow position"]
        .iter()
        .map(|name| {
            let p = s.param(name);
            (0, Ev::Param(p.id, p.default))
        })
        .collect();
    s.render(1024, 1024, &events);
}

#[test]
fn same_input_same_output_after_reset_and_reactivation() {
    let rate = 48_000.0;
    let n = 24_000;
    let mut s = Session::new(rate, 1024);
    let events = phrase(&mut s);
    let (first, _) = s.render(n, 1024, &events);
    restore_defaults(&mut s);
    s.reset();
    let (after_reset, ended) = s.render(n, 1024, &events);
    assert_eq!(first, after_reset, "reset, then the same input");
    // The notes killed by the reset are reported at the start of the next buffer.
    assert!(ended.iter().any(|e| e.0 == 0), "{ended:?}");
    restore_defaults(&mut s);
    s.activate(rate, 1024);
    let (after_reactivation, _) = s.render(n, 1024, &events);
    assert_eq!(
        first, after_reactivation,
        "re-activation, then the same input"
    );
    restore_defaults(&mut s);
    s.sleep_and_wake();
    s.reset();
    let (after_sleep, _) = s.render(n, 1024, &events);
    assert_eq!(first, after_sleep, "sleep, continue, reset");
    let mut fresh = Session::new(rate, 1024);
    let (other_instance, _) = fresh.render(n, 1024, &events);
    assert_eq!(first, other_instance, "another instance");
}

/// Renders `block`-sample buffers (events in the first) until `done(output so far, notes
/// ended so far)` or `limit` of wall-clock time, sleeping a little between buffers so the
/// builder thread can work as it would beside a real-time host. Returns the output and the
/// ended notes; panics at the limit.
fn render_until(
    s: &mut Session,
    block: usize,
    events: &[(usize, Ev)],
    limit: Duration,
    done: &mut dyn FnMut(&Session, &[f32]) -> bool,
) -> (Vec<f32>, Vec<host::Ended>) {
    let start = Instant::now();
    let (mut out, mut ended) = s.render(block, block, events);
    while !done(s, &out) {
        assert!(start.elapsed() < limit, "nothing happened in {limit:?}");
        std::thread::sleep(Duration::from_millis(2));
        let (more, more_ended) = s.render(block, block, &[]);
        out.extend(more);
        ended.extend(more_ended);
    }
    (out, ended)
}

/// The first exactly-zero sample of `out` (a held bowed note never gives one: the fade does).
fn first_zero(out: &[f32]) -> Option<usize> {
    out.iter().position(|&y| y == 0.0)
}

#[test]
fn instrument_change_hands_over_new_strings_while_a_note_plays() {
    let rate = 48_000.0;
    let mut s = Session::new(rate, 512);
    let instrument = s.param("Instrument");
    assert_eq!(
        s.value_to_text(instrument.id, 0.0).as_deref(),
        Some("Cello D (Dominant)")
    );
    assert_eq!(
        s.value_to_text(instrument.id, 1.0).as_deref(),
        Some("Cello G")
    );
    let (before, _) = s.render(seconds(rate, 0.5), 512, &[(0, on(1, D3))]);
    assert_eq!(
        first_zero(&before[1000..]),
        None,
        "a held note has no zeros"
    );
    let (during, ended) = render_until(
        &mut s,
        512,
        &[(0, Ev::Param(instrument.id, 1.0))],
        Duration::from_secs(20),
        &mut |_, out| first_zero(out).is_some_and(|i| out.len() > i + seconds(rate, 0.8)),
    );
    check_samples(&during, "instrument change");
    assert!(ended.is_empty(), "the held note carries on: {ended:?}");
    let zero = first_zero(&during).unwrap();
    // The fade: 5 ms down to zero, ending at most one control block before the new strings.
    let fade = seconds(rate, 0.005);
    let level = |a: usize, b: usize| peak(&during[a..b]);
    assert!(zero >= fade, "a fade precedes the swap");
    assert!(
        level(zero - fade / 4, zero) < 0.5 * level(0, zero - fade),
        "faded out"
    );
    assert!(!s.take_restart_request(), "same latency: no restart needed");
    // The note goes on at its pitch on the new string, as loud as before within a factor 3.
    let after = &during[zero + seconds(rate, 0.3)..];
    let f = peak_frequency(after, rate, 100.0, 200.0);
    assert!(cents(f, D3_HZ).abs() < MAX_CENTS, "{f} Hz on the G string");
    let (p_before, p_after) = (peak(&before[seconds(rate, 0.3)..]), peak(after));
    assert!(
        p_after > p_before / 3.0 && p_after < p_before * 3.0,
        "{p_before} {p_after}"
    );
    // It is another string: a session that had the G string throughout differs from one that
    // never changed.
    let (d_only, _) = Session::new(rate, 512).render(seconds(rate, 1.0), 512, &[(0, on(1, D3))]);
    let mut g = Session::new(rate, 512);
    g.render(512, 512, &[(0, Ev::Param(instrument.id, 1.0))]);
    // (The activation builds the G string at once.)
    g.activate(rate, 512);
    let (g_only, _) = g.render(seconds(rate, 1.0), 512, &[(0, on(1, D3))]);
    assert_ne!(d_only, g_only);
    let (_, ended) = s.render(1024, 512, &[(0, off(1, D3)), (512, Ev::Choke(-1, -1, -1))]);
    assert_eq!(
        ended.len(),
        1,
        "the note ends once, on the new string: {ended:?}"
    );
}

#[test]
fn quality_change_swaps_strings_then_asks_to_report_the_new_latency() {
    let rate = 48_000.0;
    let mut s = Session::new(rate, 512);
    let quality = s.param("Quality");
    // The bare string: its pitch is measured to 10 cents below, and a body's slope across the
    // fundamental would bias the spectral peak of this short stretch.
    let body = s.param("Body");
    s.render(
        seconds(rate, 0.3),
        512,
        &[(0, Ev::Param(body.id, body.max)), (0, on(1, D3))],
    );
    assert!(!s.take_restart_request());
    // Normal (the default) oversamples 48 kHz by 2 through a decimator with latency; Draft
    // runs at 48 kHz without one.
    let (out, ended) = render_until(
        &mut s,
        512,
        &[(0, Ev::Param(quality.id, quality.min))],
        Duration::from_secs(20),
        &mut |s, _| s.take_restart_request(),
    );
    check_samples(&out, "quality change");
    assert!(
        first_zero(&out).is_some(),
        "the output faded before the swap"
    );
    assert!(ended.is_empty(), "{ended:?}");
    // The host restarts the plugin: the strings built already are kept, and the note that was
    // playing is reported as ended by the re-activation's reset.
    s.activate(rate, 512);
    let (_, _) = s.render(512, 512, &[]);
    assert!(!s.take_restart_request(), "asked once");
    let (out, _) = s.render(seconds(rate, 0.6), 512, &[(0, on(2, D3))]);
    let f = peak_frequency(&out[seconds(rate, 0.2)..], rate, 100.0, 200.0);
    assert!(cents(f, D3_HZ).abs() < MAX_CENTS, "{f} Hz at draft quality");
}

#[test]
fn polyphonic_modulation_reaches_one_voice() {
    let rate = 48_000.0;
    let n = 12_000;
    let render = |modulate: bool| {
        let mut s = Session::new(rate, 1024);
        let force = s.param("Bow force");
        let mut events = vec![(0, on(11, D3)), (0, on(12, 57))];
        if modulate {
            events.push((2_000, Ev::Mod(force.id, 11, -0.4)));
        }
        let (out, _) = s.render(n, 1024, &events);
        let (_, ended) = s.render(1024, 1024, &[(0, Ev::Choke(-1, -1, -1))]);
        (out, ended)
    };
    let (plain, ended) = render(false);
    let (modulated, ended_mod) = render(true);
    assert_eq!(plain[..2_000], modulated[..2_000]);
    assert_ne!(
        plain[4_000..],
        modulated[4_000..],
        "the modulation is heard"
    );
    assert_eq!(ended.len(), 2);
    assert_eq!(ended_mod.len(), 2);
}

/// Block-time percentiles.
fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// The plugin's cost at each quality: 8 and then 16 notes held for 2 s from their onsets
/// (256-sample blocks at 48 kHz, as fast as the plugin renders). The two loads separate the
/// instance's own cost (the body, the open strings, the host's calls) from each voice's, and
/// the line through them gives the load of 64 voices, which the plugin's 16-voice pool cannot
/// play (issue 14 asks for 64 under 25 % of one core at normal quality).
#[test]
fn cpu_cost_of_sixteen_voices() {
    let rate = 48_000.0;
    let block = 256;
    for quality in ["Draft", "Normal", "High"] {
        let mut loads = Vec::new();
        for notes in [8, 16] {
            let mut s = Session::new(rate, block as u32);
            let q = s.param("Quality");
            let text_value = s.text_to_value(q.id, quality).unwrap();
            s.render(block, block, &[(0, Ev::Param(q.id, text_value))]);
            s.activate(rate, block as u32);
            let mut events = bufs(notes);
            let mut times = Vec::new();
            let total = seconds(rate, 2.0);
            let mut pos = 0;
            let start = Instant::now();
            while pos < total {
                let t = Instant::now();
                let out = s.process(block, &events);
                times.push(t.elapsed());
                check_samples(&out.channels[0], "held notes");
                events = clack_host::prelude::EventBuffer::new();
                pos += block;
            }
            let wall = start.elapsed().as_secs_f64();
            let audio = pos as f64 / rate;
            times.sort();
            let load = 100.0 * wall / audio;
            eprintln!(
                "{quality}: {notes} voices at 48 kHz: {load:.1}% of one core ({:.2}% per voice); \
                 block of {block}: p50 {:?} p99 {:?} p99.9 {:?} max {:?} (deadline {:?})",
                load / notes as f64,
                percentile(&times, 0.5),
                percentile(&times, 0.99),
                percentile(&times, 0.999),
                times.last().unwrap(),
                Duration::from_secs_f64(block as f64 / rate),
            );
            loads.push(load);
        }
        let per_voice = (loads[1] - loads[0]) / 8.0;
        let instance = loads[1] - 16.0 * per_voice;
        eprintln!(
            "{quality}: {per_voice:.2}% of one core per voice, {instance:.1}% for the instance; \
             64 voices at that rate: {:.1}%",
            instance + 64.0 * per_voice
        );
    }
}

/// `notes` note-ons at time 0 (keys 36, 38, ...).
fn bufs(notes: i32) -> clack_host::prelude::EventBuffer {
    let mut buf = clack_host::prelude::EventBuffer::new();
    for i in 0..notes {
        on(100 + i, 36 + 2 * i as i16).push_to(&mut buf, 0);
    }
    buf
}

#[test]
fn factory_presets_load_exactly_and_play_in_tune() {
    use rosin_plugin::factory::{factory_presets, state_bytes};
    let rate = 48_000.0;
    for preset in factory_presets().unwrap() {
        let name = &preset.name;
        let json = state_bytes(&preset.state().unwrap());
        // nice-plug's CLAP state: the JSON's length (u64, little-endian), then the JSON.
        let mut clap_state = (json.len() as u64).to_le_bytes().to_vec();
        clap_state.extend_from_slice(&json);
        let mut s = Session::new(rate, 512);
        assert!(s.load(&clap_state, 64), "{name} loads");
        assert_eq!(
            s.save(4096),
            clap_state,
            "{name}: the plugin keeps every value"
        );
        // A host re-activates after loading a project; the strings are then built at once.
        s.activate(rate, 512);
        // The note of the preset's open string (D3, G2, D4 or A4), or of a whole instrument's
        // top string.
        let instrument = s.param("Instrument");
        let index = s.value(instrument.id).unwrap().round() as usize;
        use nice_plug::prelude::Enum;
        let choice = rosin_plugin::params::InstrumentChoice::from_index(index);
        let strings = rosin_plugin::strings::instrument(choice).unwrap().strings;
        let open_hz = strings.last().unwrap().open_hz();
        let key = (69.0 + 12.0 * (open_hz / 440.0).log2()).round();
        let note_hz = 440.0 * 2f64.powf((key - 69.0) / 12.0);
        let (out, _) = s.render(seconds(rate, 1.2), 512, &[(0, on(1, key as i16))]);
        check_samples(&out, name);
        let tail = &out[seconds(rate, 0.4)..];
        assert!(peak(tail) > 1e-3, "{name} sounds");
        let f = peak_frequency(tail, rate, note_hz / 1.3, note_hz * 1.3);
        let c = cents(f, note_hz);
        eprintln!("{name}: key {key} at {f:.2} Hz ({c:+.1} cents)");
        assert!(c.abs() < MAX_CENTS, "{name}: {f} Hz for {note_hz:.2} Hz");
    }
}

#[test]
fn a_state_load_while_playing_hands_over_and_the_note_carries_on() {
    use rosin_plugin::factory::{factory_presets, state_bytes};
    let rate = 48_000.0;
    let legato = factory_presets()
        .unwrap()
        .into_iter()
        .find(|p| p.name == "Cello G - Legato")
        .unwrap();
    let json = state_bytes(&legato.state().unwrap());
    let mut state = (json.len() as u64).to_le_bytes().to_vec();
    state.extend_from_slice(&json);
    let mut s = Session::new(rate, 512);
    let (before, _) = s.render(seconds(rate, 0.5), 512, &[(0, on(1, D3))]);
    assert_eq!(first_zero(&before[1000..]), None);
    // The host loads a preset on its main thread between two process calls.
    assert!(s.load(&state, 4096));
    let instrument = s.param("Instrument");
    let selected = s.value(instrument.id).unwrap();
    assert_eq!(
        selected.round(),
        1.0,
        "the G string is selected: {selected}"
    );
    let (during, ended) = render_until(&mut s, 512, &[], Duration::from_secs(20), &mut |_, out| {
        first_zero(out).is_some_and(|i| out.len() > i + seconds(rate, 0.8))
    });
    check_samples(&during, "state load");
    assert!(ended.is_empty(), "the held note carries on: {ended:?}");
    assert!(!s.take_restart_request(), "same quality: no restart");
    let after = &during[first_zero(&during).unwrap() + seconds(rate, 0.3)..];
    let f = peak_frequency(after, rate, 100.0, 200.0);
    assert!(cents(f, D3_HZ).abs() < MAX_CENTS, "{f} Hz on the G string");
}
