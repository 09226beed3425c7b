//! The quadrotor of `examples/quadrotor.rs` (a model written outside the crates, with public
//! items only): it plans, and its planned thrust and torques flown forward reach the end
//! state; every input within its bound on a dense grid.
#[path = "../examples/quadrotor.rs"]
#[allow(dead_code)]
mod quadrotor;

use idvd::core::SpeedLawKind;
use quadrotor::{example_move, fly, plan_move, plan_move_with_law, rotate, time_jet};

#[test]
fn the_quadrotor_plans_and_flies_to_its_end_state() {
    let m = example_move();
    let p = plan_move(&m, 30).unwrap();
    assert!(p.status.is_converged(), "{:?}", p.status);
    assert!(p.dense_violation <= 1e-7, "{}", p.dense_violation);
    let x = fly(&m, &p).unwrap();
    let scale = 10.0;
    for i in 0..3 {
        assert!(
            (x[i] - m.end[i]).abs() <= 1e-6 * scale,
            "position {i}: {}",
            x[i]
        );
        assert!(x[3 + i].abs() <= 1e-6, "velocity {i}: {}", x[3 + i]);
        assert!(x[10 + i].abs() <= 1e-6, "rate {i}: {}", x[10 + i]);
    }
    // hover at the end with the final yaw: body x along (cos psi, sin psi, 0)
    let q = [x[6], x[7], x[8], x[9]];
    let xb = rotate(q, [1.0, 0.0, 0.0]);
    let zb = rotate(q, [0.0, 0.0, 1.0]);
    let psi = m.end[3];
    assert!(
        (xb[0] - psi.cos()).abs() < 1e-6 && (xb[1] - psi.sin()).abs() < 1e-6,
        "{xb:?}"
    );
    assert!((zb[2] - 1.0).abs() < 1e-9, "{zb:?}");
    // every input within its bound on a dense grid
    let v = &m.vehicle;
    for k in 0..=2000 {
        let u = v.inputs(&time_jet(&m, &p, k as f64 / 2000.0)).unwrap();
        let tol = 1e-6;
        assert!(u.thrust <= v.thrust.1 * (1.0 + tol) && u.thrust >= v.thrust.0 * (1.0 - tol));
        assert!(u.z_b[2] >= v.tilt_max.cos() - tol);
        for i in 0..3 {
            assert!(
                u.omega[i].abs() <= v.rate_max * (1.0 + tol),
                "rate {i} at {k}"
            );
            assert!(
                u.torque[i].abs() <= v.torque_max[i] * (1.0 + tol),
                "torque {i} at {k}"
            );
        }
    }
}

/// Under a cubic B-spline speed law (whose third derivative is not zero: the snap, and with
/// it the torques, depend on it) the quadrotor still flies to its end state, no later than
/// under the free quadratic it starts from.
#[test]
fn the_quadrotor_flies_under_a_b_spline_law() {
    let m = example_move();
    let quadratic = plan_move_with_law(&m, 30, SpeedLawKind::Eq36).unwrap();
    let law = SpeedLawKind::BSpline {
        degree: 3,
        pieces: 4,
    };
    let p = plan_move_with_law(&m, 30, law).unwrap();
    assert!(p.status.is_converged(), "{:?}", p.status);
    assert!(p.dense_violation <= 1e-7, "{}", p.dense_violation);
    assert!(
        p.tf <= quadratic.tf * (1.0 + 1e-9),
        "{} > {}",
        p.tf,
        quadratic.tf
    );
    let x = fly(&m, &p).unwrap();
    for i in 0..3 {
        assert!((x[i] - m.end[i]).abs() <= 1e-5, "position {i}: {}", x[i]);
        assert!(x[3 + i].abs() <= 1e-6, "velocity {i}: {}", x[3 + i]);
        assert!(x[10 + i].abs() <= 1e-6, "rate {i}: {}", x[10 + i]);
    }
    eprintln!("t_f {} (quadratic {})", p.tf, quadratic.tf);
}
