//! Whether the editor's window is shown: an editor that forwards everything to the one it wraps
//! and keeps a flag, set when the window is spawned or shown and cleared when the host hides it
//! (CLAP `gui.hide`, VST3 `IPlugView::removed` as nice-plug maps it) or destroys it.
//!
//! nice-plug-egui's state says only whether the window exists; a host that hides the window
//! keeps it. While hidden, the audio thread need not record the views (nothing would draw
//! them, and each publication asks for a repaint: software GL draws a hidden window as dearly
//! as a shown one), and the Schelleng map worker pauses.

use nice_plug::context::gui::GuiContext;
use nice_plug::editor::{
    dpi::NativeSize, EditorHandle, HostMethods, SpawnedEditor, VirtualKeyCode,
};
use nice_plug::plugin::TrackInfo;
use nice_plug::prelude::{Editor, Modifiers, ParentWindowHandle, ResizeHint};
use std::error::Error;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The shared flag: true while the window is shown.
#[derive(Clone, Default)]
pub struct Shown(Arc<AtomicBool>);

impl Shown {
    /// Whether the window is shown (an atomic load; real-time safe).
    #[inline]
    pub fn get(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    fn set(&self, on: bool) {
        self.0.store(on, Ordering::Relaxed);
    }
}

/// An editor `E` that keeps [`Shown`] up to date.
pub struct Watched<E> {
    inner: E,
    shown: Shown,
}

impl<E> Watched<E> {
    /// Wraps `inner`; `shown` follows its window.
    pub fn new(inner: E, shown: Shown) -> Self {
        Self { inner, shown }
    }
}

/// The handle of a spawned [`Watched`] editor.
pub struct WatchedHandle<H> {
    inner: H,
    shown: Shown,
}

impl<H> Drop for WatchedHandle<H> {
    fn drop(&mut self) {
        self.shown.set(false);
    }
}

impl<E: Editor> Editor for Watched<E> {
    type Handle = WatchedHandle<E::Handle>;

    fn spawn(
        &self,
        parent: Option<ParentWindowHandle>,
        wait_for_parent: bool,
        fallback_scale_factor: Option<f64>,
        gui_context: GuiContext,
        host: Option<HostMethods>,
    ) -> Result<SpawnedEditor<Self::Handle>, Box<dyn Error>> {
        let spawned = self.inner.spawn(
            parent,
            wait_for_parent,
            fallback_scale_factor,
            gui_context,
            host,
        )?;
        // A standalone window is never shown by a host: it is shown from the start.
        self.shown.set(true);
        Ok(SpawnedEditor {
            handle: WatchedHandle {
                inner: spawned.handle,
                shown: self.shown.clone(),
            },
            window: spawned.window,
        })
    }

    fn size(&self) -> NativeSize<u32> {
        self.inner.size()
    }

    fn resize_hint(&self) -> ResizeHint {
        self.inner.resize_hint()
    }

    fn track_info_updated(&self, info: TrackInfo) {
        self.inner.track_info_updated(info);
    }

    unsafe fn assume_standalone_in_process(&self) {
        // SAFETY: the caller upholds the wrapped editor's contract, which is the same.
        unsafe { self.inner.assume_standalone_in_process() }
    }
}

impl<H: EditorHandle> EditorHandle for WatchedHandle<H> {
    type Window = H::Window;
    type Error = H::Error;

    fn run_until_closed(window: Self::Window) -> Result<(), Self::Error> {
        H::run_until_closed(window)
    }

    fn set_parent(
        &self,
        parent: ParentWindowHandle,
        window: &Self::Window,
    ) -> Result<(), Self::Error> {
        self.inner.set_parent(parent, window)
    }

    fn show(&self, window: &Self::Window) -> Result<(), Self::Error> {
        self.shown.set(true);
        self.inner.show(window)
    }

    fn hide(&self, window: &Self::Window) -> Result<(), Self::Error> {
        self.shown.set(false);
        self.inner.hide(window)
    }

    fn set_size(
        &self,
        new_size: NativeSize<u32>,
        window: &Self::Window,
    ) -> Result<(), Self::Error> {
        self.inner.set_size(new_size, window)
    }

    fn host_main_thread_callback(&self, window: &Self::Window) {
        self.inner.host_main_thread_callback(window);
    }

    fn adjust_size(
        &self,
        new_size: NativeSize<u32>,
        window: &Self::Window,
    ) -> Option<NativeSize<u32>> {
        self.inner.adjust_size(new_size, window)
    }

    fn set_fallback_scale_factor(
        &self,
        scale_factor: f64,
        window: &Self::Window,
    ) -> Result<(), Self::Error> {
        self.inner.set_fallback_scale_factor(scale_factor, window)
    }

    fn on_virtual_key_from_host(
        &self,
        key_code: VirtualKeyCode,
        is_down: bool,
        modifiers: Modifiers,
    ) -> bool {
        self.inner
            .on_virtual_key_from_host(key_code, is_down, modifiers)
    }

    fn state_changed(&self) {
        self.inner.state_changed();
    }

    fn param_value_changed(&self, id: &str, normalized_value: f32) {
        self.inner.param_value_changed(id, normalized_value);
    }

    fn param_modulation_changed(&self, id: &str, modulation_offset: f32) {
        self.inner.param_modulation_changed(id, modulation_offset);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_follows_show_hide_and_destroy() {
        let shown = Shown::default();
        let handle = WatchedHandle {
            inner: (),
            shown: shown.clone(),
        };
        shown.set(true); // as spawn does
        let _ = handle.hide(&());
        assert!(!shown.get(), "hidden");
        let _ = handle.show(&());
        assert!(shown.get(), "shown again");
        drop(handle);
        assert!(!shown.get(), "destroyed");
    }
}
