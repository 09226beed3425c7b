//! Fuzzing with proptest: arbitrary spec files through `idvd solve` (in-process), and
//! arbitrary inputs to the library's entry points. Never a panic; never exit 0 with a
//! non-finite number in an output file; a bad spec always exits 2 with a message that
//! names a key.
use idvd::attitude::boundary::{match_boundary, BoundaryCondition};
use idvd::attitude::slew::{solve, Feasibility, Maneuver, SlewSettings};
use idvd::attitude::{EigenaxisSlew, Quat, QuatBezier, RigidBody, TorqueBounds};
use idvd::cli::spec::Spec;
use idvd::core::speed_law::{Eq20, Eq20Cone, Eq36};
use idvd::core::SpeedLaw;
use proptest::prelude::*;
use proptest::test_runner::Config;

/// Numbers at the edges: zeros of both signs, the extremes, subnormals, NaN and infinities,
/// and ordinary values.
const EDGE: &[&str] = &[
    "0",
    "-0.0",
    "1",
    "-1",
    "0.5",
    "2.0",
    "3",
    "1e308",
    "-1e308",
    "5e-324",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "1e12",
    "1e-12",
    "0.7071067811865476",
    "100",
];

fn edge() -> impl Strategy<Value = String> {
    prop::sample::select(EDGE).prop_map(String::from)
}

/// An array of `n` edge numbers, or of a wrong length, or not an array at all.
fn vector(n: usize) -> impl Strategy<Value = String> {
    prop_oneof![
        4 => prop::collection::vec(edge(), n).prop_map(|v| format!("[{}]", v.join(", "))),
        1 => prop::collection::vec(edge(), 0..7).prop_map(|v| format!("[{}]", v.join(", "))),
        1 => Just("\"text\"".to_string()),
        1 => Just("[[1, 0, 0], [0, 1, 0]]".to_string()),
        1 => edge(),
    ]
}

/// A value for a key that wants a count.
fn count() -> impl Strategy<Value = String> {
    prop::sample::select(
        &[
            "0", "1", "2", "3", "4", "5", "7", "9", "12", "25", "-1", "10001", "1000000", "2.5",
            "\"5\"", "true",
        ][..],
    )
    .prop_map(String::from)
}

/// One spec as `(table, key, value)` lines; pins are tables of their own.
type Lines = Vec<(String, String, String)>;

fn pick(values: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop::sample::select(values).prop_map(String::from)
}

