//! Numbers as people read them: a setting in its shortest form that reads back exactly, an
//! estimate rounded to a few significant digits; plain decimals from 1e-4 to 1e7, an exponent
//! outside (`0.01485`, `33.33`, `6e-5`, never `3.3333e1` or `0.0000e0`). No allocation, so
//! that the FMU's log can use it.

use core::fmt;

/// Significant digits of an estimate (a measured α, a noise, a deviation).
pub const ESTIMATE_DIGITS: usize = 4;

/// A number for people: `Num(x, 0)` exact (the shortest round-trip form), `Num(x, d)` rounded
/// to d significant digits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64, pub usize);

/// An estimate, at [`ESTIMATE_DIGITS`].
pub fn sig(x: f64) -> Num {
    Num(x, ESTIMATE_DIGITS)
}

/// A setting, exact.
pub fn exact(x: f64) -> Num {
    Num(x, 0)
}

/// `x` rounded to `digits` significant digits (the same rounding as `{:.*e}`).
pub fn round_sig(x: f64, digits: usize) -> f64 {
    if !x.is_finite() || x == 0.0 || digits == 0 {
        return x;
    }
    let mut b = Buf::default();
    if fmt::write(&mut b, format_args!("{:.*e}", digits - 1, x)).is_err() {
        return x;
    }
    b.as_str().parse().unwrap_or(x)
}

/// `x` > 0 rounded up to a value a person types: one significant digit when that is within
/// 1.5 × x, else two (5.68 → 6, 1.1 → 1.1, 0.00043 → 0.0005).
pub fn round_up(x: f64) -> f64 {
    round_to(x, libm::ceil)
}

/// `x` > 0 rounded down alike (0.000047 → 0.00004, 1.9 → 1.9).
pub fn round_down(x: f64) -> f64 {
    round_to(x, libm::floor)
}

fn round_to(x: f64, f: fn(f64) -> f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let e = libm::floor(libm::log10(x));
    for digits in [0.0, 1.0] {
        let unit = libm::pow(10.0, e - digits);
        // (x / unit at 12 digits: 1.9 / 0.1 is 18.999999999999996.)
        let r = round_sig(f(round_sig(x / unit, 12)) * unit, 2);
        if digits == 1.0 || (r / x).max(x / r) <= 1.5 {
            return r;
        }
    }
    x
}

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Num(x, digits) = *self;
        if !x.is_finite() || x == 0.0 {
            return write!(f, "{}", if x == 0.0 { 0.0 } else { x });
        }
        let r = round_sig(x, digits);
        if (1e-4..1e7).contains(&r.abs()) {
            write!(f, "{r}")
        } else {
            write!(f, "{r:e}")
        }
    }
}

/// A list of numbers, `[a, b]`, each as [`Num`] with the same digits.
#[derive(Clone, Copy, Debug)]
pub struct Nums<'a>(pub &'a [f64], pub usize);

impl fmt::Display for Nums<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[")?;
        for (k, &x) in self.0.iter().enumerate() {
            if k > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{}", Num(x, self.1))?;
        }
        f.write_str("]")
    }
}

/// A stack buffer for one formatted number.
#[derive(Default)]
struct Buf {
    bytes: [u8; 32],
    len: usize,
}

impl Buf {
    fn as_str(&self) -> &str {
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

impl fmt::Write for Buf {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let end = self.len + s.len();
        if end > self.bytes.len() {
            return Err(fmt::Error);
        }
        self.bytes[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::format;

    #[test]
    fn estimates_have_four_significant_digits_and_no_padding() {
        assert_eq!(format!("{}", sig(5.921_63)), "5.922");
        assert_eq!(format!("{}", sig(33.333_333)), "33.33");
        assert_eq!(format!("{}", sig(0.014_853)), "0.01485");
        assert_eq!(format!("{}", sig(4.0)), "4");
        assert_eq!(format!("{}", sig(0.0)), "0");
        assert_eq!(format!("{}", sig(-0.0)), "0");
        assert_eq!(format!("{}", sig(1.503_9e-6)), "1.504e-6");
        assert_eq!(format!("{}", sig(6.1e-5)), "6.1e-5");
        assert_eq!(format!("{}", sig(2.5e9)), "2.5e9");
        assert_eq!(
            format!("{}", Nums(&[53.406_831_078_086_725, 0.0], 4)),
            "[53.41, 0]"
        );
    }

    #[test]
    fn settings_are_exact_and_read_back() {
        let x = 2.583_342_043_225_721;
        let s = format!("{}", exact(x));
        assert_eq!(s, "2.583342043225721");
        assert_eq!(s.parse::<f64>().unwrap(), x);
        let y = 8.563_7e-9;
        assert_eq!(format!("{}", exact(y)).parse::<f64>().unwrap(), y);
    }

    #[test]
    fn suggested_values_round_up_or_down_to_what_a_person_types() {
        assert_eq!(round_up(5.68), 6.0);
        assert_eq!(round_up(1.1), 1.1);
        assert_eq!(round_up(0.000_43), 0.0005);
        assert_eq!(round_up(12.0), 12.0);
        assert_eq!(round_up(16.0), 20.0);
        assert_eq!(round_down(0.000_047), 0.00004);
        assert_eq!(round_down(1.9), 1.9);
        assert!(round_up(3.41) >= 3.41 && round_down(3.41) <= 3.41);
    }
}
