//! The audio backends: their names, the order `auto` tries them in, what to tell the user when
//! one does not open, and a look at the JACK server before the wrapper connects to it.

/// The backends `auto` tries, in order, by their `--backend` names. Never the dummy backend:
/// a standalone that plays nothing must say so, not pretend to run.
#[cfg(all(unix, not(target_os = "macos")))]
pub const AUTO_ORDER: &[&str] = &["jack", "alsa"];
/// The backends `auto` tries, in order, by their `--backend` names.
#[cfg(target_os = "macos")]
pub const AUTO_ORDER: &[&str] = &["jack", "core-audio"];
/// The backends `auto` tries, in order, by their `--backend` names.
#[cfg(windows)]
pub const AUTO_ORDER: &[&str] = &["jack", "wasapi"];

/// Environment variable naming the JACK server to connect to (libjack's own).
pub const JACK_SERVER_ENV: &str = "JACK_DEFAULT_SERVER";
/// Name of the short-lived JACK client that reads the server's settings.
const JACK_PROBE_CLIENT: &str = "rosin-standalone-probe";

/// The name to show for backend `cli` (a `--backend` value).
pub fn display_name(cli: &str) -> String {
    match cli {
        "jack" => "JACK".into(),
        "alsa" => "ALSA".into(),
        "core-audio" => "CoreAudio".into(),
        "wasapi" => "WASAPI".into(),
        "asio" => "ASIO".into(),
        other => other.into(),
    }
}

/// What to check when backend `cli` did not open.
pub fn hint(cli: &str) -> String {
    match cli {
        "jack" => format!(
            "see the error above (JACK server {}; the client name 'rosin' may be taken by \
             another rosin-standalone)",
            jack_server_name()
        ),
        "alsa" | "core-audio" | "wasapi" | "asio" => "see the error above; check \
             --output-device and --midi-input (an empty name, as in --output-device '', lists \
             the devices), --sample-rate and --period-size"
            .into(),
        _ => "see the messages above".into(),
    }
}

/// What to check when no JACK server answered.
pub fn jack_hint() -> String {
    format!(
        "is a JACK server running? rosin-standalone never starts one; it connects to the server \
         named by ${JACK_SERVER_ENV} ({})",
        jack_server_name()
    )
}

/// The JACK server the standalone connects to.
pub fn jack_server_name() -> String {
    std::env::var(JACK_SERVER_ENV)
        .ok()
        .filter(|s| !s.is_empty())
        .map_or_else(|| "'default'".into(), |s| format!("'{s}'"))
}

/// Settings of a running JACK server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JackServer {
    /// Sample rate (Hz).
    pub sample_rate_hz: u32,
    /// Period (frames per process cycle).
    pub period_frames: u32,
}

/// Connects briefly to the JACK server (never starting one) and reads its sample rate and
/// period. The wrapper tells the plugin its own `--sample-rate` whatever rate JACK runs at, so
/// `main` passes the server's values on. The client (no ports, never activated) is closed at
/// once, while the graph is healthy: closed at the end of the run instead, it would wait on the
/// server's shutdown stall described in `watchdog`.
pub fn probe_jack() -> Result<JackServer, String> {
    let (client, _status) =
        jack::Client::new(JACK_PROBE_CLIENT, jack::ClientOptions::NO_START_SERVER)
            .map_err(|e| format!("{e}"))?;
    Ok(JackServer {
        sample_rate_hz: client.sample_rate(),
        period_frames: client.buffer_size(),
    })
}
