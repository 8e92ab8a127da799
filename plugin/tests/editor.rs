//! The editor hosted through CLAP's GUI extension (clack-host, in-process): created, embedded in
//! a parent X11 window, shown, resized, hidden and destroyed ten times while the plugin plays, with
//! no crash; in release builds with no heap left behind (counted as `tests/memory.rs` counts it),
//! in debug builds with nice-plug's allocation guard live around `process` while the editor is
//! open (the audio thread then records and publishes the editor's view; an allocation there
//! aborts the test).
//!
//! Needs an X server: `DISPLAY`, or else `Xvfb` (Debian `xvfb`, installed by `.ci/install-deps`),
//! which the test starts on a free display and stops. The editor draws with OpenGL: Mesa's
//! software GL (`libgl1-mesa-dri`) under Xvfb.

#[cfg(not(debug_assertions))]
mod counting;
mod host;
mod xvfb;

use clack_extensions::gui::{GuiApiType, GuiConfiguration, GuiSize, PluginGui, Window};
use host::{peak, Ev, Session};
use std::time::{Duration, Instant};
use xvfb::{turn, Parent};

/// How long an X server or a window may take to appear.
const WAIT: Duration = Duration::from_secs(20);
/// Times the editor is opened and closed.
const CYCLES: usize = 10;

/// Plays on (audio blocks with the note held) until `done` holds, at most [`WAIT`].
fn play_until(s: &mut Session, what: &str, mut done: impl FnMut() -> bool) -> f32 {
    let start = Instant::now();
    let mut loudest = 0.0f32;
    while !done() {
        assert!(start.elapsed() < WAIT, "{what}: not within {WAIT:?}");
        let (out, _) = s.render(512, 512, &[]);
        loudest = loudest.max(peak(&out));
        std::thread::sleep(Duration::from_millis(5));
    }
    loudest
}

/// The plugin's GUI extension.
fn gui(s: &Session) -> PluginGui {
    s.instance
        .plugin_shared_handle()
        .get_extension()
        .expect("the plugin has the GUI extension")
}

/// Opens the editor in `parent` and checks it appears and takes a new size; returns the loudest
/// sample played meanwhile.
fn open(s: &mut Session, parent: &Parent, cycle: usize) -> f32 {
    let gui = gui(s);
    let handle = s.instance.plugin_handle();
    assert!(gui.is_api_supported(
        &handle,
        GuiConfiguration {
            api_type: GuiApiType::X11,
            is_floating: false,
        }
    ));
    gui.create(
        &handle,
        GuiConfiguration {
            api_type: GuiApiType::X11,
            is_floating: false,
        },
    )
    .expect("the editor is created");
    assert!(gui.can_resize(&handle), "the editor is resizable");
    let size = gui.get_size(&handle).expect("the editor has a size");
    assert!(size.width >= 800 && size.height >= 560, "{size:?}");
    // SAFETY: the parent window outlives the editor (destroyed below).
    unsafe { gui.set_parent(&handle, Window::from_x11_handle(parent.window)) }
        .expect("the editor embeds");
    gui.show(&handle).expect("the editor shows");
    let mut loudest = play_until(s, "the editor window appears", || parent.children() > 0);
    // A new size, different each cycle, within the resize hints.
    let handle = s.instance.plugin_handle();
    let wanted = GuiSize {
        width: 900 + 40 * cycle as u32,
        height: 620 + 20 * cycle as u32,
    };
    let adjusted = gui.adjust_size(&handle, wanted).unwrap_or(wanted);
    gui.set_size(&handle, adjusted).expect("the editor resizes");
    loudest = loudest.max(play_until(s, "the editor takes its new size", || {
        parent.child_size() == Some((adjusted.width, adjusted.height))
    }));
    loudest
}

/// Opens the editor, plays while it is open (the audio thread records and publishes its view),
/// and closes it. Returns the loudest sample played while it was open.
fn open_and_close(s: &mut Session, parent: &Parent, cycle: usize) -> f32 {
    let mut loudest = open(s, parent, cycle);
    for _ in 0..40 {
        let (out, _) = s.render(512, 512, &[]);
        loudest = loudest.max(peak(&out));
    }
    close(s, parent);
    loudest
}