/// A valid spec, as lines: good values for every key present.
fn valid_spec() -> impl Strategy<Value = Lines> {
    (
        pick(&[
            "[1.0, 1.0, 1.0]",
            "[3.0, 1.0, 2.0]",
            "[[2.0, 0.1, 0.0], [0.1, 1.5, 0.05], [0.0, 0.05, 1.0]]",
            "[1e-3, 2e-3, 1.5e-3]",
        ]),
        pick(&["[1.0, 1.0, 1.0]", "[0.5, 2.0, 1.0]", "[1e-3, 1e-3, 2e-3]"]),
        prop::option::of(pick(&["[-1.0, -1.0, -1.0]", "[-0.5, -2.0, -1.0]"])),
        pick(&["[0.0, 0.0, 0.0, 1.0]", "[0.5, -0.5, 0.5, 0.5]"]),
        pick(&[
            "[0.0, 0.0, 1.0, 0.0]",
            "[0.0, 0.0, 0.7071067811865476, 0.7071067811865476]",
            "[0.0, 0.0, 0.0, -1.0]",
            "[0.1, 0.2, 0.3, 0.9273618495495703]",
        ]),
        prop::option::of(pick(&["[0.0, 0.0, 0.0]", "[0.05, 0.0, -0.02]"])),
        prop::option::of(pick(&["[0.0, 0.0, 0.0]", "[0.0, 0.03, 0.0]"])),
        (
            prop::option::of(pick(&[
                "\"idvd\"",
                "\"idvd\"",
                "\"eigenaxis\"",
                "\"pseudospectral\"",
            ])),
            prop::option::of(pick(&["3", "5", "7"])),
            prop::option::of(pick(&["2", "3", "12", "25"])),
            prop::option::of(pick(&["\"eq20\"", "\"eq36\"", "\"eq20-cone\""])),
            prop::option::of(pick(&["\"points\"", "\"continuous\""])),
            prop::option::of(pick(&["1", "2", "4"])),
            prop::option::of(pick(&["1", "2"])),
            prop::option::of(pick(&["0", "7"])),
            prop::option::of(pick(&["8", "12"])),
            prop::option::of(pick(&["\"gauss\"", "\"radau\""])),
            prop::option::of(pick(&["\"idvd\"", "\"eigenaxis\""])),
            prop::option::of(pick(&["1", "1"])),
        ),
    )
        .prop_map(|(inertia, tmax, tmin, q0, qf, w0, wf, m)| {
            let mut l: Lines = Vec::new();
            let mut push = |t: &str, k: &str, v: Option<String>| {
                if let Some(v) = v {
                    l.push((t.into(), k.into(), v));
                }
            };
            push("body", "inertia", Some(inertia));
            push("body", "torque_max", Some(tmax));
            push("body", "torque_min", tmin);
            push("boundary", "q0", Some(q0));
            push("boundary", "qf", Some(qf));
            push("boundary", "w0", w0);
            push("boundary", "wf", wf);
            let (name, order, points, law, feas, starts, polish, seed, nodes, col, start, pin) = m;
            let ps = name.as_deref() == Some("\"pseudospectral\"");
            let eig = name.as_deref() == Some("\"eigenaxis\"");
            let idvd_keys = !(eig || ps && start.as_deref() == Some("\"eigenaxis\""));
            push("method", "name", name);
            if eig {
                push("method", "points", points.clone());
            }
            if idvd_keys {
                let five = order.as_deref() != Some("3");
                push("method", "order", order);
                push("method", "points", points);
                push("method", "speed_law", law);
                push("method", "feasibility", feas);
                push("method", "starts", starts.clone());
                if starts.is_some() {
                    push("method", "polish", polish);
                }
                push("method", "seed", seed);
                if five && pin.is_some() {
                    push("method.pin", "at", Some("\"end\"".into()));
                    push("method.pin", "derivative", Some("1".into()));
                    push("method.pin", "value", Some("[0.0, 0.0, 0.0]".into()));
                }
            }
            if ps {
                push("method", "nodes", nodes);
                push("method", "collocation", col);
                push("method", "start", start);
                push("method", "coarse_nodes", Some("0".into()));
            }
            l
        })
}

/// A valid translation spec, as lines.
fn valid_translation_spec() -> impl Strategy<Value = Lines> {
    (
        pick(&["100.0", "1.0", "2500"]),
        pick(&["[0.1, 0.1, 0.1]", "[0.5, 0.2, 0.3]"]),
        prop::option::of(pick(&["0.12", "1.0"])),
        prop::option::of(pick(&["0.0010618", "0.0"])),
        pick(&["[0.0, -10.0, 0.0]", "[5.0, 3.0, -2.0]"]),
        pick(&["[0.0, 10.0, 0.0]", "[0.0, 0.0, 0.0]", "[20.0, 0.0, 1.0]"]),
        prop::option::of(pick(&["[0.0, 0.01, 0.0]", "[0.0, 0.0, 0.0]"])),
        prop::option::of(pick(&["[0.0, 0.0, 0.0]", "[0.001, 0.0, 0.0]"])),
        prop::option::of(pick(&["1.0", "2.0"])),
        (
            prop::option::of(pick(&["3", "5", "7"])),
            prop::option::of(pick(&["2", "12", "25"])),
            prop::option::of(pick(&["\"eq20\"", "\"eq36\""])),
            prop::option::of(pick(&["\"points\"", "\"continuous\""])),
            prop::option::of(pick(&["\"effort\"", "\"time-effort\"", "\"time\""])),
        ),
    )
        .prop_map(|(mass, f, norm, n, r0, rf, vf, a0, radius, m)| {
            let mut l: Lines = vec![("".into(), "model".into(), "\"translation\"".into())];
            let mut push = |t: &str, k: &str, v: Option<String>| {
                if let Some(v) = v {
                    l.push((t.into(), k.into(), v));
                }
            };
            push("vehicle", "mass", Some(mass));
            push("vehicle", "force_max", Some(f));
            push("vehicle", "force_norm_max", norm);
            match n {
                Some(n) => {
                    push("dynamics", "kind", Some("\"cw\"".into()));
                    push("dynamics", "mean_motion", Some(n));
                }
                None => push("dynamics", "kind", Some("\"double-integrator\"".into())),
            }
            push("boundary", "r0", Some(r0));
            push("boundary", "rf", Some(rf));
            push("boundary", "vf", vf);
            let (order, points, law, feas, objective) = m;
            if order.as_deref() != Some("3") {
                push("boundary", "a0", a0);
            }
            if let Some(r) = radius {
                push("keep_out", "center", Some("[100.0, 100.0, 100.0]".into()));
                push("keep_out", "radius", Some(r));
            }
            push("method", "order", order);
            push("method", "points", points);
            push("method", "speed_law", law);
            push("method", "feasibility", feas);
            match objective.as_deref() {
                Some("\"effort\"") => {
                    push("method", "objective", objective.clone());
                    push("method", "tf", Some("5000.0".into()));
                }
                Some("\"time-effort\"") => {
                    push("method", "objective", objective.clone());
                    push("method", "effort_weight", Some("10.0".into()));
                }
                _ => push("method", "objective", objective),
            }
            l
        })
}

