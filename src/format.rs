//! Numbers as a person reads them: to the digits they carry, not to every digit an f32 or f64
//! prints (0.09599707275629044 is 0.0960 to the three figures a colour scale can show).

/// `v` to `digits` significant figures, in plain notation between 10⁻³ and 10⁶ and in scientific
/// notation outside; trailing zeros kept (they say how precise the number is), "−" for minus.
pub fn significant(v: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let magnitude = v.abs().log10().floor() as i32;
    let text = if (-3..6).contains(&magnitude) {
        let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
        let text = format!("{v:.decimals$}");
        // Rounding may carry into a new digit (0.09996 → 0.1000): one decimal fewer then.
        let carried =
            text.trim_start_matches('-').trim_start_matches(['0', '.']).trim_end_matches('.').replace('.', "");
        if carried.len() > digits && decimals > 0 {
            let decimals = decimals - 1;
            format!("{v:.decimals$}")
        } else {
            text
        }
    } else {
        format!("{v:.prec$e}", prec = digits - 1)
    };
    text.replace('-', "−")
}

#[cfg(test)]
mod tests {
    use super::significant;

    #[test]
    fn to_their_significant_figures() {
        for (v, d, want) in [
            (0.09599707275629044, 3, "0.0960"),
            (0.4559832811355591, 3, "0.456"),
            (15.174, 3, "15.2"),
            (1234.4, 3, "1234"),
            (0.0999996, 3, "0.100"),
            (9.9996, 4, "10.00"),
            (-1.0, 3, "−1.00"),
            (0.0, 3, "0"),
            (2.5e-5, 2, "2.5e−5"),
            (3.0e7, 3, "3.00e7"),
        ] {
            assert_eq!(significant(v, d), want, "{v} to {d}");
        }
    }
}
