fn main() {
    for fs in [48_000.0, 96_000.0, 192_000.0, 384_000.0] {
        let p = fs / 146.8;
        let w = rosin::classify::loss_rounding_periods(p, 146.8);
        println!(
            "fs {fs}: w_L {:.4} P0 = {:.1} us; 3b+wL at b=0.02: {:.2} b, b=0.1: {:.2} b",
            w,
            w / 146.8 * 1e6,
            (0.06 + w) / 0.02,
            (0.3 + w) / 0.1
        );
    }
}
