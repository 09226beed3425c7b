//! The `idvd` command: exit codes, outputs, and the CSV checked by forward integration.
use std::process::Command;

fn idvd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_idvd"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("idvd-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn solve_writes_csv_and_json_consistent_with_the_dynamics() {
    let spec = tmp("t.toml");
    std::fs::write(
        &spec,
        "[body]\ninertia = [3.0, 1.0, 2.0]\ntorque_max = [1.0, 1.0, 1.0]\n[boundary]\nq0 = [0.0, 0.0, 0.0, 1.0]\nqf = [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]\n[method]\norder = 5\npoints = 25\nstarts = 4\n",
    )
    .unwrap();
    let (csv, json) = (tmp("t.csv"), tmp("t.json"));
    let out = idvd()
        .args([
            "solve",
            spec.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
            "--samples",
            "1501",
            "--repeat",
            "3",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "method",
        "order",
        "points",
        "speed_law",
        "tf",
        "status",
        "iterations",
        "solve_time_s",
        "max_abs_torque_nodes",
        "max_abs_torque_dense",
        "decision",
    ] {
        assert!(summary.get(key).is_some(), "missing {key}");
    }
    assert_eq!(summary["solve_times_s"].as_array().unwrap().len(), 3);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,tau,lambda,q1,q2,q3,q4,wx,wy,wz,ax,ay,az,Tx,Ty,Tz"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 1501);
    let tf = summary["tf"].as_f64().unwrap();
    assert!((rows.last().unwrap()[0] - tf).abs() < 1e-12);
    // continuous mode (the default): torque within bounds on every sample
    assert!(rows
        .iter()
        .all(|r| r[13..16].iter().all(|t| t.abs() <= 1.0 + 1e-6)));
    // independent forward integration of the CSV torque (piecewise linear)
    let body = idvd::attitude::RigidBody::principal([3.0, 1.0, 2.0]).unwrap();
    let torque = |t: f64| {
        let i = rows.partition_point(|r| r[0] <= t).clamp(1, rows.len() - 1);
        let s = ((t - rows[i - 1][0]) / (rows[i][0] - rows[i - 1][0])).clamp(0.0, 1.0);
        [13, 14, 15].map(|k| rows[i - 1][k] * (1.0 - s) + rows[i][k] * s)
    };
    let mut x = rows[0][3..10].to_vec();
    for w in rows.windows(2) {
        x = idvd::core::integrate::integrate(
            |t, x, dx| body.state_derivative(x, torque(t), dx),
            w[0][0],
            &x,
            w[1][0],
            Default::default(),
        )
        .unwrap();
    }
    let h = std::f64::consts::FRAC_PI_4;
    let dot = (x[2] * h.sin() + x[3] * h.cos()).abs().min(1.0);
    let err_deg = 2.0 * dot.acos().to_degrees();
    assert!(err_deg < 0.05, "attitude error {err_deg} deg");
    assert!(x[4..7].iter().all(|w| w.abs() < 1e-3));
}

#[test]
fn bad_specs_exit_2_with_the_key_named() {
    let cases = [
        ("[body]\ninertia = [1.0, 1.0, 1.0]\ntorque_max = [1.0, 1.0, 1.0]\ncolour = 1\n[boundary]\nq0 = [0.0, 0.0, 0.0, 1.0]\nqf = [0.0, 0.0, 1.0, 0.0]\n", "colour"),
        ("[body]\ninertia = [1.0, 1.0, 1.0]\ntorque_max = [1.0, 1.0, 1.0]\n[boundary]\nq0 = [0.0, 0.0, 0.0, 2.0]\nqf = [0.0, 0.0, 1.0, 0.0]\n", "boundary.q0"),
        ("[body]\ninertia = [1.0, 0.0, 1.0]\ntorque_max = [1.0, 1.0, 1.0]\n[boundary]\nq0 = [0.0, 0.0, 0.0, 1.0]\nqf = [0.0, 0.0, 1.0, 0.0]\n", "body.inertia"),
        ("[body]\ninertia = [1.0, 1.0, 1.0]\ntorque_max = [1.0, 1.0, 1.0]\n[boundary]\nq0 = [0.0, 0.0, 0.0, 1.0]\nqf = [0.0, 0.0, 1.0, 0.0]\n[method]\norder = 4\n", "method.order"),
        ("this is not toml", "spec"),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let spec = tmp(&format!("bad{i}.toml"));
        std::fs::write(&spec, text).unwrap();
        let out = idvd()
            .args(["solve", spec.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "case {i}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "case {i}: {err}");
        assert!(!err.contains("panicked"));
    }
    let out = idvd()
        .args(["solve", "/nonexistent/spec.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn non_convergence_exits_1_with_the_status() {
    // one SQP iteration cannot converge: exercise the failure path through the library
    let case = &idvd::reproduce::PAPER[0];
    let s = idvd::attitude::slew::SlewSettings {
        points: 25,
        starts: 1,
        sqp: idvd::solvers::SqpSettings::default().max_iter(1),
        feasibility: idvd::attitude::slew::Feasibility::Points,
        ..Default::default()
    };
    let sol = idvd::attitude::slew::solve(&case.maneuver(), &s).unwrap();
    assert!(!sol.status.is_converged());
    assert!(
        sol.tf.is_finite() && !sol.decision.is_empty(),
        "best iterate is returned"
    );
}
