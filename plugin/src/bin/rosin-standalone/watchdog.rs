//! Watches a run of the wrapper so that the process never hangs silently, and says when audio
//! starts flowing ("audio is flowing through the JACK backend"):
//!
//! - **start**: a backend that has not opened after [`START_TIMEOUT`] ends the process with
//!   status [`FAILURE_EXIT_CODE`];
//! - **stall**: nice-plug's wrapper keeps waiting for a signal when its audio stream ends on
//!   its own (an ALSA stream error, a JACK server that quit, a panic on the audio thread). Once
//!   the backend has opened, a sample counter that stands still for [`STALL_TIMEOUT`] ends the
//!   process with status [`FAILURE_EXIT_CODE`] and a message;
//! - **shutdown**: on Ctrl-C, SIGTERM or SIGHUP the wrapper stops the audio, deactivates the
//!   plugin and closes its audio client. nice-plug's JACK backend stops by returning "quit" from
//!   its process callback; libjack then deactivates the client from inside that callback, and
//!   JACK2 waits for a cycle that cannot finish until its 5 s timeout (jackd logs
//!   "ClientDeactivate wait error"), while the wrapper's `deactivate` or `jack_client_close`
//!   blocks. It happens often in JACK's synchronous mode or on a loaded machine, rarely
//!   otherwise. Nothing is left to do by then, so if the process is still alive
//!   [`SHUTDOWN_GRACE`] after the signal, the clean stop is reported and the process exits with
//!   status 0, leaving the connection to the operating system.
//!
//! The signals are seen through `signal-hook`, registered once audio flows: the wrapper has
//! installed its `ctrlc` handler by then (it refuses to install one over another), and
//! signal-hook calls that earlier handler after setting its own flag.

use rosin_plugin::standalone::Session;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

/// How long a backend may take to open (JACK and ALSA take milliseconds).
pub const START_TIMEOUT: Duration = Duration::from_secs(10);
/// How long audio may stand still before the standalone gives up. Far above any period a
/// backend uses (JACK and ALSA periods are milliseconds to tenths of a second).
pub const STALL_TIMEOUT: Duration = Duration::from_secs(5);
/// How long the wrapper may take to shut down after a signal.
pub const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);
/// How often the counters are read.
const POLL_INTERVAL: Duration = Duration::from_millis(100);
/// Exit status after a stall or a backend that did not open in time.
pub const FAILURE_EXIT_CODE: i32 = 1;

/// Set by whoever reports how the run ended, the watchdog or `main`: one report only.
static ENDED: AtomicBool = AtomicBool::new(false);

/// Claims the one report of how the run ended; `false` if it was claimed already.
fn claim_end() -> bool {
    !ENDED.swap(true, Ordering::SeqCst)
}

/// One attempt to run the wrapper on a backend.
#[derive(Debug, Clone)]
pub struct Run {
    /// Display name of the backend.
    pub backend: String,
    /// Sample rate the plugin runs at (Hz).
    pub sample_rate_hz: f64,
}

/// Prints the line that ends a clean run (tests read it): samples processed, seconds, backend.
/// Prints nothing if the end was reported already.
pub fn report_clean_stop(session: &Session, run: &Run) {
    if claim_end() {
        print_clean_stop(session, run, "");
    }
}

/// The clean-stop line, with `note` appended.
fn print_clean_stop(session: &Session, run: &Run, note: &str) {
    let samples = session.processed_samples();
    eprintln!(
        "rosin-standalone: stopped cleanly after {samples} samples ({:.1} s at {} Hz) through \
         the {} backend{note}",
        samples as f64 / run.sample_rate_hz,
        run.sample_rate_hz,
        run.backend
    );
}

/// Reports `message` as the end of the run and exits with `code` (unless the end was reported
/// already: then `main` is finishing and this thread just stops).
fn end(message: &str, code: i32) {
    if claim_end() {
        eprintln!("rosin-standalone: {message}");
        std::process::exit(code);
    }
}