/// Hides and destroys the open editor and waits for its window to go.
fn close(s: &mut Session, parent: &Parent) {
    let gui = gui(s);
    let handle = s.instance.plugin_handle();
    gui.hide(&handle).expect("the editor hides");
    gui.destroy(&handle);
    play_until(s, "the editor window goes", || parent.children() == 0);
}

/// Bytes on the heap now (release builds; debug builds count nothing: nice-plug's allocation
/// guard is the global allocator there).
fn live_heap() -> usize {
    #[cfg(not(debug_assertions))]
    return counting::live();
    #[cfg(debug_assertions)]
    return 0;
}

/// Heap growth over the last nine cycles that still counts as no leak (bytes): what egui and
/// the wrapper may keep in caches that reach their size after the first cycles.
#[cfg(not(debug_assertions))]
const LEAK_BOUND_BYTES: usize = 256 << 10;

#[test]
fn the_editor_opens_resizes_and_closes_ten_times_while_playing() {
    let _turn = turn();
    let parent = Parent::new(1600, 1200);
    let mut s = Session::new(48_000.0, 512);
    s.render(512, 512, &[(0, Ev::On(1, 0, 50, 0.8))]);
    let mut heap = Vec::new();
    for cycle in 0..CYCLES {
        let loudest = open_and_close(&mut s, &parent, cycle);
        assert!(loudest > 1e-3, "cycle {cycle}: the note sounds ({loudest})");
        heap.push(live_heap());
    }
    #[cfg(not(debug_assertions))]
    {
        eprintln!("heap after each cycle (bytes): {heap:?}");
        let growth = heap[CYCLES - 1].saturating_sub(heap[0]);
        eprintln!("heap growth over cycles 2-{CYCLES}: {growth} bytes");
        assert!(
            growth < LEAK_BOUND_BYTES,
            "the editor leaks: {growth} bytes over {} cycles ({heap:?})",
            CYCLES - 1
        );
    }
}

/// Plays on until a picture of the editor's window in `parent` (taken with `xwd` into `xwd`)
/// shows both live traces, at most [`WAIT`]; returns that picture.
fn live_traces(
    s: &mut Session,
    display: &str,
    parent: &Parent,
    xwd: &std::path::Path,
    what: &str,
) -> xvfb::Image {
    let id = parent.child().expect("the editor's window").to_string();
    let start = Instant::now();
    loop {
        s.render(512, 512, &[]);
        if let Some(image) = xvfb::screenshot(display, ["-id", &id], xwd) {
            if xvfb::TRACES
                .iter()
                .all(|&c| xvfb::count_near(&image, c, 16) > 100)
            {
                return image;
            }
        }
        assert!(start.elapsed() < WAIT, "{what}: not within {WAIT:?}");
    }
}

/// How long the editor takes to open (a measurement, printed; asserted only to happen within
/// [`WAIT`]): from `gui.create` through `set_parent` and `show` to its window being mapped in
/// the parent, and to its first picture with both live traces on screen (polled with `xwd`,
/// whose own run of some tens of milliseconds bounds the resolution). Five openings; the first
/// includes loading Mesa's software GL.
#[test]
fn how_long_the_editor_takes_to_open() {
    let (_turn, display) = turn();
    let parent = Parent::new(1600, 1200);
    let mut s = Session::new(48_000.0, 512);
    s.render(512, 512, &[(0, Ev::On(1, 0, 50, 0.8))]);
    let xwd = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("editor-open.xwd");
    let config = GuiConfiguration {
        api_type: GuiApiType::X11,
        is_floating: false,
    };
    let mut report = Vec::new();
    for _ in 0..5 {
        let gui = gui(&s);
        let handle = s.instance.plugin_handle();
        let start = Instant::now();
        gui.create(&handle, config).expect("the editor is created");
        // SAFETY: the parent window outlives the editor (destroyed below).
        unsafe { gui.set_parent(&handle, Window::from_x11_handle(parent.window)) }.expect("embeds");
        gui.show(&handle).expect("the editor shows");
        let calls = start.elapsed();
        play_until(&mut s, "the editor window appears", || {
            parent.children() > 0
        });
        let mapped = start.elapsed();
        live_traces(
            &mut s,
            &display,
            &parent,
            &xwd,
            "the live traces on opening",
        );
        let drawn = start.elapsed();
        eprintln!(
            "editor opening: create + set_parent + show {calls:?}, window mapped {mapped:?}, \
             live traces on screen {drawn:?}"
        );
        report.push(drawn);
        close(&mut s, &parent);
    }
    report.sort();
    eprintln!(
        "editor opening to live traces, five openings: median {:?}, slowest {:?}",
        report[2], report[4]
    );
}

