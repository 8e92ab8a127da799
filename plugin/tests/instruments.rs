//! Whole instruments through the real CLAP entry: each plays its lowest and highest note in tune
//! at the default bowing, on the string a player would take, and refuses notes it cannot play.

mod host;

use host::{cents, check_samples, peak, peak_frequency, Ev, Session};

/// Host rate (Hz).
const RATE: f64 = 48_000.0;
/// A bowed string sounds slightly flat of its plucked pitch, more so at high force and low β
/// (Schoonderwaldt 2009). With the correction by ear off, at the default bowing the lowest notes
/// sound 7–11 cents flat and the top notes up to 26 (the force grows with the stopped pitch,
/// `rosin::instrument::POSITION_EXPONENT`). A player plays in tune by ear, and so do Rosin's
/// instruments (`rosin::intonation`): notes are checked within ±10 cents of 12-TET.
const MAX_CENTS: f64 = 10.0;

fn seconds(s: f64) -> usize {
    (s * RATE) as usize
}

fn hz(key: i16) -> f64 {
    440.0 * 2f64.powf((f64::from(key) - 69.0) / 12.0)
}

/// A session playing `instrument` (its display name), its strings built at activation.
fn session(instrument: &str) -> Session {
    let mut s = Session::new(RATE, 512);
    let p = s.param("Instrument");
    let index = s.choice("Instrument", instrument);
    s.render(512, 512, &[(0, Ev::Param(p.id, index))]);
    s.activate(RATE, 512);
    s
}

/// Plays `key` for 2 s and returns its pitch error (cents) in the last second.
fn play(s: &mut Session, key: i16, what: &str) -> f64 {
    let (out, ended) = s.render(seconds(2.0), 512, &[(0, Ev::On(1, 0, key, 0.8))]);
    check_samples(&out, what);
    assert!(ended.is_empty(), "{what}: the note is played");
    let tail = &out[seconds(1.0)..];
    assert!(peak(tail) > 1e-3, "{what} sounds");
    let f = peak_frequency(tail, RATE, hz(key) / 1.2, hz(key) * 1.2);
    let c = cents(f, hz(key));
    eprintln!("{what}: {f:.2} Hz ({c:+.1} cents)");
    s.render(seconds(0.1), 512, &[(0, Ev::Choke(-1, -1, -1))]);
    c
}

#[test]
fn each_instrument_plays_its_lowest_and_highest_note_in_tune() {
    // (instrument, lowest, highest): G3–E7, C3–E6, C2–A5, E1–G4.
    for (name, low, high) in [
        ("Violin", 55, 100),
        ("Viola", 48, 88),
        ("Cello", 36, 81),
        ("Double bass", 28, 67),
    ] {
        let mut s = session(name);
        for key in [low, high] {
            let c = play(&mut s, key, &format!("{name} key {key}"));
            assert!(c.abs() < MAX_CENTS, "{name} key {key}: {c:+.1} cents");
        }
        // A semitone outside the range at either end is not played: its note ends at once.
        for key in [low - 1, high + 1] {
            let (out, ended) = s.render(seconds(0.3), 512, &[(0, Ev::On(2, 0, key, 0.8))]);
            assert_eq!(ended.len(), 1, "{name} key {key} is refused");
            assert!(peak(&out) == 0.0, "{name} key {key} is silent");
        }
    }
}

/// Without the correction by ear the bowed string sounds flat, as bowed strings do; with it the
/// note is within a cent.
#[test]
fn the_player_corrects_the_bowed_strings_flattening_by_ear() {
    let mut s = session("Cello");
    let by_ear = play(&mut s, 81, "cello A5, by ear");
    let p = s.param("Intonation by ear").id;
    s.render(512, 512, &[(0, Ev::Param(p, 0.0))]);
    let fixed = play(&mut s, 81, "cello A5, fixed finger");
    assert!(by_ear.abs() < 1.0, "{by_ear:+.1} cents");
    assert!(
        fixed < -5.0,
        "the bowed string's flattening: {fixed:+.1} cents"
    );
}

#[test]
fn a_cello_d3_is_the_papers_note_on_its_open_d_string() {
    // The cello's D string is the research preset's: the same note renders the same samples
    // (without the other strings ringing along).
    let mut cello = Session::new(RATE, 512);
    let (instrument, sympathetic) = (
        cello.param("Instrument"),
        cello.param("Sympathetic strings"),
    );
    let index = cello.choice("Instrument", "Cello");
    cello.render(
        512,
        512,
        &[
            (0, Ev::Param(instrument.id, index)),
            (0, Ev::Param(sympathetic.id, 0.0)),
        ],
    );
    cello.activate(RATE, 512);
    let (cello, _) = cello.render(seconds(1.0), 512, &[(0, Ev::On(1, 0, 50, 0.8))]);
    let (d, _) =
        session("Cello D (Dominant)").render(seconds(1.0), 512, &[(0, Ev::On(1, 0, 50, 0.8))]);
    assert!(peak(&cello) > 1e-3);
    assert!(cello == d, "the cello's D3 differs from the paper's string");
}

#[test]
fn a_string_is_never_longer_than_it_is() {
    // The single violin D string no longer plays G3 by lengthening itself.
    let mut s = session("Violin D");
    let (out, ended) = s.render(seconds(0.3), 512, &[(0, Ev::On(1, 0, 55, 0.8))]);
    assert_eq!(ended.len(), 1);
    assert!(peak(&out) == 0.0);
    // The violin plays it on its G string.
    let c = play(&mut session("Violin"), 55, "violin G3");
    assert!(c.abs() < MAX_CENTS);
}
