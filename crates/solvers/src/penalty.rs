//! The penalty `mu` of the l1 merit function `f + mu |c|_1` that the SQPs' line searches
//! accept steps by (Nocedal & Wright, Numerical Optimization, 2nd ed., Sec. 15.4 and 18.3).
use serde::{Deserialize, Serialize};

/// Largest constraint violation at which [`descent_bound`] keeps the penalty above the
/// multipliers.
const EXACT_PENALTY_VIOLATION: f64 = 1e-6;

/// How the dense SQP ([`crate::Sqp`]) sets the l1 merit's penalty each iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PenaltyRule {
    /// Raised to `1.5 max|y|` whenever it is below `1.1 max|y|` (the QP's multipliers), never
    /// lowered: the merit stays exact once the multipliers settle, also at degenerate points
    /// with more active rows than variables, but a multiplier spike of an early iteration
    /// holds the penalty high, and steps that trade a little feasibility for objective are
    /// then cut short.
    #[default]
    Monotone,
    /// The smallest penalty that makes the QP step a descent direction with margin
    /// (Nocedal & Wright, Eq. 18.36), halving at most per iteration, and above `1.1 max|y|`
    /// once the iterate is feasible to 1e-6 (as the sparse SQP's).
    DescentBound,
}

/// [`PenaltyRule::Monotone`]: the penalty after `mu` for multipliers up to `y_max`.
pub(crate) fn monotone(mu: f64, y_max: f64) -> f64 {
    if mu < 1.1 * y_max {
        1.5 * y_max
    } else {
        mu
    }
}

/// [`PenaltyRule::DescentBound`]: the penalty for a QP step of directional derivative `gd`
/// and curvature `dpd`, from the previous penalty `mu`, where the step predicts the l1
/// violation `v1` to vanish, at a point whose largest violation is `v_inf`, the QP's
/// constraint multipliers at most `y_max` in magnitude.
///
/// Nocedal & Wright (18.36): the smallest penalty for which the step is a descent direction
/// with margin is `(g'd + d'Pd/2) / ((1 - 0.5) |c|_1)`; the penalty follows it each
/// iteration (halving at most, not only increasing), so early multiplier spikes do not
/// freeze the steps. Below the multipliers, though, the merit is not exact (Nocedal &
/// Wright, Theorem 17.3: a KKT point minimises it for `mu > |y|_inf`), and where the
/// objective is flat along some direction (a singular arc) its minimisers lie off the
/// constraints: a nearly feasible iterate then trades feasibility for objective and the
/// solve wanders. So once the violation is below [`EXACT_PENALTY_VIOLATION`], the penalty is
/// also kept at `1.1 |y|_inf`.
pub(crate) fn descent_bound(mu: f64, gd: f64, dpd: f64, v1: f64, v_inf: f64, y_max: f64) -> f64 {
    let mut mu = mu;
    if v1 > 0.0 {
        let need = (gd + 0.5 * dpd.max(0.0)) / (0.5 * v1);
        // 1 % above the bound; where the bound is lower, the penalty falls by half at most
        let floor = if need > mu { 0.0 } else { 0.5 * mu };
        mu = (1.01 * need).max(1e-6).max(floor);
    }
    if v_inf <= EXACT_PENALTY_VIOLATION {
        mu = mu.max(1.1 * y_max);
    }
    mu
}

#[cfg(test)]
mod tests {
    use super::{descent_bound, monotone};

    /// The descent bound's penalty may fall below the multipliers far from feasibility, but
    /// not once the iterate is nearly feasible (the exact penalty).
    #[test]
    fn the_descent_bound_is_exact_near_feasibility() {
        // a step that needs a small penalty (g'd = -1e-3, |c|_1 = 1e-2), multipliers up to 5
        let far = descent_bound(4.0, -1e-3, 0.0, 1e-2, 1e-2, 5.0);
        assert_eq!(far, 2.0, "halved from 4, below the multipliers");
        let near = descent_bound(4.0, -1e-3, 0.0, 1e-8, 1e-8, 5.0);
        assert!((near - 5.5).abs() < 1e-12, "{near}");
        // a step that needs more than either
        let need = (1.0 + 0.5 * 2.0) / (0.5 * 1e-8);
        let steep = descent_bound(4.0, 1.0, 2.0, 1e-8, 1e-8, 5.0);
        assert!((steep - 1.01 * need).abs() < 1e-6 * need, "{steep}");
        // at a feasible point the descent bound is void, the multipliers still count
        assert!((descent_bound(1.0, -1.0, 0.0, 0.0, 0.0, 5.0) - 5.5).abs() < 1e-12);
    }

    /// The monotone penalty only rises: a spike of the multipliers stays in it.
    #[test]
    fn the_monotone_penalty_never_falls() {
        assert_eq!(monotone(1.0, 10.0), 15.0, "raised to 1.5 max|y|");
        assert_eq!(monotone(15.0, 1.0), 15.0, "kept after the multipliers fall");
        assert_eq!(monotone(10.5, 10.0), 15.0, "below 1.1 max|y|: raised");
        assert_eq!(monotone(11.5, 10.0), 11.5, "within the margin: kept");
    }
}
