//! Achieved loop Q at harmonics 1..60 from the designed filters (analytic), and the
//! conditioning of the constant-Q fit's first Gauss-Newton normal matrix.
use rosin::config::StringConfig;
use rosin::reflection::{allpass_group_delay, BandLimit, FitGrid, Harmonics, DISPERSION_STAGES, LOSS_FIT_POINTS, LOSS_SECTIONS};
use rosin::waveguide::Waveguide;
use std::f64::consts::PI;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let beta: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0.1);
    let cfg = StringConfig::default();
    for fs in [48_000.0, 96_000.0, 192_000.0, 384_000.0, 768_000.0] {
        let mut wg = Waveguide::new(&cfg, fs);
        wg.design(cfg.f0_hz, beta);
        let band = BandLimit::new(cfg.band_limit_hz, fs);
        let segs = wg.segments();
        let (mut lo, mut hi) = (f64::MAX, 0.0f64);
        let mut worst = (0, 500.0f64);
        let mut line = String::new();
        for n in 1..=60 {
            let w = 2.0 * PI * cfg.f0_hz * n as f64 / fs;
            let h = Harmonics::of(w);
            let mut a = 0.0;
            let mut tg = 0.0;
            for s in &segs[..2] {
                let l = s.loss();
                a += l.nepers_at(h.cos[1]) + band.nepers_at(&h);
                let dw = 1e-6 * w;
                let gd_loss = ((w + dw) * l.phase_delay(w + dw) - (w - dw) * l.phase_delay(w - dw)) / (2.0 * dw);
                tg += s.delay_samples() + band.group_delay_at(&h) + gd_loss
                    + DISPERSION_STAGES as f64 * allpass_group_delay(s.dispersion_coeff(), h.cos[1]);
            }
            let q = w * tg / (2.0 * a);
            lo = lo.min(q);
            hi = hi.max(q);
            if (q - 500.0).abs() >= (worst.1 - 500.0).abs() { worst = (n, q); }
            if [1, 2, 5, 10, 20, 30, 40, 50, 55, 58, 59, 60, 70, 80].contains(&n) { line += &format!(" {n}:{q:.0}"); }
        }
        println!("fs {:>4} kHz beta {beta}: Q {lo:.1}-{hi:.1} (worst partial {} {:.1}) |{line}", fs / 1e3, worst.0, worst.1);
        for (i, s) in segs[..2].iter().enumerate() {
            let l = s.loss();
            let ps: Vec<String> = l.sections.iter().map(|q| format!("p=1-{:.2e} z={:+.6}", 1.0 - q.p, q.z)).collect();
            println!("   seg {i}: {}", ps.join(", "));
        }
        // Conditioning of J^T W^2 J at the lossless start (z = p) for this grid.
        let grid = FitGrid::new(cfg.f0_hz, fs);
        let (w_lo, w_hi) = (grid.points[0].w, grid.points[LOSS_FIT_POINTS - 1].w);
        let (c_lo, c_hi) = (0.5 * w_lo, (2.0 * w_hi).min(0.95 * PI));
        let k = LOSS_SECTIONS;
        let p: Vec<f64> = (0..k).map(|i| (-(c_lo * (c_hi / c_lo).powf(i as f64 / (k - 1) as f64))).exp()).collect();
        let mut m = vec![vec![0.0; k]; k];
        for pt in grid.points.iter() {
            let c = pt.cos[1];
            let wt = 1.0 / (pt.w * fs / cfg.f0_hz / (2.0 * 500.0)); // ~1/reference
            let j: Vec<f64> = p.iter().map(|&z| (-(z - c) / (1.0 - 2.0 * z * c + z * z) - 1.0 / (1.0 - z)) * wt).collect();
            for a in 0..k { for b in 0..k { m[a][b] += j[a] * j[b]; } }
        }
        // Scaled (Jacobi) condition by power iteration on M and its inverse via Cholesky-free Gaussian.
        let d: Vec<f64> = (0..k).map(|i| m[i][i].sqrt()).collect();
        let ms: Vec<Vec<f64>> = (0..k).map(|a| (0..k).map(|b| m[a][b] / (d[a] * d[b])).collect()).collect();
        let eig = jacobi_eig(ms.clone());
        let eraw = jacobi_eig(m.clone());
        let cond = |e: &Vec<f64>| e.iter().cloned().fold(0.0, f64::max) / e.iter().cloned().fold(f64::MAX, f64::min);
        println!("   normal matrix cond: raw {:.2e}, diag-scaled {:.2e}; diag {:?}", cond(&eraw), cond(&eig), d.iter().map(|x| format!("{x:.2e}")).collect::<Vec<_>>());
    }
}
fn jacobi_eig(mut a: Vec<Vec<f64>>) -> Vec<f64> {
    let n = a.len();
    for _ in 0..100 {
        for p in 0..n { for q in p + 1..n {
            if a[p][q].abs() < 1e-300 { continue; }
            let th = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = th.signum() / (th.abs() + (th * th + 1.0).sqrt());
            let t = if th == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt(); let s = t * c;
            for k in 0..n { let (akp, akq) = (a[k][p], a[k][q]); a[k][p] = c * akp - s * akq; a[k][q] = s * akp + c * akq; }
            for k in 0..n { let (apk, aqk) = (a[p][k], a[q][k]); a[p][k] = c * apk - s * aqk; a[q][k] = s * apk + c * aqk; }
        }}
    }
    (0..n).map(|i| a[i][i]).collect()
}
