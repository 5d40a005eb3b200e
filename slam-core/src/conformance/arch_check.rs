//! The check of [`crate::arch`] against its portable twins, which a firmware runs on its
//! target before it tracks: the functions must agree bit for bit on edge cases and a sweep of
//! every binade.

use crate::arch::{portable_sqrt_f32, sqrt_f32};

/// The edge cases: zeros, one, the smallest normal and subnormal, the largest finite value,
/// infinity.
const EDGES: [f32; 8] = [
    0.0,
    -0.0,
    1.0,
    2.0,
    f32::MIN_POSITIVE,
    1e-45,
    f32::MAX,
    f32::INFINITY,
];

/// Step of the sweep over the bit patterns of the positive normal floats.
const SWEEP_STEP: u32 = 0x0001_3579;

/// Compares [`sqrt_f32`] with [`portable_sqrt_f32`] on the edge cases and on every
/// `SWEEP_STEP`-th positive normal float; returns how many values agreed, or the first input
/// whose bits differ, with both results' bits. NaN inputs (negative numbers, NaN) must give
/// NaN from both.
pub fn check_sqrt() -> Result<usize, (f32, u32, u32)> {
    let mut agreed = 0usize;
    let mut compare = |x: f32| {
        let (a, b) = (sqrt_f32(x), portable_sqrt_f32(x));
        let same = a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        if same {
            agreed += 1;
            Ok(())
        } else {
            Err((x, a.to_bits(), b.to_bits()))
        }
    };
    for x in EDGES.into_iter().chain([-1.0, f32::NAN]) {
        compare(x)?;
    }
    let mut bits = 0x0080_0000u32;
    while bits < 0x7f80_0000 {
        compare(f32::from_bits(bits))?;
        bits = bits.saturating_add(SWEEP_STEP);
    }
    Ok(agreed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_square_roots_agree_and_round_correctly() {
        let agreed = check_sqrt().expect("arch and portable square roots differ");
        assert!(agreed > 20_000, "only {agreed} values compared");
        // An independent reference: the f64 root rounded once to f32 is the correctly
        // rounded f32 root (f64 carries more than twice f32's precision).
        let mut bits = 0x0000_0001u32;
        while bits < 0x7f80_0000 {
            let x = f32::from_bits(bits);
            let reference = f64::from(x).sqrt() as f32;
            assert_eq!(sqrt_f32(x).to_bits(), reference.to_bits(), "sqrt of {x:e}");
            bits = bits.saturating_add(0x0000_7fff);
        }
    }
}
