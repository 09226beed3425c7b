//! End-to-end checks of the generic pipeline through the facade crate.
use idvd::attitude::boundary::{match_boundary, BoundaryCondition};
use idvd::attitude::{Quat, RigidBody};
use idvd::core::speed_law::Eq20;
use idvd::core::trajectory::{linspace, sample};
use idvd::core::{SpeedLaw, Trajectory};

mod common;

fn track_to_track() -> (Trajectory, RigidBody, Quat<f64>, [f64; 3], [f64; 5]) {
    let p = [0.2, 0.05, 0.1, 0.15, 0.02];
    let h = std::f64::consts::FRAC_PI_4;
    let qf = Quat::new(0.0, 0.0, h.sin(), h.cos());
    let wf = [-0.1, -0.1, -0.1];
    let start = BoundaryCondition {
        q: Quat::identity(),
        rates: vec![[0.1; 3], [0.0; 3], [0.0; 3]],
    };
    let end = BoundaryCondition {
        q: qf,
        rates: vec![wf, [0.0; 3], [0.0; 3]],
    };
    let curve = match_boundary(
        7,
        &start,
        &end,
        &Eq20.taylor(&p, 0.0, 3),
        &Eq20.taylor(&p, 1.0, 3),
    )
    .unwrap();
    let body = RigidBody::principal([3.0, 1.0, 2.0]).unwrap();
    let tr = sample(&curve, &Eq20, &p, &body, &linspace(2001)).unwrap();
    (tr, body, qf, wf, p)
}

#[test]
fn sampled_controls_drive_the_body_to_the_target() {
    // Independent check from the samples alone: integrate Euler's equations under the
    // piecewise-linear interpolation of the sampled torque.
    let (tr, body, qf, wf, p) = track_to_track();
    assert!((tr.final_time() - Eq20.final_time(&p)).abs() < 1e-12);
    let x = common::integrate_samples(&body, &tr);
    let q = Quat::new(x[0], x[1], x[2], x[3]);
    let err_deg = 2.0 * (q.dot(&qf).abs().min(1.0)).acos().to_degrees();
    assert!(err_deg < 0.01, "attitude error {err_deg} deg");
    for k in 0..3 {
        assert!(
            (x[4 + k] - wf[k]).abs() < 1e-4,
            "rate error {}",
            x[4 + k] - wf[k]
        );
    }
}

#[test]
fn trajectory_serde_and_csv() {
    let (tr, ..) = track_to_track();
    let json = serde_json::to_string(&tr).unwrap();
    let back: Trajectory = serde_json::from_str(&json).unwrap();
    assert!(back == tr, "JSON round trip changed the trajectory");
    let csv = tr.to_csv();
    let header = csv.lines().next().unwrap();
    assert_eq!(
        header,
        "t,tau,lambda,q1,q2,q3,q4,wx,wy,wz,ax,ay,az,Tx,Ty,Tz"
    );
    assert_eq!(csv.lines().count(), tr.len() + 1);
}
