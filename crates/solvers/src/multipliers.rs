//! Least-squares KKT multipliers: the multipliers that best satisfy stationarity at a point,
//! with the inequality ones nonnegative, independent of any QP step.
//!
//! An SQP method usually tests stationarity with its QP's multipliers, whose residual
//! `grad f - J' y` equals `B d`: small only once the step is. At a degenerate point (more
//! active rows than variables, or a nearly flat valley) the QP can keep proposing steps
//! that the merit function cuts, and its residual stays above tolerance at a point that
//! satisfies the KKT conditions. Solving for the multipliers directly,
//! `min |g - A y|_2` with `y_i >= 0` on the inequality columns, tests the conditions
//! themselves (Nocedal & Wright, Sec. 12.3, Eq. 12.34).
use nalgebra::{DMatrix, DVector};

/// Largest number of Lawson-Hanson iterations, as a multiple of the columns.
const MAX_ITER_PER_COLUMN: usize = 3;

/// Lawson & Hanson's active-set method (Solving Least Squares Problems, 1974, Ch. 23)
/// for `min |a y - g|_2` with `y_j >= 0` where `!free[j]`: the free columns are always in
/// the passive set. Least-squares subproblems by SVD, so dependent columns (degenerate
/// rows) get the minimum-norm solution. `None` if the iteration limit is reached.
pub(crate) fn nonnegative_least_squares(
    a: &DMatrix<f64>,
    g: &DVector<f64>,
    free: &[bool],
) -> Option<DVector<f64>> {
    let m = a.ncols();
    debug_assert_eq!(free.len(), m);
    let scale = a.amax().max(g.amax()).max(f64::MIN_POSITIVE);
    let tol = 1e-12 * scale * scale * (a.nrows().max(m) as f64);
    let mut passive: Vec<bool> = free.to_vec();
    let mut y = DVector::zeros(m);
    let solve = |passive: &[bool]| -> DVector<f64> {
        let cols: Vec<usize> = (0..m).filter(|&j| passive[j]).collect();
        let mut z = DVector::zeros(m);
        if cols.is_empty() {
            return z;
        }
        let sub = a.select_columns(&cols);
        let svd = sub.svd(true, true);
        let eps = 1e-13 * svd.singular_values.max();
        if let Ok(s) = svd.solve(g, eps) {
            for (k, &j) in cols.iter().enumerate() {
                z[j] = s[k];
            }
        }
        z
    };
    let mut z = solve(&passive);
    for _ in 0..MAX_ITER_PER_COLUMN * m + 1 {
        // inner loop: step back towards y until every constrained passive entry is positive
        let mut guard = 0;
        while let Some(alpha) = (0..m)
            .filter(|&j| passive[j] && !free[j] && z[j] <= 0.0)
            .map(|j| y[j] / (y[j] - z[j]))
            .reduce(f64::min)
        {
            y += (&z - &y) * alpha;
            for j in 0..m {
                if passive[j] && !free[j] && y[j] <= 1e-15 * scale {
                    passive[j] = false;
                    y[j] = 0.0;
                }
            }
            z = solve(&passive);
            guard += 1;
            if guard > m {
                return None;
            }
        }
        y = z.clone();
        // the dual: the most promising constrained column not yet passive
        let w = a.transpose() * (g - a * &y);
        let next = (0..m)
            .filter(|&j| !passive[j])
            .max_by(|&i, &j| w[i].total_cmp(&w[j]));
        match next {
            Some(t) if w[t] > tol => {
                passive[t] = true;
                z = solve(&passive);
            }
            _ => return Some(y),
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::nonnegative_least_squares;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn a_consistent_system_with_a_negative_free_entry_is_solved_exactly() {
        // g = 2 a0 - 1 a1 + 0.5 a2, column 1 free
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0]);
        let g = a.clone() * DVector::from_vec(vec![2.0, -1.0, 0.5]);
        let y = nonnegative_least_squares(&a, &g, &[false, true, false]).unwrap();
        assert!(
            (&y - DVector::from_vec(vec![2.0, -1.0, 0.5])).amax() < 1e-12,
            "{y}"
        );
    }

    #[test]
    fn a_wrong_sign_is_clamped_at_zero_and_the_residual_is_the_projection() {
        // g = (1, -1): with y >= 0 on both unit columns the best fit is y = (1, 0)
        let a = DMatrix::identity(2, 2);
        let g = DVector::from_vec(vec![1.0, -1.0]);
        let y = nonnegative_least_squares(&a, &g, &[false, false]).unwrap();
        assert_eq!(y.as_slice(), &[1.0, 0.0]);
        // with the second column free it fits exactly
        let y = nonnegative_least_squares(&a, &g, &[false, true]).unwrap();
        assert!((y[1] + 1.0).abs() < 1e-14);
    }

    #[test]
    fn dependent_columns_have_a_nonnegative_fit_where_the_minimum_norm_one_is_not() {
        // columns a0 = (1, 0), a1 = (1, 1), a2 = (0, 1), a3 = (-1, 1) with g = (2, 0.5):
        // more columns than rows; the unconstrained minimum-norm solution A' (A A')^-1 g =
        // (2/3, 5/6, 1/6, -1/2) has a negative entry, the nonnegative fit 1.5 a0 + 0.5 a1
        // is exact
        let a = DMatrix::from_row_slice(2, 4, &[1.0, 1.0, 0.0, -1.0, 0.0, 1.0, 1.0, 1.0]);
        let g = DVector::from_vec(vec![2.0, 0.5]);
        let min_norm = a.clone().svd(true, true).solve(&g, 1e-14).unwrap();
        assert!(min_norm.iter().any(|&v| v < -1e-3), "{min_norm}");
        let y = nonnegative_least_squares(&a, &g, &[false; 4]).unwrap();
        assert!(y.iter().all(|&v| v >= 0.0), "{y}");
        assert!((&a * &y - &g).amax() < 1e-12, "{y}");
    }
}
