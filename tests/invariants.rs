//! Engine invariants (`design.md`, "Tests"): the output does not depend on how the host cuts its
//! buffers; render, reset, render again is bit-identical (and equals a fresh voice); every engine
//! type is `Send`; processing never allocates; hostile controls never produce NaN, infinite or
//! subnormal output; a lifted bow decays to silence; every supported host rate works and
//! unsupported ones are refused; invalid configurations name the offending field.

use rosin::{
    BowedString, ConfigError, Controls, Frame, FrictionModel, Quality, Voice, VoiceConfig,
};

/// Host rate of most tests (Hz).
const HOST_RATE_HZ: f64 = 48_000.0;

/// The paper's operating point on the cello D string (`physics.md` §10.5).
fn note() -> Controls {
    Controls {
        bow_force_n: 0.3,
        bow_velocity_m_per_s: 0.05,
        beta: 0.1,
        f0_hz: 146.8,
        bow_on: true,
    }
}

/// A voice with the default configuration for `model` (default quality) at `rate_hz`.
fn voice(model: FrictionModel, rate_hz: f64) -> Voice {
    Voice::new(
        &VoiceConfig {
            model,
            ..VoiceConfig::default()
        },
        rate_hz,
    )
    .expect("valid config")
}

/// Host samples in `seconds` at `rate_hz`.
fn samples(seconds: f64, rate_hz: f64) -> usize {
    (seconds * rate_hz).round() as usize
}

/// Renders `len` host samples in host blocks of `block` samples. Each host block is split at the
/// control changes `events` (host sample position, controls), as a plugin splits its buffers.
fn render(voice: &mut Voice, len: usize, block: usize, events: &[(usize, Controls)]) -> Vec<f32> {
    assert!(block > 0);
    let mut out = vec![0.0f32; len];
    let mut next_event = 0;
    let mut pos = 0;
    while pos < len {
        let block_end = (pos + block).min(len);
        let mut p = pos;
        while p < block_end {
            while next_event < events.len() && events[next_event].0 <= p {
                voice.set_controls(&events[next_event].1);
                next_event += 1;
            }
            let seg_end = events
                .get(next_event)
                .map_or(block_end, |e| e.0.min(block_end));
            voice.process(&mut out[p..seg_end]);
            p = seg_end;
        }
        pos = block_end;
    }
    out
}

/// Index of the first sample where `a` and `b` differ bit for bit.
fn first_difference(a: &[f32], b: &[f32]) -> Option<usize> {
    assert_eq!(a.len(), b.len(), "lengths differ");
    a.iter()
        .zip(b)
        .position(|(x, y)| x.to_bits() != y.to_bits())
}

/// Panics at the first sample where `a` and `b` differ bit for bit.
fn assert_bit_identical(a: &[f32], b: &[f32], what: &str) {
    if let Some(i) = first_difference(a, b) {
        panic!(
            "{what}: first difference at sample {i}: {} vs {}",
            a[i], b[i]
        );
    }
}

/// Largest magnitude (N).
fn peak(x: &[f32]) -> f32 {
    x.iter().fold(0.0f32, |m, &v| m.max(v.abs()))
}

/// Panics unless the signal is clearly sounding (so that comparisons are not of silence).
fn assert_sounding(x: &[f32], what: &str) {
    let p = peak(x);
    assert!(
        p > 1e-2,
        "{what}: expected a sounding note, peak bridge force {p} N"
    );
}

/// Index of the first sample that is NaN, infinite or subnormal.
fn first_bad_sample(x: &[f32]) -> Option<usize> {
    x.iter().position(|&v| !(v == 0.0 || v.is_normal()))
}

/// Control changes at fixed host positions, every 4800 samples (0.1 s at 48 kHz), that exercise
/// every control: force, bow speed and direction, bow position, f0 glides, bow lift.
fn control_changes() -> Vec<(usize, Controls)> {
    let n = note();
    vec![
        (0, n),
        (
            4_800,
            Controls {
                f0_hz: 196.0,
                beta: 0.13,
                bow_force_n: 0.5,
                ..n
            },
        ),
        (
            9_600,
            Controls {
                bow_velocity_m_per_s: -0.08,
                f0_hz: 110.0,
                ..n
            },
        ),
        (
            14_400,
            Controls {
                beta: 0.07,
                bow_force_n: 0.2,
                ..n
            },
        ),
        (19_200, Controls { bow_on: false, ..n }),
        (24_000, n),
    ]
}

// ---------------------------------------------------------------------------------------------
// Block-size independence
// ---------------------------------------------------------------------------------------------

/// Host block sizes that must give bit-identical output.
const BLOCK_SIZES: [usize; 4] = [1, 7, 64, 512];

