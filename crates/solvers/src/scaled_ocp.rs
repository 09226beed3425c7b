//! An optimal control problem in scaled units, so that a transcription of it is well
//! conditioned.
//!
//! With `x = S_x x~`, `u = S_u u~` and `t = s_t t~` (diagonal `S`), the problem
//! `min t_f, x' = f(x, u), psi(x(t_f)) = 0, g(x, u) >= 0` becomes
//! `min t~_f, dx~/dt~ = s_t S_x^-1 f(S_x x~, S_u u~), S_psi^-1 psi(S_x x~(t~_f)) = 0,
//! g(S_x x~, S_u u~) >= 0`: the collocation rows are those of the original problem divided
//! by the state scales, and with scales of the size the states actually take, every
//! variable and row of the transcription is of order one (the scaling GPOPS applies and
//! Betts's *Practical Methods for Optimal Control* recommends). The path constraints are
//! left as they are: the trait asks for them normalised already.
//!
//! [`ScaledOcp::solve`] takes the guess and returns the solution in the problem's own
//! units; only its KKT residuals are those of the scaled transcription.
use crate::argmin_sqp::SqpObservers;
use crate::{OptimalControlProblem, Pseudospectral, PseudospectralSolution, SolverError};
use flatness_core::Scalar;

/// The scales of [`ScaledOcp`]: the typical magnitudes of the states, controls, time and
/// final conditions, all positive.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpScaling {
    /// One per state.
    pub state: Vec<f64>,
    /// One per control.
    pub control: Vec<f64>,
    /// The time unit (the final time's typical size).
    pub time: f64,
    /// One per final condition.
    pub final_conditions: Vec<f64>,
}

/// `problem` in the units of an [`OcpScaling`].
#[derive(Debug, Clone)]
pub struct ScaledOcp<'a, P> {
    problem: &'a P,
    scaling: OcpScaling,
}

fn divided(v: &[f64], s: &[f64]) -> Vec<f64> {
    v.iter().zip(s).map(|(a, b)| a / b).collect()
}

fn multiplied(v: &[f64], s: &[f64]) -> Vec<f64> {
    v.iter().zip(s).map(|(a, b)| a * b).collect()
}

fn to_original<T: Scalar>(v: &[T], s: &[f64]) -> Vec<T> {
    v.iter().zip(s).map(|(a, b)| *a * T::cst(*b)).collect()
}

impl<'a, P: OptimalControlProblem> ScaledOcp<'a, P> {
    /// The problem in scaled units. Fails, naming the field, when a scale is not positive
    /// and finite or a field's length is not the problem's dimension.
    pub fn new(problem: &'a P, scaling: OcpScaling) -> Result<Self, SolverError> {
        let check = |name: &str, v: &[f64], n: usize| {
            if v.len() != n {
                return Err(SolverError::Invalid(format!(
                    "OcpScaling::{name}: {} scales for dimension {n}",
                    v.len()
                )));
            }
            match v.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
                Some(s) => Err(SolverError::Invalid(format!(
                    "OcpScaling::{name}: scales must be positive and finite, got {s}"
                ))),
                None => Ok(()),
            }
        };
        check("state", &scaling.state, problem.state_dim())?;
        check("control", &scaling.control, problem.control_dim())?;
        check("time", &[scaling.time], 1)?;
        check(
            "final_conditions",
            &scaling.final_conditions,
            problem.final_dim(),
        )?;
        Ok(Self { problem, scaling })
    }

    /// The scales.
    pub fn scaling(&self) -> &OcpScaling {
        &self.scaling
    }

    /// Solve by `method` ([`Pseudospectral::solve_continued`] on the scaled problem, with
    /// mesh continuation from `coarse` nodes), from a guess and to a solution in the
    /// problem's own units: states, controls, times, costates and final multipliers are
    /// converted back (`lambda = s_t lambda~ / s_x`, `nu = s_t nu~ / s_psi`, from the
    /// scaled Lagrangian times `s_t`); the KKT residuals are the scaled transcription's.
    pub fn solve(
        &self,
        method: &Pseudospectral,
        tf: f64,
        state: &dyn Fn(f64) -> Vec<f64>,
        control: &dyn Fn(f64) -> Vec<f64>,
        coarse: Option<usize>,
        observers: &SqpObservers,
    ) -> Result<PseudospectralSolution, SolverError> {
        let s = &self.scaling;
        let scaled_state = |t: f64| divided(&state(t * s.time), &s.state);
        let scaled_control = |t: f64| divided(&control(t * s.time), &s.control);
        let r = method.solve_continued(
            self,
            tf / s.time,
            &scaled_state,
            &scaled_control,
            coarse,
            observers,
        )?;
        Ok(self.unscaled(r))
    }

    /// A solution of the scaled problem in the problem's own units.
    fn unscaled(&self, mut r: PseudospectralSolution) -> PseudospectralSolution {
        let s = &self.scaling;
        r.tf *= s.time;
        let tr = &mut r.trajectory;
        tr.tf *= s.time;
        for t in &mut tr.node_t {
            *t *= s.time;
        }
        for x in tr.node_states.iter_mut().chain(&mut tr.support_states) {
            *x = multiplied(x, &s.state);
        }
        tr.final_state = multiplied(&tr.final_state, &s.state);
        for u in &mut tr.node_controls {
            *u = multiplied(u, &s.control);
        }
        tr.control_lower = multiplied(&tr.control_lower, &s.control);
        tr.control_upper = multiplied(&tr.control_upper, &s.control);
        for l in &mut r.costates {
            for (v, sx) in l.iter_mut().zip(&s.state) {
                *v *= s.time / sx;
            }
        }
        for (v, sf) in r.final_multipliers.iter_mut().zip(&s.final_conditions) {
            *v *= s.time / sf;
        }
        r
    }
}

