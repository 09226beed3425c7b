//! `idvd simulate`: fly an attitude spec's IDVD plan in closed loop with replanning
//! (`attitude::closed_loop`), from the spec's `[body]`, `[boundary]` and `[method]` and a
//! `[simulation]` table.
use super::output::Outputs;
use super::reader::{err, parse_toml, short, Section, SpecError, VectorOrMatrix};
use super::spec::{AttitudeMethod, Spec};
use super::CliError;
use attitude::closed_loop::{
    simulate, ClosedLoopRun, ClosedLoopSettings, InertiaError, SimulationError,
};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

const SIMULATION_KEYS: &[&str] = &[
    "inertia_error",
    "disturbance_torque",
    "noise_attitude_deg",
    "noise_rate",
    "seed",
    "control_period",
    "replan_period",
    "replan_iterations",
    "deadline",
    "final_phase",
    "bandwidth",
    "damping",
    "hold",
    "plan_margin",
    "attitude_tolerance_deg",
    "rate_tolerance",
];

pub use attitude::closed_loop::MAX_STEPS;

/// `[simulation]`: the closed-loop settings (defaults of [`ClosedLoopSettings`] for the keys
/// left out).
pub fn settings(s: &Section) -> Result<ClosedLoopSettings, SpecError> {
    let d = ClosedLoopSettings::default();
    let inertia_error = match s.vector_or_matrix("inertia_error")? {
        None => d.inertia_error,
        Some(VectorOrMatrix::Vector(v)) => InertiaError::PerAxis(v),
        Some(VectorOrMatrix::Matrix(m)) => InertiaError::Matrix(m),
    };
    let num =
        |k: &str, default: f64| -> Result<f64, SpecError> { Ok(s.number(k)?.unwrap_or(default)) };
    let c = ClosedLoopSettings {
        inertia_error,
        disturbance_torque: s
            .vector::<3>("disturbance_torque")?
            .unwrap_or(d.disturbance_torque),
        noise_attitude_deg: num("noise_attitude_deg", d.noise_attitude_deg)?,
        noise_rate: num("noise_rate", d.noise_rate)?,
        seed: s
            .integer("seed", 0, i64::MAX)?
            .map(|v| v as u64)
            .unwrap_or(d.seed),
        control_period: num("control_period", d.control_period)?,
        replan_period: num("replan_period", d.replan_period)?,
        replan_iterations: s
            .integer("replan_iterations", 1, 1_000_000)?
            .map_or(d.replan_iterations, |v| v as usize),
        deadline: s.number("deadline")?,
        final_phase: num("final_phase", d.final_phase)?,
        bandwidth: num("bandwidth", d.bandwidth)?,
        damping: num("damping", d.damping)?,
        hold: num("hold", d.hold)?,
        plan_margin: num("plan_margin", d.plan_margin)?,
        attitude_tolerance_deg: num("attitude_tolerance_deg", d.attitude_tolerance_deg)?,
        rate_tolerance: num("rate_tolerance", d.rate_tolerance)?,
    };
    c.validate().map_err(|e| spec_error(s, e))?;
    Ok(c)
}

/// A settings error as a spec error naming its key in `[simulation]`.
fn spec_error(s: &Section, e: SimulationError) -> SpecError {
    match e {
        SimulationError::Invalid { key, message } => err(&s.key(key), message),
        other => err(&s.key(""), other),
    }
}

/// The JSON summary of `idvd simulate`.
#[derive(Debug, Clone, Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    summary: &'a attitude::closed_loop::ClosedLoopSummary,
    settings: &'a ClosedLoopSettings,
    replan_log: &'a [attitude::closed_loop::Replan],
}

fn write_csv(run: &ClosedLoopRun, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(
        w,
        "t,q1,q2,q3,q4,wx,wy,wz,Tx,Ty,Tz,Tff_x,Tff_y,Tff_z,replan"
    )?;
    for s in &run.steps {
        let mut v: Vec<String> = vec![format!("{:e}", s.t)];
        v.extend(
            s.q.iter()
                .chain(&s.omega)
                .chain(&s.torque)
                .chain(&s.feed_forward)
                .map(|x| format!("{x:e}")),
        );
        v.push(u8::from(s.replan).to_string());
        writeln!(w, "{}", v.join(","))?;
    }
    Ok(())
}

