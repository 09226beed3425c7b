//! The IDVD planner against the paper, and every returned trajectory checked against the
//! dynamics by forward integration.
use idvd::attitude::slew::{solve, Feasibility, Maneuver, Pin, SlewSettings};
use idvd::attitude::{body_rates, Quat};
use idvd::core::time_map::virtual_to_time;
use idvd::core::{SpeedLaw, SpeedLawKind, Trajectory};
use idvd::paper::PAPER;

mod common;

/// Attitude error (deg) and rate error at `t_f` of the forward-integrated samples.
fn forward_errors(m: &Maneuver, tr: &Trajectory) -> (f64, f64) {
    let x = common::integrate_samples(&m.body, tr);
    let q = Quat::new(x[0], x[1], x[2], x[3]);
    let err_deg = 2.0 * q.dot(&m.qf).abs().min(1.0).acos().to_degrees();
    let werr = (0..3)
        .map(|k| (x[4 + k] - m.wf[k]).abs())
        .fold(0.0, f64::max);
    (err_deg, werr)
}

fn settings(order: usize, points: usize, feasibility: Feasibility) -> SlewSettings {
    SlewSettings {
        order,
        points,
        feasibility,
        ..SlewSettings::default()
    }
}

#[test]
fn table2_order5_paper_setting_matches_the_paper() {
    let case = &PAPER[0];
    let m = case.maneuver();
    let sol = solve(&m, &settings(5, 25, Feasibility::Points)).unwrap();
    let paper = case.idvd[0].2;
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    assert!(sol.tf <= paper * 1.005, "t_f {} vs paper {paper}", sol.tf);
    // bound at the evaluation points, overshoot between them (the paper's setting)
    assert!(sol.max_abs_torque_nodes.iter().all(|&t| t <= 1.0 + 1e-9));
    assert!(
        sol.dense_violation > 1e-4,
        "a 25-point solution should overshoot between points"
    );
    // the eigenaxis row, closed form
    let eig = idvd::attitude::EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf).unwrap();
    assert!((eig.tf - case.eigenaxis.unwrap()).abs() < 5e-5);
    assert!(sol.tf < eig.tf);
}

/// In the paper's setting the dense check runs on the worker of each fine solve; the figures
/// returned must be those of the returned trajectory. Table 4 at 100 points has two branches
/// in the fine stage, with overshoots 4.5e-4 and 9.0e-4.
#[test]
fn the_reported_dense_overshoot_is_that_of_the_returned_trajectory() {
    let m = PAPER[2].maneuver();
    let sol = solve(&m, &settings(5, 100, Feasibility::Points)).unwrap();
    let n = 10 * 99 + 1;
    let (mut max_abs, mut worst) = ([0.0f64; 3], 0.0f64);
    for j in 0..n {
        let t = sol.torque(j as f64 / (n - 1) as f64);
        for i in 0..3 {
            max_abs[i] = max_abs[i].max(t[i].abs());
            worst = worst.max(t[i] / m.bounds.max[i] - 1.0);
            worst = worst.max(t[i] / m.bounds.min[i] - 1.0);
        }
    }
    // (the reported maxima are refined between the grid points: at least the grid's, and
    // within a hair of them)
    for (i, (got, grid)) in sol.max_abs_torque_dense.iter().zip(&max_abs).enumerate() {
        let d = got - grid;
        assert!((-1e-12..=2e-5).contains(&d), "axis {i}: {d:e}");
    }
    let d = sol.dense_violation - worst;
    assert!(
        worst > 1e-4 && (-1e-12..=2e-5).contains(&d),
        "{worst:e} {d:e}"
    );
}

