//! The Pareto front of time against error: a configuration is on it when no other is at least
//! as fast and at least as accurate, and strictly better in one of the two. Points with a
//! non-finite coordinate are never on it (and dominate nothing).

/// For each `(time, error)` point, whether it is on the front (minimising both). Two equal
/// points are both on it when nothing else dominates them.
pub fn front(points: &[(f64, f64)]) -> Vec<bool> {
    let ok = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let dominates = |a: &(f64, f64), b: &(f64, f64)| a.0 <= b.0 && a.1 <= b.1 && (a.0 < b.0 || a.1 < b.1);
    points.iter().map(|p| ok(p) && !points.iter().any(|q| ok(q) && dominates(q, p))).collect()
}

/// The front's indices sorted by time (then error): the order to draw its staircase in.
pub fn front_order(points: &[(f64, f64)]) -> Vec<usize> {
    let on = front(points);
    let mut idx: Vec<usize> = (0..points.len()).filter(|&i| on[i]).collect();
    idx.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(points[a].1.total_cmp(&points[b].1)));
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_of_a_known_set() {
        // (ms, rmse): the front is the fastest (1, 9), (2, 4), (4, 1) and the exact tie at
        // (2, 4); (3, 5) is beaten by (2, 4), (5, 1) by (4, 1), (1, 10) by (1, 9), NaN is out.
        let pts = [(4.0, 1.0), (3.0, 5.0), (1.0, 9.0), (2.0, 4.0), (5.0, 1.0), (2.0, 4.0), (1.0, 10.0), (f64::NAN, 0.0)];
        assert_eq!(front(&pts), [true, false, true, true, false, true, false, false]);
        assert_eq!(front_order(&pts), [2, 3, 5, 0]);
        assert_eq!(front(&[]), Vec::<bool>::new());
        assert_eq!(front(&[(1.0, 1.0)]), [true]);
    }
}
