//! Property tests of the attitude flat output: hand-derived derivatives against num-dual,
//! unit norm, boundary matching, and an inverse-dynamics round trip by forward integration.
use attitude::boundary::{match_boundary, BoundaryCondition};
use attitude::eigenaxis::eigenaxis_time;
use attitude::exp_log::exp;
use attitude::{body_rates, EigenaxisSlew, Quat, QuatBezier, RigidBody, TorqueBounds};
use flatness_core::integrate::{integrate, Tolerances};
use flatness_core::speed_law::{Eq20, Eq36};
use flatness_core::time_map::virtual_to_time;
use flatness_core::{InverseDynamics, SpeedLaw};
use num_dual::{third_derivative, Dual3_64};
use proptest::prelude::*;
use std::f64::consts::PI;

fn unit_from(v: [f64; 4]) -> Quat<f64> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    Quat::new(v[0] / n, v[1] / n, v[2] / n, v[3] / n)
}

fn vec3() -> impl Strategy<Value = [f64; 3]> {
    prop::array::uniform3(-1.5f64..1.5)
}

fn rel_close(a: Quat<f64>, b: Quat<f64>, tol: f64) -> bool {
    let scale = 1.0 + b.norm_sq().sqrt();
    (a - b).norm_sq().sqrt() <= tol * scale
}