/// A bad value for any key: edge numbers, wrong lengths and types.
fn bad_value() -> impl Strategy<Value = String> {
    prop_oneof![
        edge(),
        count(),
        vector(3),
        vector(4),
        Just("\"text\"".to_string()),
        Just("[[1, 0, 0], [0, 1, 0], [0, 0]]".to_string()),
        Just("{ a = 1 }".to_string()),
    ]
}

/// Render lines as TOML (each pin line group as one `[[method.pin]]` table).
fn render(l: &Lines) -> String {
    let mut out = String::new();
    let mut table = String::new();
    for (t, k, v) in l {
        if *t != table || (t == "method.pin" && k == "at") {
            table = t.clone();
            if t == "method.pin" {
                out.push_str("[[method.pin]]\n");
            } else if !t.is_empty() {
                out.push_str(&format!("[{t}]\n"));
            }
        }
        out.push_str(&format!("{k} = {v}\n"));
    }
    out
}

/// A whole spec file: a valid one, most of the time broken in zero to two places (a
/// value replaced by an edge or ill-typed one, a line dropped or doubled, an unknown key,
/// a syntax error).
fn spec_text() -> impl Strategy<Value = String> {
    (
        prop_oneof![2 => valid_spec(), 1 => valid_translation_spec()],
        prop::collection::vec((0..4usize, any::<prop::sample::Index>(), bad_value()), 0..3),
    )
        .prop_map(|(mut l, muts)| {
            let mut prefix = String::new();
            for (kind, at, v) in muts {
                if l.is_empty() {
                    break;
                }
                let i = at.index(l.len());
                match kind {
                    0 => l[i].2 = v,
                    1 => {
                        l.remove(i);
                    }
                    2 => {
                        let extra = (
                            l[i].0.clone(),
                            ["colour", "inertia", "order"][i % 3].to_string(),
                            v,
                        );
                        l.insert(i, extra);
                    }
                    _ => {
                        prefix = [
                            "model = \"translation\"\n",
                            "x = [1, 2\n",
                            "\u{0}=\n",
                            "model = 3\n",
                        ][i % 4]
                            .into()
                    }
                }
            }
            format!("{prefix}{}", render(&l))
        })
}

/// The tables and keys a spec error may name.
const KEY_ROOTS: &[&str] = &[
    "spec", "model", "body", "boundary", "method", "colour", "extra", "vehicle", "dynamics",
    "keep_out", "inertia", "order",
];

/// Whether every number of a CSV file and of a JSON value is finite.
fn csv_finite(text: &str) -> bool {
    text.lines().skip(1).all(|l| {
        l.split(',')
            .all(|v| v.parse::<f64>().is_ok_and(|x| x.is_finite()))
    })
}