#[test]
fn continuous_mode_bounds_the_dense_grid_and_integrates_to_the_target() {
    let m = PAPER[1].maneuver(); // Case 2, 180 deg
    let sol = solve(&m, &settings(5, 25, Feasibility::Continuous)).unwrap();
    assert!(sol.status.is_converged());
    assert!(
        sol.dense_violation <= 1e-6,
        "dense violation {}",
        sol.dense_violation
    );
    assert!(sol.tf <= PAPER[1].idvd[0].2 * 1.01);
    let tr = sol.trajectory(Some(2001)).unwrap();
    // the samples are consistent with the dynamics and reach the target
    let (qerr, werr) = forward_errors(&m, &tr);
    assert!(
        qerr < 0.05 && werr < 1e-3,
        "attitude error {qerr} deg, rate error {werr}"
    );
    // and with the analytic trajectory: states from the curve equal the sampled ones
    let p = &sol.speed_params;
    for (i, &tau) in tr.tau.iter().enumerate().step_by(200) {
        let y = virtual_to_time(&sol.curve.jet(tau, 2), SpeedLawKind::Eq20.lambda(p, tau));
        let r = body_rates(&y);
        for k in 0..3 {
            assert!((tr.states[i][4 + k] - r.omega[k]).abs() < 1e-12);
        }
    }
}

#[test]
fn track_to_track_order7_reaches_the_rates() {
    let case = &PAPER[4];
    let m = case.maneuver();
    let s = SlewSettings {
        starts: 4,
        ..settings(7, 25, Feasibility::Points)
    };
    let sol = solve(&m, &s).unwrap();
    assert!(sol.status.is_converged());
    assert!(
        sol.tf <= case.idvd[3].2 * 1.005,
        "t_f {} vs paper {}",
        sol.tf,
        case.idvd[3].2
    );
    let tr = sol.trajectory(Some(2001)).unwrap();
    let (qerr, werr) = forward_errors(&m, &tr);
    assert!(
        qerr < 0.05 && werr < 1e-3,
        "attitude error {qerr} deg, rate error {werr}"
    );
    let first = &tr.states[0];
    let last = tr.states.last().unwrap();
    for k in 0..3 {
        assert!((first[4 + k] - 0.1).abs() < 1e-10 && (last[4 + k] + 0.1).abs() < 1e-10);
    }
}

#[test]
fn pinned_zero_jerk_is_honoured() {
    let m = PAPER[2].maneuver();
    let pins = vec![
        Pin {
            at_end: false,
            derivative: 2,
            value: [0.0; 3],
        },
        Pin {
            at_end: true,
            derivative: 2,
            value: [0.0; 3],
        },
    ];
    let s = SlewSettings {
        pins,
        starts: 3,
        ..settings(7, 25, Feasibility::Points)
    };
    let sol = solve(&m, &s).unwrap();
    assert!(sol.status.is_converged());
    for tau in [0.0, 1.0] {
        let y = virtual_to_time(
            &sol.curve.jet(tau, 3),
            SpeedLawKind::Eq20.lambda(&sol.speed_params, tau),
        );
        let r = body_rates(&y);
        assert!(
            r.jerk.iter().all(|j| j.abs() < 1e-9),
            "jerk at {tau}: {:?}",
            r.jerk
        );
    }
}

#[test]
fn unreachable_pinned_acceleration_is_a_typed_error() {
    let m = PAPER[0].maneuver();
    let pins = vec![Pin {
        at_end: false,
        derivative: 1,
        value: [0.0, 0.0, 2.0],
    }];
    let s = SlewSettings {
        pins,
        ..settings(5, 25, Feasibility::Points)
    };
    assert!(matches!(
        solve(&m, &s),
        Err(idvd::attitude::AttitudeError::Unmatchable(_))
    ));
}

/// Every IDVD row of Tables 2-6 in the paper's setting (slow: run with
/// `cargo test --release --test planner -- --ignored`).
#[test]
#[ignore]
fn every_paper_row_within_half_a_percent() {
    let rows = idvd::cli::reproduce::rows(false, |_| {});
    for r in rows.iter().filter(|r| r.method == "idvd") {
        assert_eq!(r.status, "Converged", "{r:?}");
        assert!(
            r.rel_diff <= 0.005,
            "table {} order {:?} N {:?}: {} vs {}",
            r.table,
            r.order,
            r.points,
            r.tf,
            r.paper_tf
        );
    }
    for r in rows.iter().filter(|r| r.method == "eigenaxis") {
        assert!(r.rel_diff.abs() < 2e-5);
    }
}