/// Run `idvd simulate`; the exit code.
pub fn command(
    spec_path: &Path,
    csv: Option<&Path>,
    json: Option<&Path>,
    quiet: bool,
) -> Result<u8, CliError> {
    let text = std::fs::read_to_string(spec_path)
        .map_err(|e| CliError::Io(format!("cannot read {}: {e}", spec_path.display())))?;
    let mut root = parse_toml(&text).map_err(CliError::Spec)?;
    let sim_table = match root.remove("simulation") {
        Some(toml::Value::Table(t)) => t,
        Some(_) => return Err(CliError::Spec(err("simulation", "must be a table"))),
        None => {
            return Err(CliError::Spec(err(
                "simulation",
                "missing: idvd simulate needs a [simulation] table",
            )))
        }
    };
    let section =
        Section::new("simulation", &sim_table, SIMULATION_KEYS).map_err(CliError::Spec)?;
    let sim = settings(&section).map_err(CliError::Spec)?;
    let spec = Spec::from_table(&root).map_err(CliError::Spec)?;
    let a = match &spec {
        Spec::Attitude(a) => a,
        _ => {
            return Err(CliError::Spec(err(
                "model",
                "idvd simulate flies attitude specs (model = \"attitude\")",
            )))
        }
    };
    let AttitudeMethod::Idvd(plan) = &a.method else {
        return Err(CliError::Spec(err(
            "method.name",
            "idvd simulate replans with IDVD: name = \"idvd\"",
        )));
    };
    let m = &a.maneuver;
    sim.validate_for(m)
        .map_err(|e| CliError::Spec(spec_error(&section, e)))?;
    // the span in control periods, before any work: a one-row-per-period CSV must stay sane.
    // The plan uses plan_margin of the bounds, and the eigenaxis time grows as the inverse
    // square root of the torque (the simulation checks the plan's own t_f again)
    let eig = attitude::EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf)
        .map(|e| e.tf / sim.plan_margin.sqrt())
        .unwrap_or(0.0);
    let steps = (2.0 * eig + sim.hold) / sim.control_period;
    if steps > MAX_STEPS {
        let key = if sim.hold > 2.0 * eig {
            "simulation.hold"
        } else {
            "simulation.control_period"
        };
        return Err(CliError::Spec(err(
            key,
            format!(
                "about {} control periods: at most {} are supported",
                short(steps),
                short(MAX_STEPS)
            ),
        )));
    }
    let mut requested: Vec<(&'static str, &Path)> = Vec::new();
    if let Some(p) = csv {
        requested.push(("--csv", p));
    }
    if let Some(p) = json {
        requested.push(("--json", p));
    }
    let mut outputs = Outputs::stage(&[spec_path], &requested)?;
    let run = simulate(m, plan, &sim).map_err(|e| match e {
        e @ SimulationError::Invalid { .. } => CliError::Spec(spec_error(&section, e)),
        e => CliError::Failed(e.to_string()),
    })?;
    if let Some(w) = outputs.writer("--csv") {
        write_csv(&run, w).map_err(|e| CliError::Io(format!("--csv: {e}")))?;
    }
    let report = Report {
        summary: &run.summary,
        settings: &sim,
        replan_log: &run.replans,
    };
    let text =
        serde_json::to_string_pretty(&report).map_err(|e| CliError::Failed(e.to_string()))?;
    outputs.write_text("--json", &text)?;
    let mut report = outputs.report();
    outputs.commit()?;
    if !quiet {
        let s = &run.summary;
        let ms = |v: Option<f64>| v.map_or("-".into(), |x| format!("{:.2} ms", 1e3 * x));
        let times = &run.replan_times_s;
        let _ = writeln!(
            report,
            "closed loop: planned t_f = {:.4} s; at the end of the run ({:.2} s, {} s after the last plan's end) the attitude is {:.4} deg and the rate {:.2e} rad/s off; {} replans ({} over their budget, {} failed), median {}, max {}; command jump at a replan {:.2e} of the bound; saturated {:.2} s",
            s.tf_planned,
            s.end_time_s,
            sim.hold,
            s.final_attitude_error_deg,
            s.final_rate_error,
            s.replans,
            s.replans_missed,
            s.replans_failed,
            ms(attitude::closed_loop::median(times)),
            ms(times.iter().copied().reduce(f64::max)),
            s.max_command_jump,
            s.saturated_time_s
        );
    }
    let s = &run.summary;
    if !s.reached {
        eprintln!(
            "error: the target was not reached: at the end of the run the attitude is {} deg off (tolerance {} deg) and the rate {} rad/s (tolerance {} rad/s)",
            s.final_attitude_error_deg,
            sim.attitude_tolerance_deg,
            s.final_rate_error,
            sim.rate_tolerance
        );
        return Ok(1);
    }
    Ok(0)
}
