//! Boundary-layer replacements for `sgn(s)` in the sliding-mode laws.
//!
//! The paper's "Sigmoid" is kept exactly as written, for reproduction, although it jumps from about
//! 0.46 to 1 at `|s| = ε` (docs/reproduction.md, reading 3); continuous saturation is the
//! well-behaved alternative. The configuration picks one and every report names it.

use crate::sig::sgn;

/// Which function replaces `sgn(s)` inside the boundary layer of width `ε`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BoundaryFunction {
    /// The paper's: `2/(1 + e^(−s/ε)) − 1` for `|s| ≤ ε`, `sgn(s)` outside. Discontinuous at `|s| = ε`.
    PaperSigmoid,
    /// `clamp(s/ε, −1, 1)`: continuous, slope `1/ε` inside the layer.
    Saturation,
}

impl BoundaryFunction {
    /// The name used in configuration files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::PaperSigmoid => "sigmoid",
            Self::Saturation => "saturation",
        }
    }

    /// Evaluates the function at `s` for a layer of width `epsilon > 0`.
    #[inline]
    pub fn apply(self, s: f64, epsilon: f64) -> f64 {
        match self {
            Self::PaperSigmoid => {
                if s.abs() > epsilon {
                    sgn(s)
                } else {
                    // Evaluated on |s| and signed afterwards: the same value as the paper's
                    // expression, but exactly odd in floating point.
                    sgn(s) * (2.0 / (1.0 + (-s.abs() / epsilon).exp()) - 1.0)
                }
            }
            Self::Saturation => (s / epsilon).clamp(-1.0, 1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const ALL: [BoundaryFunction; 2] = [BoundaryFunction::PaperSigmoid, BoundaryFunction::Saturation];

    #[test]
    fn paper_sigmoid_jumps_at_the_layer_edge_as_written() {
        let eps = 0.2;
        let inside = BoundaryFunction::PaperSigmoid.apply(eps, eps);
        let outside = BoundaryFunction::PaperSigmoid.apply(eps * (1.0 + 1e-12), eps);
        assert!((inside - (2.0 / (1.0 + (-1.0f64).exp()) - 1.0)).abs() < 1e-15);
        assert!((inside - 0.4621).abs() < 1e-4);
        assert_eq!(outside, 1.0);
    }

    #[test]
    fn both_are_zero_at_zero() {
        for f in ALL {
            assert_eq!(f.apply(0.0, 0.1), 0.0);
        }
    }

    proptest! {
        #[test]
        fn both_are_odd(s in -10.0f64..10.0, eps in 1e-3f64..5.0) {
            for f in ALL {
                prop_assert_eq!(f.apply(-s, eps), -f.apply(s, eps));
            }
        }

        #[test]
        fn both_are_bounded_by_one(s in -1e6f64..1e6, eps in 1e-3f64..5.0) {
            for f in ALL {
                prop_assert!(f.apply(s, eps).abs() <= 1.0);
            }
        }

        #[test]
        fn both_equal_sgn_outside_the_layer(s in 1e-3f64..1e3, eps in 1e-3f64..5.0) {
            let s = s + eps;
            for f in ALL {
                prop_assert_eq!(f.apply(s, eps), 1.0);
                prop_assert_eq!(f.apply(-s, eps), -1.0);
            }
        }

        #[test]
        fn saturation_is_lipschitz_with_constant_one_over_epsilon(
            s in -10.0f64..10.0, ds in -1e-3f64..1e-3, eps in 1e-3f64..5.0,
        ) {
            let f = BoundaryFunction::Saturation;
            let jump = (f.apply(s + ds, eps) - f.apply(s, eps)).abs();
            prop_assert!(jump <= ds.abs() / eps * (1.0 + 1e-9) + 1e-15);
        }

        #[test]
        fn both_are_monotonic(s in -10.0f64..10.0, ds in 1e-9f64..1.0, eps in 1e-3f64..5.0) {
            for f in ALL {
                prop_assert!(f.apply(s + ds, eps) >= f.apply(s, eps));
            }
        }
    }
}
