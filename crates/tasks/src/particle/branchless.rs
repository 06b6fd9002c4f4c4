//! The branch-free model of the AVX2 kernel's bearing ([`keeper_batch`](super::keeper_batch)), tested to equal
//! `rtqmdp_filter::fastmath::atan2` bit for bit.

#[cfg(test)]
use rtqmdp_filter::fastmath::{atan2, sin_cos};

/// [`atan2`] without branches (every path computed, the result selected): the scalar model
/// of the AVX2 successor kernel's bearing (`keeper_batch.rs`), tested to equal `atan2` bit for bit
/// (NaN in, NaN out).
#[cfg(test)]
pub(crate) fn atan2_branchless(y: f64, x: f64) -> f64 {
    use rtqmdp_filter::fastmath::{ATAN_P as P, ATAN_Q as Q};
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let num = if swap { ax } else { ay };
    let den = if swap { ay } else { ax };
    let ratio = num / den;
    let z = if den == 0.0 { 0.0 } else { ratio };
    let big = z > 0.66;
    let reduced = (z - 1.0) / (z + 1.0);
    let w = if big { reduced } else { z };
    let base = if big { FRAC_PI_4 } else { 0.0 };
    let ww = w * w;
    let p = (((P[0] * ww + P[1]) * ww + P[2]) * ww + P[3]) * ww + P[4];
    let q = ((((ww + Q[0]) * ww + Q[1]) * ww + Q[2]) * ww + Q[3]) * ww + Q[4];
    let a = base + (w + w * ww * p / q);
    let a = if swap { FRAC_PI_2 - a } else { a };
    // `x < 0 || x == -0` is the sign bit whenever the result is not NaN; negating is
    // flipping the sign bit.
    let a = if (x.to_bits() as i64) < 0 { PI - a } else { a };
    f64::from_bits(a.to_bits() ^ (y.to_bits() & (1 << 63)))
}

#[cfg(test)]
mod tests {
    #[test]
    fn branchless_atan2_is_atan2_bit_for_bit() {
        let mut s = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let special = [
            0.0, -0.0, 1.0, -1.0, 0.66, -0.66, 1e-300, -1e-300, 2000.0, -2000.0,
        ];
        for &y in &special {
            for &x in &special {
                assert_eq!(
                    super::atan2_branchless(y, x).to_bits(),
                    super::atan2(y, x).to_bits(),
                    "{y} {x}"
                );
            }
        }
        for _ in 0..200_000 {
            let (y, x) = ((next() - 0.5) * 4000.0, (next() - 0.5) * 4000.0);
            assert_eq!(
                super::atan2_branchless(y, x).to_bits(),
                super::atan2(y, x).to_bits(),
                "{y} {x}"
            );
            let (y, x) = (x * (1.0 + 1e-12 * (next() - 0.5)), x);
            assert_eq!(
                super::atan2_branchless(y, x).to_bits(),
                super::atan2(y, x).to_bits(),
                "{y} {x}"
            );
        }
        assert!(super::atan2_branchless(f64::NAN, 1.0).is_nan());
    }

    #[test]
    fn atan2_matches_std() {
        let mut worst: f64 = 0.0;
        for i in 0..4000 {
            for r in [1e-3, 0.7, 123.0, 5e4] {
                let t =
                    -std::f64::consts::PI + 2.0 * std::f64::consts::PI * (i as f64 + 0.37) / 4000.0;
                let (y, x) = (r * t.sin(), r * t.cos());
                worst = worst.max((super::atan2(y, x) - y.atan2(x)).abs());
            }
        }
        assert!(worst < 1e-14, "{worst}");
        assert!(super::atan2(f64::NAN, 1.0).is_nan());
    }

    #[test]
    fn sin_cos_matches_std() {
        let mut worst: f64 = 0.0;
        let mut a = -7.0;
        while a < 7.0 {
            let (s, c) = super::sin_cos(a);
            worst = worst.max((s - a.sin()).abs()).max((c - a.cos()).abs());
            a += 0.000_731;
        }
        assert!(worst < 3e-9, "{worst}");
    }
}
