//! The median of the finite values of a set, the one helper engine v2's pair choice
//! (offline and live) and its shrinkage of the pairs' changes use: a distance or change
//! that could not be measured (NaN, infinite) is no vote.

/// The median of the finite values of `values` (the mean of the middle two for an even
/// count), `None` when none is finite. Reorders `values` in place and allocates nothing,
/// so the live stage can call it on a buffer of its own.
pub fn median_finite(values: &mut [f64]) -> Option<f64> {
    let mut n = 0;
    for i in 0..values.len() {
        if values[i].is_finite() {
            values.swap(n, i);
            n += 1;
        }
    }
    let s = &mut values[..n];
    s.sort_unstable_by(f64::total_cmp);
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(s[n / 2]),
        _ => Some(0.5 * (s[n / 2 - 1] + s[n / 2])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_leaves_out_what_is_not_finite() {
        assert_eq!(median_finite(&mut [3.0, f64::NAN, 1.0, 2.0]), Some(2.0));
        assert_eq!(
            median_finite(&mut [4.0, 1.0, f64::INFINITY, 2.0, 3.0]),
            Some(2.5)
        );
        assert_eq!(median_finite(&mut [f64::NAN, f64::NEG_INFINITY]), None);
        assert_eq!(median_finite(&mut []), None);
    }
}