fn check_block_size_independence(model: FrictionModel) {
    let len = samples(0.3, HOST_RATE_HZ);
    let fixed = [(0, note())];
    let reference = render(&mut voice(model, HOST_RATE_HZ), len, BLOCK_SIZES[0], &fixed);
    assert_sounding(&reference, model.name());
    for &block in &BLOCK_SIZES[1..] {
        let out = render(&mut voice(model, HOST_RATE_HZ), len, block, &fixed);
        assert_bit_identical(
            &reference,
            &out,
            &format!("{}: block {block} vs 1", model.name()),
        );
    }

    let events = control_changes();
    let len = events.last().unwrap().0 + 4_800;
    let reference = render(
        &mut voice(model, HOST_RATE_HZ),
        len,
        BLOCK_SIZES[0],
        &events,
    );
    assert_sounding(&reference, model.name());
    for &block in &BLOCK_SIZES[1..] {
        let out = render(&mut voice(model, HOST_RATE_HZ), len, block, &events);
        let what = format!("{}, with control changes: block {block} vs 1", model.name());
        assert_bit_identical(&reference, &out, &what);
    }
}

#[test]
fn output_is_independent_of_host_block_size_thermal() {
    check_block_size_independence(FrictionModel::Thermal);
}

#[test]
fn output_is_independent_of_host_block_size_curve() {
    check_block_size_independence(FrictionModel::Curve);
}