impl<P: OptimalControlProblem> OptimalControlProblem for ScaledOcp<'_, P> {
    fn state_dim(&self) -> usize {
        self.problem.state_dim()
    }
    fn control_dim(&self) -> usize {
        self.problem.control_dim()
    }
    /// `dx~/dt~ = s_t S_x^-1 f(S_x x~, S_u u~)`.
    fn dynamics<T: Scalar>(&self, x: &[T], u: &[T], dx: &mut [T]) {
        let s = &self.scaling;
        let (x, u) = (to_original(x, &s.state), to_original(u, &s.control));
        self.problem.dynamics(&x, &u, dx);
        for (d, sx) in dx.iter_mut().zip(&s.state) {
            *d *= T::cst(s.time / sx);
        }
    }
    fn control_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.problem.control_bounds();
        let c = &self.scaling.control;
        (divided(&lo, c), divided(&hi, c))
    }
    fn state_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.problem.state_bounds();
        let x = &self.scaling.state;
        (divided(&lo, x), divided(&hi, x))
    }
    fn initial_state(&self) -> Vec<f64> {
        divided(&self.problem.initial_state(), &self.scaling.state)
    }
    fn final_state(&self) -> Vec<f64> {
        divided(&self.problem.final_state(), &self.scaling.state)
    }
    fn final_dim(&self) -> usize {
        self.problem.final_dim()
    }
    /// `S_psi^-1 psi(S_x x~)`.
    fn final_residual<T: Scalar>(&self, x: &[T], r: &mut [T]) {
        let s = &self.scaling;
        self.problem.final_residual(&to_original(x, &s.state), r);
        for (v, sf) in r.iter_mut().zip(&s.final_conditions) {
            *v *= T::cst(1.0 / sf);
        }
    }
    fn path_dim(&self) -> usize {
        self.problem.path_dim()
    }
    fn path<T: Scalar>(&self, x: &[T], u: &[T], g: &mut [T]) {
        let s = &self.scaling;
        self.problem
            .path(&to_original(x, &s.state), &to_original(u, &s.control), g);
    }
    fn final_time_bounds(&self) -> (f64, f64) {
        let (lo, hi) = self.problem.final_time_bounds();
        (lo / self.scaling.time, hi / self.scaling.time)
    }
    fn state_names(&self) -> Vec<String> {
        self.problem.state_names()
    }
    fn control_names(&self) -> Vec<String> {
        self.problem.control_names()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pseudospectral::tests::DoubleIntegrator;

    /// Scales far from one, so that every conversion factor shows.
    fn scales() -> OcpScaling {
        OcpScaling {
            state: vec![5.0, 0.2],
            control: vec![0.5],
            time: 4.0,
            final_conditions: vec![5.0, 0.2],
        }
    }

    #[test]
    fn scaled_and_plain_solves_agree_in_the_problem_units() {
        // rest to rest over 1 with |u| <= 1: t_f = 2
        let p = DoubleIntegrator;
        let guess_x = |t: f64| vec![t / 2.5, 0.4];
        let guess_u = |t: f64| vec![if t < 1.25 { 0.5 } else { -0.5 }];
        let ps = Pseudospectral::gauss(20);
        let plain = ps
            .solve(&p, 2.5, &guess_x, &guess_u, &SqpObservers::new())
            .unwrap();
        let scaled = ScaledOcp::new(&p, scales()).unwrap();
        let r = scaled
            .solve(&ps, 2.5, &guess_x, &guess_u, None, &SqpObservers::new())
            .unwrap();
        assert!(plain.status.is_converged() && r.status.is_converged());
        assert!(
            (r.tf - plain.tf).abs() < 1e-6 * plain.tf,
            "{} {}",
            r.tf,
            plain.tf
        );
        let t = 0.3 * r.tf;
        for (a, b) in r.trajectory.state(t).iter().zip(plain.trajectory.state(t)) {
            assert!((a - b).abs() < 1e-5, "{a} {b}");
        }
        // costates and final multipliers back in the problem's units: with every control at
        // a bound the transcription's multipliers are only loosely determined, so the two
        // solves agree to about 1e-3, while a missing factor s_t / s_x or s_t / s_psi (0.8
        // or 20 here) would be off by a fifth or more
        let mut worst = 0.0f64;
        for (a, b) in r.costates.iter().flatten().chain(&r.final_multipliers).zip(
            plain
                .costates
                .iter()
                .flatten()
                .chain(&plain.final_multipliers),
        ) {
            worst = worst.max((a - b).abs() / (1e-3 + b.abs()));
        }
        assert!(worst < 1e-2, "{worst}");
    }

    #[test]
    fn scales_are_checked_by_field() {
        let p = DoubleIntegrator;
        let good = scales();
        assert!(ScaledOcp::new(&p, good.clone()).is_ok());
        let err = |s: OcpScaling| ScaledOcp::new(&p, s).unwrap_err().to_string();
        assert!(err(OcpScaling {
            state: vec![1.0],
            ..good.clone()
        })
        .contains("OcpScaling::state"));
        assert!(err(OcpScaling {
            time: 0.0,
            ..good.clone()
        })
        .contains("OcpScaling::time"));
        assert!(err(OcpScaling {
            final_conditions: vec![1.0, f64::NAN],
            ..good
        })
        .contains("OcpScaling::final_conditions"));
    }
}
