use idvd::attitude::slew::{Layout, Maneuver, SlewNlp};
use idvd::attitude::{RigidBody, TorqueBounds};
use idvd::core::trajectory::linspace;
use idvd::core::SpeedLawKind;
use idvd::solvers::{Sqp, SqpSettings};
use std::time::Instant;

fn main() {
    let m = Maneuver::new(
        RigidBody::principal([1.0, 1.0, 1.0]).unwrap(),
        TorqueBounds::symmetric([1.0; 3]).unwrap(),
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap();
    let order: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5);
    let layout = Layout::new(order, SpeedLawKind::Eq20, &[]).unwrap();
    let starts = idvd::attitude::slew::starts(&m, &layout, 16, 1, true).unwrap();
    let only: Option<usize> = std::env::args().nth(2).and_then(|a| a.parse().ok());
    for (i, x0) in starts.iter().enumerate() {
        if only.is_some_and(|o| o != i) {
            continue;
        }
        let mut nlp = SlewNlp::new(&m, &layout, linspace(100));
        let t = Instant::now();
        let mut log = |it: &idvd::solvers::Iteration| {
            if false {
                println!(
                    "  {} f {:.10} stat {:.2e} feas {:.2e} compl {:.2e} step {:.2e} w {}",
                    it.k,
                    it.f,
                    it.kkt.stationarity,
                    it.kkt.feasibility,
                    it.kkt.complementarity,
                    it.step,
                    it.working
                )
            }
        };
        let r = Sqp::new(SqpSettings::default().max_iter(300).tol(1e-9)).solve(
            &mut nlp,
            x0,
            Some(&mut log),
        );
        println!(
            "start {i}: tf {:.5} {:?} it {} evals {} jac {} {:.2} ms",
            r.f,
            r.status,
            r.iterations,
            r.evaluations,
            r.jacobians,
            t.elapsed().as_secs_f64() * 1e3
        );
    }
}