/// CPU time (user + system, s) of each thread of this process, by thread name, from
/// `/proc/self/task/*/stat` (Linux counts it in USER_HZ = 100 per second on x86_64).
fn thread_cpu_s() -> Vec<(u64, String, f64)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc/self/task")
        .expect("/proc/self/task")
        .flatten()
    {
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = stat[open + 1..close].to_string();
        let fields: Vec<&str> = stat[close + 2..].split(' ').collect();
        // Fields 14 and 15 of the line (utime, stime) are 12 and 13 after the name.
        let ticks =
            fields[11].parse::<f64>().unwrap_or(0.0) + fields[12].parse::<f64>().unwrap_or(0.0);
        let tid = entry.file_name().to_string_lossy().parse().unwrap_or(0);
        out.push((tid, name, ticks / 100.0));
    }
    out
}

/// CPU seconds between two [`thread_cpu_s`] readings: (the Schelleng map worker, every other
/// thread but `audio_tid`'s: the editor's drawing, Mesa's and the wrapper's threads).
fn cpu_between(
    before: &[(u64, String, f64)],
    after: &[(u64, String, f64)],
    audio_tid: u64,
) -> (f64, f64) {
    let mut map = 0.0;
    let mut others = 0.0;
    for (tid, name, t) in after {
        if *tid == audio_tid {
            continue;
        }
        let t0 = before
            .iter()
            .find(|(b, _, _)| b == tid)
            .map_or(0.0, |(_, _, t0)| *t0);
        if name == "rosin-schelleng" {
            map += t - t0;
        } else {
            others += t - t0;
        }
    }
    (map, others)
}

/// Asks for SCHED_FIFO priority 80 for the calling thread; whether it was granted.
fn realtime_priority() -> bool {
    let param = libc::sched_param { sched_priority: 80 };
    // SAFETY: plain system call on the calling thread (pid 0) with a valid parameter.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 }
}

