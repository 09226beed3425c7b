//! The `idvd` command: exit codes, outputs, and the CSV checked by forward integration.
use std::process::Command;

fn idvd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_idvd"))
}

/// The command exited 2 and its message names `what`.
fn assert_refused(out: &std::process::Output, what: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(what), "{what}: {err}");
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("idvd-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Integrate the dynamics from the first CSV row (`q` and `omega` in columns 3..10) under
/// the piecewise-linear interpolation of the torque columns `cols`; the final state.
fn fly_csv(body: &idvd::attitude::RigidBody, rows: &[Vec<f64>], cols: [usize; 3]) -> Vec<f64> {
    let torque = |t: f64| {
        let i = rows.partition_point(|r| r[0] <= t).clamp(1, rows.len() - 1);
        let s = ((t - rows[i - 1][0]) / (rows[i][0] - rows[i - 1][0])).clamp(0.0, 1.0);
        cols.map(|k| rows[i - 1][k] * (1.0 - s) + rows[i][k] * s)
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
    x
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
    let x = fly_csv(&body, &rows, [13, 14, 15]);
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
    let case = &idvd::paper::PAPER[0];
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

#[test]
fn pseudospectral_csv_has_nodes_and_both_control_forms_and_flies_to_the_target() {
    let spec = tmp("ps.toml");
    std::fs::write(
        &spec,
        "[body]\ninertia = [1.0, 1.0, 1.0]\ntorque_max = [1.0, 1.0, 1.0]\n[boundary]\nq0 = [0.0, 0.0, 0.0, 1.0]\nqf = [0.0, 0.0, 1.0, 0.0]\n[method]\nname = \"pseudospectral\"\nnodes = 20\npoints = 25\nfeasibility = \"points\"\n",
    )
    .unwrap();
    let (csv, dense, json) = (tmp("ps.csv"), tmp("ps_dense.csv"), tmp("ps.json"));
    let run = |extra: &[&str]| {
        let mut args = vec!["solve", spec.to_str().unwrap()];
        args.extend_from_slice(extra);
        idvd().args(&args).output().unwrap()
    };
    let out = run(&[
        "--csv",
        csv.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // progress goes to stderr unless --quiet
    assert!(String::from_utf8_lossy(&out.stderr).contains("iter"));
    let quiet = run(&["--quiet"]);
    assert!(quiet.status.success() && quiet.stderr.is_empty() && quiet.stdout.is_empty());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(summary["method"], "pseudospectral");
    assert_eq!(summary["nodes"], 20);
    let tf = summary["tf"].as_f64().unwrap();
    assert!((tf - 3.2431).abs() < 0.01, "t_f = {tf}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,tau,lambda,q1,q2,q3,q4,wx,wy,wz,Tx,Ty,Tz,Tx_linear,Ty_linear,Tz_linear"
    );
    // t = 0, the 20 nodes, t_f
    assert_eq!(lines.count(), 22);
    // dense samples of the Lagrange controls, integrated forward
    let out = run(&[
        "--csv",
        dense.to_str().unwrap(),
        "--samples",
        "2001",
        "--quiet",
    ]);
    assert!(out.status.success());
    let rows: Vec<Vec<f64>> = std::fs::read_to_string(&dense)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let body = idvd::attitude::RigidBody::principal([1.0; 3]).unwrap();
    let x = fly_csv(&body, &rows, [10, 11, 12]);
    // q_f = [0, 0, 1, 0] up to sign
    let err_deg = 2.0 * x[2].abs().min(1.0).acos().to_degrees();
    assert!(err_deg < 0.05, "attitude error {err_deg} deg");
    assert!(x[4..7].iter().all(|w| w.abs() < 1e-3), "{x:?}");
    // the clipped linear controls stay within the bound
    assert!(rows
        .iter()
        .all(|r| r[13..16].iter().all(|t| t.abs() <= 1.0 + 1e-12)));
}

#[test]
fn bad_pseudospectral_keys_exit_2() {
    let spec = tmp("ps_bad.toml");
    for (bad, key) in [
        ("collocation = \"chebyshev\"", "method.collocation"),
        ("nodes = 2", "method.nodes"),
        ("start = \"random\"", "method.start"),
    ] {
        std::fs::write(
            &spec,
            format!("[body]\ninertia = [1.0, 1.0, 1.0]\ntorque_max = [1.0, 1.0, 1.0]\n[boundary]\nq0 = [0.0, 0.0, 0.0, 1.0]\nqf = [0.0, 0.0, 1.0, 0.0]\n[method]\nname = \"pseudospectral\"\n{bad}\n"),
        )
        .unwrap();
        let out = idvd()
            .args(["solve", spec.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(key), "{bad}");
    }
}

#[test]
fn translation_specs_solve_and_report_forces() {
    let (csv, json) = (tmp("tr.csv"), tmp("tr.json"));
    let out = idvd()
        .args([
            "solve",
            "examples/cw_keep_out.toml",
            "--csv",
            csv.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
            "--samples",
            "801",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "tf",
        "status",
        "converged",
        "iterations",
        "solve_time_s",
        "solve_times_s",
        "decision",
        "max_abs_force_nodes",
        "max_abs_force_dense",
        "max_force_norm_dense",
        "min_keep_out_distance",
        "verification",
    ] {
        assert!(s.get(key).is_some(), "missing {key}");
    }
    assert!(s.get("max_abs_torque_dense").is_none());
    assert_eq!(s["verified"], true);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,tau,lambda,x,y,z,vx,vy,vz,ax,ay,az,Fx,Fy,Fz"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 801);
    // the force within its bounds and the path outside the sphere on every sample
    for r in &rows {
        assert!(
            r[12..15].iter().all(|f| f.abs() <= 0.1 * (1.0 + 1e-6)),
            "{r:?}"
        );
        let d = (r[3] * r[3] + r[4] * r[4] + r[5] * r[5]).sqrt();
        assert!(d >= 2.0 * (1.0 - 1e-6), "{d}");
    }
    let last = rows.last().unwrap();
    assert!((last[0] - s["tf"].as_f64().unwrap()).abs() < 1e-9);
    assert!((last[4] - 10.0).abs() < 1e-9 && last[3].abs() < 1e-9);
    // bad translation keys name the key
    let spec = tmp("tr_bad.toml");
    let good = std::fs::read_to_string("examples/cw_keep_out.toml").unwrap();
    for (from, to, key) in [
        ("mass = 100.0", "mass = -1.0", "vehicle.mass"),
        ("kind = \"cw\"", "kind = \"kepler\"", "dynamics.kind"),
        ("mean_motion = 0.0010618", "", "dynamics.mean_motion"),
        ("radius = 2.0", "radius = 20.0", "boundary.r0"),
        ("radius = 2.0", "radius = 1e-9", "keep_out.radius"),
        ("r0 = [0.0, -10.0, 0.0]", "r0 = [0.0, -10.0]", "boundary.r0"),
        // a pinned start acceleration ten times what the force bound gives
        (
            "r0 = [0.0, -10.0, 0.0]         # m",
            "r0 = [0.0, -10.0, 0.0]\na0 = [0.0, 0.01, 0.0]",
            "boundary.a0",
        ),
        // end states 1e-12 m apart: too short a transfer is about them, not the force
        (
            "rf = [0.0, 10.0, 0.0]",
            "rf = [0.0, -9.999999999999, 0.0]",
            "boundary.rf",
        ),
        ("order = 7", "order = 7\nnodes = 20", "method.nodes"),
        ("[keep_out]", "[keep_out]\nheight = 1", "keep_out.height"),
    ] {
        std::fs::write(&spec, good.replace(from, to)).unwrap();
        let out = idvd()
            .args(["solve", spec.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{to}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "{to}: {err}");
    }
}

#[test]
fn a_translation_pseudospectral_spec_reports_the_optimum_from_its_idvd_start() {
    let spec = tmp("trps.toml");
    let good = std::fs::read_to_string("examples/cw_keep_out.toml").unwrap();
    std::fs::write(
        &spec,
        good.replace("name = \"idvd\"", "name = \"pseudospectral\"\nnodes = 30")
            .replace("order = 7", "order = 5")
            .replace("points = 100", "points = 30"),
    )
    .unwrap();
    let json = tmp("trps.json");
    let out = idvd()
        .args([
            "solve",
            spec.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["method"], "pseudospectral");
    assert_eq!(s["verification"]["passed"], true);
    let (tf, warm) = (
        s["tf"].as_f64().unwrap(),
        s["warm_start_tf"].as_f64().unwrap(),
    );
    assert!(tf < warm && tf > 0.9 * warm, "{tf} vs {warm}");
}

#[test]
fn a_docking_spec_docks_and_reports_the_ports() {
    let (csv, json) = (tmp("dock.csv"), tmp("dock.json"));
    let out = idvd()
        .args([
            "solve",
            "examples/docking.toml",
            "--csv",
            csv.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
            "--samples",
            "2001",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["status"], "Converged");
    assert_eq!(s["verified"], true);
    for key in [
        "port_position_error_m",
        "port_velocity_error_mps",
        "attitude_error_deg",
        "rate_error_degps",
        "max_abs_force_dense",
        "max_abs_torque_dense",
        "min_keep_out_distance_m",
    ] {
        assert!(s.get(key).is_some(), "missing {key}");
    }
    assert!(s["port_position_error_m"].as_f64().unwrap() < 0.01);
    assert!(s["attitude_error_deg"].as_f64().unwrap() < 0.1);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,tau,lambda,x,y,z,vx,vy,vz,q1,q2,q3,q4,wx,wy,wz,Fx,Fy,Fz,Tx,Ty,Tz,tq1,tq2,tq3,tq4,twx,twy,twz"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2001);
    // the CSV's own torque, flown from its first row, reaches the attitude of its last
    // (piecewise-linear interpolation of 2001 samples: a coarse but independent check)
    let body = idvd::attitude::RigidBody::principal([1000.0, 2000.0, 1000.0]).unwrap();
    let att: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| {
            let mut v = vec![r[0], r[1], r[2]];
            v.extend(&r[9..16]);
            v.extend(&r[19..22]);
            v
        })
        .collect();
    let x = fly_csv(&body, &att, [10, 11, 12]);
    let last = &rows.last().unwrap()[9..13];
    let dot: f64 = (0..4).map(|i| x[i] * last[i]).sum();
    assert!(
        2.0 * dot.abs().min(1.0).acos().to_degrees() < 0.1,
        "{x:?} vs {last:?}"
    );
    // forces and torques within their bounds, outside the keep-out sphere, on every sample
    for r in &rows {
        assert!(
            r[16..19].iter().all(|f| f.abs() <= 0.1 * (1.0 + 1e-6)),
            "{r:?}"
        );
        assert!(r[19..22].iter().all(|t| t.abs() <= 1.0 + 1e-6), "{r:?}");
        let d = (r[3] * r[3] + r[4] * r[4] + r[5] * r[5]).sqrt();
        assert!(d >= 2.0 * (1.0 - 1e-6), "{d}");
    }
    // bad docking keys name the key
    let spec = tmp("dock_bad.toml");
    let good = std::fs::read_to_string("examples/docking.toml").unwrap();
    for (from, to, key) in [
        ("mass = 100.0", "mass = -1.0", "chaser.mass"),
        ("a = 7071e3", "a = 7.071", "orbit.a"),
        (
            "r0 = [0.0, -10.0, 0.0]",
            "r0 = [0.0, -1.5, 0.0]",
            "chaser.r0",
        ),
        ("mode = \"full\"", "mode = \"both\"", "docking.mode"),
        // the identity q_dock with both ports on +y and no keep-out sphere: centre on centre
        (
            "q_dock = [0.0, 0.0, 1.0, 0.0]        # chaser body relative to target body at docking\nkeep_out_radius = 2.0",
            "q_dock = [0.0, 0.0, 0.0, 1.0]",
            "docking.q_dock",
        ),
        // port mode: no docked geometry puts the chaser's centre outside 2.5 m
        (
            "mode = \"full\"                        # or \"port\": ports and their velocities only\nq_dock = [0.0, 0.0, 1.0, 0.0]        # chaser body relative to target body at docking\nkeep_out_radius = 2.0",
            "mode = \"port\"\nq_dock = [0.0, 0.0, 1.0, 0.0]\nkeep_out_radius = 2.5",
            "docking.keep_out_radius",
        ),
        (
            "q_dock = [0.0, 0.0, 1.0, 0.0]",
            "q_dock = [0.0, 0.0, 2.0, 0.0]",
            "docking.q_dock",
        ),
        (
            "port = [0.0, 1.01, 0.0]              # m, body frame",
            "port = [0.0, 1.01]",
            "chaser.port",
        ),
        ("order = 5", "order = 5\nnodes = 20", "method.nodes"),
        ("order = 5", "order = 11", "method.order"),
        ("[target]", "[target]\nmass = 3.0", "target.mass"),
    ] {
        std::fs::write(&spec, good.replace(from, to)).unwrap();
        let out = idvd()
            .args(["solve", spec.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{to}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "{to}: {err}");
    }
}

#[test]
fn simulate_flies_the_plan_and_names_bad_keys() {
    let (csv, json) = (tmp("sim.csv"), tmp("sim.json"));
    let spec = tmp("sim.toml");
    let good = std::fs::read_to_string("examples/closed_loop.toml").unwrap();
    std::fs::write(&spec, &good).unwrap();
    let out = idvd()
        .args([
            "simulate",
            spec.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "final_attitude_error_deg",
        "final_rate_error",
        "settle_time_s",
        "replans",
        "replans_missed",
        "replans_failed",
        "replan_iterations_median",
        "replan_iterations_max",
        "reached",
        "saturated_time_s",
        "max_command_jump",
        "tf_planned",
    ] {
        assert!(s.get(key).is_some(), "missing {key}");
    }
    assert!(s["final_attitude_error_deg"].as_f64().unwrap() <= 0.1);
    assert!(s["max_command_jump"].as_f64().unwrap() < 0.01);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,q1,q2,q3,q4,wx,wy,wz,Tx,Ty,Tz,Tff_x,Tff_y,Tff_z,replan"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(
        rows.iter().filter(|r| r[14] == 1.0).count() as u64,
        s["replans"].as_u64().unwrap()
    );
    assert!(rows.iter().all(|r| r[8..11].iter().all(|t| t.abs() <= 1.0)));
    // bad keys name the key, and leave no output behind
    for (from, to, key) in [
        (
            "control_period = 0.01",
            "control_period = -1.0",
            "simulation.control_period",
        ),
        (
            "plan_margin = 0.95",
            "plan_margin = 2.0",
            "simulation.plan_margin",
        ),
        ("seed = 1", "seed = 1\ngain = 3.0", "simulation.gain"),
        (
            "name = \"idvd\"\norder = 5",
            "name = \"eigenaxis\"",
            "method.name",
        ),
        ("[simulation]", "[simulations]", "simulation"),
    ] {
        std::fs::write(&spec, good.replace(from, to)).unwrap();
        let _ = std::fs::remove_file(&json);
        let out = idvd()
            .args([
                "simulate",
                spec.to_str().unwrap(),
                "--json",
                json.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{to}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "{to}: {err}");
        assert!(!json.exists(), "{to}");
    }
}

/// Tags of an XML text balanced (a well-formedness check without an XML parser): every
/// opened element closed in order, no stray `<` or `>`.
fn balanced_xml(text: &str) -> Result<(), String> {
    let mut open: Vec<String> = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find('<') {
        if rest[..i].contains('>') {
            return Err(format!(
                "stray '>' before {:?}",
                &rest[i..(i + 40).min(rest.len())]
            ));
        }
        let j = rest[i..].find('>').ok_or("unclosed tag")? + i;
        let tag = &rest[i + 1..j];
        if let Some(name) = tag.strip_prefix('/') {
            match open.pop() {
                Some(o) if o == name.trim() => {}
                o => return Err(format!("</{name}> closes {o:?}")),
            }
        } else if !tag.ends_with('/') && !tag.starts_with('?') && !tag.starts_with('!') {
            let name = tag.split_whitespace().next().ok_or("empty tag")?;
            open.push(name.to_string());
        }
        rest = &rest[j + 1..];
    }
    if open.is_empty() {
        Ok(())
    } else {
        Err(format!("unclosed elements {open:?}"))
    }
}

#[test]
fn solve_plot_writes_a_well_formed_svg_with_labelled_axes() {
    let svg_path = tmp("plot.svg");
    let st = idvd()
        .args([
            "solve",
            "examples/table2_case1_180.toml",
            "--quiet",
            "--plot",
        ])
        .arg(&svg_path)
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    balanced_xml(&svg).unwrap();
    for label in [
        "t (s)",
        "tau",
        "N m",
        "rad/s",
        "torque",
        "body rate",
        "attitude quaternion",
        "Tz",
        "lambda",
        "idvd solve examples/table2_case1_180.toml",
    ] {
        assert!(svg.contains(label), "no {label:?} in the figure");
    }
    // an unwritable --plot exits 2 before solving, and no other output is left behind
    let json = tmp("plot-bad.json");
    let out = idvd()
        .args([
            "solve",
            "examples/table2_case1_180.toml",
            "--quiet",
            "--json",
        ])
        .arg(&json)
        .args(["--plot", "/nonexistent-dir/x.svg"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--plot"));
    assert!(!json.exists());
}

#[test]
fn reproduce_figures_draws_one_figure_per_table() {
    let dir = tmp("figures");
    std::fs::create_dir_all(&dir).unwrap();
    let out = idvd()
        .args(["reproduce", "--quick", "--figures"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for table in 2..=6 {
        let svg = std::fs::read_to_string(dir.join(format!("table{table}.svg"))).unwrap();
        balanced_xml(&svg).unwrap();
        let title = format!("Table {table}");
        for label in [
            title.as_str(),
            "torque Tx",
            "body rate wz",
            "t (s)",
            "N m",
            "rad/s",
            "IDVD order 5",
            "IDVD order 7",
            "Gauss pseudospectral",
        ] {
            assert!(svg.contains(label), "table {table}: no {label:?}");
        }
        // the eigenaxis slew is rest to rest: in every table but the track-to-track one
        assert_eq!(svg.contains("eigenaxis"), table != 6, "table {table}");
    }
    // a directory that does not exist: exit 2 before any work, nothing created
    let missing = tmp("no-such-dir");
    let out = idvd()
        .args(["reproduce", "--quick", "--figures"])
        .arg(&missing)
        .output()
        .unwrap();
    assert_refused(&out, "--figures");
    assert!(!missing.exists());
}

#[test]
fn the_docking_example_spec_is_the_literature_case() {
    use idvd::attitude::Quat;
    use idvd::cli::spec::Spec;
    use idvd::translation::docking::{Docking, DockingMode};
    let text = std::fs::read_to_string("examples/docking.toml").unwrap();
    let Spec::Docking(spec) = Spec::parse(&text).unwrap() else {
        panic!("examples/docking.toml is not a docking spec");
    };
    let case = Docking::literature(DockingMode::Full {
        q_dock: Quat::new(0.0, 0.0, 1.0, 0.0),
    });
    assert_eq!(spec.docking, case);
}

/// A reader that closes the pipe early (`idvd reproduce --quick | head -1`) ends the command
/// quietly: by the broken pipe's signal or a normal exit, never a panic.
#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_the_command_without_a_panic() {
    use std::io::Read;
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let mut child = idvd()
        .args(["solve", "examples/table2_case1_180.toml", "--repeat", "3"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // the reader goes away before the command prints
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        status.success() || status.signal() == Some(libc::SIGPIPE),
        "{status:?}: {err}"
    );
}

/// `simulate` on inputs that would turn the state non-finite, or that name an inadmissible
/// simulated body, or an endless run: exit 2 naming the key, before any work; and a run
/// that ends far from its target exits 1 and says so.
#[test]
fn simulate_checks_the_physics_of_its_inputs_and_says_when_it_misses() {
    let spec = tmp("sim-physics.toml");
    let good = std::fs::read_to_string("examples/closed_loop.toml").unwrap();
    let json = tmp("sim-physics.json");
    let run = |text: &str| {
        std::fs::write(&spec, text).unwrap();
        let _ = std::fs::remove_file(&json);
        idvd()
            .args([
                "simulate",
                spec.to_str().unwrap(),
                "--json",
                json.to_str().unwrap(),
            ])
            .output()
            .unwrap()
    };
    let set = |key: &str, value: &str| {
        let line = good
            .lines()
            .find(|l| l.starts_with(&format!("{key} =")))
            .unwrap_or_else(|| panic!("{key} in the example"));
        good.replace(line, &format!("{key} = {value}"))
    };
    for (text, key) in [
        (
            set("disturbance_torque", "[1e308, 0.0, 0.0]"),
            "simulation.disturbance_torque",
        ),
        (
            set("disturbance_torque", "[0.0, 1.5, 0.0]"),
            "simulation.disturbance_torque",
        ),
        (
            set("noise_attitude_deg", "1e308"),
            "simulation.noise_attitude_deg",
        ),
        (set("noise_rate", "1e308"), "simulation.noise_rate"),
        (set("bandwidth", "1e200"), "simulation.bandwidth"),
        (set("damping", "1e308"), "simulation.damping"),
        (
            set("control_period", "1e308").replace("replan_period = 0.25", "replan_period = 0.0"),
            "simulation.control_period",
        ),
        (
            set(
                "inertia_error",
                "[[-2.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]",
            ),
            "simulation.inertia_error",
        ),
        (
            set(
                "inertia_error",
                "[[0.0, 0.3, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]",
            ),
            "simulation.inertia_error",
        ),
        (set("hold", "1e6"), "simulation.hold"),
        (set("plan_margin", "1e-6"), "simulation.replan_period"),
        (
            set("replan_iterations", "0"),
            "simulation.replan_iterations",
        ),
        (format!("{good}\ndeadline = -1.0\n"), "simulation.deadline"),
    ] {
        let started = std::time::Instant::now();
        let out = run(&text);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(key), "{key}: {err}");
        assert!(!json.exists(), "{key}");
        assert!(started.elapsed().as_secs_f64() < 30.0, "{key}");
    }
    // a body four times heavier than planned, no replanning: far off at t_f + hold
    let heavy = set("inertia_error", "[3.0, 3.0, 3.0]")
        .replace("replan_period = 0.25", "replan_period = 0.0");
    let out = run(&heavy);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("not reached"), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["reached"], serde_json::Value::Bool(false));
    assert!(s["final_attitude_error_deg"].as_f64().unwrap() > 0.1);
}

/// The same spec and seed give the same JSON on an idle machine and beside six busy
/// processes: a replan's budget is counted in SQP iterations, not timed.
#[test]
fn simulate_is_reproducible_under_load() {
    let spec = tmp("sim-load.toml");
    let text = std::fs::read_to_string("examples/closed_loop.toml")
        .unwrap()
        .replace("noise_attitude_deg = 0.0", "noise_attitude_deg = 0.005")
        .replace("noise_rate = 0.0", "noise_rate = 1e-4");
    std::fs::write(&spec, text).unwrap();
    let run = |name: &str| {
        let json = tmp(name);
        let out = idvd()
            .args([
                "simulate",
                spec.to_str().unwrap(),
                "--json",
                json.to_str().unwrap(),
                "--quiet",
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read_to_string(json).unwrap()
    };
    let idle = run("sim-idle.json");
    let mut busy: Vec<std::process::Child> = (0..6)
        .map(|_| {
            Command::new("sh")
                .args(["-c", "while :; do :; done"])
                .spawn()
                .unwrap()
        })
        .collect();
    let loaded = run("sim-loaded.json");
    for c in &mut busy {
        let _ = c.kill();
        let _ = c.wait();
    }
    assert_eq!(idle, loaded);
    let s: serde_json::Value = serde_json::from_str(&idle).unwrap();
    assert!(s["replans"].as_u64().unwrap() >= 8, "{s}");
}

/// `--csv -` writes the trajectory to standard output (the report moves to standard error),
/// and a figure must be named `.svg`.
#[test]
fn a_dash_is_standard_output_and_figures_are_svg_files() {
    let out = idvd()
        .args([
            "solve",
            "examples/table2_case1_180.toml",
            "--csv",
            "-",
            "--samples",
            "11",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("t,"), "{text}");
    assert_eq!(lines.count(), 11, "{text}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("t_f ="));
    let png = tmp("slew.png");
    let out = idvd()
        .args([
            "solve",
            "examples/table2_case1_180.toml",
            "--plot",
            png.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_refused(&out, "--plot");
    assert!(!png.exists());
}

/// A docking target whose rotation over the plan is beyond what is propagated is refused
/// quickly, naming the key at fault (no runaway memory); a faster tumble than the chaser can
/// follow in full mode ends with the exit-1 contract: a status, the best iterate, the JSON,
/// and a note on what is out of reach.
#[test]
fn docking_beyond_reach_names_the_key_or_keeps_the_exit_1_contract() {
    let example = std::fs::read_to_string("examples/docking.toml").unwrap();
    let target_w0 = |v: &str| {
        let (head, tail) = example.split_once("[target]").unwrap();
        let line = tail.lines().find(|l| l.starts_with("w0 =")).unwrap();
        format!(
            "{head}[target]{}",
            tail.replacen(line, &format!("w0 = {v}"), 1)
        )
    };
    let spec = tmp("dock-reach.toml");
    let json = tmp("dock-reach.json");
    let run = |text: &str| {
        std::fs::write(&spec, text).unwrap();
        let _ = std::fs::remove_file(&json);
        let started = std::time::Instant::now();
        let out = idvd()
            .args([
                "solve",
                spec.to_str().unwrap(),
                "--json",
                json.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        (out, started.elapsed().as_secs_f64())
    };
    for (text, key) in [
        (target_w0("[0.0, 0.0, 1000.0]"), "target.w0"),
        (
            example.replace(
                "force_max = [0.1, 0.1, 0.1]",
                "force_max = [1e-9, 1e-9, 1e-9]",
            ),
            "chaser.force_max",
        ),
    ] {
        let (out, secs) = run(&text);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(key), "{key}: {err}");
        assert!(!json.exists());
        assert!(secs < 10.0, "{key}: {secs} s");
    }
    let (out, _) = run(&target_w0("[0.0, 0.1, 0.05]"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("best iterate") && err.contains("note: the target turns"),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_ne!(s["status"], "Converged");
    assert!(s["tf"].as_f64().unwrap().is_finite());
}
