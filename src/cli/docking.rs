//! `model = "docking"` on the command line: the spec's tables `[orbit]`, `[chaser]`,
//! `[target]`, `[docking]` and `[method]`, validated key by key, and the solve with its check.
use super::reader::{err, short, short_list, Section, SpecError};
use super::solve::{
    failed, median, timed, Check, DockingReport, LawSummary, Outcome, Rows, SolveOptions, Summary,
};
use super::spec::{
    body, check_law_size, inertia, mass_and_force, planner_keys, reference_settings_with,
    NearOptimal, PsDefaults, MAX_MEAN_MOTION, MAX_RATE, PRESET_LAW, TIME_SCALE,
};
use super::CliError;
use attitude::Quat;
use flatness_core::problem::FlatProblem;
use flatness_core::SpeedLaw;
use translation::docking::reference::{solve_reference, verify_reference, ReferenceSettings};
use translation::docking::{
    default_plan, solve, Docking, DockingMode, DockingProblem, DockingSettings, MAX_ORDER,
};
use translation::TransferError;

/// A docking spec.
#[derive(Debug, Clone, PartialEq)]
pub struct DockingSpec {
    /// The docking.
    pub docking: Docking,
    /// The IDVD settings (for `name = "pseudospectral"`: of its warm start).
    pub settings: DockingSettings,
    /// `name = "pseudospectral"`: the true minimum-time docking's settings.
    pub reference: Option<ReferenceSettings>,
}

/// The root keys of a docking spec.
pub const ROOT_KEYS: &[&str] = &["model", "orbit", "chaser", "target", "docking", "method"];
const ORBIT_KEYS: &[&str] = &["mu", "a"];
const CHASER_KEYS: &[&str] = &[
    "mass",
    "inertia",
    "force_max",
    "torque_max",
    "torque_min",
    "port",
    "r0",
    "v0",
    "q0",
    "w0",
];
const TARGET_KEYS: &[&str] = &["inertia", "q0", "w0", "port"];
const DOCKING_KEYS: &[&str] = &["mode", "q_dock", "keep_out_radius", "frame_rotation"];
const IDVD_KEYS: &[&str] = &[
    "preset",
    "order",
    "points",
    "speed_law",
    "law_degree",
    "law_pieces",
    "feasibility",
    "starts",
    "polish",
    "seed",
    "objective",
    "tf",
    "effort_weight",
];
const PS_KEYS: &[&str] = &["nodes", "collocation", "coarse_nodes", "max_iter"];
/// A target span beyond this, s (ten times the first guess of `t_f` with the target at
/// rest), puts a [`TransferError::TargetSpan`] on the chaser's force bound rather than on the
/// target's rate.
const MAX_PLAN_SPAN: f64 = 1e6;
/// Largest port offset and start distance, m.
const MAX_LENGTH: f64 = 1e6;

/// A unit quaternion (scalar last) of a section.
fn unit(s: &Section, k: &'static str, required: bool) -> Result<Option<Quat<f64>>, SpecError> {
    let v = if required {
        Some(s.vector_req::<4>(k)?)
    } else {
        s.vector::<4>(k)?
    };
    v.map(|v| Quat::unit(v, k).map_err(|e| err(&s.key(k), e)))
        .transpose()
}

/// A length vector (m) of a section.
fn length(s: &Section, k: &str, required: bool) -> Result<[f64; 3], SpecError> {
    let v = if required {
        s.vector_req::<3>(k)?
    } else {
        s.vector::<3>(k)?.unwrap_or([0.0; 3])
    };
    if v.iter().any(|x| x.abs() > MAX_LENGTH) {
        return Err(err(
            &s.key(k),
            format!(
                "components above {} m are not supported, got {}",
                short(MAX_LENGTH),
                short_list(&v)
            ),
        ));
    }
    Ok(v)
}

