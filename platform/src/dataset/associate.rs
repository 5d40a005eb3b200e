//! Timestamp association exactly as TUM's `associate.py`.
//!
//! Every pair `(a, b)` with `|a - (b + offset)| < max_difference` is a candidate; candidates are
//! sorted by that difference (ties by `a`, then `b`, as Python sorts tuples) and taken greedily,
//! each stamp at most once. The result is sorted by the first stamp.

/// The default `max_difference` of `associate.py`, in seconds.
pub const DEFAULT_MAX_DIFFERENCE: f64 = 0.02;

/// Associates two lists of timestamps; returns index pairs `(i, j)` into `first` and `second`,
/// sorted by `first[i]`.
///
/// The stamps within each list should be distinct (the list readers ensure it); duplicates are
/// treated as distinct entries.
pub fn associate(
    first: &[f64],
    second: &[f64],
    offset: f64,
    max_difference: f64,
) -> Vec<(usize, usize)> {
    if first.is_empty() || second.is_empty() || max_difference.is_nan() || max_difference <= 0.0 {
        return Vec::new();
    }
    // Sort `second` once so that each stamp of `first` only looks at a window of it.
    let mut order: Vec<usize> = (0..second.len()).collect();
    order.sort_by(|&x, &y| second[x].total_cmp(&second[y]).then(x.cmp(&y)));
    let shifted: Vec<f64> = order.iter().map(|&j| second[j] + offset).collect();

    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &a) in first.iter().enumerate() {
        // A generous window; the exact test below decides.
        let slack = 1e-9 * (1.0 + a.abs());
        let lo = shifted.partition_point(|&s| s < a - max_difference - slack);
        for (k, &s) in shifted.iter().enumerate().skip(lo) {
            if s > a + max_difference + slack {
                break;
            }
            let j = order[k];
            let diff = (a - (second[j] + offset)).abs();
            if diff < max_difference {
                candidates.push((diff, i, j));
            }
        }
    }
    candidates.sort_by(|x, y| {
        x.0.total_cmp(&y.0)
            .then(first[x.1].total_cmp(&first[y.1]))
            .then(second[x.2].total_cmp(&second[y.2]))
    });

    let mut used_first = vec![false; first.len()];
    let mut used_second = vec![false; second.len()];
    let mut matches = Vec::new();
    for (_, i, j) in candidates {
        if !used_first[i] && !used_second[j] {
            used_first[i] = true;
            used_second[j] = true;
            matches.push((i, j));
        }
    }
    matches.sort_by(|x, y| {
        first[x.0]
            .total_cmp(&first[y.0])
            .then(second[x.1].total_cmp(&second[y.1]))
    });
    matches
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_takes_the_closest_pair_first() {
        // 1.00 is closest to 1.005 (0.005) but 1.012 is closest to 1.005 as well (0.007):
        // 1.00 gets 1.005; 1.012 must then take 1.025 (0.013).
        let a = [1.0, 1.012];
        let b = [1.005, 1.025];
        assert_eq!(associate(&a, &b, 0.0, 0.02), vec![(0, 0), (1, 1)]);
    }

    #[test]
    fn offset_and_strict_bound() {
        let a = [10.0];
        let b = [9.0];
        assert_eq!(associate(&a, &b, 1.0, 0.02), vec![(0, 0)]);
        assert!(associate(&[1.0], &[1.5], 0.0, 0.5).is_empty());
        assert!(associate(&[1.0], &[1.0], 0.0, f64::NAN).is_empty());
    }

    #[test]
    fn result_sorted_by_first_stamp() {
        let a = [3.0, 1.0, 2.0];
        let b = [2.001, 3.001, 1.001];
        assert_eq!(associate(&a, &b, 0.0, 0.02), vec![(1, 2), (2, 0), (0, 1)]);
    }
}
