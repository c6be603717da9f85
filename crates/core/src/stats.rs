//! Order statistics shared by every report: the study's summaries, the benchmarks' tables and
//! the twin's measurements. One definition everywhere, numpy's default (linear interpolation
//! between order statistics), so that a number here can be checked against numpy.

/// The `q` quantile of non-empty ascending `sorted`, as numpy's `quantile(method="linear")`:
/// position `q * (n - 1)` between order statistics, including numpy's way of interpolating
/// from the nearer end so that results match it to the last bit where possible.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    assert!(!sorted.is_empty(), "quantile of no values");
    let h = q * (sorted.len() - 1) as f64;
    let lo = (h.floor() as usize).min(sorted.len() - 1);
    let hi = (lo + 1).min(sorted.len() - 1);
    let t = h - lo as f64;
    let (a, b) = (sorted[lo], sorted[hi]);
    let diff = b - a;
    if t >= 0.5 {
        b - diff * (1.0 - t)
    } else {
        a + diff * t
    }
}

/// The `q` quantile of `values` in any order ([`quantile_sorted`] on a sorted copy); NaN for
/// no values.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    quantile_sorted(&sorted, q)
}

/// The median of `values` in any order; NaN for no values.
pub fn median(values: &[f64]) -> f64 {
    quantile(values, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_an_even_count_is_the_mean_of_the_middle_two() {
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[5.0, 1.0, 3.0]), 3.0);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn quantiles_of_unsorted_values_are_those_of_the_sorted_ones() {
        let v = [9.0, 2.0, 7.0, 4.0, 5.0];
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        for q in [0.0, 0.1, 0.25, 0.5, 0.9, 1.0] {
            assert_eq!(quantile(&v, q), quantile_sorted(&s, q));
        }
        assert_eq!(quantile(&v, 0.0), 2.0);
        assert_eq!(quantile(&v, 1.0), 9.0);
    }
}
