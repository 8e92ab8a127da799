//! Notes as the host names them, note patterns with wildcards, and the note stack of mono
//! legato (fixed capacity, no allocation).

/// Held notes remembered under the sounding one in mono legato.
pub const MAX_STACK: usize = 16;

/// A note as the host names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoteId {
    /// The host's note id, if it gave one.
    pub voice_id: Option<i32>,
    /// MIDI channel, 0–15.
    pub channel: u8,
    /// MIDI key, 0–127.
    pub key: u8,
}

impl NoteId {
    /// The id nice-plug's poly-modulation uses for a note that came without one.
    pub(crate) fn fallback_id(&self) -> i32 {
        i32::from(self.key) | (i32::from(self.channel) << 16)
    }
}

/// A note pattern: `None` fields are wildcards (CLAP's "-1").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NoteMatch {
    /// Note id, or any.
    pub voice_id: Option<i32>,
    /// Channel, or any.
    pub channel: Option<u8>,
    /// Key, or any.
    pub key: Option<u8>,
}

impl NoteMatch {
    /// Whether `note` fits the pattern. A note that came without an id matches any id.
    pub fn matches(&self, note: &NoteId) -> bool {
        let id_ok = match (self.voice_id, note.voice_id) {
            (Some(want), Some(have)) => want == have,
            _ => true,
        };
        id_ok
            && self.channel.is_none_or(|c| c == note.channel)
            && self.key.is_none_or(|k| k == note.key)
    }
}

/// A held note under the sounding one (mono legato).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Stacked {
    pub(crate) note: NoteId,
    pub(crate) velocity: f64,
    /// Key up, held by the pedal.
    pub(crate) pedal: bool,
}

/// The held notes of mono legato, oldest first (fixed capacity).
#[derive(Debug, Clone)]
pub(crate) struct NoteStack {
    items: [Option<Stacked>; MAX_STACK],
    pub(crate) len: usize,
}

impl NoteStack {
    pub(crate) fn new() -> Self {
        Self {
            items: [None; MAX_STACK],
            len: 0,
        }
    }

    /// Pushes `item`; when full, the oldest entry is dropped and returned.
    pub(crate) fn push(&mut self, item: Stacked) -> Option<Stacked> {
        let dropped = if self.len == MAX_STACK {
            let first = self.items[0];
            self.items.copy_within(1.., 0);
            self.len -= 1;
            first
        } else {
            None
        };
        self.items[self.len] = Some(item);
        self.len += 1;
        dropped
    }

    pub(crate) fn pop(&mut self) -> Option<Stacked> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        self.items[self.len].take()
    }

    pub(crate) fn remove(&mut self, index: usize) -> Option<Stacked> {
        if index >= self.len {
            return None;
        }
        let item = self.items[index];
        self.items.copy_within(index + 1..self.len, index);
        self.len -= 1;
        self.items[self.len] = None;
        item
    }

    pub(crate) fn get(&self, index: usize) -> Option<&Stacked> {
        self.items[..self.len].get(index).and_then(Option::as_ref)
    }

    pub(crate) fn get_mut(&mut self, index: usize) -> Option<&mut Stacked> {
        self.items[..self.len]
            .get_mut(index)
            .and_then(Option::as_mut)
    }
}
