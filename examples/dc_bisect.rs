// WIP probe: which event of the techniques test's script leaves the loop a DC.
use rosin::{Controls, FrictionModel, Pluck, Touch, Voice, VoiceConfig};
const F0: f64 = 146.8;
#[derive(Clone, Copy)]
struct Opt { glide_f0: bool, glide_beta: bool, bow: bool, plucks: bool, touches: bool, weird: bool, lift: bool }
fn events(v: &mut Voice, b: usize, o: Opt) {
    let string = VoiceConfig::default().string;
    let weird = [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e300, -1e-300];
    let t = (b * 64) as f64 / v.host_rate_hz();
    v.set_controls(&Controls {
        f0_hz: if o.glide_f0 { F0 * (1.0 + 0.05 * (9.0 * t).sin()) } else { F0 },
        beta: if o.glide_beta { 0.1 + 0.05 * (5.0 * t).sin() } else { 0.1 },
        bow_on: o.bow && (b / 40) % 3 == 1,
        bow_force_n: 0.15, bow_velocity_m_per_s: 0.15,
    });
    match b % 23 {
        0 if o.plucks => v.pluck(&Pluck { position: 0.1 + 0.8 * ((b * 7 % 13) as f64 / 13.0), displacement_m: 0.003 * (t * 3.0).cos(), finger_width_m: 0.001 * (b % 30) as f64 }),
        5 if o.touches => v.set_touch(Some(Touch::matched([0.5, 1.0 / 3.0, 0.25, 0.9, 0.05][b % 5], &string))),
        9 if o.weird => { let w = weird[b % weird.len()];
            v.pluck(&Pluck { position: w, displacement_m: w, finger_width_m: w });
            v.pluck(&Pluck { displacement_m: w, ..Pluck::default() });
            v.set_touch(Some(Touch { position: w, resistance_kg_per_s: w }));
            v.set_touch(Some(Touch { position: 0.4, resistance_kg_per_s: w })); }
        15 if o.touches && o.lift => v.set_touch(None),
        _ => {}
    }
}
fn main() {
    let all = Opt { glide_f0: true, glide_beta: true, bow: true, plucks: true, touches: true, weird: true, lift: true };
    let cases: Vec<(&str, Opt)> = vec![
        ("all", all),
        ("no f0 glide", Opt { glide_f0: false, ..all }),
        ("no beta glide", Opt { glide_beta: false, ..all }),
        ("no bow", Opt { bow: false, ..all }),
        ("no plucks", Opt { plucks: false, ..all }),
        ("no touches", Opt { touches: false, ..all }),
        ("no weird", Opt { weird: false, ..all }),
        ("no lifts", Opt { lift: false, ..all }),
        ("bow + beta glide only", Opt { glide_f0: false, plucks: false, touches: false, weird: false, ..all }),
        ("bow + f0 glide only", Opt { glide_beta: false, plucks: false, touches: false, weird: false, ..all }),
        ("bow only", Opt { glide_f0: false, glide_beta: false, plucks: false, touches: false, weird: false, ..all }),
    ];
    let model = if std::env::args().any(|a| a == "curve") { FrictionModel::Curve } else { FrictionModel::Thermal };
    for (name, o) in cases {
        let cfg = VoiceConfig { model, ..VoiceConfig::default() };
        let mut v = Voice::new(&cfg, 48_000.0).unwrap();
        let n = 3 * 48_000 / 64;
        let mut buf = [0.0f32; 64];
        for b in 0..n { events(&mut v, b, o); v.process(&mut buf); }
        v.set_controls(&Controls { f0_hz: F0, beta: 0.1, ..Controls::default() });
        v.set_touch(Some(Touch::matched(0.5, &cfg.string)));
        let mut out = vec![0.0f32; 10 * 48_000];
        v.process(&mut out);
        let last = &out[out.len() - 4800..];
        let mean = last.iter().map(|&y| y as f64).sum::<f64>() / last.len() as f64;
        let mx = last.iter().fold(0.0f32, |a, y| a.max(y.abs()));
        println!("{name:>24}: at 10 s mean {mean:+.3e} max {mx:.3e}");
    }
}
