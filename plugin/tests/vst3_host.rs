//! The plugin through its VST3 entry, hosted with vst3-host (in-process, no audio device).
//!
//! The bundle is built in the test's setup: `cargo test` always builds this package's cdylib
//! next to the test binary, and a VST3 bundle on Linux is only the directory
//! `rosin.vst3/Contents/x86_64-linux/rosin.so` around it, so the test assembles one in a
//! temporary directory (the same layout `cargo xtask bundle` writes to `target/bundled/`).

mod host;

use host::{cents, check_samples, peak, peak_frequency};
use std::path::{Path, PathBuf};
use vst3_host::audio::AudioBuffers;
use vst3_host::midi::MidiChannel;
use vst3_host::Vst3Host;

/// Host rate (Hz).
const RATE: f64 = 48_000.0;
/// Host block size.
const BLOCK: usize = 512;
/// D3 (Hz).
const D3_HZ: f64 = 146.832_383_7;

/// A VST3 bundle around this build's cdylib, removed on drop.
struct Bundle {
    root: PathBuf,
    path: PathBuf,
}

impl Bundle {
    fn new() -> Self {
        let library = host::cdylib_path();
        // One folder per bundle: the tests run in parallel in this process.
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let root = std::env::temp_dir().join(format!("rosin-vst3-test-{}-{n}", std::process::id()));
        let path = root.join("rosin.vst3");
        let binary_dir = path.join("Contents").join("x86_64-linux");
        std::fs::create_dir_all(&binary_dir).unwrap();
        std::fs::copy(&library, binary_dir.join("rosin.so")).unwrap();
        Self { root, path }
    }

    fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Bundle {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

fn new_host() -> Vst3Host {
    Vst3Host::builder()
        .sample_rate(RATE)
        .block_size(BLOCK)
        .with_process_isolation(false)
        .build()
        .expect("a VST3 host")
}

#[test]
fn vst3_loads_plays_in_tune_and_restores_state() {
    let bundle = Bundle::new();
    let mut host = new_host();
    let mut plugin = host
        .load_plugin(bundle.path())
        .expect("the VST3 bundle loads");
    assert_eq!(plugin.info().name, "Rosin");

    // Parameters: listed, formatted by the plugin, settable.
    let params = plugin.get_parameters().unwrap();
    let force = params
        .iter()
        .find(|p| p.name == "Bow force")
        .expect("Bow force");
    let text = plugin.format_parameter(force.id, force.default).unwrap();
    assert!(text.starts_with("0.300"), "{text:?}");
    let gain = plugin.find_parameter("Output gain").unwrap();
    plugin.set_parameter(gain.id, gain.default).unwrap();

    // A note: finite, never subnormal, in tune.
    plugin.start_processing().unwrap();
    plugin.send_midi_note(50, 100, MidiChannel::Ch1).unwrap();
    let mut buffers = AudioBuffers::new(0, 2, BLOCK, RATE);
    let mut left = Vec::new();
    for _ in 0..(2 * RATE as usize / BLOCK) {
        plugin.process_audio(&mut buffers).unwrap();
        check_samples(&buffers.outputs[0], "vst3 left");
        check_samples(&buffers.outputs[1], "vst3 right");
        left.extend_from_slice(&buffers.outputs[0]);
    }
    let n = left.len();
    assert!(peak(&left[n / 2..]) > 1e-3, "the note sounds");
    let f = peak_frequency(&left[n / 2..], RATE, 130.0, 165.0);
    let c = cents(f, D3_HZ);
    eprintln!("VST3: D3 sounds at {f:.3} Hz ({c:+.2} cents)");
    assert!(c.abs() < 10.0, "{f} Hz");
    plugin.send_midi_note_off(50, MidiChannel::Ch1).unwrap();
    plugin.process_audio(&mut buffers).unwrap();
    plugin.stop_processing().unwrap();

    // State: save → load into another instance → save is identical; garbage is refused.
    plugin.set_parameter(force.id, 0.8).unwrap();
    let saved = plugin.save_state().unwrap();
    let mut other = host.load_plugin(bundle.path()).unwrap();
    other.load_state(&saved).unwrap();
    assert_eq!(other.save_state().unwrap(), saved);
    assert!((other.get_parameter(force.id).unwrap() - 0.8).abs() < 1e-6);
    for garbage in [
        &b""[..],
        b"\x00",
        b"\xff\xff\xff\xff\xff\xff\xff\xff garbage",
    ] {
        let _ = other.load_state(garbage);
    }
    other.start_processing().unwrap();
    other.send_midi_note(57, 100, MidiChannel::Ch1).unwrap();
    let mut peak_after = 0.0f32;
    for _ in 0..20 {
        other.process_audio(&mut buffers).unwrap();
        check_samples(&buffers.outputs[0], "after garbage state");
        peak_after = peak_after.max(peak(&buffers.outputs[0]));
    }
    assert!(peak_after > 1e-3, "plays after garbage states");
    other.stop_processing().unwrap();
}

/// The component state in vst3-host's state snapshot: a 16-byte magic, version, component
/// length, controller length (u32 little-endian each), then the component's bytes.
fn component(snapshot: &[u8]) -> &[u8] {
    assert!(
        snapshot.starts_with(b"VST3HOST_STATE"),
        "a vst3-host snapshot"
    );
    let len = u32::from_le_bytes(snapshot[20..24].try_into().unwrap()) as usize;
    &snapshot[28..28 + len]
}

#[test]
fn vst3_factory_preset_files_load_and_play() {
    use nice_plug::prelude::Vst3Plugin;
    use rosin_plugin::factory::read_vstpreset;
    let bundle = Bundle::new();
    let dir = bundle.root.join("presets");
    // The binary `cargo xtask bundle` runs to write target/bundled/presets/.
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_rosin-presets"))
        .arg("--out-dir")
        .arg(&dir)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), rosin_plugin::factory::FACTORY.len());
    let class_id: String = rosin_plugin::Rosin::VST3_CLASS_ID
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect();
    let mut host = new_host();
    for file in &files {
        assert_eq!(file.extension().unwrap(), "vstpreset");
        let bytes = std::fs::read(file).unwrap();
        let (id, component_state) = read_vstpreset(&bytes).unwrap();
        assert_eq!(id, class_id, "{}", file.display());
        let mut plugin = host.load_plugin(bundle.path()).unwrap();
        plugin.load_state(component_state).unwrap();
        let saved = plugin.save_state().unwrap();
        assert_eq!(component(&saved), component_state, "{}", file.display());
    }
    // One of them played: the legato preset on the G string, stopped at D3.
    let legato = files
        .iter()
        .find(|f| f.to_string_lossy().contains("Cello G - Legato"))
        .expect("the legato preset");
    let bytes = std::fs::read(legato).unwrap();
    let mut plugin = host.load_plugin(bundle.path()).unwrap();
    plugin
        .load_state(read_vstpreset(&bytes).unwrap().1)
        .unwrap();
    plugin.start_processing().unwrap();
    plugin.send_midi_note(50, 100, MidiChannel::Ch1).unwrap();
    let mut buffers = AudioBuffers::new(0, 2, BLOCK, RATE);
    let mut left = Vec::new();
    for _ in 0..(RATE as usize / BLOCK) {
        plugin.process_audio(&mut buffers).unwrap();
        check_samples(&buffers.outputs[0], "vst3 preset");
        left.extend_from_slice(&buffers.outputs[0]);
    }
    plugin.stop_processing().unwrap();
    let tail = &left[left.len() / 3..];
    let f = peak_frequency(tail, RATE, 130.0, 165.0);
    assert!(peak(tail) > 1e-3 && cents(f, D3_HZ).abs() < 10.0, "{f} Hz");
}