/// A body rate (rad/s) of a section.
fn rate(s: &Section, k: &str) -> Result<[f64; 3], SpecError> {
    let v = s.vector::<3>(k)?.unwrap_or([0.0; 3]);
    if v.iter().any(|x| x.abs() > MAX_RATE) {
        return Err(err(
            &s.key(k),
            format!(
                "body rates above {} rad/s per axis are not supported, got {}",
                short(MAX_RATE),
                short_list(&v)
            ),
        ));
    }
    Ok(v)
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Parse a `model = "docking"` spec.
pub fn docking_spec(top: &Section) -> Result<DockingSpec, SpecError> {
    let o = top.section_req("orbit", ORBIT_KEYS)?;
    let mu = o.number_req("mu")?;
    if !(mu.is_finite() && mu > 0.0) {
        return Err(err(
            &o.key("mu"),
            format!("must be positive, got {}", short(mu)),
        ));
    }
    let a = o.number_req("a")?;
    if !(a.is_finite() && a > 0.0) {
        return Err(err(
            &o.key("a"),
            format!("must be positive, got {}", short(a)),
        ));
    }
    let n = (mu / (a * a * a)).sqrt();
    if !(n.is_finite() && n <= MAX_MEAN_MOTION) {
        return Err(err(
            &o.key("a"),
            format!(
                "the mean motion sqrt(mu / a^3) = {} rad/s; at most {} is supported (check the units: m^3/s^2 and m)",
                short(n),
                short(MAX_MEAN_MOTION)
            ),
        ));
    }
    let c = top.section_req("chaser", CHASER_KEYS)?;
    let (mass, force_max) = mass_and_force(&c)?;
    let (chaser_body, torque_bounds) = body(&c)?;
    let chaser_port = length(&c, "port", true)?;
    let r0 = length(&c, "r0", true)?;
    let v0 = length(&c, "v0", false)?;
    let q0 = unit(&c, "q0", false)?.unwrap_or_else(Quat::identity);
    let w0 = rate(&c, "w0")?;
    let t = top.section_req("target", TARGET_KEYS)?;
    let target_body = inertia(&t)?;
    let target_q0 = unit(&t, "q0", false)?.unwrap_or_else(Quat::identity);
    let target_w0 = rate(&t, "w0")?;
    let target_port = length(&t, "port", true)?;
    let empty = toml::Table::new();
    let dk = match top.section("docking", DOCKING_KEYS)? {
        Some(s) => s,
        None => Section::new("docking", &empty, DOCKING_KEYS)?,
    };
    let q_dock = unit(&dk, "q_dock", false)?.unwrap_or_else(Quat::identity);
    let mode = match dk.choice("mode", &["full", "port"])? {
        Some("port") => DockingMode::Port { q_dock },
        _ => DockingMode::Full { q_dock },
    };
    let keep_out_radius = dk.number("keep_out_radius")?;
    if let Some(r) = keep_out_radius {
        let key = dk.key("keep_out_radius");
        if !(r.is_finite() && r > 0.0 && r <= MAX_LENGTH) {
            return Err(err(&key, format!("must be positive, got {}", short(r))));
        }
        if norm(r0) <= r {
            return Err(err(
                &c.key("r0"),
                format!(
                    "lies inside the keep-out sphere ({} m from the target, radius {})",
                    short(norm(r0)),
                    short(r)
                ),
            ));
        }
        if let DockingMode::Full { q_dock } = mode {
            let rc = q_dock.rotate(chaser_port);
            let docked = norm(std::array::from_fn(|i| target_port[i] - rc[i]));
            if docked <= r {
                return Err(err(
                    &key,
                    format!(
                        "docked, the chaser's centre is {} m from the target's: inside the radius {}",
                        short(docked),
                        short(r)
                    ),
                ));
            }
        }
    }
    let frame_rotation = dk.boolean("frame_rotation")?.unwrap_or(false);
    let docking = Docking {
        mean_motion: n,
        mass,
        chaser_body,
        force_max,
        torque_bounds,
        chaser_port,
        r0,
        v0,
        q0,
        w0,
        target_body,
        target_q0,
        target_w0,
        target_port,
        mode,
        keep_out_radius,
        frame_rotation,
    };
    // the key each geometric check of Docking::validate is about
    docking.validate().map_err(|e| {
        let m = e.to_string();
        let key = if m.starts_with("r0 ") {
            "chaser.r0"
        } else if m.starts_with("q_dock docks") {
            "docking.q_dock"
        } else if m.starts_with("keep-out radius") || m.starts_with("docked,") {
            "docking.keep_out_radius"
        } else {
            "docking"
        };
        err(key, e)
    })?;
    let keys: Vec<&str> = ["name"]
        .iter()
        .chain(IDVD_KEYS)
        .chain(PS_KEYS)
        .copied()
        .collect();
    let mut all = keys.clone();
    all.push("pin");
    let m = match top.section("method", &all)? {
        Some(s) => s,
        None => Section::new("method", &empty, &all)?,
    };
    if m.has("pin") {
        return Err(err(
            &m.key("pin"),
            "does not apply to model = \"docking\" (the boundary derivatives are all free)",
        ));
    }
    let name = m
        .choice("name", &["idvd", "pseudospectral"])?
        .unwrap_or("idvd");
    let reference = if name == "pseudospectral" {
        if m.has("objective") {
            return Err(err(
                &m.key("objective"),
                "does not apply to name = \"pseudospectral\" (the reference minimises t_f)",
            ));
        }
        Some(reference_settings(&m)?)
    } else {
        if let Some(k) = m.present(PS_KEYS).first() {
            return Err(err(&m.key(k), "applies only to name = \"pseudospectral\""));
        }
        None
    };
    let k = planner_keys(
        &m,
        MAX_ORDER,
        NearOptimal {
            order: 7,
            speed_law: PRESET_LAW,
        },
    )?;
    // (attitude and position derivatives at both ends, and the port mode's free end)
    check_law_size(
        &m,
        k.order,
        12 * ((k.order - 1) / 2 - 1) + 6,
        k.plan.speed_law,
    )?;
    let problem =
        DockingProblem::new(&docking, k.order, 1.0).map_err(|e| err("method.order", e))?;
    let tf = 1.0 / problem.hints().speed;
    if !(TIME_SCALE.0..=TIME_SCALE.1).contains(&tf) {
        return Err(err(
            "chaser.force_max",
            format!(
                "with these bounds, inertias, mass and distances the docking takes about {} s; {}..{} s is supported (check the units)",
                short(tf),
                short(TIME_SCALE.0),
                short(TIME_SCALE.1)
            ),
        ));
    }
    let d = default_plan();
    Ok(DockingSpec {
        docking,
        settings: DockingSettings {
            order: k.order,
            plan: solvers::idvd::PlanSettings {
                sqp: d.sqp,
                ..k.plan
            },
            ..DockingSettings::default()
        },
        reference,
    })
}

/// The docking's pseudospectral defaults: 40 nodes from a 20-node solve (nodes / 2), 300 SQP
/// iterations per stage.
const PS_DEFAULTS: PsDefaults = PsDefaults {
    nodes: 40,
    coarse: |nodes| (nodes > 20).then_some(nodes / 2),
    max_iter: 300,
};

/// The pseudospectral keys of `[method]` with the docking's defaults.
fn reference_settings(m: &Section) -> Result<ReferenceSettings, SpecError> {
    let r = reference_settings_with(m, &PS_DEFAULTS)?;
    Ok(ReferenceSettings {
        collocation: r.collocation,
        nodes: r.nodes,
        coarse_nodes: r.coarse_nodes,
        sqp: r.sqp,
        ..ReferenceSettings::default()
    })
}

/// Solve a docking spec and check the result.
pub fn run(spec: &DockingSpec, opts: &SolveOptions) -> Result<Outcome, CliError> {
    let s = &spec.settings;
    let (sol, times) = timed(opts.repeat, || solve(&spec.docking, s)).map_err(|e| match e {
        // the target's rotation over the plan is beyond what is propagated: the chaser's
        // authority is at fault when the span alone, with the target at rest, is more than
        // MAX_PLAN_SPAN s; otherwise the target's rate
        e @ TransferError::TargetSpan { .. } => {
            let at_rest = Docking {
                target_w0: [0.0; 3],
                ..spec.docking.clone()
            };
            let span = DockingProblem::new(&at_rest, s.order, 1.0)
                .map_or(f64::INFINITY, |p| s.span_factor / p.hints().speed);
            let key = if span > MAX_PLAN_SPAN {
                "chaser.force_max"
            } else {
                "target.w0"
            };
            CliError::Spec(err(key, e))
        }
        e => failed(e),
    })?;
    let p = &s.plan;
    if let Some(rs) = &spec.reference {
        let warm_time = median(&times);
        let (r, times) = timed(opts.repeat, || solve_reference(&sol, rs)).map_err(failed)?;
        let v = verify_reference(&spec.docking, &r).map_err(failed)?;
        let mut nodes_max = [0.0f64; 6];
        for u in &r.trajectory.node_controls {
            for k in 0..6 {
                nodes_max[k] = nodes_max[k].max(u[k].abs());
            }
        }
        let mut dense_max = [0.0f64; 6];
        for i in 0..2001 {
            let u = r.trajectory.control_lagrange(r.tf * i as f64 / 2000.0);
            for k in 0..6 {
                dense_max[k] = dense_max[k].max(u[k].abs());
            }
        }
        let success = r.status.is_success();
        let status = match (success, v.passed) {
            (true, false) => "Unverified".to_string(),
            _ => format!("{:?}", r.status),
        };
        let three = |a: &[f64]| [a[0], a[1], a[2]];
        return Ok(Outcome::new(
            Summary {
                method: "pseudospectral".into(),
                order: None,
                points: None,
                speed_law: None,
                law: LawSummary::default(),
                feasibility: None,
                tf: r.tf,
                status,
                solver_status: format!("{:?}", r.status),
                converged: success && v.passed,
                verified: v.passed,
                iterations: r.iterations,
                starts: 1,
                best_start: 0,
                refinements: 0,
                solve_time_s: median(&times),
                solve_times_s: times,
                max_abs_torque_nodes: Some(three(&nodes_max[3..])),
                max_abs_torque_dense: Some(three(&dense_max[3..])),
                max_abs_force_nodes: Some(three(&nodes_max[..3])),
                max_abs_force_dense: Some(three(&dense_max[..3])),
                max_force_norm_dense: None,
                min_keep_out_distance: None,
                docking: Some(DockingReport {
                    port_position_error_m: v.port_position_error_m,
                    port_velocity_error_mps: v.port_velocity_error_mps,
                    attitude_error_deg: v.attitude_error_deg,
                    rate_error_degps: v.rate_error_degps,
                    min_keep_out_distance_m: v.min_keep_out_distance_m,
                }),
                dense_violation: v.lagrange_overshoot.max(0.0),
                decision: vec![r.tf],
                evaluation_points: r.trajectory.node_t.len(),
                nodes: Some(rs.nodes),
                collocation: Some(format!("{:?}", rs.collocation).to_lowercase()),
                start: Some("idvd".into()),
                warm_start_tf: Some(sol.tf),
                warm_start_time_s: Some(warm_time),
                verification: Check::DockingReference(v),
            },
            Rows::DockingReference(Box::new(r)),
        ));
    }
    let check = sol.verify().map_err(failed)?;
    let solver_converged = sol.status.is_converged();
    let status = match (solver_converged, check.passed) {
        (true, true) => "Converged".to_string(),
        (true, false) => "Unverified".to_string(),
        _ => format!("{:?}", sol.status),
    };
    Ok(Outcome::new(
        Summary {
            method: "idvd".into(),
            order: Some(s.order),
            points: Some(p.points),
            speed_law: Some(p.speed_law.name().into()),
            law: LawSummary::of(
                p.speed_law,
                &sol.decision[sol.decision.len() - p.speed_law.n_params()..],
            ),
            feasibility: Some(format!("{:?}", p.feasibility).to_lowercase()),
            tf: sol.tf,
            status,
            solver_status: format!("{:?}", sol.status),
            converged: solver_converged && check.passed,
            verified: check.passed,
            iterations: sol.iterations,
            starts: sol.starts,
            best_start: sol.best_start,
            refinements: sol.refinements,
            solve_time_s: median(&times),
            solve_times_s: times,
            max_abs_torque_nodes: Some(sol.max_abs_torque_nodes),
            max_abs_torque_dense: Some(sol.max_abs_torque_dense),
            max_abs_force_nodes: Some(sol.max_abs_force_nodes),
            max_abs_force_dense: Some(sol.max_abs_force_dense),
            max_force_norm_dense: None,
            min_keep_out_distance: None,
            docking: Some(DockingReport {
                port_position_error_m: check.port_position_error_m,
                port_velocity_error_mps: check.port_velocity_error_mps,
                attitude_error_deg: check.attitude_error_deg,
                rate_error_degps: check.rate_error_degps,
                min_keep_out_distance_m: check.min_keep_out_distance_m,
            }),
            dense_violation: sol.dense_violation,
            decision: sol.decision.clone(),
            evaluation_points: sol.taus.len(),
            nodes: None,
            collocation: None,
            start: None,
            warm_start_tf: None,
            warm_start_time_s: None,
            verification: Check::Docking(check),
        },
        Rows::Docking(Box::new(sol)),
    ))
}

/// What a docking that did not converge may have been asked beyond reach, for the error
/// message: the Clohessy-Wiltshire gravity gradient at the start distance against the force
/// bound, and in full mode the target's angular momentum and revolutions, which the chaser
/// must take up and then follow with a single quaternion curve.
pub fn reach_note(spec: &DockingSpec, tf: f64) -> Option<String> {
    let d = &spec.docking;
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let f_min = d.force_max.iter().copied().fold(f64::INFINITY, f64::min);
    let mut notes = Vec::new();
    // the radial CW term 3 n^2 x at the start distance, per unit mass
    let gradient = 3.0 * d.mean_motion * d.mean_motion * norm(d.r0) * d.mass;
    if gradient > f_min {
        notes.push(format!(
            "the gravity gradient of the orbit (3 n^2 |r0| m = {gradient:.3e} N) exceeds the smallest force bound ({f_min:.3e} N)"
        ));
    }
    if matches!(d.mode, DockingMode::Full { .. }) && tf.is_finite() {
        let turns = norm(d.target_w0) * tf / std::f64::consts::TAU;
        let h = norm(d.chaser_body.apply(d.target_w0));
        let t_min = (0..3)
            .map(|i| d.torque_bounds.max[i].min(-d.torque_bounds.min[i]))
            .fold(f64::INFINITY, f64::min);
        // (the literature case turns about 1.2 revolutions and plans; 3 is well beyond)
        if turns > 3.0 {
            notes.push(format!(
                "the target turns about {turns:.1} revolutions over the best iterate's t_f = {tf:.1} s, and matching its rate takes about {h:.3e} N m s of angular momentum ({:.1} s at the smallest torque bound): a full-mode attitude curve of order {} may not follow that tumble (mode = \"port\" matches the ports only)",
                h / t_min,
                spec.settings.order
            ));
        }
    }
    (!notes.is_empty()).then(|| notes.join("; "))
}
