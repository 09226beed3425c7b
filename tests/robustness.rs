//! Bad input and edge cases: every one a regression test of a defect that reported a wrong
//! answer as right, changed the input silently, or left partial outputs.
use idvd::attitude::slew::{solve, Feasibility, Maneuver, SlewSettings};
use idvd::attitude::{AttitudeError, EigenaxisSlew, Quat, RigidBody, TorqueBounds};
use idvd::core::trajectory::linspace;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn idvd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_idvd"))
}

/// A fresh directory of its own for each test.
fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("idvd-robust-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn files_in(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

const BASE: &str = "[body]\ninertia = [1.0, 2.0, 3.0]\ntorque_max = [1.0, 1.0, 1.0]\n[boundary]\nq0 = [0.0, 0.0, 0.0, 1.0]\nqf = [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]\n[method]\npoints = 25\n";

/// `idvd solve` of the spec `text` (written to `d/spec.toml`) with extra arguments.
fn solve_spec(d: &Path, text: &str, extra: &[&str]) -> Output {
    let spec = d.join("spec.toml");
    std::fs::write(&spec, text).unwrap();
    let mut args = vec!["solve".to_string(), spec.display().to_string()];
    args.extend(extra.iter().map(|s| s.to_string()));
    idvd().current_dir(d).args(&args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 2, a message naming `key` (and containing `words`), no panic, nothing written.
fn assert_rejected(name: &str, text: &str, key: &str, words: &[&str]) {
    let d = dir(name);
    let out = solve_spec(&d, text, &["--csv", "out.csv", "--json", "out.json"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{name}: {err}");
    assert!(err.contains(key), "{name}: expected {key} in {err}");
    for w in words {
        assert!(err.contains(w), "{name}: expected {w:?} in {err}");
    }
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert_eq!(files_in(&d), ["spec.toml"], "{name}");
}

fn maneuver_90z(inertia: [f64; 3]) -> Maneuver {
    let h = std::f64::consts::FRAC_PI_4;
    Maneuver::new(
        RigidBody::principal(inertia).unwrap(),
        TorqueBounds::symmetric([1.0; 3]).unwrap(),
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, h.sin(), h.cos()],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap()
}

/// The continuous mode with 2 or 3 evaluation points: the reported dense overshoot is the
/// true continuous one (20001 samples), and the bound holds. (Reported 0 while the torque
/// reached 1.0077 of the bound at 2 points, 2.1e-6 for a real 6.6e-4 at 3.)
#[test]
fn the_continuous_check_does_not_depend_on_the_number_of_points() {
    let m = maneuver_90z([1.0, 2.0, 3.0]);
    for points in [2, 3] {
        let s = SlewSettings {
            points,
            feasibility: Feasibility::Continuous,
            ..SlewSettings::default()
        };
        let sol = solve(&m, &s).unwrap();
        assert!(sol.status.is_converged(), "{points}: {:?}", sol.status);
        let tr = sol.trajectory_at(&linspace(20001)).unwrap();
        let excess = tr
            .controls
            .iter()
            .flat_map(|u| u.iter().map(|t| t.abs() - 1.0))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(excess <= 1e-7, "{points} points: true excess {excess}");
        assert!(
            sol.dense_violation >= excess - 1e-9,
            "{points} points: reported {} below the sampled {excess}",
            sol.dense_violation
        );
        assert!(sol.verify().unwrap().passed);
    }
}

/// `q_f = q_0` (or `-q_0`) at rest is no maneuver: a typed error in the library and exit 2
/// naming `boundary.qf` in every method (was: eigenaxis exit 0 with a CSV of NaN, IDVD
/// `MaxIterations` with `t_f = 0.000024`).
#[test]
fn a_zero_maneuver_is_a_typed_error_in_every_method() {
    let body = RigidBody::principal([1.0, 2.0, 3.0]).unwrap();
    let bounds = TorqueBounds::symmetric([1.0; 3]).unwrap();
    for qf in [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0]] {
        let r = Maneuver::new(body, bounds, [0.0, 0.0, 0.0, 1.0], qf, [0.0; 3], [0.0; 3]);
        assert!(
            matches!(r, Err(AttitudeError::ZeroManeuver { .. })),
            "{r:?}"
        );
        let e = EigenaxisSlew::rest_to_rest(
            &body,
            &bounds,
            Quat::identity(),
            Quat::new(qf[0], qf[1], qf[2], qf[3]),
        );
        assert!(matches!(e, Err(AttitudeError::ZeroManeuver { .. })));
    }
    // a turn back to the same attitude with nonzero rates is a maneuver
    assert!(Maneuver::new(
        body,
        bounds,
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.1, 0.0, 0.0],
        [0.1, 0.0, 0.0]
    )
    .is_ok());
    for (i, method) in ["idvd", "eigenaxis", "pseudospectral"].iter().enumerate() {
        for (j, qf) in ["[0.0, 0.0, 0.0, 1.0]", "[0.0, 0.0, 0.0, -1.0]"]
            .iter()
            .enumerate()
        {
            let text = BASE
                .replace("[0.0, 0.0, 0.7071067811865476, 0.7071067811865476]", qf)
                .replace("[method]\n", &format!("[method]\nname = \"{method}\"\n"));
            assert_rejected(
                &format!("zero{i}{j}"),
                &text,
                "boundary.qf",
                &["nothing to plan"],
            );
        }
    }
}

/// Pseudospectral with 4 nodes converges to a trajectory whose controls miss the target:
/// not `Converged` but `Unverified`, exit 1.
#[test]
fn a_pseudospectral_solution_that_fails_its_check_is_not_converged() {
    let d = dir("ps4");
    let text = BASE.replace(
        "[method]\n",
        "[method]\nname = \"pseudospectral\"\nnodes = 4\n",
    );
    let out = solve_spec(&d, &text, &["--json", "s.json", "--quiet"]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("failed its check"),
        "{}",
        stderr(&out)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "Unverified");
    assert_eq!(s["solver_status"], "Converged");
    assert_eq!(s["converged"], false);
    assert!(
        s["verification"]["lagrange_attitude_error_deg"]
            .as_f64()
            .unwrap()
            > 0.01
    );
}

/// Vectors longer or shorter than declared, duplicate pins, settings that contradict each
/// other and keys that do not apply to the method: exit 2 naming the key (was: truncated,
/// the last pin won, or ignored).
#[test]
fn input_is_never_changed_silently() {
    let cases: Vec<(String, &str, &[&str])> = vec![
        (
            BASE.replace(
                "qf = [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]",
                "qf = [0.0, 0.0, 0.0, 1.0, 0.0]",
            ),
            "boundary.qf",
            &["expected 4 numbers, got 5"],
        ),
        (
            BASE.replace("[method]", "w0 = [0.0, 0.0, 0.0, 0.0]\n[method]"),
            "boundary.w0",
            &["expected 3 numbers, got 4"],
        ),
        (
            BASE.replace("torque_max = [1.0, 1.0, 1.0]", "torque_max = [1.0, 1.0, 1.0, 1.0]"),
            "body.torque_max",
            &["got 4"],
        ),
        (
            BASE.replace("torque_max = [1.0, 1.0, 1.0]", "torque_max = [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"),
            "body.torque_max",
            &["got 10"],
        ),
        (
            format!("{BASE}[[method.pin]]\nat = \"start\"\nderivative = 1\nvalue = [0.0, 0.0, 0.0, 0.0]\n"),
            "method.pin[0].value",
            &["expected 3 numbers, got 4"],
        ),
        (
            format!("{BASE}order = 7\n[[method.pin]]\nat = \"end\"\nderivative = 2\nvalue = [0.0, 0.0, 0.0]\n[[method.pin]]\nat = \"end\"\nderivative = 2\nvalue = [0.1, 0.0, 0.0]\n"),
            "method.pin[1]",
            &["pinned twice"],
        ),
        (
            BASE.replace("points = 25", "points = 25\nstarts = 2\npolish = 3"),
            "method.polish",
            &["at most method.starts (2)"],
        ),
        (
            BASE.replace("points = 25", "name = \"pseudospectral\"\nnodes = 20\ncoarse_nodes = 25"),
            "method.coarse_nodes",
            &["below method.nodes"],
        ),
        (
            BASE.replace("points = 25", "name = \"eigenaxis\"\norder = 7"),
            "method.order",
            &["does not apply to name = \"eigenaxis\""],
        ),
        (
            BASE.replace("points = 25", "nodes = 20"),
            "method.nodes",
            &["does not apply to name = \"idvd\""],
        ),
        (
            BASE.replace("points = 25", "name = \"pseudospectral\"\nstart = \"eigenaxis\"\norder = 7"),
            "method.order",
            &["does not apply"],
        ),
    ];
    for (i, (text, key, words)) in cases.iter().enumerate() {
        assert_rejected(&format!("changed{i}"), text, key, words);
    }
    // --repeat 0 and huge --samples are refused before anything runs
    let d = dir("repeat");
    for bad in [
        ["--repeat", "0"],
        ["--samples", "2000000"],
        ["--samples", "1"],
    ] {
        let out = solve_spec(&d, BASE, &["--json", "x.json", bad[0], bad[1]]);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        assert!(stderr(&out).contains(bad[0]), "{bad:?}: {}", stderr(&out));
    }
    assert_eq!(files_in(&d), ["spec.toml"]);
}

/// Equal output paths, an output over the input, a missing directory: refused before the
/// solve, with a message, and nothing written (was: the CSV lost, the spec overwritten, a
/// CSV left behind, exit 2 with no message after the whole reproduce run).
#[test]
fn outputs_are_checked_first_and_written_atomically() {
    let d = dir("outputs");
    let spec = d.join("spec.toml");
    std::fs::write(&spec, BASE).unwrap();
    let s = spec.display().to_string();
    let x = d.join("x").display().to_string();
    let nodir = d.join("nodir/x.json").display().to_string();
    let csv = d.join("ok.csv").display().to_string();
    for (args, words) in [
        (
            vec!["solve", &s, "--csv", &x, "--json", &x],
            "the same file as --csv",
        ),
        (vec!["solve", &s, "--csv", &s], "is an input"),
        (
            vec!["solve", &s, "--csv", &csv, "--json", &nodir],
            "does not exist",
        ),
    ] {
        let out = idvd().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(stderr(&out).contains(words), "{args:?}: {}", stderr(&out));
        assert_eq!(files_in(&d), ["spec.toml"], "{args:?}");
        assert_eq!(std::fs::read_to_string(&spec).unwrap(), BASE);
    }
    // reproduce refuses at once (these would otherwise run every table first)
    let md = d.join("x.md").display().to_string();
    let nomd = d.join("nodir/x.md").display().to_string();
    let json = d.join("r.json").display().to_string();
    for (args, words) in [
        (
            vec!["reproduce", "--json", &x, "--markdown", &x],
            "the same file",
        ),
        (
            vec!["reproduce", "--quick", "--json", &nodir],
            "does not exist",
        ),
        (
            vec!["reproduce", "--quick", "--json", &json, "--markdown", &nomd],
            "does not exist",
        ),
    ] {
        let t = std::time::Instant::now();
        let out = idvd().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(stderr(&out).contains(words), "{args:?}: {}", stderr(&out));
        assert!(
            t.elapsed().as_secs_f64() < 5.0,
            "{args:?} ran before refusing"
        );
        assert_eq!(files_in(&d), ["spec.toml"], "{args:?}");
    }
    let _ = md;
    // a good run writes both files and no temporary
    let out = idvd()
        .args(["solve", &s, "--csv", &csv, "--json", &x, "--quiet"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(files_in(&d), ["ok.csv", "spec.toml", "x"]);
}

/// Messages name the key and the accepted forms, and print numbers in short form.
#[test]
fn messages_name_the_key_in_short_form() {
    let cases: Vec<(String, &str, &[&str])> = vec![
        (
            BASE.replace("inertia = [1.0, 2.0, 3.0]", "inertia = [1, 5e-324, 1]"),
            "body.inertia",
            &["5e-324"],
        ),
        (
            BASE.replace("torque_max = [1.0, 1.0, 1.0]", "torque_max = [1e308, 1, 1]"),
            "body.torque_max",
            &["1e308"],
        ),
        (
            BASE.replace("[method]", "w0 = [1e308, 0, 0]\n[method]"),
            "boundary.w0",
            &["1e308"],
        ),
        (
            BASE.replace("[method]", "wf = [0, nan, 0]\n[method]"),
            "boundary.wf[1]",
            &["finite"],
        ),
        (
            BASE.replace("inertia = [1.0, 2.0, 3.0]", "inertia = [[1, 0], [0, 1]]"),
            "body.inertia",
            &["3x3 matrix", "principal values"],
        ),
        (
            BASE.replace("inertia = [1.0, 2.0, 3.0]", "inertia = [1.0, 1.0, 5.0]"),
            "body.inertia",
            &["triangle inequality"],
        ),
        (
            BASE.replace("inertia = [1.0, 2.0, 3.0]", "inertia = \"big\""),
            "body.inertia",
            &["principal values", "string"],
        ),
        (
            BASE.replace("points = 25", "name = 5"),
            "method.name",
            &["expected a string", "\"idvd\"", "integer 5"],
        ),
        (
            format!("{BASE}order = 3\n[[method.pin]]\nat = \"start\"\nderivative = 1\nvalue = [0.0, 0.0, 0.0]\n"),
            "method.pin[0]",
            &["order 3 varies no boundary derivative"],
        ),
        (
            BASE.replace("points = 25", "order = 51"),
            "method.order",
            &["3..=17"],
        ),
        (
            BASE.replace("points = 25", "points = 2.5"),
            "method.points",
            &["expected an integer"],
        ),
    ];
    for (i, (text, key, words)) in cases.iter().enumerate() {
        assert_rejected(&format!("message{i}"), text, key, words);
        let d = dir(&format!("long{i}"));
        let err = stderr(&solve_spec(&d, text, &[]));
        assert!(!err.contains("0000000000"), "{key}: long number in {err}");
    }
}
