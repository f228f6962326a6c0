//! The text of a real number in a log message: exact (it parses back to the same bits)
//! and short. Rust's `{}` is exact but writes every digit of 1e300 (301 of them) and of
//! 5e-324; `{:e}` is exact but writes 0.005 as 5e-3. [`Short`] takes `{}` for the
//! magnitudes people read as decimals and `{:e}` for the rest.

#![warn(missing_docs)]

use std::fmt;

/// Displays an `f64` exactly and briefly: `0.005`, `1500`, `1e300`, `5e-324`, `NaN`,
/// `inf`. Every finite value parses back to the same bits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Short(pub f64);

impl fmt::Display for Short {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        let a = v.abs();
        if v == 0.0 || !v.is_finite() || (1e-4..1e16).contains(&a) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

// Reference formulas in tests may use std's maths: only the models' own code must be
// bit-identical across platforms (see clippy.toml).
#[allow(clippy::disallowed_methods)]
#[cfg(test)]
mod tests {
    use super::Short;

    #[test]
    fn short_and_exact() {
        let cases = [
            (0.005, "0.005"),
            (1500.0, "1500"),
            (-0.43, "-0.43"),
            (1e300, "1e300"),
            (-1e308, "-1e308"),
            (5e-324, "5e-324"),
            (1.5e-9, "1.5e-9"),
            (0.0, "0"),
            (f64::INFINITY, "inf"),
            (f64::NAN, "NaN"),
        ];
        for (v, text) in cases {
            assert_eq!(Short(v).to_string(), text);
        }
        for v in [
            0.1 + 0.2,
            1e-5 / 3.0,
            2f64.powi(60) / 7.0,
            f64::MAX,
            f64::MIN_POSITIVE,
        ] {
            let text = Short(v).to_string();
            assert!(text.len() <= 24, "{text}");
            assert_eq!(
                text.parse::<f64>().unwrap().to_bits(),
                v.to_bits(),
                "{text}"
            );
        }
    }
}
