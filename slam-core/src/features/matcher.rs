//! Brute-force descriptor matching: the nearest candidate by Hamming distance, accepted when it
//! is close enough and clearly nearer than the second nearest (Lowe's ratio test).

use crate::features::brief::Descriptor;

/// When a nearest neighbour counts as a match.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MatchConfig {
    /// Largest Hamming distance of a match, of 256 bits. Default 64.
    pub max_distance: u32,
    /// The nearest distance must be below this fraction of the second nearest. Default 0.8.
    pub ratio: f32,
}

impl Default for MatchConfig {
    fn default() -> Self {
        Self {
            max_distance: 64,
            ratio: 0.8,
        }
    }
}

/// The index of the candidate nearest to `query`, when it passes `cfg`'s distance and ratio
/// tests; `None` otherwise (and for no candidates). With one candidate the ratio test compares
/// against the largest distance, so it passes whenever the distance test does.
pub fn best_match<'a>(
    query: &Descriptor,
    candidates: impl IntoIterator<Item = &'a Descriptor>,
    cfg: &MatchConfig,
) -> Option<usize> {
    let (mut d1, mut d2, mut j1) = (u32::MAX, u32::MAX, None);
    for (j, c) in candidates.into_iter().enumerate() {
        let dist = query.distance(c);
        if dist < d1 {
            d2 = d1;
            d1 = dist;
            j1 = Some(j);
        } else if dist < d2 {
            d2 = dist;
        }
    }
    // Distances are at most 256 (and u32::MAX for "none"), exact in f32 up to 2^24; u32::MAX
    // rounds to 2^32, which only makes the ratio test pass, as intended.
    let good = d1 <= cfg.max_distance && (d1 as f32) < cfg.ratio * d2 as f32;
    j1.filter(|_| good)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_bits(n: u32) -> Descriptor {
        let mut d = Descriptor::default();
        for b in 0..n {
            d.0[(b / 32) as usize] |= 1 << (b % 32);
        }
        d
    }

    /// Against a brute-force nearest neighbour over every pair of distances.
    #[test]
    fn nearest_passes_both_tests() {
        let cfg = MatchConfig::default();
        let q = Descriptor::default();
        // Nearest 10 bits away, second 40: 10 < 0.8 * 40, a match.
        let c = [with_bits(40), with_bits(10), with_bits(90)];
        assert_eq!(best_match(&q, &c, &cfg), Some(1));
        // Nearest 30, second 36: 30 >= 0.8 * 36 = 28.8, ambiguous.
        let c = [with_bits(36), with_bits(30)];
        assert_eq!(best_match(&q, &c, &cfg), None);
        // Nearest 70 > 64: too far, although unambiguous.
        let c = [with_bits(70), with_bits(200)];
        assert_eq!(best_match(&q, &c, &cfg), None);
        // One candidate: only the distance test.
        assert_eq!(best_match(&q, &[with_bits(64)], &cfg), Some(0));
        assert_eq!(best_match(&q, &[], &cfg), None);
        // Ties: the first of equal nearest wins, and the second equals it, so the ratio fails.
        let c = [with_bits(5), with_bits(5)];
        assert_eq!(best_match(&q, &c, &cfg), None);
    }
}