#[test]
fn process_and_process_frames_agree() {
    for model in FrictionModel::ALL {
        let len = samples(0.2, HOST_RATE_HZ);
        let mut a = voice(model, HOST_RATE_HZ);
        let mut b = voice(model, HOST_RATE_HZ);
        a.set_controls(&note());
        b.set_controls(&note());
        let mut out_a = vec![0.0f32; len];
        let mut out_b = vec![0.0f32; len];
        let mut frames = vec![Frame::default(); len];
        a.process(&mut out_a);
        for (out, fr) in out_b.chunks_mut(64).zip(frames.chunks_mut(64)) {
            b.process_frames(out, fr);
        }
        assert_sounding(&out_a, model.name());
        assert_bit_identical(
            &out_a,
            &out_b,
            &format!("{}: process vs process_frames", model.name()),
        );
        assert_eq!(
            frames[len - 1],
            *b.last_frame(),
            "{}: last frame",
            model.name()
        );
        assert_eq!(
            a.last_frame(),
            b.last_frame(),
            "{}: final state",
            model.name()
        );
        assert!(
            frames.iter().any(|f| f.contact.is_slipping()),
            "{}: no slip",
            model.name()
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Reset determinism
// ---------------------------------------------------------------------------------------------

#[test]
fn render_reset_render_is_bit_identical_and_equals_a_fresh_voice() {
    for model in FrictionModel::ALL {
        let len = samples(0.3, HOST_RATE_HZ);
        let fixed = [(0, note())];
        let mut v = voice(model, HOST_RATE_HZ);
        let first = render(&mut v, len, 64, &fixed);
        assert_sounding(&first, model.name());
        v.reset();
        let second = render(&mut v, len, 64, &fixed);
        assert_bit_identical(
            &first,
            &second,
            &format!("{}: render, reset, render", model.name()),
        );
        let fresh = render(&mut voice(model, HOST_RATE_HZ), len, 64, &fixed);
        assert_bit_identical(
            &fresh,
            &second,
            &format!("{}: fresh vs reset", model.name()),
        );
        assert_eq!(v.fault_count(), 0);
    }
}

#[test]
fn reset_after_a_busy_history_equals_a_fresh_voice() {
    // The history leaves every kind of state dirty: glides in progress, a pluck, a hot contact,
    // a temporary model switch, a bow-direction change. Reset lands at odd positions.
    for model in FrictionModel::ALL {
        for &rate in &[44_100.0, HOST_RATE_HZ, 192_000.0] {
            for &cut in &[1_000usize, 4_801, 9_650, 14_403] {
                let mut v = voice(model, rate);
                let _ = render(&mut v, cut, 37, &control_changes());
                v.excite(0.02);
                let other = if model == FrictionModel::Thermal {
                    FrictionModel::Curve
                } else {
                    FrictionModel::Thermal
                };
                v.set_model(other);
                v.set_controls(&Controls {
                    f0_hz: 300.0,
                    beta: 0.2,
                    ..note()
                });
                let mut scratch = [0.0f32; 13];
                v.process(&mut scratch);
                v.set_model(model);
                v.reset();
                let len = samples(0.15, rate);
                let after = render(&mut v, len, 64, &[(0, note())]);
                let fresh = render(&mut voice(model, rate), len, 64, &[(0, note())]);
                assert_sounding(&fresh, model.name());
                let what = format!("{} at {rate} Hz, reset after {cut} samples", model.name());
                assert_bit_identical(&fresh, &after, &what);
            }
        }
    }
}

/// Drives a string so that a filter redesign lands exactly on the last internal sample of an
/// f0 glide back to the open-string pitch (the design cache then holds the open-string key),
/// starts another glide and resets before the next redesign is due. `set` sets the controls,
/// `run(n)` advances `n` internal samples, `ramp` is the ramp length in internal samples.
fn glide_then_reset(
    set: &mut dyn FnMut(&Controls),
    run: &mut dyn FnMut(usize),
    reset: &mut dyn FnMut(),
    ramp: usize,
) {
    let open = note();
    set(&open);
    run(100);
    set(&Controls {
        f0_hz: 200.0,
        ..open
    });
    run(1); // the first glide sample redesigns; the next redesign is due 32 samples later
    set(&open);
    run(ramp); // ramp is a multiple of 32: the last sample lands on a redesign at the open key
    set(&Controls {
        f0_hz: 300.0,
        ..open
    });
    run(5);
    reset();
}

#[test]
fn reset_during_a_glide_right_after_a_redesign_equals_a_fresh_voice() {
    let mut failures = Vec::new();
    // At 192 kHz both models run without oversampling (one internal sample per host sample),
    // so the timing above is reachable from the host side.
    let rate = 192_000.0;
    let ramp = (rosin::controls::DEFAULT_RAMP_S * rate).round() as usize;
    for model in FrictionModel::ALL {
        let v = std::cell::RefCell::new(voice(model, rate));
        assert_eq!(v.borrow().oversampling(), 1);
        let mut scratch = vec![0.0f32; ramp.max(100)];
        glide_then_reset(
            &mut |c| v.borrow_mut().set_controls(c),
            &mut |n| v.borrow_mut().process(&mut scratch[..n]),
            &mut || v.borrow_mut().reset(),
            ramp,
        );
        let len = samples(0.1, rate);
        let after = render(&mut v.borrow_mut(), len, 64, &[(0, note())]);
        let fresh = render(&mut voice(model, rate), len, 64, &[(0, note())]);
        assert_sounding(&fresh, model.name());
        if let Some(i) = first_difference(&fresh, &after) {
            failures.push(format!(
                "Voice, {} at {rate} Hz: sample {i}: fresh {} vs reset {}",
                model.name(),
                fresh[i],
                after[i]
            ));
        }
    }
    // The string core, at 96 kHz.
    let rate = 96_000.0;
    let ramp = (rosin::controls::DEFAULT_RAMP_S * rate).round() as usize;
    for model in FrictionModel::ALL {
        let config = VoiceConfig {
            model,
            ..VoiceConfig::default()
        };
        let s = std::cell::RefCell::new(BowedString::new(&config, rate).expect("valid config"));
        glide_then_reset(
            &mut |c| s.borrow_mut().set_controls(c),
            &mut |n| {
                for _ in 0..n {
                    let _ = s.borrow_mut().tick();
                }
            },
            &mut || s.borrow_mut().reset(),
            ramp,
        );
        let mut fresh = BowedString::new(&config, rate).expect("valid config");
        let mut s = s.into_inner();
        s.set_controls(&note());
        fresh.set_controls(&note());
        let len = samples(0.1, rate);
        let after: Vec<f32> = (0..len).map(|_| s.tick().bridge_force_n as f32).collect();
        let fresh: Vec<f32> = (0..len)
            .map(|_| fresh.tick().bridge_force_n as f32)
            .collect();
        if let Some(i) = first_difference(&fresh, &after) {
            failures.push(format!(
                "BowedString, {} at {rate} Hz: sample {i}: fresh {} vs reset {}",
                model.name(),
                fresh[i],
                after[i]
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "reset is not equivalent to a fresh construction:\n{}",
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Send
// ---------------------------------------------------------------------------------------------

fn assert_send<T: Send>() {}

/// Every public engine type can move to the audio thread (checked at compile time).
#[test]
fn engine_types_are_send() {
    use rosin::{bow, calibration, classify, config, controls, delay, error, friction_curve};
    use rosin::{kernel, reflection, resample, string, thermal, voice, waveguide};
    assert_send::<voice::Voice>();
    assert_send::<string::BowedString>();
    assert_send::<bow::Frame>();
    assert_send::<bow::ContactState>();
    assert_send::<controls::Controls>();
    assert_send::<controls::Ramp>();
    assert_send::<config::VoiceConfig>();
    assert_send::<config::StringConfig>();
    assert_send::<config::ContactConfig>();
    assert_send::<config::Material>();
    assert_send::<config::FrictionModel>();
    assert_send::<config::Quality>();
    assert_send::<error::ConfigError>();
    assert_send::<friction_curve::FrictionCurve>();
    assert_send::<thermal::ThermalCoefficients>();
    assert_send::<thermal::ThermalContact>();
    assert_send::<calibration::ThermalCalibration>();
    assert_send::<kernel::ConductionKernel>();
    assert_send::<kernel::ModeBank>();
    assert_send::<waveguide::Waveguide>();
    assert_send::<waveguide::Segment>();
    assert_send::<waveguide::Incoming>();
    assert_send::<delay::DelayLine>();
    assert_send::<reflection::OnePole>();
    assert_send::<reflection::OnePoleState>();
    assert_send::<reflection::AllpassCascade>();
    assert_send::<resample::Decimator>();
    assert_send::<classify::Regime>();
    assert_send::<classify::Classification>();
    assert_send::<classify::Episode>();
    #[cfg(feature = "presets")]
    {
        assert_send::<rosin::preset::Preset>();
        assert_send::<rosin::preset::BowPreset>();
        assert_send::<rosin::preset::PresetError>();
    }
}

#[test]
fn a_voice_renders_the_same_on_another_thread() {
    let len = samples(0.1, HOST_RATE_HZ);
    for model in FrictionModel::ALL {
        let here = render(&mut voice(model, HOST_RATE_HZ), len, 64, &[(0, note())]);
        let mut v = voice(model, HOST_RATE_HZ);
        let there = std::thread::spawn(move || render(&mut v, len, 64, &[(0, note())]))
            .join()
            .expect("audio thread");
        assert_sounding(&here, model.name());
        assert_bit_identical(&here, &there, &format!("{}: other thread", model.name()));
    }
}

// ---------------------------------------------------------------------------------------------
// No allocation in processing
// ---------------------------------------------------------------------------------------------

/// The allocation guard of this test binary.
///
/// `assert_no_alloc` 1.1 with its default feature `disable_release` checks only builds with debug
/// assertions: in release builds (`cargo test --release`, which CI runs) its guard is a no-op and
/// its `AllocDisabler` does not exist. So debug builds use the crate (it aborts the test binary at
/// the first allocation inside the guard), and release builds install a counting allocator of
/// their own that makes the test fail with a message.
#[cfg(debug_assertions)]
mod alloc_guard {
    #[global_allocator]
    static ALLOCATOR: assert_no_alloc::AllocDisabler = assert_no_alloc::AllocDisabler;

    /// Runs `f`; the process aborts if `f` (de)allocates on this thread.
    pub fn forbid_alloc<T>(f: impl FnOnce() -> T) -> T {
        assert_no_alloc::assert_no_alloc(f)
    }
}

#[cfg(not(debug_assertions))]
mod alloc_guard {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static ARMED: Cell<bool> = const { Cell::new(false) };
        static CALLS: Cell<u64> = const { Cell::new(0) };
    }

    /// The system allocator, counting the calls made on a thread while its guard is armed.
    struct CountingAllocator;

    #[inline]
    fn note_call() {
        // Const-initialised thread-locals without destructors: no allocation, never destroyed.
        let _ = ARMED.try_with(|armed| {
            if armed.get() {
                let _ = CALLS.try_with(|c| c.set(c.get() + 1));
            }
        });
    }

    // SAFETY: every call is forwarded unchanged to the system allocator; the bookkeeping only
    // touches the thread-local cells above.
    unsafe impl GlobalAlloc for CountingAllocator {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            note_call();
            unsafe { System.alloc(layout) }
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            note_call();
            unsafe { System.alloc_zeroed(layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            note_call();
            unsafe { System.realloc(ptr, layout, new_size) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            note_call();
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    #[global_allocator]
    static ALLOCATOR: CountingAllocator = CountingAllocator;

    /// Runs `f` and returns its result with the number of allocator calls it made on this thread.
    pub fn count_allocs<T>(f: impl FnOnce() -> T) -> (T, u64) {
        CALLS.with(|c| c.set(0));
        ARMED.with(|a| a.set(true));
        let result = f();
        ARMED.with(|a| a.set(false));
        (result, CALLS.with(|c| c.get()))
    }

    /// Runs `f`; panics if `f` (de)allocated on this thread.
    pub fn forbid_alloc<T>(f: impl FnOnce() -> T) -> T {
        let (result, calls) = count_allocs(f);
        assert_eq!(
            calls, 0,
            "{calls} allocator calls inside the no-allocation guard"
        );
        result
    }
}

/// The guard of release builds must see allocations, or the test below proves nothing.
#[cfg(not(debug_assertions))]
#[test]
fn allocation_guard_detects_allocations() {
    let (v, calls) = alloc_guard::count_allocs(|| std::hint::black_box(vec![1u8; 64]));
    assert!(calls >= 1, "the counting allocator saw no allocation");
    let ((), calls) = alloc_guard::count_allocs(|| drop(v));
    assert!(calls >= 1, "the counting allocator saw no deallocation");
    let caught = std::panic::catch_unwind(|| {
        alloc_guard::forbid_alloc(|| std::hint::black_box(Box::new(7u64)).checked_add(1))
    });
    assert!(caught.is_err(), "forbid_alloc let an allocation through");
}

/// Everything a host does to a voice on the audio thread, for `seconds` of host time. Returns
/// the peak output (N).
fn exercise(v: &mut Voice, out: &mut [f32], frames: &mut [Frame], seconds: f64) -> f32 {
    let blocks = samples(seconds, v.host_rate_hz()) / out.len();
    let weird = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0, 0.0, 1e300];
    let home = v.string().model();
    let other = if home == FrictionModel::Thermal {
        FrictionModel::Curve
    } else {
        FrictionModel::Thermal
    };
    v.set_controls(&note());
    let mut loudest = 0.0f32;
    for b in 0..blocks {
        let t = b as f64 / blocks as f64;
        // An f0 glide (vibrato) and a bow-position glide, every block.
        let glide = Controls {
            f0_hz: 146.8 * (1.0 + 0.03 * (40.0 * t).sin()),
            beta: 0.1 + 0.04 * (13.0 * t).sin(),
            bow_force_n: 0.3 + 0.1 * (7.0 * t).sin(),
            ..note()
        };
        v.set_controls(&glide);
        match b % 50 {
            10 => {
                let w = weird[b / 50 % weird.len()];
                v.set_controls(&Controls {
                    bow_force_n: w,
                    bow_velocity_m_per_s: w,
                    beta: w,
                    f0_hz: w,
                    bow_on: true,
                });
                v.excite(w);
            }
            20 => v.set_model(other),
            30 => v.set_model(home),
            35 => v.excite(0.01),
            40 => v.set_controls(&Controls {
                bow_on: false,
                ..glide
            }),
            _ => {}
        }
        if b % 100 == 99 {
            v.reset();
            v.set_controls(&note());
        }
        if b % 2 == 0 {
            v.process(out);
        } else {
            v.process_frames(out, frames);
        }
        std::hint::black_box((v.fault_count(), v.last_frame(), v.controls()));
        loudest = loudest.max(peak(out));
    }
    loudest
}

#[test]
fn processing_does_not_allocate() {
    for model in FrictionModel::ALL {
        for &rate in &[44_100.0, HOST_RATE_HZ, 96_000.0] {
            // Construction allocates: outside the guard.
            let mut v = voice(model, rate);
            let mut out = vec![0.0f32; 64];
            let mut frames = vec![Frame::default(); 64];
            let mut tail = vec![0.0f32; 7];
            let loudest = alloc_guard::forbid_alloc(|| {
                let loudest = exercise(&mut v, &mut out, &mut frames, 0.5);
                v.process(&mut tail);
                v.reset();
                loudest
            });
            // The exercise must have played, or it proves little.
            assert_sounding(&[loudest], &format!("{} at {rate} Hz", model.name()));
            assert_eq!(v.fault_count(), 0);
        }
    }
}

#[test]
fn string_core_does_not_allocate() {
    for model in FrictionModel::ALL {
        let config = VoiceConfig {
            model,
            ..VoiceConfig::default()
        };
        let mut s = BowedString::new(&config, 96_000.0).expect("valid config");
        let slips = alloc_guard::forbid_alloc(|| {
            s.set_controls(&note());
            s.set_ramp_time(0.01);
            let mut slips = 0usize;
            for n in 0..48_000 {
                if n % 64 == 0 {
                    let f0 = 146.8 + (n / 64 % 20) as f64;
                    s.set_controls(&Controls {
                        f0_hz: f0,
                        ..note()
                    });
                }
                if n == 30_000 {
                    s.set_model(FrictionModel::Curve);
                    s.excite(f64::NAN);
                    s.set_ramp_time(f64::INFINITY);
                }
                slips += usize::from(s.tick().contact.is_slipping());
            }
            s.reset();
            slips
        });
        assert!(slips > 0, "{}: the string never slipped", model.name());
    }
}

// ---------------------------------------------------------------------------------------------
// Robustness
// ---------------------------------------------------------------------------------------------

/// xorshift64* (Vigna 2016): a small deterministic generator for the fuzz run.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Uniform in 0..n.
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// Values no control should ever be given, and some it may be given at its limits.
const HOSTILE: [f64; 14] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN,
    1e300,
    -1e300,
    1e9,
    -1e9,
    -1.0,
    0.0,
    -0.0,
    5e-324,                  // smallest subnormal f64
    f64::MIN_POSITIVE / 2.0, // subnormal
];

/// A plausible value in `[lo, hi]` most of the time, a hostile one otherwise.
fn control_value(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    if rng.chance(0.2) {
        HOSTILE[rng.below(HOSTILE.len())]
    } else {
        rng.range(lo, hi)
    }
}

fn random_controls(rng: &mut Rng) -> Controls {
    let force_max_n = if rng.chance(0.1) { 20.0 } else { 2.0 };
    Controls {
        bow_force_n: control_value(rng, 0.0, force_max_n),
        bow_velocity_m_per_s: control_value(rng, -0.5, 0.5),
        beta: control_value(rng, 0.0, 0.5),
        f0_hz: control_value(rng, 20.0, 2_100.0),
        bow_on: rng.chance(0.8),
    }
}

/// Seed of the fuzz run (any nonzero value).
const FUZZ_SEED: u64 = 0x5EED_B0E5_2024_0001;

#[test]
fn random_hostile_controls_for_60_s_never_give_bad_output() {
    let mut rng = Rng(FUZZ_SEED);
    let mut v = voice(FrictionModel::Thermal, HOST_RATE_HZ);
    let total = samples(60.0, HOST_RATE_HZ);
    let mut buf = vec![0.0f32; 512];
    let mut first_fault: Option<String> = None;
    let (mut pos, mut block_index, mut sounding_blocks) = (0usize, 0usize, 0usize);
    while pos < total {
        let len = (1 + rng.below(512)).min(total - pos);
        let requested = random_controls(&mut rng);
        v.set_controls(&requested);
        if rng.chance(0.05) {
            let m = FrictionModel::ALL[rng.below(2)];
            v.set_model(m);
        }
        if rng.chance(0.02) {
            v.excite(control_value(&mut rng, -0.1, 0.1));
        }
        let faults_before = v.fault_count();
        let out = &mut buf[..len];
        v.process(out);
        if let Some(i) = first_bad_sample(out) {
            panic!(
                "seed {FUZZ_SEED:#x}: sample {} is {} (block {block_index}, requested \
                 {requested:?}, in force {:?}, model {:?})",
                pos + i,
                out[i],
                v.controls(),
                v.string().model()
            );
        }
        if v.fault_count() > faults_before && first_fault.is_none() {
            first_fault = Some(format!(
                "first at block {block_index} (host samples {pos}..{}), requested \
                 {requested:?}, in force {:?}, model {:?}",
                pos + len,
                v.controls(),
                v.string().model()
            ));
        }
        sounding_blocks += usize::from(peak(out) > 1e-3);
        pos += len;
        block_index += 1;
    }
    assert!(
        sounding_blocks > block_index / 4,
        "the fuzz run was mostly silent ({sounding_blocks} of {block_index} blocks sounding)"
    );
    assert_eq!(
        v.fault_count(),
        0,
        "seed {FUZZ_SEED:#x}: the voice blew up and was reset; {}",
        first_fault.unwrap_or_default()
    );
}

#[test]
fn long_silent_tail_decays_to_silence_without_subnormals() {
    for model in FrictionModel::ALL {
        let mut v = voice(model, HOST_RATE_HZ);
        v.set_controls(&note());
        let mut bowed = vec![0.0f32; samples(0.5, HOST_RATE_HZ)];
        v.process(&mut bowed);
        assert_sounding(&bowed, model.name());
        v.set_controls(&Controls {
            bow_on: false,
            ..note()
        });
        let mut tail = vec![0.0f32; samples(30.0, HOST_RATE_HZ)];
        v.process(&mut tail);
        if let Some(i) = first_bad_sample(&tail) {
            panic!("{}: tail sample {i} is {}", model.name(), tail[i]);
        }
        let last_second = &tail[tail.len() - samples(1.0, HOST_RATE_HZ)..];
        let p = peak(last_second);
        assert!(
            p < 1e-6,
            "{}: bridge force still {p} N after 30 s with the bow lifted",
            model.name()
        );
        assert_eq!(v.fault_count(), 0);
        assert!(v.string().is_finite());
    }
}

// ---------------------------------------------------------------------------------------------
// Host sample rates
// ---------------------------------------------------------------------------------------------

/// Host rates a plugin meets.
const HOST_RATES_HZ: [f64; 8] = [
    8_000.0, 22_050.0, 44_100.0, 48_000.0, 96_000.0, 192_000.0, 384_000.0, 768_000.0,
];

#[test]
fn every_supported_host_rate_plays_a_bowed_note() {
    for model in FrictionModel::ALL {
        for &rate in &HOST_RATES_HZ {
            let mut v = Voice::new(
                &VoiceConfig {
                    model,
                    ..VoiceConfig::default()
                },
                rate,
            )
            .unwrap_or_else(|e| panic!("{} at {rate} Hz: {e}", model.name()));
            let what = format!("{} at {rate} Hz", model.name());
            assert_eq!(v.host_rate_hz(), rate, "{what}");
            assert_eq!(
                v.internal_rate_hz(),
                rate * v.oversampling() as f64,
                "{what}"
            );
            let out = render(&mut v, samples(0.3, rate), 64, &[(0, note())]);
            if let Some(i) = first_bad_sample(&out) {
                panic!("{what}: sample {i} is {}", out[i]);
            }
            assert_sounding(&out, &what);
            assert_eq!(v.fault_count(), 0, "{what}");
        }
    }
}

#[test]
fn unsupported_host_rates_are_refused_not_panicked_on() {
    let bad = [
        0.0,
        -0.0,
        f64::NAN,
        -48_000.0,
        1e9,
        f64::INFINITY,
        f64::NEG_INFINITY,
        999.0,
        768_001.0,
    ];
    for model in FrictionModel::ALL {
        for quality in [None, Some(Quality::Draft), Some(Quality::Reference)] {
            let config = VoiceConfig {
                model,
                quality,
                ..VoiceConfig::default()
            };
            for &rate in &bad {
                match std::panic::catch_unwind(|| Voice::new(&config, rate)) {
                    Ok(Err(e)) => assert_eq!(e.field, "sample_rate_hz", "{rate} Hz: {e}"),
                    Ok(Ok(_)) => panic!("{} at {rate} Hz was accepted", model.name()),
                    Err(_) => panic!("{} at {rate} Hz panicked", model.name()),
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Invalid configuration
// ---------------------------------------------------------------------------------------------

/// Expects every way of building an engine from `config` to fail, naming `field`; also
/// [`VoiceConfig::validate`] unless `construction_only`.
fn assert_refused(config: &VoiceConfig, field: &str, what: &str, construction_only: bool) {
    let check = |r: Result<(), ConfigError>, how: &str| match r {
        Err(e) => {
            assert_eq!(e.field, field, "{what} ({how}): {e}");
            assert!(!e.reason.is_empty(), "{what} ({how}): empty reason");
        }
        Ok(()) => panic!("{what} ({how}) was accepted"),
    };
    if !construction_only {
        check(config.validate(), "validate");
    }
    check(Voice::new(config, HOST_RATE_HZ).map(drop), "Voice::new");
    check(
        BowedString::new(config, 96_000.0).map(drop),
        "BowedString::new",
    );
}

#[test]
fn invalid_configurations_name_the_field() {
    type Mutation = fn(&mut VoiceConfig);
    let cases: &[(&str, Mutation, &str)] = &[
        (
            "negative impedance",
            |c| c.string.impedance_kg_per_s = -0.55,
            "string.impedance_kg_per_s",
        ),
        (
            "zero impedance",
            |c| c.string.impedance_kg_per_s = 0.0,
            "string.impedance_kg_per_s",
        ),
        (
            "NaN Q",
            |c| c.string.q_transverse = f64::NAN,
            "string.q_transverse",
        ),
        (
            "tiny Q",
            |c| c.string.q_transverse = 1.0,
            "string.q_transverse",
        ),
        (
            "zero length",
            |c| c.string.length_m = 0.0,
            "string.length_m",
        ),
        (
            "infinite length",
            |c| c.string.length_m = f64::INFINITY,
            "string.length_m",
        ),
        ("f0 too low", |c| c.string.f0_hz = 10.0, "string.f0_hz"),
        ("NaN f0", |c| c.string.f0_hz = f64::NAN, "string.f0_hz"),
        (
            "negative EI",
            |c| c.string.bending_stiffness_n_m2 = -1e-4,
            "string.bending_stiffness_n_m2",
        ),
        (
            "slow torsional waves",
            |c| c.string.torsional_wave_speed_m_per_s = 100.0,
            "string.torsional_wave_speed_m_per_s",
        ),
        (
            "zero torsional impedance",
            |c| c.string.torsional_impedance_kg_per_s = 0.0,
            "string.torsional_impedance_kg_per_s",
        ),
        (
            "infinite torsional Q",
            |c| c.string.q_torsional = f64::INFINITY,
            "string.q_torsional",
        ),
        (
            "negative amplitude",
            |c| c.curve.fast_amplitude = -0.4,
            "bow.curve.fast_amplitude",
        ),
        (
            "zero speed scale",
            |c| c.curve.slow_speed_m_per_s = 0.0,
            "bow.curve.slow_speed_m_per_s",
        ),
        (
            "negative dynamic mu",
            |c| c.curve.dynamic_mu = -0.35,
            "bow.curve.dynamic_mu",
        ),
        (
            "NaN contact radius",
            |c| c.contact.contact_radius_at_1n_m = f64::NAN,
            "bow.contact.contact_radius_at_1n_m",
        ),
        (
            "thick rosin layer",
            |c| c.contact.layer_thickness_m = 1.0,
            "bow.contact.layer_thickness_m",
        ),
        (
            "negative rosin density",
            |c| c.contact.rosin.density_kg_per_m3 = -1.0,
            "bow.contact.rosin",
        ),
        (
            "zero string conductivity",
            |c| c.contact.string_side.conductivity_w_per_m_k = 0.0,
            "bow.contact.string_side",
        ),
        (
            "NaN bow specific heat",
            |c| c.contact.bow_side.specific_heat_j_per_kg_k = f64::NAN,
            "bow.contact.bow_side",
        ),
        (
            "negative rig density",
            |c| c.contact.rig_moving_side.density_kg_per_m3 = -1.0,
            "bow.contact.rig_moving_side",
        ),
        (
            "zero calibration force",
            |c| c.contact.calibration_force_n = 0.0,
            "bow.contact.calibration_force_n",
        ),
        (
            "zero mu scale",
            |c| c.contact.mu_scale = 0.0,
            "bow.contact.mu_scale",
        ),
    ];
    // The default configuration is accepted, so the refusals below are not a blanket refusal.
    let default = VoiceConfig::default();
    assert_eq!(default.validate(), Ok(()));
    for (what, mutate, field) in cases {
        let mut config = VoiceConfig::default();
        mutate(&mut config);
        assert_refused(&config, field, what, false);
    }
    // A steep fast exponential makes the rig temperature fall with speed, so μ(θ) would be
    // ambiguous. Only the calibration at construction detects it: `validate` checks ranges.
    let mut config = VoiceConfig::default();
    config.curve.fast_amplitude = 10.0;
    assert_refused(&config, "bow.contact", "ambiguous calibration", true);
}

#[test]
fn out_of_range_internal_rates_are_refused() {
    let config = VoiceConfig::default();
    for rate in [0.0, f64::NAN, -96_000.0, 7_999.0, 1e7, f64::INFINITY] {
        match BowedString::new(&config, rate) {
            Err(e) => assert_eq!(e.field, "internal_rate_hz", "{rate} Hz: {e}"),
            Ok(_) => panic!("internal rate {rate} Hz was accepted"),
        }
    }
    assert!(BowedString::new(&config, 96_000.0).is_ok());
}

/// The instrument body processes (blocks of every length, in place, per sample, in `f64`) and
/// resets without allocating.
#[test]
fn the_body_does_not_allocate() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bodies/cello.toml");
    let config = rosin::body_preset::load_body(&path).expect("the shipped cello body");
    // Construction allocates: outside the guard.
    let mut body = rosin::body::Body::new(&config, 96_000.0).expect("a valid body");
    let input: Vec<f32> = (0..4096).map(|n| ((n as f32) * 0.01).sin()).collect();
    let mut out = vec![0.0f32; 4096];
    let mut wide = vec![0.5f64; 100];
    let loudest = alloc_guard::forbid_alloc(|| {
        body.process(&input, &mut out);
        body.process_in_place(&mut out[..7]);
        body.process_f64(&mut wide);
        std::hint::black_box(body.process_sample(f64::NAN) + body.process_sample(1.0));
        body.reset();
        out.iter().fold(0.0f32, |m, x| m.max(x.abs()))
    });
    assert!(loudest > 0.0);
}

/// The frame's fields as bits, so that a comparison sees the sign of a zero.
fn frame_bits(f: &Frame) -> ([u64; 9], rosin::ContactState) {
    let v = [
        f.bridge_force_n,
        f.v_string_m_per_s,
        f.v_out_bridge_m_per_s,
        f.v_rel_m_per_s,
        f.temperature_rise_k,
        f.friction_coefficient,
        f.friction_force_n,
        f.v_bow_m_per_s,
        f.bow_force_n,
    ];
    (v.map(f64::to_bits), f.contact)
}

/// A string at rest in every control takes `BowedString::tick_at_rest`, which the voice runs for
/// such blocks: the same frames, bit for bit, as `BowedString::tick`, for both models, through
/// held notes, control changes (force, f0, β, the bow lifted), an impulse, a pluck and a touched
/// harmonic put on and lifted; and each of those takes the string out of rest until it is done.
#[test]
fn a_string_at_rest_ticks_the_same_bits_the_short_way() {
    use rosin::{Pluck, Touch};
    for model in [FrictionModel::Thermal, FrictionModel::Curve] {
        let config = VoiceConfig {
            model,
            ..VoiceConfig::default()
        };
        let mut general = BowedString::new(&config, 48_000.0).unwrap();
        let mut short = general.clone();
        let mut c = Controls {
            bow_force_n: 0.3,
            bow_velocity_m_per_s: 0.05,
            beta: 0.1,
            f0_hz: 146.8,
            bow_on: true,
        };
        let touch = Touch::matched(0.5, &config.string);
        let (mut at_rest, mut total) = (0usize, 0usize);
        for block in 0..700 {
            let mut changed = true;
            match block {
                0 => {}
                100 => c.bow_force_n = 0.5,
                160 => c.f0_hz = 164.8,
                220 => c.beta = 0.13,
                280 => c.bow_on = false,
                340 => c.bow_on = true,
                _ => changed = false,
            }
            if changed {
                general.set_controls(&c);
                short.set_controls(&c);
                if block > 0 {
                    assert!(!short.is_at_rest(), "block {block}: a control moves");
                }
            }
            for s in [&mut general, &mut short] {
                match block {
                    400 => s.excite(0.01),
                    460 => s.pluck(&Pluck::default()),
                    520 => s.set_touch(Some(touch)),
                    600 => s.set_touch(None),
                    _ => continue,
                }
                assert!(!s.is_at_rest(), "block {block}: an event is under way");
            }
            for i in 0..64 {
                let g = general.tick();
                let rest = short.is_at_rest();
                let s = if rest {
                    short.tick_at_rest()
                } else {
                    short.tick()
                };
                assert_eq!(
                    frame_bits(&g),
                    frame_bits(&s),
                    "{model:?}, block {block}, sample {i} (at rest: {rest})"
                );
                at_rest += usize::from(rest);
                total += 1;
            }
        }
        // Most of the time nothing moves: the short way was taken, and left for every event.
        assert!(
            at_rest > total / 2 && at_rest < total,
            "{model:?}: {at_rest} of {total} samples at rest"
        );
    }
}
