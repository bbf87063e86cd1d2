//! Signed powers and the sign function, as the sliding-mode laws need them.
//!
//! `x.powf(a)` is NaN for negative `x` and fractional `a`, and `f64::signum(0.0)` is 1.0: both
//! are wrong for the NTSMC's `ė^(p/q)`. These two functions are the only way the laws raise a
//! signed quantity to a power (docs/reproduction.md, reading 1).

/// The sign function with `sgn(0) = 0` (and `sgn(NaN)` = NaN, so a bad input stays visible).
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        f64::NAN
    }
}

/// `sig(x, a) = sgn(x)·|x|^a`: the odd, real extension of `x^a` to negative `x`.
#[inline]
pub fn sig(x: f64, a: f64) -> f64 {
    sgn(x) * x.abs().powf(a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn sgn_of_zero_is_zero_unlike_signum() {
        assert_eq!(sgn(0.0), 0.0);
        assert_eq!(sgn(-0.0), 0.0);
        assert_eq!(sgn(3.0), 1.0);
        assert_eq!(sgn(-3.0), -1.0);
        assert!(sgn(f64::NAN).is_nan());
    }

    #[test]
    fn sig_is_real_where_powf_is_nan() {
        assert!((-0.5f64).powf(15.0 / 13.0).is_nan());
        let v = sig(-0.5, 15.0 / 13.0);
        assert!((v + 0.5f64.powf(15.0 / 13.0)).abs() < 1e-15);
    }

    proptest! {
        #[test]
        fn sig_is_odd(x in -1e3f64..1e3, a in 0.05f64..3.0) {
            prop_assert_eq!(sig(-x, a), -sig(x, a));
        }

        #[test]
        fn sig_keeps_the_sign_and_the_magnitude_is_a_power(x in -1e3f64..1e3, a in 0.05f64..3.0) {
            let v = sig(x, a);
            prop_assert!(v.is_finite());
            prop_assert_eq!(sgn(v), sgn(x));
            prop_assert!((v.abs() - x.abs().powf(a)).abs() <= 1e-12 * (1.0 + v.abs()));
        }

        #[test]
        fn sig_with_exponent_one_is_identity(x in -1e3f64..1e3) {
            prop_assert_eq!(sig(x, 1.0), x);
        }

        #[test]
        fn sig_is_monotonic(x in -1e2f64..1e2, dx in 1e-6f64..1.0, a in 0.05f64..3.0) {
            prop_assert!(sig(x + dx, a) >= sig(x, a));
        }
    }
}
