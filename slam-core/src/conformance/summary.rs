//! The figures of a firmware run's `summary` line: the median and the largest instruction
//! count over the frames (or keyframes), as `budgets.toml` holds them.

/// Median and largest of `counts` (sorted in place): the median is the upper middle of an even
/// count, the element at `len / 2`; both 0 for no counts.
pub fn median_max(counts: &mut [u64]) -> (u64, u64) {
    counts.sort_unstable();
    let median = counts.get(counts.len() / 2).copied().unwrap_or(0);
    let max = counts.last().copied().unwrap_or(0);
    (median, max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_is_the_upper_middle_and_empty_is_zero() {
        assert_eq!(median_max(&mut [5, 1, 3]), (3, 5));
        assert_eq!(median_max(&mut [4, 1, 3, 2]), (3, 4));
        assert_eq!(median_max(&mut []), (0, 0));
    }
}
