//! The step acceptance both SQPs share: backtracking on the l1 merit function
//! `phi = f + mu (sum |c_eq| + sum max(0, -c_in))` with an Armijo test, and second-order
//! corrections after a rejected full step (against the Maratos effect; Nocedal & Wright,
//! Numerical Optimization, 2nd ed., Sec. 15.4 and 18.3). Each correction starts from the
//! last corrected point, as IPOPT's do (Waechter & Biegler 2006, Sec. 2.4), while the merit
//! keeps falling: near a flat direction of the reduced Hessian the objective's decrease is
//! of the order of the constraints' curvature, and one correction may leave too much.
//!
//! The penalty `mu` follows one of the rules of [`crate::penalty`] (the dense SQP's by its
//! settings, the sparse SQP's the descent bound); the second-order step itself is each
//! solver's: the dense SQP re-solves its dense QP, the sparse one its factorised sparse QP.

/// How the step length shrinks after a rejected trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Shrink {
    /// `alpha / 2`.
    Halve,
    /// The minimiser of the quadratic through `phi(0)`, `phi'(0)` and `phi(alpha)`,
    /// safeguarded to `[alpha / 10, alpha / 2]` (Nocedal & Wright, Sec. 3.5).
    Interpolate,
}

/// The line search's constants.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Backtracking {
    /// Armijo constant (sufficient decrease `armijo * alpha * phi'(0)`).
    pub armijo: f64,
    /// Largest number of trials.
    pub max_trials: usize,
    /// The step after a rejected trial.
    pub shrink: Shrink,
    /// The factor on `alpha` after a trial point that could not be evaluated.
    pub on_failure: f64,
    /// Largest number of second-order corrections after a rejected full step.
    pub corrections: usize,
}

/// The merit function along the step: its value at the iterate, the reference value the
/// Armijo test compares with (the iterate's own, or the largest of the last few in a
/// non-monotone search), and its directional derivative `phi'(0)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MeritSlope {
    pub phi0: f64,
    pub phi_ref: f64,
    pub dd: f64,
}

/// What the line search asks for.
pub(crate) enum Ask<'a, P> {
    /// The point at step `alpha` (`None` where the problem cannot be evaluated there).
    Step(f64),
    /// The second-order correction from a rejected point (the full step, then the last
    /// correction), evaluated, if any.
    Correction(&'a P),
}

/// A trial point with its merit value.
pub(crate) struct Trial<P> {
    pub point: P,
    pub phi: f64,
}

impl Backtracking {
    /// Whether a trial at step `alpha` with merit `phi` is accepted: sufficient decrease
    /// against the reference, or, where the QP step is not a descent direction of the
    /// merit function (`phi'(0) >= 0`), any decrease.
    fn accepts(&self, m: &MeritSlope, alpha: f64, phi: f64) -> bool {
        phi <= m.phi_ref + self.armijo * alpha * m.dd.min(0.0) || (m.dd >= 0.0 && phi < m.phi0)
    }

