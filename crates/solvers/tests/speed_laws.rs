//! The planner with the Bernstein and B-spline speed laws on a problem whose optimum is
//! known: a unit mass on a line, rest to rest over a unit distance, `|u| <= 1`, along the
//! fixed cubic `x = 3 tau^2 - 2 tau^3`. Every monotone timing of a one-dimensional path is
//! admissible, so the optimum is the bang-bang `t_f = 2`, and only the speed law decides
//! how close a plan comes.
use flatness_core::problem::{FlatProblem, Hints};
use flatness_core::{CoreError, Scalar, SpeedLaw, SpeedLawKind, SpeedProfile};
use solvers::idvd::{plan, Plan, PlanSettings};

struct Line;

impl FlatProblem for Line {
    type Curves<T: Scalar> = ();
    type Point = ();
    fn boundary_len(&self) -> usize {
        0
    }
    fn curves<T: Scalar>(&self, _b: &[T], _law: &SpeedProfile<T>) -> Result<(), CoreError> {
        Ok(())
    }
    fn point(&self, _tau: f64) {}
    fn n_series(&self) -> usize {
        2
    }
    fn n_control_series(&self) -> usize {
        2
    }
    fn slacks<T: Scalar>(
        &self,
        c: &(),
        p: &(),
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        let mut u = [T::zero()];
        self.controls(c, p, tau, lam, &mut u)?;
        out[0] = T::one() - u[0];
        out[1] = T::one() + u[0];
        Ok(())
    }
    fn n_controls(&self) -> usize {
        1
    }
    fn controls<T: Scalar>(
        &self,
        _c: &(),
        _p: &(),
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        // u = x_tt = lambda^2 x'' + lambda lambda' x'
        let (x1, x2) = (6.0 * tau - 6.0 * tau * tau, 6.0 - 12.0 * tau);
        out[0] = lam[0] * lam[0] * T::cst(x2) + lam[0] * lam[1] * T::cst(x1);
        Ok(())
    }
    fn hints(&self) -> Hints {
        Hints {
            speed: 0.5,
            speed_scale: 0.5,
            boundary_scale: vec![],
            start_amplitude: vec![],
            symmetric_start: false,
            dense_intervals: 100,
        }
    }
}

fn solve(law: SpeedLawKind) -> Plan {
    let s = PlanSettings {
        points: 100,
        speed_law: law,
        ..PlanSettings::default()
    };
    plan(&Line, &s).unwrap()
}

#[test]
fn richer_laws_approach_the_bang_bang_time() {
    let quadratic = solve(SpeedLawKind::Eq36);
    assert!(quadratic.status.is_converged());
    for law in [
        SpeedLawKind::Bernstein { degree: 6 },
        SpeedLawKind::BSpline {
            degree: 3,
            pieces: 8,
        },
        SpeedLawKind::BSpline {
            degree: 2,
            pieces: 12,
        },
    ] {
        let p = solve(law);
        eprintln!(
            "{law:?}: {:?} t_f {} (quadratic {})",
            p.status, p.tf, quadratic.tf
        );
        assert!(p.status.is_converged(), "{law:?}: {:?}", p.status);
        assert!(p.dense_violation <= 1e-7, "{law:?}: {}", p.dense_violation);
        assert!(
            p.tf >= 2.0 - 1e-9 && p.tf <= quadratic.tf + 1e-9,
            "{law:?}: {}",
            p.tf
        );
        // positivity on a dense grid
        let profile = law.profile(p.speed_params());
        assert!(profile.min_on_unit().0 > 0.0);
        assert!((law.final_time(p.speed_params()) - p.tf).abs() < 1e-12);
    }
}
