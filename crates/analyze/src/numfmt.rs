//! Numbers for people: a value rounded to its standard error.
//!
//! The error keeps two significant digits when its first digit is 1 or 2,
//! one otherwise (0.0123 → 0.012, 0.0047 → 0.005), and the value is rounded
//! to the same decimal place (0.118372 ± 0.0047 → `0.118 ± 0.005`). A value
//! whose error is unknown keeps four significant digits. A value that is
//! zero up to rounding (|v| below 10⁻¹² of `scale`, e.g. 4.4·10⁻¹⁶ left by
//! a subtraction of two O(1) numbers) prints as `0`.

/// The decimal place of the last significant digit of `err` (negative =
/// tens, hundreds …), None when `err` is not a positive finite number.
pub fn error_place(err: f64) -> Option<i32> {
    if !(err.is_finite() && err > 0.0) {
        return None;
    }
    let e = err.log10().floor() as i32;
    // Leading digit after rounding to two digits decides 2 or 1 digits.
    let lead2 = (err / 10f64.powi(e - 1)).round();
    let (e, lead2) = if lead2 >= 100.0 {
        (e + 1, 10.0)
    } else {
        (e, lead2)
    };
    Some(if lead2 < 30.0 { 1 - e } else { -e })
}

/// `v` with `places` decimals (negative: rounded to tens, hundreds …).
fn at_place(v: f64, places: i32) -> String {
    if places >= 0 {
        let s = format!("{:.*}", places as usize, v);
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            // -0.000: no sign on a rounded zero.
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    } else {
        let q = 10f64.powi(-places);
        let r = (v / q).round() * q;
        if r == 0.0 {
            "0".into()
        } else {
            format!("{r:.0}")
        }
    }
}

/// A value alone, to four significant digits without trailing zeros
/// (exact zeros as `0`).
pub fn sig4(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&e) {
        return format!("{v:.3e}");
    }
    let s = at_place(v, (3 - e).max(0));
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The value rounded to its error's last digit (no `±`).
pub fn value_to_error(v: f64, err: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    match error_place(err) {
        Some(p) => at_place(v, p),
        None => sig4(v),
    }
}

/// The error rounded to its significant digits.
pub fn error(err: f64) -> String {
    match error_place(err) {
        Some(p) => at_place(err, p),
        None if err == 0.0 => "0".into(),
        None => "-".into(),
    }
}

/// `value ± error`, both rounded to the error (the value alone when the
/// error is unknown).
pub fn pm(v: f64, err: f64) -> String {
    match error_place(err) {
        Some(_) if v.is_finite() => format!("{} ± {}", value_to_error(v, err), error(err)),
        _ => sig4(v),
    }
}

/// Three significant digits with an SI prefix: `374 k`, `1.23 M`, `950`
/// (for rates such as photons per second).
pub fn si3(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    let (scaled, prefix) = [(1e9, " G"), (1e6, " M"), (1e3, " k")]
        .iter()
        .find(|(f, _)| v.abs() >= 0.9995 * f)
        .map_or((v, " "), |&(f, p)| (v / f, p));
    let digits = if scaled.abs() >= 99.95 {
        0
    } else if scaled.abs() >= 9.995 {
        1
    } else {
        2
    };
    format!("{scaled:.digits$}{prefix}").trim_end().to_string()
}

/// `v`, or 0 when it is zero up to rounding relative to `scale`.
pub fn zero_below_rounding(v: f64, scale: f64) -> f64 {
    if v.abs() <= 1e-12 * scale.abs() {
        0.0
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_to_their_errors() {
        assert_eq!(pm(0.118372, 0.0047), "0.118 ± 0.005");
        assert_eq!(pm(0.118372, 0.0123), "0.118 ± 0.012");
        assert_eq!(pm(0.1047, 0.0247), "0.105 ± 0.025");
        assert_eq!(pm(0.1197, 0.0007), "0.1197 ± 0.0007");
        assert_eq!(pm(5432.1, 37.0), "5430 ± 40");
        assert_eq!(pm(5432.1, 12.0), "5432 ± 12");
        assert_eq!(pm(12.41, 0.14), "12.41 ± 0.14");
        // 0.0996 rounds up to 0.10: two digits of the new leading 1.
        assert_eq!(pm(0.5, 0.0996), "0.50 ± 0.10");
        assert_eq!(pm(-0.00012, 0.003), "0.000 ± 0.003");
        assert_eq!(pm(0.25, f64::NAN), "0.25");
        assert_eq!(value_to_error(0.31234, 0.0011), "0.3123");
        assert_eq!(sig4(374418.8219), "374419");
        assert_eq!(sig4(0.0), "0");
        assert_eq!(sig4(0.000123456), "0.0001235");
        assert_eq!(si3(374418.8219), "374 k");
        assert_eq!(si3(1_234_567.0), "1.23 M");
        assert_eq!(si3(999.7), "1.00 k");
        assert_eq!(si3(950.0), "950");
        assert_eq!(zero_below_rounding(4.44e-16, 1.0), 0.0);
        assert_eq!(zero_below_rounding(1e-9, 1.0), 1e-9);
    }
}
