//! Robust vector arithmetic shared by the scene, the host geometry and the CPU shading model:
//! lengths and normalizations that neither overflow nor underflow, and the face normal. A
//! leaf: it imports nothing from the crate.

use glam::DVec3;

/// Unnormalized face normal `(p1 - p0) x (p2 - p0)`; its length is twice the face area.
/// Counter-clockwise faces (seen from outside) give an outward normal.
pub fn face_normal(p0: DVec3, p1: DVec3, p2: DVec3) -> DVec3 {
    (p1 - p0).cross(p2 - p0)
}

/// `(v / |v|, |v|)` computed by dividing by the largest component first, so `|v|` neither
/// overflows nor underflows; `(0, 0)` for the zero vector (and for NaN), as in GLSL.
pub fn dir_and_length(v: DVec3) -> (DVec3, f64) {
    let m = v.abs().max_element();
    // max_element skips NaN: a vector with a NaN counts as no direction, as in GLSL.
    if !v.is_finite() || m == 0.0 {
        return (DVec3::ZERO, 0.0);
    }
    let u = v / m;
    let len = u.length();
    (u / len, m * len)
}

/// `v / |v|`, or zero for the zero vector (never NaN), as in GLSL.
#[cfg(feature = "lab")]
pub fn normalize_or_zero(v: DVec3) -> DVec3 {
    dir_and_length(v).0
}

/// `v / |v|` without overflow or underflow in `|v|`: divides by the largest component first, so
/// `[1e-320, 0, 0]` and `[1e300, 1e300, 0]` normalize as well as `[1, 0, 0]`. `None` for a zero
/// or non-finite vector.
pub fn unit_or_none(v: DVec3) -> Option<DVec3> {
    let (u, len) = dir_and_length(v);
    (len > 0.0).then_some(u)
}

/// A number as a user would write it: `0`, `1/N` for the reciprocal of a power of two (the
/// budgets' usual values), the plain decimal between 1e-4 and 1e7 (`15.5`, `0.01`), else the
/// shortest exponent form (`1e-7`, `2.5e22`). Exact: the text parses back to the same
/// number.
pub fn plain(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let r = 1.0 / x;
    if x > 0.0 && x < 1.0 && r <= 16_777_216.0 && r.fract() == 0.0 && r.log2().fract() == 0.0 {
        return format!("1/{r}");
    }
    match x.abs() {
        a if (1e-4..1e7).contains(&a) => format!("{x}"),
        _ => format!("{x:e}"),
    }
}

/// `x` to `digits` significant digits in the form [`plain`] would choose, trailing zeros
/// dropped (`15.5`, `0.0823`, `2.4e22`): for measured values, not for settings.
#[cfg(feature = "lab")]
pub fn plain_digits(x: f64, digits: usize) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-4..1e7).contains(&a) {
        let decimals = (digits as i32 - 1 - a.log10().floor() as i32).max(0) as usize;
        let t = format!("{x:.decimals$}");
        match t.contains('.') {
            true => t.trim_end_matches('0').trim_end_matches('.').to_string(),
            false => t,
        }
    } else {
        let t = format!("{:.*e}", digits.saturating_sub(1), x);
        // "2.400e22" -> "2.4e22"
        match t.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => t,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_numbers_read_as_typed_and_parse_back() {
        for (x, t) in [
            (0.0, "0"),
            (1.0 / 256.0, "1/256"),
            (1.0 / 1024.0, "1/1024"),
            (0.01, "0.01"),
            (15.5, "15.5"),
            (1.0, "1"),
            (1e-7, "1e-7"),
            (2.5e22, "2.5e22"),
            (0.3, "0.3"),
        ] {
            assert_eq!(plain(x), t);
        }
        for x in [0.1234567891234, 1e-5, 3.0e9, 0.75, 1.0 / 3.0] {
            let t = plain(x);
            let back: f64 = match t.split_once('/') {
                Some((a, b)) => a.parse::<f64>().unwrap_or(0.0) / b.parse::<f64>().unwrap_or(1.0),
                None => t.parse().unwrap_or(f64::NAN),
            };
            assert_eq!(back, x, "{t}");
        }
        assert_eq!(plain_digits(15.51234, 3), "15.5");
        assert_eq!(plain_digits(0.08249, 3), "0.0825");
        assert_eq!(plain_digits(2.4e22, 3), "2.4e22");
        assert_eq!(plain_digits(1000.0, 3), "1000");
    }
}