/// Maneuvers about arbitrary axes and angles (up to 180 deg, q_f sign flipped), full
/// inertia matrices and nonzero rates: the planner converges and the trajectory reaches the
/// target under forward integration.
#[test]
fn arbitrary_axes_angles_inertias_and_rates() {
    use idvd::attitude::{exp_log::exp, RigidBody, TorqueBounds};
    let mut seed = 7u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for case in 0..6 {
        let axis = [rnd(), rnd(), rnd()];
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let angle = if case == 0 {
            std::f64::consts::PI
        } else {
            0.3 + 2.8 * (0.5 + 0.5 * rnd())
        };
        let q0 = exp([rnd(), rnd(), rnd()]);
        let mut qf = q0 * exp(axis.map(|a| a / n * angle));
        if case % 2 == 1 {
            qf = -qf; // the same attitude: the planner must take the short way
        }
        let d = [
            1.0 + 2.0 * (0.5 + 0.5 * rnd()),
            1.0 + 2.0 * (0.5 + 0.5 * rnd()),
            1.0 + 2.0 * (0.5 + 0.5 * rnd()),
        ];
        let off = 0.1 * rnd();
        let body =
            RigidBody::new([[d[0], off, 0.0], [off, d[1], 0.05], [0.0, 0.05, d[2]]]).unwrap();
        let rates = if case >= 3 { 0.1 } else { 0.0 };
        let w0 = [rates * rnd(), rates * rnd(), rates * rnd()];
        let wf = [rates * rnd(), rates * rnd(), rates * rnd()];
        let m = Maneuver::new(
            body,
            TorqueBounds::symmetric([1.0, 0.8, 1.2]).unwrap(),
            q0.to_array(),
            qf.to_array(),
            w0,
            wf,
        )
        .unwrap();
        let s = SlewSettings {
            starts: 4,
            ..settings(5, 25, Feasibility::Continuous)
        };
        let sol = solve(&m, &s).unwrap();
        assert!(sol.status.is_converged(), "case {case}: {:?}", sol.status);
        assert!(
            sol.dense_violation <= 1e-6,
            "case {case}: {}",
            sol.dense_violation
        );
        let tr = sol.trajectory(Some(1501)).unwrap();
        let (qerr, werr) = forward_errors(&m, &tr);
        assert!(
            qerr < 0.05 && werr < 1e-3,
            "case {case}: attitude error {qerr} deg, rate error {werr}"
        );
        // not slower than the eigenaxis slew for rest-to-rest cases (it is a feasible point)
        if rates == 0.0 {
            let eig = idvd::attitude::EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf)
                .unwrap();
            assert!(
                sol.tf < eig.tf * 1.1,
                "case {case}: {} vs eigenaxis {}",
                sol.tf,
                eig.tf
            );
        }
    }
}

/// The independent starts run on several threads; the answer does not depend on how many.
#[test]
fn the_result_does_not_depend_on_the_thread_count() {
    let m = PAPER[4].maneuver();
    let run = |threads| {
        let s = SlewSettings {
            threads,
            ..settings(5, 50, Feasibility::Continuous)
        };
        solve(&m, &s).unwrap()
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.decision, two.decision);
    assert_eq!(one.taus, two.taus);
    assert_eq!(
        (one.best_start, one.iterations),
        (two.best_start, two.iterations)
    );
    assert!(one.dense_violation <= 1e-6, "{}", one.dense_violation);
}

/// Solves from several threads at once share the planner's helper threads (one solve at a
/// time runs its pipelined polish and fine stages with them, the others alone) and still
/// give the single-threaded answer.
#[test]
fn concurrent_solves_give_the_single_threaded_answer() {
    let m = PAPER[0].maneuver();
    let s = |threads| SlewSettings {
        threads,
        ..settings(5, 25, Feasibility::Points)
    };
    let want = solve(&m, &s(1)).unwrap();
    let got: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|_| scope.spawn(|| solve(&m, &s(2)).unwrap()))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for sol in got {
        assert_eq!(sol.decision, want.decision);
        assert_eq!(
            (sol.best_start, sol.iterations),
            (want.best_start, want.iterations)
        );
    }
}
