//! Helpers shared by the end-to-end tests.
use idvd::attitude::RigidBody;
use idvd::core::integrate::{integrate, Tolerances};
use idvd::core::Trajectory;

/// Integrate Euler's equations and the kinematics from the first sample under the
/// piecewise-linear interpolation of the sampled torque; the state `[q, omega]` at `t_f`.
pub fn integrate_samples(body: &RigidBody, tr: &Trajectory) -> Vec<f64> {
    let torque = |t: f64| {
        let i = tr.t.partition_point(|&x| x <= t).clamp(1, tr.t.len() - 1);
        let (t0, t1) = (tr.t[i - 1], tr.t[i]);
        let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        [0, 1, 2].map(|k| tr.controls[i - 1][k] * (1.0 - s) + tr.controls[i][k] * s)
    };
    let mut x = tr.states[0][..7].to_vec();
    let tol = Tolerances {
        rtol: 1e-11,
        atol: 1e-11,
        max_steps: 100_000,
    };
    for w in tr.t.windows(2) {
        x = integrate(
            |t, x, dx| body.state_derivative(x, torque(t), dx),
            w[0],
            &x,
            w[1],
            tol,
        )
        .unwrap();
    }
    x
}