fn check_against_num_dual(curve: &QuatBezier<f64>, tau: f64) -> Result<(), TestCaseError> {
    let jet = curve.jet(tau, 3);
    let lifted: QuatBezier<Dual3_64> = curve.lift();
    let comps: Vec<(f64, f64, f64, f64)> = (0..4)
        .map(|c| third_derivative(|s: Dual3_64| lifted.value(s).to_array()[c], tau))
        .collect();
    for k in 0..4 {
        let ad = Quat::new(
            [comps[0].0, comps[0].1, comps[0].2, comps[0].3][k],
            [comps[1].0, comps[1].1, comps[1].2, comps[1].3][k],
            [comps[2].0, comps[2].1, comps[2].2, comps[2].3][k],
            [comps[3].0, comps[3].1, comps[3].2, comps[3].3][k],
        );
        prop_assert!(
            rel_close(jet.d[k], ad, 1e-10),
            "order {k} at tau {tau}: {:?} vs {:?}",
            jet.d[k],
            ad
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn derivatives_match_num_dual(
        n in prop::sample::select(vec![3usize, 5, 7, 9, 11]),
        q0 in prop::array::uniform4(-1.0f64..1.0),
        omegas in prop::collection::vec(vec3(), 11),
        zero_at in 0usize..12,
        tau in prop_oneof![Just(0.0), Just(1.0), 0.0f64..1.0],
    ) {
        prop_assume!(q0.iter().map(|x| x * x).sum::<f64>() > 1e-2);
        let mut w: Vec<[f64; 3]> = omegas[..n].to_vec();
        if zero_at < n { w[zero_at] = [0.0; 3]; } // a factor through the zero rotation
        let curve = QuatBezier::new(unit_from(q0), w).unwrap();
        check_against_num_dual(&curve, tau)?;
        let q = curve.jet(tau, 0).d[0];
        prop_assert!((q.norm_sq().sqrt() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn matched_curve_meets_every_boundary_condition(
        order in prop::sample::select(vec![3usize, 5, 7, 9]),
        q0 in prop::array::uniform4(-1.0f64..1.0),
        qf in prop::array::uniform4(-1.0f64..1.0),
        rates0 in prop::collection::vec(prop::array::uniform3(-0.3f64..0.3), 4),
        ratesf in prop::collection::vec(prop::array::uniform3(-0.3f64..0.3), 4),
        lam in (0.2f64..1.0, -0.3f64..0.3, -0.3f64..0.3),
    ) {
        prop_assume!(q0.iter().map(|x| x * x).sum::<f64>() > 1e-2 && qf.iter().map(|x| x * x).sum::<f64>() > 1e-2);
        let (q0, mut qf) = (unit_from(q0), unit_from(qf));
        if q0.dot(&qf) < 0.0 { qf = -qf; }
        let p = [lam.0, lam.1, lam.2];
        prop_assume!(Eq36.check(&p).is_ok() && Eq36.min_on_unit(&p).0 > 0.05);
        let k = (order - 1) / 2;
        let start = BoundaryCondition { q: q0, rates: rates0[..k].to_vec() };
        let end = BoundaryCondition { q: qf, rates: ratesf[..k].to_vec() };
        let curve = match_boundary(order, &start, &end, &Eq36.taylor(&p, 0.0, k), &Eq36.taylor(&p, 1.0, k)).unwrap();
        prop_assert!(rel_close(curve.value(0.0), q0, 1e-12));
        prop_assert!(rel_close(curve.value(1.0), qf, 1e-10), "{:?} vs {:?}", curve.value(1.0), qf);
        // rate, acceleration and jerk at both ends (orders up to 3 carried by the jet)
        for (tau, bc) in [(0.0, &start), (1.0, &end)] {
            let y = virtual_to_time(&curve.jet(tau, 3), Eq36.lambda(&p, tau));
            let r = body_rates(&y);
            let got = [r.omega, r.alpha, r.jerk];
            for (j, want) in bc.rates.iter().enumerate().take(k.min(3)) {
                for i in 0..3 {
                    prop_assert!((got[j][i] - want[i]).abs() < 1e-10, "order {order} tau {tau} derivative {j}: {:?} vs {:?}", got[j], want);
                }
            }
        }
    }

    #[test]
    fn control_points_keep_one_hemisphere(pts in prop::collection::vec(prop::array::uniform4(-1.0f64..1.0), 4..8)) {
        prop_assume!(pts.iter().all(|p| p.iter().map(|x| x * x).sum::<f64>() > 1e-2));
        let qs: Vec<Quat<f64>> = pts.into_iter().map(unit_from).collect();
        let curve = QuatBezier::from_control_points(&qs).unwrap();
        for w in curve.omega() {
            prop_assert!(w.iter().map(|x| x * x).sum::<f64>().sqrt() <= PI + 1e-9);
        }
        let end = curve.value(1.0);
        prop_assert!((end.dot(qs.last().unwrap()).abs() - 1.0).abs() < 1e-12);
    }
}

/// Match an order-`n` curve for rest-to-rest or track-to-track boundary data.
fn slew(n: usize, body_rates0: [f64; 3], rates_f: [f64; 3], p: &[f64; 5]) -> QuatBezier<f64> {
    let k = (n - 1) / 2;
    let mut r0 = vec![[0.0; 3]; k];
    let mut rf = vec![[0.0; 3]; k];
    r0[0] = body_rates0;
    rf[0] = rates_f;
    if k > 1 {
        r0[1] = [0.2, -0.1, 0.3];
        rf[1] = [-0.1, 0.25, 0.1];
    }
    let start = BoundaryCondition {
        q: Quat::identity(),
        rates: r0,
    };
    let end = BoundaryCondition {
        q: Quat::new(0.0, 0.0, (PI / 4.0).sin(), (PI / 4.0).cos()),
        rates: rf,
    };
    match_boundary(
        n,
        &start,
        &end,
        &Eq20.taylor(p, 0.0, k),
        &Eq20.taylor(p, 1.0, k),
    )
    .unwrap()
}

#[test]
fn inverse_dynamics_round_trip_by_forward_integration() {
    // Forward-integrate Euler's equations and the kinematics under the computed torque
    // (torque evaluated exactly at each integrator stage through tau(t)) and compare with
    // the curve's q(t), omega(t).
    let p = [0.4, 0.1, 0.05, 0.2, 0.1];
    for (n, body) in [
        (5, RigidBody::principal([3.0, 1.0, 2.0]).unwrap()),
        (
            7,
            RigidBody::new([[2.0, 0.1, -0.2], [0.1, 1.5, 0.05], [-0.2, 0.05, 1.0]]).unwrap(),
        ),
    ] {
        let curve = slew(n, [0.1, 0.1, 0.1], [-0.1, -0.1, -0.1], &p);
        let tf = Eq20.final_time(&p);
        // tau(t) by Newton on the closed-form t(tau)
        let tau_of = |t: f64| {
            let mut tau = t / tf;
            for _ in 0..60 {
                let f = Eq20.time(&p, tau) - t;
                tau = (tau - f * Eq20.lambda(&p, tau)[0]).clamp(0.0, 1.0);
                if f.abs() < 1e-15 {
                    break;
                }
            }
            tau
        };
        let torque_at = |t: f64| {
            let tau = tau_of(t);
            let y = virtual_to_time(&curve.jet(tau, 2), Eq20.lambda(&p, tau));
            let (_, u) = body.inverse_dynamics(&y).unwrap();
            [u[0], u[1], u[2]]
        };
        let y0 = virtual_to_time(&curve.jet(0.0, 2), Eq20.lambda(&p, 0.0));
        let r0 = body_rates(&y0);
        let mut x = vec![
            y0.d[0].x,
            y0.d[0].y,
            y0.d[0].z,
            y0.d[0].w,
            r0.omega[0],
            r0.omega[1],
            r0.omega[2],
        ];
        let steps = 10;
        for s in 0..steps {
            let (ta, tb) = (
                tf * s as f64 / steps as f64,
                tf * (s + 1) as f64 / steps as f64,
            );
            x = integrate(
                |t, x, dx| body.state_derivative(x, torque_at(t), dx),
                ta,
                &x,
                tb,
                Tolerances {
                    rtol: 1e-13,
                    atol: 1e-13,
                    max_steps: 100_000,
                },
            )
            .unwrap();
            let tau = tau_of(tb);
            let y = virtual_to_time(&curve.jet(tau, 2), Eq20.lambda(&p, tau));
            let r = body_rates(&y);
            let q = y.d[0];
            for (a, b) in x[..4].iter().zip(q.to_array()) {
                assert!((a - b).abs() < 1e-8, "n={n} t={tb}: q {a} vs {b}");
            }
            for (a, b) in x[4..].iter().zip(r.omega) {
                assert!((a - b).abs() < 1e-8, "n={n} t={tb}: omega {a} vs {b}");
            }
        }
    }
}

#[test]
fn eigenaxis_times_of_the_paper() {
    let bounds = TorqueBounds::symmetric([1.0; 3]).unwrap();
    let case1 = RigidBody::principal([1.0, 1.0, 1.0]).unwrap();
    let case2 = RigidBody::principal([3.0, 1.0, 2.0]).unwrap();
    let qz = |deg: f64| {
        let h = deg.to_radians() / 2.0;
        Quat::new(0.0, 0.0, h.sin(), h.cos())
    };
    for (body, deg, want) in [
        (case1, 180.0, 3.5449),
        (case2, 180.0, 5.0133),
        (case1, 90.0, 2.5066),
        (case2, 90.0, 3.5449),
    ] {
        let s = EigenaxisSlew::rest_to_rest(&body, &bounds, Quat::identity(), qz(deg)).unwrap();
        assert!((s.tf - want).abs() < 5e-5, "{deg}: {} vs {want}", s.tf);
        let t2 = eigenaxis_time(&body, &bounds, [0.0, 0.0, 1.0], deg.to_radians()).unwrap();
        assert!((t2 - s.tf).abs() < 1e-12);
        // the sampled slew ends at qf at rest and never exceeds the bound
        let tr = s.sample(201);
        let last = tr.states.last().unwrap();
        let qf = qz(deg);
        assert!(
            (last[0] * qf.x + last[1] * qf.y + last[2] * qf.z + last[3] * qf.w - 1.0).abs() < 1e-12
        );
        assert!(last[4..7].iter().all(|w| w.abs() < 1e-12));
        assert!(tr.max_abs_control().iter().all(|&t| t <= 1.0 + 1e-12));
    }
}

#[test]
fn eigenaxis_general_axis_respects_bounds_with_gyroscopic_term() {
    let body = RigidBody::principal([3.0, 1.0, 2.0]).unwrap();
    let bounds = TorqueBounds::symmetric([1.0, 0.5, 2.0]).unwrap();
    let qf = exp([0.9, -1.1, 1.6]);
    let s = EigenaxisSlew::rest_to_rest(&body, &bounds, Quat::identity(), qf).unwrap();
    let tr = s.sample(2001);
    let m = tr.max_abs_control();
    let lim = [1.0, 0.5, 2.0];
    assert!((0..3).all(|i| m[i] <= lim[i] * (1.0 + 1e-12)));
    // the bound is attained on some axis (the time is not conservative for no reason)
    assert!((0..3).any(|i| m[i] >= lim[i] * (1.0 - 5e-3)), "{m:?}");
}

#[test]
fn bad_inputs_are_typed_errors() {
    use attitude::AttitudeError as E;
    assert!(matches!(
        RigidBody::principal([1.0, -1.0, 1.0]),
        Err(E::Inertia(_))
    ));
    assert!(matches!(
        RigidBody::principal([1.0, f64::NAN, 1.0]),
        Err(E::NotFinite(_))
    ));
    assert!(matches!(
        RigidBody::new([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        Err(E::Inertia(_))
    ));
    assert!(matches!(
        TorqueBounds::symmetric([1.0, 0.0, 1.0]),
        Err(E::TorqueBounds { .. })
    ));
    let rest = BoundaryCondition {
        q: Quat::identity(),
        rates: vec![[0.0; 3]; 2],
    };
    let bad_q = BoundaryCondition {
        q: Quat::new(0.0, 0.0, 0.0, 2.0),
        rates: vec![[0.0; 3]; 2],
    };
    let lam = [1.0, 0.0];
    assert!(matches!(
        match_boundary(4, &rest, &rest, &lam, &lam),
        Err(E::BadOrder(4))
    ));
    assert!(matches!(
        match_boundary(5, &bad_q, &rest, &lam, &lam),
        Err(E::NotUnit { .. })
    ));
    assert!(matches!(
        match_boundary(7, &rest, &rest, &[1.0, 0.0, 0.0], &[1.0, 0.0, 0.0]),
        Err(E::MissingBoundaryRates { .. })
    ));
    assert!(matches!(
        match_boundary(5, &rest, &rest, &[-1.0, 0.0], &lam),
        Err(E::Unmatchable(_))
    ));
    let nan = BoundaryCondition {
        q: Quat::identity(),
        rates: vec![[f64::NAN, 0.0, 0.0]; 2],
    };
    assert!(matches!(
        match_boundary(5, &nan, &rest, &lam, &lam),
        Err(E::NotFinite(_))
    ));
    let curve = QuatBezier::new(Quat::identity(), vec![[0.1, 0.0, 0.0]; 3]).unwrap();
    use flatness_core::{CoreError, FlatOutput};
    assert!(matches!(
        curve.eval(1.5, 1),
        Err(CoreError::TauOutOfRange(_))
    ));
    assert!(matches!(
        curve.eval(f64::NAN, 1),
        Err(CoreError::TauOutOfRange(_))
    ));
    assert!(matches!(
        curve.eval(0.5, 4),
        Err(CoreError::OrderTooHigh { .. })
    ));
    assert!(matches!(
        QuatBezier::new(Quat::new(1.0, 1.0, 0.0, 0.0), vec![[0.0; 3]]),
        Err(E::NotUnit { .. })
    ));
}