fn json_finite(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Number(n) => n.as_f64().is_some_and(|x| x.is_finite()),
        serde_json::Value::Array(a) => a.iter().all(json_finite),
        serde_json::Value::Object(o) => o.values().all(json_finite),
        _ => true,
    }
}

/// Whether the spec would take long to solve in a debug build (only small valid specs
/// are solved here; the campaign covers the planner at scale).
fn expensive(text: &str) -> bool {
    ["= 10001", "= 1000000", "= 1e308", "= 1e12"]
        .iter()
        .any(|s| text.contains(s))
}

proptest! {
    #![proptest_config(Config { cases: 512, ..Config::default() })]

    /// Parsing never panics, and a rejected spec names a key under a table of the spec.
    #[test]
    fn any_spec_parses_or_names_a_key(text in spec_text()) {
        if let Err(e) = Spec::parse(&text) {
            let root = e.key.split(['.', '[', ' ']).next().unwrap_or("");
            prop_assert!(KEY_ROOTS.contains(&root), "key {:?}: {}", e.key, e.message);
            prop_assert!(!e.message.is_empty());
        }
    }
}

proptest! {
    #![proptest_config(Config { cases: 256, ..Config::default() })]

    /// `idvd solve` in-process: exit 0, 1 or 2; exit 2 exactly for the specs the parser
    /// rejects; exit 0 only with finite outputs; nothing written unless it succeeded or
    /// the solver failed honestly (exit 1).
    #[test]
    fn idvd_solve_exits_cleanly_with_finite_outputs(text in spec_text()) {
        prop_assume!(!expensive(&text));
        let d = std::env::temp_dir().join(format!("idvd-fuzz-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let spec = d.join("spec.toml");
        std::fs::write(&spec, &text).unwrap();
        let (csv, json) = (d.join("out.csv"), d.join("out.json"));
        let code = idvd::cli::run([
            "idvd", "solve", spec.to_str().unwrap(), "--csv", csv.to_str().unwrap(),
            "--json", json.to_str().unwrap(), "--quiet",
        ]);
        let parsed = Spec::parse(&text);
        match code {
            0 => {
                prop_assert!(parsed.is_ok());
                prop_assert!(csv_finite(&std::fs::read_to_string(&csv).unwrap()));
                let s: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
                prop_assert!(json_finite(&s), "{s}");
                prop_assert!(s["converged"] == true && s["verified"] == true, "{s}");
            }
            1 => prop_assert!(parsed.is_ok()),
            2 => {
                prop_assert!(parsed.is_err(), "exit 2 for a valid spec");
                prop_assert!(!csv.exists() && !json.exists());
            }
            other => prop_assert!(false, "exit code {other}"),
        }
        // no temporary files are left either way
        for e in std::fs::read_dir(&d).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            prop_assert!(!name.ends_with(".tmp"), "{name}");
        }
    }
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -10.0..10.0f64,
        1 => prop::num::f64::ANY,
        1 => prop::sample::select(&[0.0, -0.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, f64::MIN_POSITIVE, 5e-324, 1e-300, 1e300][..]),
    ]
}

fn arr<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    prop::collection::vec(any_f64(), N).prop_map(|v| std::array::from_fn(|i| v[i]))
}