/// The editor's cost, as `clap_host.rs`'s `cpu_cost_of_sixteen_voices` measures the plugin's:
/// 16 voices at 48 kHz, normal quality, 256-sample blocks, here paced in real time as a host's
/// audio thread is (4 s of audio a mode), with the editor closed, open and shown, open but
/// hidden (the audio thread stops recording, nothing is published or drawn, the map worker
/// pauses), and closed again. Prints
/// the audio thread's load (process time over audio time, p50/p99/max block), the Schelleng map
/// worker's and the other threads' CPU (the drawing: egui, Mesa's software GL). A benchmark:
/// nothing is asserted but that the audio stays finite.
#[test]
fn cpu_cost_with_the_editor_closed_and_open() {
    let _turn = turn();
    let parent = Parent::new(1600, 1200);
    let rate = 48_000.0;
    let block = 256;
    let mut s = Session::new(rate, block as u32);
    let notes: Vec<(usize, Ev)> = (0..16)
        .map(|i| (0, Ev::On(100 + i, 0, 36 + 2 * i as i16, 0.8)))
        .collect();
    s.render(block, block, &notes);
    // This thread plays the host's audio thread, at real-time priority where allowed, as a
    // host's audio thread runs.
    let realtime = realtime_priority();
    eprintln!(
        "audio thread: {}",
        if realtime {
            "SCHED_FIFO 80"
        } else {
            "normal priority (SCHED_FIFO not permitted here)"
        }
    );
    let audio_tid = std::fs::read_link("/proc/thread-self")
        .ok()
        .and_then(|p| p.file_name().and_then(|n| n.to_str()?.parse().ok()))
        .unwrap_or(0);
    for mode in ["closed", "open", "open, hidden", "closed again"] {
        match mode {
            "open" => {
                open(&mut s, &parent, 0);
            }
            "open, hidden" => {
                let gui: PluginGui = s.instance.plugin_shared_handle().get_extension().unwrap();
                gui.hide(&s.instance.plugin_handle())
                    .expect("the editor hides");
            }
            "closed again" => close(&mut s, &parent),
            _ => {}
        }
        let total = (4.0 * rate) as usize;
        let block_time = Duration::from_secs_f64(block as f64 / rate);
        let mut times = Vec::new();
        let threads0 = thread_cpu_s();
        let events = clack_host::prelude::EventBuffer::new();
        let mut pos = 0;
        let start = Instant::now();
        let mut deadline = start;
        while pos < total {
            let t = Instant::now();
            let out = s.process(block, &events);
            times.push(t.elapsed());
            host::check_samples(&out.channels[0], "16 voices");
            pos += block;
            // Real-time pacing: the next block is due one block later.
            deadline += block_time;
            if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        let wall = start.elapsed().as_secs_f64();
        let (map, others) = cpu_between(&threads0, &thread_cpu_s(), audio_tid);
        let audio = pos as f64 / rate;
        let busy: f64 = times.iter().map(Duration::as_secs_f64).sum();
        times.sort();
        eprintln!(
            "editor {mode}: audio thread {:.1}% of one core (block p50 {:?}, p99 {:?}, max {:?}, \
             deadline {block_time:?}); map worker {:.0}%, other threads {:.0}% of one core \
             ({wall:.2} s)",
            100.0 * busy / audio,
            times[times.len() / 2],
            times[times.len() * 99 / 100],
            times[times.len() - 1],
            100.0 * map / wall,
            100.0 * others / wall,
        );
    }
}

/// At a host scale of 200 % the editor asks for twice its size in pixels and draws at that
/// scale: the window takes the doubled size, and its picture (`target/tmp/editor-200.png`, to
/// look at) shows the live traces.
#[test]
fn the_editor_draws_at_twice_the_scale() {
    let (_turn, display) = turn();
    let parent = Parent::new(2400, 1600);
    let mut s = Session::new(48_000.0, 512);
    s.render(512, 512, &[(0, Ev::On(1, 0, 50, 0.8))]);
    let gui = gui(&s);
    let config = GuiConfiguration {
        api_type: GuiApiType::X11,
        is_floating: false,
    };
    let handle = s.instance.plugin_handle();
    gui.create(&handle, config).expect("the editor is created");
    let at_1 = gui.get_size(&handle).expect("a size");
    gui.set_scale(&handle, 2.0)
        .expect("the editor takes a scale");
    let at_2 = gui.get_size(&handle).expect("a size");
    assert_eq!((at_2.width, at_2.height), (2 * at_1.width, 2 * at_1.height));
    // SAFETY: the parent window outlives the editor (destroyed below).
    unsafe { gui.set_parent(&handle, Window::from_x11_handle(parent.window)) }.expect("embeds");
    gui.show(&handle).expect("the editor shows");
    play_until(&mut s, "the editor window at 200 %", || {
        parent.child_size() == Some((at_2.width, at_2.height))
    });
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let xwd = out.join("editor-200.xwd");
    let picture = live_traces(&mut s, &display, &parent, &xwd, "the live traces at 200 %");
    assert_eq!(
        (picture.width, picture.height),
        (at_2.width as usize, at_2.height as usize)
    );
    xvfb::write_png(&picture, &out.join("editor-200.png"));
    eprintln!("200 %: {}", out.join("editor-200.png").display());
    close(&mut s, &parent);
}