/// Sets `flag` on Ctrl-C, SIGTERM and SIGHUP, after which the handler installed earlier (the
/// wrapper's) runs as before. A failure only loses the shutdown bound, so it is reported, not
/// fatal.
fn watch_signals(flag: &Arc<AtomicBool>) {
    #[cfg(unix)]
    let signals = [
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
    ];
    #[cfg(not(unix))]
    let signals = [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM];
    for signal in signals {
        if let Err(e) = signal_hook::flag::register(signal, flag.clone()) {
            eprintln!("rosin-standalone: cannot watch signal {signal}: {e}");
        }
    }
}

/// What the watching thread shares with its owner.
#[derive(Debug, Default)]
struct Shared {
    stop: AtomicBool,
    /// Sample rate of the run (Hz, `f64` bits); zero until set.
    sample_rate_bits: AtomicU64,
}

/// The watching thread; it stops when this is dropped.
pub struct Watchdog {
    shared: Arc<Shared>,
}

impl Watchdog {
    /// Starts watching `session` during `run`, before the backend is opened.
    pub fn start(session: &'static Session, run: Run) -> Self {
        let shared = Arc::new(Shared::default());
        let seen = shared.clone();
        let activations_before = session.activations();
        thread::spawn(move || {
            let started = Instant::now();
            let signalled = Arc::new(AtomicBool::new(false));
            let mut signal_at: Option<Instant> = None;
            let mut flowing = false;
            let mut last = session.processed_samples();
            let mut since = Instant::now();
            loop {
                thread::sleep(POLL_INTERVAL);
                if seen.stop.load(Ordering::Relaxed) {
                    return;
                }
                if signalled.load(Ordering::Relaxed) {
                    let at = *signal_at.get_or_insert_with(Instant::now);
                    if at.elapsed() >= SHUTDOWN_GRACE && claim_end() {
                        let bits = seen.sample_rate_bits.load(Ordering::Relaxed);
                        let run = Run {
                            sample_rate_hz: if bits == 0 {
                                run.sample_rate_hz
                            } else {
                                f64::from_bits(bits)
                            },
                            ..run.clone()
                        };
                        print_clean_stop(
                            session,
                            &run,
                            " (the backend did not close its connection in time; left to the \
                             system)",
                        );
                        std::process::exit(0);
                    }
                    continue;
                }
                let now = session.processed_samples();
                if now > 0 && !flowing {
                    flowing = true;
                    watch_signals(&signalled);
                    eprintln!(
                        "rosin-standalone: audio is flowing through the {} backend",
                        run.backend
                    );
                }
                if session.activations() == activations_before {
                    if started.elapsed() >= START_TIMEOUT {
                        end(
                            &format!(
                                "the {} backend did not open within {} s. Exiting.",
                                run.backend,
                                START_TIMEOUT.as_secs()
                            ),
                            FAILURE_EXIT_CODE,
                        );
                        return;
                    }
                    // Still opening: not yet watched for stalls.
                    last = now;
                    since = Instant::now();
                } else if now != last {
                    last = now;
                    since = Instant::now();
                } else if since.elapsed() >= STALL_TIMEOUT {
                    end(
                        &format!(
                            "no audio was processed for {} s through the {} backend (after \
                             {now} samples): the audio device or server stopped, see the \
                             messages above. Exiting.",
                            STALL_TIMEOUT.as_secs(),
                            run.backend
                        ),
                        FAILURE_EXIT_CODE,
                    );
                    return;
                }
            }
        });
        Self { shared }
    }

    /// The run's sample rate once known (JACK's is read after the watch begins).
    pub fn set_sample_rate(&self, sample_rate_hz: f64) {
        self.shared
            .sample_rate_bits
            .store(sample_rate_hz.to_bits(), Ordering::Relaxed);
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
    }
}
