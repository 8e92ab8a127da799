//! New strings without stopping the audio: when the instrument, the quality or an "Advanced"
//! parameter changes, a builder thread owned by the plugin builds the new voices (which
//! allocates) and hands them to the audio thread through a wait-free queue ([`rtrb`]); the
//! audio thread fades its output out over [`FADE_S`], swaps the voices into its pool at a control
//! update (notes, envelopes and glides carry on, on the new strings) and hands the old voices
//! back through a second queue, to be dropped on the builder thread.
//!
//! The builder wakes every [`POLL_INTERVAL`] and compares the parameters (atomics) with the key
//! of the strings it last built or was told about, and builds once the parameters have stayed
//! the same for one poll (an automated sweep of the contact radius builds its end point, not every
//! value on the way); nothing on the audio thread signals, locks or waits. Strings that arrive for another sample rate (the plugin was re-activated meanwhile) or
//! for the key already playing are handed straight back.

use crate::params::RosinParams;
use crate::strings::{build_strings, BuildKey, Strings};
use atomic_float::AtomicF64;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the builder looks at the parameters.
pub const POLL_INTERVAL: Duration = Duration::from_millis(10);
/// Output fade before new strings take over (s).
pub const FADE_S: f64 = 0.005;
/// Strings in flight to the audio thread.
const INCOMING_CAPACITY: usize = 2;
/// Old strings in flight back from the audio thread (more than can be in flight the other way,
/// so the audio thread always finds room).
const RETURNED_CAPACITY: usize = 4;

/// State shared by the plugin's main thread and the builder.
struct Shared {
    /// Host rate of the active plugin; 0 while inactive (nothing is built then).
    sample_rate_hz: AtomicF64,
    /// The key of the newest strings built (by `activate` or the builder).
    newest: Mutex<Option<BuildKey>>,
    stop: AtomicBool,
}

/// The audio thread's ends of the two queues.
pub struct AudioEnds {
    incoming: rtrb::Consumer<Strings>,
    returned: rtrb::Producer<Strings>,
}

impl AudioEnds {
    /// New strings, if some arrived and the old ones can be handed back. Wait-free.
    pub fn receive(&mut self) -> Option<Strings> {
        if self.returned.slots() == 0 {
            return None;
        }
        self.incoming.pop().ok()
    }

    /// Hands strings back to be dropped off the audio thread. Wait-free. Room is guaranteed
    /// by [`AudioEnds::receive`] (one hand-back per receipt); if there were none anyway, the
    /// strings are kept (leaked rather than freed on the audio thread).
    pub fn hand_back(&mut self, strings: Strings) {
        if let Err(rtrb::PushError::Full(strings)) = self.returned.push(strings) {
            std::mem::forget(strings);
        }
    }

    /// Drops whatever is in flight to the audio thread. Off the audio thread only (in
    /// `activate`).
    pub fn discard_incoming(&mut self) {
        while self.incoming.pop().is_ok() {}
    }
}

/// The builder thread and the plugin's handle on it. Dropping it stops and joins the thread.
pub struct Builder {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Builder {
    /// Starts the builder thread for `params`; returns it and the audio thread's queue ends.
    /// Allocates (in `activate`).
    pub fn spawn(params: Arc<RosinParams>) -> std::io::Result<(Self, AudioEnds)> {
        let (incoming_tx, incoming) = rtrb::RingBuffer::new(INCOMING_CAPACITY);
        let (returned, returned_rx) = rtrb::RingBuffer::new(RETURNED_CAPACITY);
        let shared = Arc::new(Shared {
            sample_rate_hz: AtomicF64::new(0.0),
            newest: Mutex::new(None),
            stop: AtomicBool::new(false),
        });
        let thread = std::thread::Builder::new()
            .name("rosin-builder".into())
            .spawn({
                let shared = shared.clone();
                move || run(&shared, &params, incoming_tx, returned_rx)
            })?;
        let builder = Self {
            shared,
            thread: Some(thread),
        };
        Ok((builder, AudioEnds { incoming, returned }))
    }

    /// The plugin is active at `sample_rate_hz` with strings built for `key`.
    pub fn activated(&self, key: BuildKey) {
        *lock(&self.shared.newest) = Some(key);
        self.shared
            .sample_rate_hz
            .store(key.sample_rate_hz, Ordering::Release);
    }

    /// The plugin is inactive: nothing is built until the next activation.
    pub fn deactivated(&self) {
        self.shared.sample_rate_hz.store(0.0, Ordering::Release);
    }
}

impl Drop for Builder {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(thread) = self.thread.take() {
            thread.thread().unpark();
            let _ = thread.join();
        }
    }
}

/// The mutex's value; a panic elsewhere while holding it leaves a valid `Option` behind.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The builder thread.
fn run(
    shared: &Shared,
    params: &RosinParams,
    mut incoming: rtrb::Producer<Strings>,
    mut returned: rtrb::Consumer<Strings>,
) {
    // Strings built but not yet taken (the queue was full).
    let mut waiting: Option<Strings> = None;
    // The key the parameters gave at the previous poll.
    let mut previous: Option<BuildKey> = None;
    while !shared.stop.load(Ordering::Acquire) {
        while let Ok(old) = returned.pop() {
            drop(old);
        }
        let rate = shared.sample_rate_hz.load(Ordering::Acquire);
        if waiting.is_none() && rate > 0.0 {
            let key = BuildKey::from_params(params, rate);
            let settled = previous == Some(key);
            previous = Some(key);
            let newest = *lock(&shared.newest);
            if settled && newest != Some(key) {
                // A key the engine refuses (it cannot happen with the parameters' ranges) is
                // remembered as built, so that it is not retried every poll.
                waiting = build_strings(&key).ok();
                // Unless `activate` built strings meanwhile (then these are for an old rate
                // and the audio thread hands them back).
                let mut guard = lock(&shared.newest);
                if *guard == newest {
                    *guard = Some(key);
                }
            }
        }
        if let Some(strings) = waiting.take() {
            waiting = incoming
                .push(strings)
                .err()
                .map(|rtrb::PushError::Full(s)| s);
        }
        std::thread::park_timeout(POLL_INTERVAL);
    }
}
