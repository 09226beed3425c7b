//! The paper's Table 2 slew flown in closed loop with a 10 % inertia error and a constant
//! disturbance: replanning from the measured state lands within 0.1 deg at the planned
//! `t_f` + 0.5 s, closer than the feedback alone, without a jump of the command.
use attitude::closed_loop::{simulate, ClosedLoopSettings, InertiaError, ReplanOutcome};
use attitude::slew::{Maneuver, SlewSettings};
use attitude::{Quat, RigidBody, TorqueBounds};

fn case() -> (Maneuver, SlewSettings, ClosedLoopSettings) {
    let m = Maneuver::new(
        RigidBody::principal([1.0, 1.0, 1.0]).unwrap(),
        TorqueBounds::symmetric([1.0; 3]).unwrap(),
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap();
    let plan = SlewSettings {
        order: 5,
        points: 25,
        ..SlewSettings::default()
    };
    // (the default compute budget, counted in SQP iterations: the outcome does not depend on
    // the machine's load; the replan times on an idle machine are in the README, from
    // examples/closed_loop.rs)
    let sim = ClosedLoopSettings {
        inertia_error: InertiaError::PerAxis([0.1; 3]),
        disturbance_torque: [0.02, 0.0, 0.0],
        ..ClosedLoopSettings::default()
    };
    (m, plan, sim)
}

#[test]
fn replanning_lands_closer_than_the_feedback_alone() {
    let (m, plan, sim) = case();
    let with = simulate(&m, &plan, &sim).unwrap();
    let without = simulate(
        &m,
        &plan,
        &ClosedLoopSettings {
            replan_period: 0.0,
            ..sim.clone()
        },
    )
    .unwrap();
    let (a, b) = (&with.summary, &without.summary);
    assert!(a.final_attitude_error_deg <= 0.1, "{a:?}");
    assert!(
        a.final_attitude_error_deg < b.final_attitude_error_deg,
        "with {} without {}",
        a.final_attitude_error_deg,
        b.final_attitude_error_deg
    );
    assert!(a.replans >= 8, "{a:?}");
    assert_eq!(
        a.replans + a.replans_missed + a.replans_failed,
        with.replans.len()
    );
    assert!(with
        .replans
        .iter()
        .all(|r| r.outcome != ReplanOutcome::Applied || r.iterations <= sim.replan_iterations));
    assert!(a.reached);
    // the command within the bound, and continuous at the replans (the pinned start)
    assert!(a.max_command_ratio <= 1.0 + 1e-12);
    assert!(a.max_command_jump < 0.01, "{a:?}");
    for s in &with.steps {
        assert!(s.torque.iter().all(|t| t.abs() <= 1.0 + 1e-12));
    }
    // the run is the simulated body's: its last step is where the summary says
    let last = with.steps.last().unwrap();
    let q = Quat::new(last.q[0], last.q[1], last.q[2], last.q[3]);
    let err = attitude::time_optimal::attitude_error_deg(q, m.qf);
    assert!((err - a.final_attitude_error_deg).abs() < 1e-12);
    assert!(last.t >= a.tf_planned + sim.hold - 1e-9);
}

#[test]
fn without_model_errors_the_plan_flies_itself() {
    // the nominal body, no disturbance, no noise: the feed-forward lands the slew (to the
    // zero-order hold's error, which the feedback takes out) and the feedback stays small
    // on average (it peaks where the held torque lags the plan's switches)
    let (m, plan, _) = case();
    let sim = ClosedLoopSettings {
        replan_period: 0.0,
        plan_margin: 1.0,
        ..ClosedLoopSettings::default()
    };
    let run = simulate(&m, &plan, &sim).unwrap();
    assert!(
        run.summary.final_attitude_error_deg < 0.01,
        "{:?}",
        run.summary
    );
    let fb = run
        .steps
        .iter()
        .map(|s| {
            (0..3)
                .map(|i| (s.torque[i] - s.feed_forward[i]).abs())
                .fold(0.0, f64::max)
        })
        .sum::<f64>()
        / run.steps.len() as f64;
    assert!(fb < 0.02, "mean feedback {fb}");
}

#[test]
fn bad_settings_name_the_setting() {
    let (m, plan, sim) = case();
    for (s, key) in [
        (
            ClosedLoopSettings {
                control_period: 0.0,
                ..sim.clone()
            },
            "control_period",
        ),
        (
            ClosedLoopSettings {
                replan_period: 0.001,
                ..sim.clone()
            },
            "replan_period",
        ),
        (
            ClosedLoopSettings {
                plan_margin: 1.5,
                ..sim.clone()
            },
            "plan_margin",
        ),
        (
            ClosedLoopSettings {
                inertia_error: InertiaError::PerAxis([-1.0, 0.0, 0.0]),
                ..sim.clone()
            },
            "inertia_error",
        ),
    ] {
        let e = simulate(&m, &plan, &s).unwrap_err().to_string();
        assert!(e.starts_with(key), "{e}");
    }
}