proptest! {
    #![proptest_config(Config { cases: 256, ..Config::default() })]

    /// The library's constructors and evaluators take any numbers without panicking: they
    /// return typed errors or finite values.
    #[test]
    fn library_entry_points_never_panic(
        inertia in arr::<3>(),
        full in arr::<9>(),
        bounds in arr::<6>(),
        q0 in arr::<4>(),
        qf in arr::<4>(),
        w in arr::<6>(),
        p in arr::<5>(),
        tau in any_f64(),
        omega in prop::collection::vec(arr::<3>(), 1..8),
    ) {
        let _ = RigidBody::principal(inertia);
        let m = [[full[0], full[1], full[2]], [full[3], full[4], full[5]], [full[6], full[7], full[8]]];
        let _ = RigidBody::new(m);
        let _ = TorqueBounds::new([bounds[0], bounds[1], bounds[2]], [bounds[3], bounds[4], bounds[5]]);
        let _ = Quat::unit(q0, "q0");
        let body = RigidBody::principal([1.0, 2.0, 3.0]).unwrap();
        let tb = TorqueBounds::symmetric([1.0; 3]).unwrap();
        let _ = Maneuver::new(body, tb, q0, qf, [w[0], w[1], w[2]], [w[3], w[4], w[5]]);
        let _ = EigenaxisSlew::rest_to_rest(
            &body, &tb, Quat::new(q0[0], q0[1], q0[2], q0[3]), Quat::new(qf[0], qf[1], qf[2], qf[3]),
        );
        // speed laws: any parameters of the right length
        let _ = Eq20.check(&p);
        let _ = Eq36.check(&p[..3]);
        let _ = Eq20Cone.check(&p[..3]);
        if Eq36.check(&p[..3]).is_ok() && tau.is_finite() {
            let tf = Eq36.final_time(&p[..3]);
            prop_assert!(tf.is_finite() && tf > 0.0, "{tf}");
            let _ = Eq36.taylor(&p[..3], tau.clamp(0.0, 1.0), 4);
        }
        // curves: any factors, any tau
        let q = Quat::new(q0[0], q0[1], q0[2], q0[3]);
        if let Ok(c) = QuatBezier::new(q, omega.clone()) {
            let _ = c.value(tau);
            let _ = c.jet(tau, 3);
        }
        // boundary matching: any rates and speed-law series
        let rates = |k: usize| vec![[w[0], w[1], w[2]]; k];
        for order in [3usize, 5, 7] {
            let k = (order - 1) / 2;
            let _ = match_boundary(
                order,
                &BoundaryCondition { q: Quat::identity(), rates: rates(k) },
                &BoundaryCondition { q: Quat::new(qf[0], qf[1], qf[2], qf[3]), rates: rates(k) },
                &Eq36.taylor(&[p[0], p[1], p[2]], 0.0, k),
                &Eq36.taylor(&[p[0], p[1], p[2]], 1.0, k),
            );
        }
    }
}

proptest! {
    #![proptest_config(Config { cases: 64, ..Config::default() })]

    /// The planner on valid but arbitrary maneuvers (any attitudes, inertias and bounds
    /// over three decades, rates up to the bound-limited scale): a typed error, or a
    /// result whose status is honest (a converged result passes its own check).
    #[test]
    fn the_planner_is_honest_on_arbitrary_maneuvers(
        q0 in arr::<4>(), qf in arr::<4>(),
        inertia in prop::collection::vec(-1.5..1.5f64, 3),
        bounds in prop::collection::vec(-1.5..1.5f64, 6),
        w in prop::collection::vec(-1.0..1.0f64, 6),
        order in prop::sample::select(&[3usize, 5, 7][..]),
        continuous in any::<bool>(),
    ) {
        let unit = |q: [f64; 4]| {
            let q = q.map(|x| if x.is_finite() { x.clamp(-1e3, 1e3) } else { 0.3 });
            let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            if n > 1e-3 { q.map(|x| x / n) } else { [0.0, 0.0, 0.0, 1.0] }
        };
        let body = RigidBody::principal([0, 1, 2].map(|i| 10f64.powf(inertia[i]))).unwrap();
        let tb = TorqueBounds::new(
            [0, 1, 2].map(|i| -(10f64.powf(bounds[i]))),
            [3, 4, 5].map(|i| 10f64.powf(bounds[i])),
        ).unwrap();
        let scale = (tb.max[0] / body.inertia()[0][0]).sqrt();
        let rates = |o: usize| [0, 1, 2].map(|i| 0.2 * scale * w[o + i]);
        let Ok(m) = Maneuver::new(body, tb, unit(q0), unit(qf), rates(0), rates(3)) else {
            return Ok(());
        };
        let s = SlewSettings {
            order,
            points: 12,
            starts: 2,
            feasibility: if continuous { Feasibility::Continuous } else { Feasibility::Points },
            threads: 1,
            ..SlewSettings::default()
        };
        if let Ok(sol) = solve(&m, &s) {
            prop_assert!(sol.tf.is_finite() && sol.tf > 0.0);
            if sol.status.is_converged() {
                let c = sol.verify().unwrap();
                prop_assert!(c.passed, "{c:?}");
            }
        }
    }
}
