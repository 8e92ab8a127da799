//! Value ↔ text conversion of the parameters: numbers with their display unit, rounded so that
//! text → value → text is stable (including at decade boundaries and for `-0.0`).
//!
//! ```
//! use rosin_plugin::format::{parse_number, significant};
//! assert_eq!(significant(0.0099999997, 3), "0.0100");
//! assert_eq!(significant(-0.0, 3), "0.00");
//! assert_eq!(parse_number("0.300 N", &["N"]), Some(0.3));
//! ```

use std::sync::Arc;

/// A value → text formatter as nice-plug stores it.
pub type ToText = Arc<dyn Fn(f32) -> String + Send + Sync>;
/// A text → value parser as nice-plug stores it.
pub type FromText = Arc<dyn Fn(&str) -> Option<f32> + Send + Sync>;

/// Most decimals printed (values are never smaller than 1e-9 in practice).
const MAX_DECIMALS: i32 = 12;

/// Removes the sign of a zero, so that `-0.0` and values that round to zero print as `0…`.
fn unsigned_zero(text: String) -> String {
    match text.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => text,
    }
}

/// `x` rounded to `digits` significant digits, in plain decimal notation (no exponent).
///
/// The number of decimals follows the exponent of the *rounded* value, so 0.0099999 and 0.01
/// print alike ("0.0100" at 3 digits) and the text parses back to a value that prints the same.
pub fn significant(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return "0".to_string();
    }
    let digits = digits.max(1);
    // `{:e}` rounds correctly; its exponent is that of the rounded value.
    let scientific = format!("{:.*e}", digits - 1, x);
    let exponent: i32 = scientific
        .split_once('e')
        .and_then(|(_, e)| e.parse().ok())
        .unwrap_or(0);
    let rounded: f64 = scientific.parse().unwrap_or(0.0);
    let decimals = (digits as i32 - 1 - exponent).clamp(0, MAX_DECIMALS) as usize;
    unsigned_zero(format!("{rounded:.decimals$}"))
}

/// `x` with a fixed number of decimals, never printed as a negative zero.
pub fn fixed(x: f64, decimals: usize) -> String {
    if !x.is_finite() {
        return "0".to_string();
    }
    unsigned_zero(format!("{x:.decimals$}"))
}

/// Parses the leading number of `text`, ignoring surrounding space and any of the `units`
/// (case-insensitive) after it. Returns `None` for text that is not a finite number.
pub fn parse_number(text: &str, units: &[&str]) -> Option<f64> {
    let mut body = text.trim();
    for unit in units {
        let n = body.len();
        if n >= unit.len()
            && body.is_char_boundary(n - unit.len())
            && body[n - unit.len()..].eq_ignore_ascii_case(unit)
        {
            body = body[..n - unit.len()].trim_end();
            break;
        }
    }
    body.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// A formatter for a parameter whose plain value is a controller position `x` ∈ [0, 1] shown
/// as `to_si(x)` with `digits` significant digits.
pub fn mapped_to_text(to_si: fn(f64) -> f64, digits: usize) -> ToText {
    Arc::new(move |x| significant(to_si(f64::from(x)), digits))
}

/// The parser matching [`mapped_to_text`]: reads an SI value and maps it back with `from_si`.
pub fn mapped_from_text(from_si: fn(f64) -> f64, units: &'static [&'static str]) -> FromText {
    Arc::new(move |text| parse_number(text, units).map(|v| from_si(v) as f32))
}

/// A formatter with `digits` significant digits.
pub fn significant_to_text(digits: usize) -> ToText {
    Arc::new(move |x| significant(f64::from(x), digits))
}

/// A formatter with a fixed number of decimals.
pub fn fixed_to_text(decimals: usize) -> ToText {
    Arc::new(move |x| fixed(f64::from(x), decimals))
}

/// A parser for plain numbers followed by one of `units`.
pub fn number_from_text(units: &'static [&'static str]) -> FromText {
    Arc::new(move |text| parse_number(text, units).map(|v| v as f32))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits_and_zero() {
        assert_eq!(significant(0.3, 3), "0.300");
        assert_eq!(significant(2000.0, 3), "2000");
        assert_eq!(significant(1.0, 3), "1.00");
        assert_eq!(significant(0.999_999, 3), "1.00");
        assert_eq!(significant(-0.0, 3), "0.00");
        assert_eq!(significant(-1e-9, 1), "-0.000000001");
        assert_eq!(fixed(-0.04, 1), "0.0");
        assert_eq!(fixed(-0.0, 2), "0.00");
        assert_eq!(fixed(-1.25, 1), "-1.2");
    }

    #[test]
    fn round_trips_are_stable() {
        for i in 0..2000 {
            let x = 0.01 * (300.0f64).powf(i as f64 / 1999.0);
            let t1 = significant(x, 3);
            let v = parse_number(&t1, &[]).unwrap();
            assert_eq!(significant(v, 3), t1);
            let v32 = v as f32;
            assert_eq!(significant(f64::from(v32), 3), t1, "{x}");
        }
    }

    #[test]
    fn parsing_units() {
        assert_eq!(parse_number(" 12.5 ms ", &["ms"]), Some(12.5));
        assert_eq!(parse_number("250 µm", &["µm", "um"]), Some(250.0));
        assert_eq!(parse_number("250um", &["µm", "um"]), Some(250.0));
        assert_eq!(parse_number("-0", &[]), Some(-0.0));
        assert_eq!(parse_number("NaN", &[]), None);
        assert_eq!(parse_number("inf", &[]), None);
        assert_eq!(parse_number("", &[]), None);
        assert_eq!(parse_number("µ", &["m"]), None);
    }
}