    /// Backtrack from `alpha = 1`, asking `points` for the trial point at each step; after
    /// a rejected full step that could be evaluated, for up to `corrections` second-order
    /// corrected points, each from the one before while the merit falls, accepted by the
    /// full step's sufficient-decrease test. Returns the accepted point and the step length
    /// of the last trial.
    pub fn search<P>(
        &self,
        m: &MeritSlope,
        mut points: impl FnMut(Ask<'_, P>) -> Option<Trial<P>>,
    ) -> (Option<P>, f64) {
        let mut alpha = 1.0;
        for k in 0..self.max_trials {
            let Some(t) = points(Ask::Step(alpha)) else {
                alpha *= self.on_failure;
                continue;
            };
            if self.accepts(m, alpha, t.phi) {
                return (Some(t.point), alpha);
            }
            let phi = t.phi;
            if k == 0 {
                let (mut from, mut last) = (t.point, phi);
                for _ in 0..self.corrections {
                    let Some(c) = points(Ask::Correction(&from)) else {
                        break;
                    };
                    if c.phi <= m.phi_ref + self.armijo * m.dd.min(0.0) {
                        return (Some(c.point), alpha);
                    }
                    if c.phi.is_nan() || c.phi >= last {
                        break;
                    }
                    (from, last) = (c.point, c.phi);
                }
            }
            alpha = match self.shrink {
                Shrink::Halve => 0.5 * alpha,
                Shrink::Interpolate => {
                    let denom = phi - m.phi0 - alpha * m.dd;
                    let anew = if denom > 0.0 {
                        -0.5 * alpha * alpha * m.dd / denom
                    } else {
                        0.5 * alpha
                    };
                    anew.clamp(0.1 * alpha, 0.5 * alpha)
                }
            };
        }
        (None, alpha)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// phi(alpha) = (alpha - 0.3)^2 along a step with phi'(0) = -0.6.
    fn parabola(alpha: f64) -> Option<Trial<f64>> {
        Some(Trial {
            point: alpha,
            phi: (alpha - 0.3).powi(2),
        })
    }

    /// Trial points from `step`, corrections from `correction`.
    fn ask(
        step: impl Fn(f64) -> Option<Trial<f64>>,
        correction: impl Fn(&f64) -> Option<Trial<f64>>,
    ) -> impl FnMut(Ask<'_, f64>) -> Option<Trial<f64>> {
        move |a| match a {
            Ask::Step(alpha) => step(alpha),
            Ask::Correction(full) => correction(full),
        }
    }

    fn slope() -> MeritSlope {
        MeritSlope {
            phi0: 0.09,
            phi_ref: 0.09,
            dd: -0.6,
        }
    }

    #[test]
    fn interpolation_lands_on_the_minimiser_of_a_parabola() {
        let bt = Backtracking {
            armijo: 1e-4,
            max_trials: 10,
            shrink: Shrink::Interpolate,
            on_failure: 0.1,
            corrections: 1,
        };
        let (p, alpha) = bt.search(&slope(), ask(parabola, |_| None));
        assert!((alpha - 0.3).abs() < 1e-12, "{alpha}");
        assert_eq!(p, Some(alpha));
    }

    #[test]
    fn halving_and_failures_and_the_correction() {
        let bt = Backtracking {
            armijo: 1e-4,
            max_trials: 10,
            shrink: Shrink::Halve,
            on_failure: 0.1,
            corrections: 1,
        };
        // 1 rejected, 0.5 accepted
        assert_eq!(bt.search(&slope(), ask(parabola, |_| None)).1, 0.5);
        // a failed evaluation at 1 shrinks by 0.1 and the next trial is accepted
        let failing = |a: f64| if a == 1.0 { None } else { parabola(a) };
        assert_eq!(
            bt.search(&slope(), ask(failing, |_| None)),
            (Some(0.1), 0.1)
        );
        // a corrected point that decreases enough is taken after the rejected full step
        let corrected = |_: &f64| {
            Some(Trial {
                point: -1.0,
                phi: 0.0,
            })
        };
        assert_eq!(
            bt.search(&slope(), ask(parabola, corrected)),
            (Some(-1.0), 1.0)
        );
        // nothing acceptable
        let rising = |a: f64| {
            Some(Trial {
                point: a,
                phi: 1.0 + a,
            })
        };
        assert_eq!(bt.search(&slope(), ask(rising, |_| None)).0, None);
    }

    /// A correction that lowers the merit without enough decrease is corrected again (up to
    /// `corrections` times); one that raises it ends the corrections.
    #[test]
    fn corrections_iterate_while_the_merit_falls() {
        let bt = |corrections| Backtracking {
            armijo: 1e-4,
            max_trials: 10,
            shrink: Shrink::Halve,
            on_failure: 0.1,
            corrections,
        };
        // the full step's merit 0.49; each correction of a point p moves it to p - 10 with
        // merit 0.4, then 0.2, then 0.0 (only the last one enough)
        let merit = |p: f64| {
            [(1.0, 0.49), (-9.0, 0.4), (-19.0, 0.2)]
                .iter()
                .find(|e| e.0 == p)
                .map_or(0.0, |e| e.1)
        };
        let corrected = |p: &f64| {
            Some(Trial {
                point: p - 10.0,
                phi: merit(p - 10.0),
            })
        };
        assert_eq!(
            bt(3).search(&slope(), ask(parabola, corrected)),
            (Some(-29.0), 1.0)
        );
        // with fewer corrections the search backtracks (0.5 is accepted)
        assert_eq!(
            bt(2).search(&slope(), ask(parabola, corrected)),
            (Some(0.5), 0.5)
        );
        // a correction that raises the merit is not corrected again
        let rising = |p: &f64| {
            Some(Trial {
                point: p - 10.0,
                phi: if *p == 1.0 { 0.6 } else { 0.0 },
            })
        };
        assert_eq!(
            bt(3).search(&slope(), ask(parabola, rising)),
            (Some(0.5), 0.5)
        );
    }
}
