//! Slews under the Bernstein and B-spline speed laws: the paper's Table 2 maneuver planned,
//! flown forward to its target, never slower than the free quadratic it starts from, and the
//! embedded quadratic reproducing the quadratic plan's torques exactly.
use attitude::slew::{solve, Maneuver, SlewProblem, SlewSettings};
use attitude::{RigidBody, TorqueBounds};
use flatness_core::problem::FlatProblem;
use flatness_core::{SpeedLaw, SpeedLawKind};

fn table2() -> Maneuver {
    Maneuver::new(
        RigidBody::principal([1.0, 1.0, 1.0]).unwrap(),
        TorqueBounds::symmetric([1.0; 3]).unwrap(),
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap()
}

fn settings(order: usize, speed_law: SpeedLawKind) -> SlewSettings {
    SlewSettings {
        order,
        speed_law,
        ..SlewSettings::default()
    }
}

#[test]
fn richer_laws_fly_to_the_target_and_are_never_slower() {
    let m = table2();
    for order in [5, 7] {
        let quadratic = solve(&m, &settings(order, SpeedLawKind::Eq36)).unwrap();
        assert!(quadratic.status.is_converged());
        for law in [
            SpeedLawKind::BSpline {
                degree: 3,
                pieces: 8,
            },
            SpeedLawKind::Bernstein { degree: 6 },
        ] {
            let s = solve(&m, &settings(order, law)).unwrap();
            assert!(s.status.is_converged(), "{order} {law:?}: {:?}", s.status);
            let check = s.verify().unwrap();
            assert!(check.passed, "{order} {law:?}: {check:?}");
            assert!(
                s.tf <= quadratic.tf * (1.0 + 1e-9),
                "{order} {law:?}: {} > {}",
                s.tf,
                quadratic.tf
            );
            // positivity on a dense grid, and the reported t_f is the law's
            let profile = law.profile(&s.speed_params);
            assert!(profile.min_on_unit().0 > 0.0, "{law:?}");
            for i in 0..=2000 {
                assert!(profile.jet(i as f64 / 2000.0)[0] > 0.0);
            }
            assert!((law.final_time(&s.speed_params) - s.tf).abs() < 1e-12);
        }
    }
}

#[test]
fn the_embedded_quadratic_reproduces_the_quadratic_plan() {
    let m = table2();
    let q = solve(&m, &settings(7, SpeedLawKind::Eq36)).unwrap();
    let problem = SlewProblem::new(&m, 7).unwrap();
    let nb = problem.boundary_len();
    let boundary = &q.decision[..nb];
    let quad = SpeedLawKind::Eq36.profile(&q.speed_params);
    let c_quad = problem.curves(boundary, &quad).unwrap();
    let poly = SpeedLawKind::Eq36.quadratic(&q.speed_params).unwrap();
    for law in [
        SpeedLawKind::BSpline {
            degree: 3,
            pieces: 8,
        },
        SpeedLawKind::BSpline {
            degree: 2,
            pieces: 5,
        },
        SpeedLawKind::Bernstein { degree: 9 },
    ] {
        let p = law.from_quadratic(poly).unwrap();
        let rich = law.profile(&p);
        let c_rich = problem.curves(boundary, &rich).unwrap();
        assert!((rich.final_time() - quad.final_time()).abs() < 1e-12);
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        for i in 0..=100 {
            let tau = i as f64 / 100.0;
            let point = problem.point(tau);
            problem
                .controls(&c_quad, &point, tau, quad.jet(tau), &mut a)
                .unwrap();
            problem
                .controls(&c_rich, &point, tau, rich.jet(tau), &mut b)
                .unwrap();
            for k in 0..3 {
                assert!(
                    (a[k] - b[k]).abs() < 1e-12,
                    "{law:?} tau {tau}: {a:?} vs {b:?}"
                );
            }
            assert!((rich.time(tau) - quad.time(tau)).abs() < 1e-12);
        }
    }
}
