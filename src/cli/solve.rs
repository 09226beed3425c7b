//! `idvd solve`: run a spec's method, check the result, and report it as a JSON summary
//! and a trajectory table.
use super::spec::{AttitudeMethod, AttitudeSpec, ReferenceStart, Spec, TranslationSpec};
use super::CliError;
use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{Error as ArgminError, State, KV};
use attitude::slew::{solve, Maneuver, SlewCheck, SlewSettings, SlewSolution};
use attitude::time_optimal::{self, Guess, ReferenceSettings, ReferenceSolution, Verification};
use attitude::EigenaxisSlew;
use flatness_core::{SpeedLaw, SpeedLawKind, Trajectory};
use serde::Serialize;
use solvers::argmin_sqp::{SqpIterState, SqpObservers};
use std::io::Write;
use std::time::Instant;
use translation::docking::reference::{ReferenceCheck as DockingReferenceCheck, ReferenceDocking};
use translation::docking::{DockingCheck, DockingSolution};
use translation::reference::{
    solve_reference, verify_reference, ReferenceCheck, ReferenceTransfer,
};
use translation::{Transfer, TransferCheck, TransferSolution};

/// Largest `--samples`: a row of the attitude CSV takes about 400 bytes, so this is a file
/// of about 400 MB.
pub const MAX_SAMPLES: usize = 1_000_000;

/// Options of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolveOptions {
    /// Sample the trajectory at this many equally spaced `tau` (default: the evaluation
    /// points, or the nodes).
    pub samples: Option<usize>,
    /// Solve this many times and report the median time.
    pub repeat: usize,
    /// Print the pseudospectral iterations on stderr.
    pub progress: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            samples: None,
            repeat: 1,
            progress: false,
        }
    }
}

/// The checks of a result: one form per method.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Check {
    /// IDVD and the eigenaxis slew: forward integration and the bound on samples.
    Slew(SlewCheck),
    /// Pseudospectral: overshoot of the Lagrange controls and flights of both interpolants.
    Reference(Verification),
    /// Translation: forward integration, the force bounds and the keep-out sphere on samples.
    Transfer(TransferCheck),
    /// Translation, pseudospectral: the Lagrange forces flown forward.
    TransferReference(ReferenceCheck),
    /// Docking: chaser and target flown forward, the bounds and the keep-out sphere on
    /// samples.
    Docking(DockingCheck),
    /// Docking, pseudospectral: the Lagrange forces and torques flown forward.
    DockingReference(DockingReferenceCheck),
}

/// The docking's numbers at the top of the summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DockingReport {
    /// Distance between the two ports at `t_f` in the forward flight, m.
    pub port_position_error_m: f64,
    /// Difference of the ports' velocities, m/s.
    pub port_velocity_error_mps: f64,
    /// Full mode: the angle between the chaser's attitude and the docked one, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attitude_error_deg: Option<f64>,
    /// Full mode: the relative angular velocity, deg/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_error_degps: Option<f64>,
    /// Smallest distance from the target centre on the samples, m.
    pub min_keep_out_distance_m: f64,
}

/// The speed law's size and parameters in a JSON summary: `law_degree` and `law_pieces` for
/// the families that have them, `speed_law_params` for every IDVD plan.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LawSummary {
    /// Degree of a Bernstein or B-spline law.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub law_degree: Option<usize>,
    /// Pieces of a B-spline law.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub law_pieces: Option<usize>,
    /// The law's parameters (IDVD).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed_law_params: Option<Vec<f64>>,
}

impl LawSummary {
    /// The summary of a law and its parameters.
    pub fn of(kind: SpeedLawKind, params: &[f64]) -> Self {
        let (law_degree, law_pieces) = match kind {
            SpeedLawKind::Bernstein { degree } => (Some(degree), None),
            SpeedLawKind::BSpline { degree, pieces } => (Some(degree), Some(pieces)),
            _ => (None, None),
        };
        Self {
            law_degree,
            law_pieces,
            speed_law_params: Some(params.to_vec()),
        }
    }
}

/// The JSON summary of `idvd solve`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// `"idvd"`, `"eigenaxis"` or `"pseudospectral"`.
    pub method: String,
    /// Bezier order (IDVD).
    pub order: Option<usize>,
    /// Evaluation points requested.
    pub points: Option<usize>,
    /// Speed law (IDVD).
    pub speed_law: Option<String>,
    /// The speed law's size and parameters (IDVD).
    #[serde(flatten)]
    pub law: LawSummary,
    /// `"continuous"` or `"points"` (IDVD).
    pub feasibility: Option<String>,
    /// Final time.
    pub tf: f64,
    /// `Converged` only when the solver converged and the result passed its check;
    /// `Unverified` when the solver converged but the check failed; otherwise the solver's
    /// status (`MaxIterations`, ...). `ClosedForm` for the eigenaxis slew.
    pub status: String,
    /// The solver's own status.
    pub solver_status: String,
    /// True when the status is a success.
    pub converged: bool,
    /// True when the result passed its check (`verification`).
    pub verified: bool,
    /// SQP iterations over all starts.
    pub iterations: usize,
    /// Starts run.
    pub starts: usize,
    /// Winning start.
    pub best_start: usize,
    /// Exchange rounds of the continuous mode.
    pub refinements: usize,
    /// Median solve time over `--repeat` runs, seconds, timed around the solve alone.
    pub solve_time_s: f64,
    /// Every run's time.
    pub solve_times_s: Vec<f64>,
    /// Attitude: largest `|T_i|` at the evaluation points (pseudospectral: the nodes), N m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_torque_nodes: Option<[f64; 3]>,
    /// Attitude: largest `|T_i|` of the continuous torque (dense grid refined at its maxima;
    /// pseudospectral: the Lagrange polynomial on a dense grid), N m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_torque_dense: Option<[f64; 3]>,
    /// Translation: largest `|F_i|` at the evaluation points, N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_force_nodes: Option<[f64; 3]>,
    /// Translation: largest `|F_i|` of the continuous force, N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_force_dense: Option<[f64; 3]>,
    /// Translation: largest `|F|` on 4001 samples and the evaluation points, N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_force_norm_dense: Option<f64>,
    /// Translation: smallest distance from the keep-out centre on the samples, m (absent
    /// without a keep-out sphere).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_keep_out_distance: Option<f64>,
    /// Docking: the ports, attitudes and rates of the forward flight.
    #[serde(flatten)]
    pub docking: Option<DockingReport>,
    /// Largest relative excess of the continuous torque over its bounds (0 within).
    pub dense_violation: f64,
    /// Full decision vector `[start derivs, end derivs, speed-law params]`.
    pub decision: Vec<f64>,
    /// Evaluation points actually used (the continuous mode adds some).
    pub evaluation_points: usize,
    /// Pseudospectral: collocation nodes.
    pub nodes: Option<usize>,
    /// Pseudospectral: `"gauss"` or `"radau"`.
    pub collocation: Option<String>,
    /// Pseudospectral: the initial guess.
    pub start: Option<String>,
    /// Pseudospectral: `t_f` of the IDVD warm start.
    pub warm_start_tf: Option<f64>,
    /// Pseudospectral: time of the IDVD warm start (not in `solve_time_s`).
    pub warm_start_time_s: Option<f64>,
    /// The check of the result.
    pub verification: Check,
}

impl Check {
    /// The numbers of the check (absent optional ones left out).
    fn numbers(&self) -> Vec<f64> {
        match self {
            Check::Slew(c) => {
                let mut v = vec![c.rate_scale, c.bound_violation];
                v.extend(c.attitude_error_deg);
                v.extend(c.rate_error);
                if let Some((a, r)) = c.segment_errors {
                    v.extend([a, r]);
                }
                v
            }
            Check::Reference(c) => vec![
                c.lagrange_overshoot,
                c.lagrange_attitude_error_deg,
                c.lagrange_rate_error,
                c.linear_attitude_error_deg,
                c.linear_rate_error,
                c.rate_scale,
            ],
            Check::Transfer(c) => {
                let mut v = vec![
                    c.position_error,
                    c.velocity_error,
                    c.length_scale,
                    c.speed_scale,
                    c.bound_violation,
                    c.max_force_norm,
                ];
                v.extend(c.min_keep_out_distance);
                v
            }
            Check::TransferReference(c) => {
                let mut v = vec![c.lagrange_overshoot, c.position_error, c.velocity_error];
                v.extend(c.min_keep_out_distance);
                v
            }
            Check::Docking(c) => {
                let mut v = vec![
                    c.port_position_error_m,
                    c.port_velocity_error_mps,
                    c.bound_violation,
                    c.min_keep_out_distance_m,
                ];
                v.extend(c.attitude_error_deg);
                v.extend(c.rate_error_degps);
                v
            }
            Check::DockingReference(c) => {
                let mut v = vec![
                    c.lagrange_overshoot,
                    c.port_position_error_m,
                    c.port_velocity_error_mps,
                    c.min_keep_out_distance_m,
                ];
                v.extend(c.attitude_error_deg);
                v.extend(c.rate_error_degps);
                v
            }
        }
    }
}

impl Summary {
    /// Whether every number of the summary is finite (absent optional ones left out).
    pub fn is_finite(&self) -> bool {
        let mut v = vec![self.tf, self.solve_time_s, self.dense_violation];
        v.extend(&self.solve_times_s);
        v.extend(&self.decision);
        for a in [
            self.max_abs_torque_nodes,
            self.max_abs_torque_dense,
            self.max_abs_force_nodes,
            self.max_abs_force_dense,
        ]
        .into_iter()
        .flatten()
        {
            v.extend(a);
        }
        v.extend(self.max_force_norm_dense);
        v.extend(self.min_keep_out_distance);
        v.extend(self.warm_start_tf);
        v.extend(self.warm_start_time_s);
        v.extend(self.verification.numbers());
        v.iter().all(|x| x.is_finite())
    }
}

/// How the trajectory table is sampled.
pub(super) enum Rows {
    Slew(Box<SlewSolution>),
    Eigenaxis(Box<EigenaxisSlew>, usize),
    Reference(Box<ReferenceSolution>),
    Transfer(Box<TransferSolution>),
    TransferReference(Box<(ReferenceTransfer, Transfer)>),
    Docking(Box<DockingSolution>),
    DockingReference(Box<ReferenceDocking>),
}

/// A solved spec: the summary and the trajectory to tabulate.
pub struct Outcome {
    /// The summary.
    pub summary: Summary,
    rows: Rows,
}

/// Rows per chunk when the table is streamed.
const CHUNK: usize = 4096;

impl Outcome {
    /// A summary and its rows.
    pub(super) fn new(summary: Summary, rows: Rows) -> Self {
        Self { summary, rows }
    }

    /// The trajectory at its natural rows (evaluation points, or `t = 0`, the nodes and
    /// `t_f`) or at `samples` equally spaced `tau`.
    pub fn trajectory(&self, samples: Option<usize>) -> Result<Trajectory, CliError> {
        match samples {
            Some(n) => self.sampled(&flatness_core::trajectory::linspace(n)),
            None => match &self.rows {
                Rows::Slew(s) => s.trajectory(None).map_err(failed),
                Rows::Eigenaxis(e, points) => Ok(e.sample(*points)),
                Rows::Reference(r) => Ok(node_table(r)),
                Rows::Transfer(t) => Ok(t.trajectory(None)),
                Rows::TransferReference(b) => Ok(b.0.table(&b.1, &b.0.node_times())),
                Rows::Docking(d) => Ok(d.trajectory(None)),
                Rows::DockingReference(r) => Ok(r.table(&r.node_times())),
            },
        }
    }

    /// The trajectory at the virtual arguments `taus` (`t = tau t_f` for the eigenaxis and
    /// pseudospectral methods).
    fn sampled(&self, taus: &[f64]) -> Result<Trajectory, CliError> {
        match &self.rows {
            Rows::Slew(s) => s.trajectory_at(taus).map_err(failed),
            Rows::Eigenaxis(e, _) => Ok(e.trajectory_at(taus)),
            Rows::Reference(r) => Ok(reference_at(r, taus)),
            Rows::Transfer(t) => Ok(t.trajectory_at(taus)),
            Rows::TransferReference(b) => {
                let times: Vec<f64> = taus.iter().map(|&u| u * b.0.tf).collect();
                Ok(b.0.table(&b.1, &times))
            }
            Rows::Docking(d) => Ok(d.trajectory_at(taus)),
            Rows::DockingReference(r) => {
                let times: Vec<f64> = taus.iter().map(|&u| u * r.tf).collect();
                Ok(r.table(&times))
            }
        }
    }

    /// Write the trajectory table as CSV, streamed in chunks of rows; a non-finite value
    /// stops it with an error.
    pub fn write_csv(&self, w: &mut dyn Write, samples: Option<usize>) -> Result<(), CliError> {
        let io = |e: std::io::Error| CliError::Io(format!("--csv: {e}"));
        let check = |t: &Trajectory| {
            if t.is_finite() {
                Ok(())
            } else {
                Err(CliError::Failed(
                    "the trajectory has a non-finite value; no CSV was written".into(),
                ))
            }
        };
        let Some(n) = samples else {
            let t = self.trajectory(None)?;
            check(&t)?;
            t.write_csv_header(w).map_err(io)?;
            return t.write_csv_rows(w).map_err(io);
        };
        let taus = flatness_core::trajectory::linspace(n);
        let mut start = 0;
        let mut header = true;
        while start < n {
            // (no chunk of a single row: a sampled trajectory needs two)
            let mut end = (start + CHUNK).min(n);
            if n - end == 1 {
                end = n;
            }
            let t = self.sampled(&taus[start..end])?;
            check(&t)?;
            if header {
                t.write_csv_header(w).map_err(io)?;
                header = false;
            }
            t.write_csv_rows(w).map_err(io)?;
            start = end;
        }
        Ok(())
    }
}

pub(super) fn failed(e: impl std::fmt::Display) -> CliError {
    CliError::Failed(e.to_string())
}

/// Median of a slice (NaN when empty).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Run `f` `repeat` times; the last result and every run's time.
pub(super) fn timed<R, E>(
    repeat: usize,
    mut f: impl FnMut() -> Result<R, E>,
) -> Result<(R, Vec<f64>), E> {
    let mut times = Vec::with_capacity(repeat);
    let mut last = None;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let r = f()?;
        times.push(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    // (repeat >= 1, so there is a result)
    Ok((last.expect("at least one run"), times))
}

/// Solve a validated spec.
pub fn run(spec: &Spec, opts: &SolveOptions) -> Result<Outcome, CliError> {
    match spec {
        Spec::Attitude(a) => run_attitude(a, opts),
        Spec::Translation(t) => run_translation(t, opts),
        Spec::Docking(d) => super::docking::run(d, opts),
    }
}

fn run_attitude(spec: &AttitudeSpec, opts: &SolveOptions) -> Result<Outcome, CliError> {
    let m = &spec.maneuver;
    match &spec.method {
        AttitudeMethod::Idvd(settings) => {
            let (sol, times) = timed(opts.repeat, || solve(m, settings)).map_err(failed)?;
            let check = sol.verify().map_err(failed)?;
            Ok(Outcome {
                summary: idvd_summary(&sol, settings, times, check),
                rows: Rows::Slew(Box::new(sol)),
            })
        }
        AttitudeMethod::Eigenaxis { points } => {
            let (slew, times) = timed(opts.repeat, || {
                EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf)
            })
            .map_err(failed)?;
            let check = eigenaxis_check(m, &slew)?;
            let dense = slew.sample(10 * (points - 1) + 1);
            let nodes = slew.sample(*points);
            let mx = |t: &Trajectory| {
                let v = t.max_abs_control();
                [v[0], v[1], v[2]]
            };
            let ok = check.passed;
            Ok(Outcome {
                summary: Summary {
                    method: "eigenaxis".into(),
                    order: None,
                    points: Some(*points),
                    speed_law: None,
                    law: LawSummary::default(),
                    feasibility: None,
                    tf: slew.tf,
                    status: if ok { "ClosedForm" } else { "Unverified" }.into(),
                    solver_status: "ClosedForm".into(),
                    converged: ok,
                    verified: ok,
                    iterations: 0,
                    starts: 0,
                    best_start: 0,
                    refinements: 0,
                    solve_time_s: median(&times),
                    solve_times_s: times,
                    max_abs_torque_nodes: Some(mx(&nodes)),
                    max_abs_torque_dense: Some(mx(&dense)),
                    max_abs_force_nodes: None,
                    max_abs_force_dense: None,
                    max_force_norm_dense: None,
                    min_keep_out_distance: None,
                    docking: None,
                    dense_violation: check.bound_violation,
                    decision: vec![slew.angle, slew.accel],
                    evaluation_points: *points,
                    nodes: None,
                    collocation: None,
                    start: None,
                    warm_start_tf: None,
                    warm_start_time_s: None,
                    verification: Check::Slew(check),
                },
                rows: Rows::Eigenaxis(Box::new(slew), *points),
            })
        }
        AttitudeMethod::Pseudospectral { settings, start } => {
            pseudospectral(m, settings, start, opts)
        }
    }
}

/// A translation spec: the IDVD transfer and its check.
fn run_translation(spec: &TranslationSpec, opts: &SolveOptions) -> Result<Outcome, CliError> {
    let settings = &spec.settings;
    let (sol, times) =
        timed(opts.repeat, || translation::solve(&spec.transfer, settings)).map_err(failed)?;
    if let Some(rs) = &spec.reference {
        return transfer_reference(spec, rs, sol, median(&times), opts);
    }
    let check = sol.verify().map_err(failed)?;
    let solver_converged = sol.status.is_converged();
    let status = match (solver_converged, check.passed) {
        (true, true) => "Converged".to_string(),
        (true, false) => "Unverified".to_string(),
        _ => format!("{:?}", sol.status),
    };
    let p = &settings.plan;
    Ok(Outcome {
        summary: Summary {
            method: "idvd".into(),
            order: Some(settings.order),
            points: Some(p.points),
            speed_law: Some(p.speed_law.name().into()),
            law: LawSummary::of(p.speed_law, &sol.speed_params),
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
            max_abs_torque_nodes: None,
            max_abs_torque_dense: None,
            max_abs_force_nodes: Some(sol.max_abs_force_nodes),
            max_abs_force_dense: Some(sol.max_abs_force_dense),
            max_force_norm_dense: Some(check.max_force_norm),
            min_keep_out_distance: check.min_keep_out_distance,
            docking: None,
            dense_violation: sol.dense_violation,
            decision: sol.decision.clone(),
            evaluation_points: sol.taus.len(),
            nodes: None,
            collocation: None,
            start: None,
            warm_start_tf: None,
            warm_start_time_s: None,
            verification: Check::Transfer(check),
        },
        rows: Rows::Transfer(Box::new(sol)),
    })
}

/// The pseudospectral transfer from the IDVD solution `warm`.
fn transfer_reference(
    spec: &TranslationSpec,
    rs: &translation::reference::ReferenceSettings,
    warm: TransferSolution,
    warm_time: f64,
    opts: &SolveOptions,
) -> Result<Outcome, CliError> {
    let (r, times) = timed(opts.repeat, || solve_reference(&warm, rs)).map_err(failed)?;
    let v = verify_reference(&spec.transfer, &r).map_err(failed)?;
    let t = &spec.transfer;
    let mut nodes_max = [0.0f64; 3];
    for u in &r.trajectory.node_controls {
        for k in 0..3 {
            nodes_max[k] = nodes_max[k].max(u[k].abs());
        }
    }
    let dense = r.table(
        t,
        &(0..2001)
            .map(|i| r.tf * i as f64 / 2000.0)
            .collect::<Vec<_>>(),
    );
    let dm = dense.max_abs_control();
    let norm = dense
        .controls
        .iter()
        .map(|u| u.iter().map(|f| f * f).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    let success = r.status.is_success();
    let status = match (success, v.passed) {
        (true, false) => "Unverified".to_string(),
        _ => format!("{:?}", r.status),
    };
    Ok(Outcome {
        summary: Summary {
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
            max_abs_torque_nodes: None,
            max_abs_torque_dense: None,
            max_abs_force_nodes: Some(nodes_max),
            max_abs_force_dense: Some([dm[0], dm[1], dm[2]]),
            max_force_norm_dense: Some(norm),
            min_keep_out_distance: v.min_keep_out_distance,
            docking: None,
            dense_violation: v.lagrange_overshoot.max(0.0),
            decision: vec![r.tf],
            evaluation_points: r.trajectory.node_t.len(),
            nodes: Some(rs.nodes),
            collocation: Some(format!("{:?}", rs.collocation).to_lowercase()),
            start: Some("idvd".into()),
            warm_start_tf: Some(warm.tf),
            warm_start_time_s: Some(warm_time),
            verification: Check::TransferReference(v),
        },
        rows: Rows::TransferReference(Box::new((r, t.clone()))),
    })
}

/// The summary of an IDVD solve.
fn idvd_summary(
    sol: &SlewSolution,
    settings: &SlewSettings,
    times: Vec<f64>,
    check: SlewCheck,
) -> Summary {
    let solver_converged = sol.status.is_converged();
    let status = match (solver_converged, check.passed) {
        (true, true) => "Converged".to_string(),
        (true, false) => "Unverified".to_string(),
        _ => format!("{:?}", sol.status),
    };
    Summary {
        method: "idvd".into(),
        order: Some(settings.order),
        points: Some(settings.points),
        speed_law: Some(settings.speed_law.name().into()),
        law: LawSummary::of(settings.speed_law, &sol.speed_params),
        feasibility: Some(format!("{:?}", settings.feasibility).to_lowercase()),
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
        max_abs_force_nodes: None,
        max_abs_force_dense: None,
        max_force_norm_dense: None,
        min_keep_out_distance: None,
        docking: None,
        dense_violation: sol.dense_violation,
        decision: sol.decision.clone(),
        evaluation_points: sol.taus.len(),
        nodes: None,
        collocation: None,
        start: None,
        warm_start_tf: None,
        warm_start_time_s: None,
        verification: Check::Slew(check),
    }
}

/// The eigenaxis slew flown forward (its bang-bang torque, switching at `t_f / 2`) and its
/// torque on a dense grid.
fn eigenaxis_check(m: &Maneuver, slew: &EigenaxisSlew) -> Result<SlewCheck, CliError> {
    let h = 0.5 * slew.tf;
    // each half flown separately, so that the switch is a step boundary
    let half = |t0: f64, t1: f64, x0: &[f64]| {
        flatness_core::integrate::integrate(
            |t, x, dx| {
                let tq = slew.state_at(t.clamp(t0, t1)).3;
                m.body.state_derivative(x, tq, dx)
            },
            t0,
            x0,
            t1,
            flatness_core::integrate::Tolerances {
                rtol: 1e-12,
                atol: 1e-14,
                max_steps: 1_000_000,
            },
        )
        .map_err(failed)
    };
    let mut x0 = m.q0.to_array().to_vec();
    x0.extend(m.w0);
    // (the first half at times just below the switch, the second just above)
    let x = half(0.0, h * (1.0 - 1e-15), &x0)?;
    let x = half(h * (1.0 + 1e-15), slew.tf, &x)?;
    let q = attitude::Quat::new(x[0], x[1], x[2], x[3]);
    let q = q * (1.0 / q.norm_sq().sqrt());
    let attitude_error_deg = time_optimal::attitude_error_deg(q, m.qf);
    let rate_error = (0..3).map(|i| x[4 + i].abs()).fold(0.0, f64::max);
    let tr = slew.sample(4001);
    let mut bound_violation = 0.0f64;
    for u in &tr.controls {
        for (i, t) in u.iter().enumerate() {
            bound_violation = bound_violation
                .max((t - m.bounds.max[i]) / m.bounds.max[i])
                .max((m.bounds.min[i] - t) / -m.bounds.min[i]);
        }
    }
    let rate_scale = slew.accel * h;
    Ok(SlewCheck {
        attitude_error_deg: Some(attitude_error_deg),
        rate_error: Some(rate_error),
        segment_errors: None,
        segments: 0,
        rate_scale,
        bound_violation,
        bound_samples: tr.len(),
        passed: attitude_error_deg <= attitude::slew::ATTITUDE_TOL_DEG
            && rate_error <= attitude::slew::RATE_TOL * rate_scale
            && bound_violation <= attitude::slew::BOUND_TOL,
    })
}

fn pseudospectral(
    m: &Maneuver,
    rs: &ReferenceSettings,
    start: &ReferenceStart,
    opts: &SolveOptions,
) -> Result<Outcome, CliError> {
    let t0 = Instant::now();
    let (guess, warm_tf) = match start {
        ReferenceStart::Idvd(settings) => {
            let s = solve(m, settings).map_err(failed)?;
            (Guess::idvd(&s, 400).map_err(failed)?, Some(s.tf))
        }
        ReferenceStart::Eigenaxis => (Guess::eigenaxis(m, 0.2).map_err(failed)?, None),
    };
    let warm_time = t0.elapsed().as_secs_f64();
    let progress = opts.progress;
    if progress {
        eprintln!(
            "pseudospectral: {} nodes ({:?}), start {} (t_f {:.4}){}",
            rs.nodes,
            rs.collocation,
            guess.name,
            guess.tf(),
            rs.coarse_nodes
                .map(|c| format!(", via a {c}-node solve"))
                .unwrap_or_default()
        );
    }
    let mut observers = SqpObservers::new();
    if progress {
        observers.push(Progress, ObserverMode::Always);
    }
    let (sol, times) = timed(opts.repeat, || {
        time_optimal::solve(m, &guess, rs, &observers)
    })
    .map_err(failed)?;
    let dense_n = 10 * rs.nodes;
    let v = time_optimal::verify(m, &sol, dense_n).map_err(failed)?;
    let mut nodes_max = [0.0f64; 3];
    for u in &sol.trajectory.node_controls {
        for k in 0..3 {
            nodes_max[k] = nodes_max[k].max(u[k].abs());
        }
    }
    let mut dense_max = [0.0f64; 3];
    for i in 0..dense_n {
        let u = sol
            .trajectory
            .control_lagrange(sol.tf * i as f64 / (dense_n - 1) as f64);
        for k in 0..3 {
            dense_max[k] = dense_max[k].max(u[k].abs());
        }
    }
    let success = sol.status.is_success();
    let status = match (success, v.passed) {
        (true, false) => "Unverified".to_string(),
        _ => format!("{:?}", sol.status),
    };
    Ok(Outcome {
        summary: Summary {
            method: "pseudospectral".into(),
            order: None,
            points: None,
            speed_law: None,
            law: LawSummary::default(),
            feasibility: None,
            tf: sol.tf,
            status,
            solver_status: format!("{:?}", sol.status),
            converged: success && v.passed,
            verified: v.passed,
            iterations: sol.iterations,
            starts: 1,
            best_start: 0,
            refinements: 0,
            solve_time_s: median(&times),
            solve_times_s: times,
            max_abs_torque_nodes: Some(nodes_max),
            max_abs_torque_dense: Some(dense_max),
            max_abs_force_nodes: None,
            max_abs_force_dense: None,
            max_force_norm_dense: None,
            min_keep_out_distance: None,
            docking: None,
            dense_violation: v.lagrange_overshoot.max(0.0),
            decision: vec![sol.tf],
            evaluation_points: sol.trajectory.node_t.len(),
            nodes: Some(rs.nodes),
            collocation: Some(format!("{:?}", rs.collocation).to_lowercase()),
            start: Some(guess.name.clone()),
            warm_start_tf: warm_tf,
            warm_start_time_s: Some(warm_time),
            verification: Check::Reference(v),
        },
        rows: Rows::Reference(Box::new(sol)),
    })
}

/// The column names of the pseudospectral table.
fn reference_table() -> Trajectory {
    Trajectory {
        t: vec![],
        tau: vec![],
        lambda: vec![],
        state_names: ["q1", "q2", "q3", "q4", "wx", "wy", "wz"]
            .map(String::from)
            .to_vec(),
        states: vec![],
        control_names: ["Tx", "Ty", "Tz", "Tx_linear", "Ty_linear", "Tz_linear"]
            .map(String::from)
            .to_vec(),
        controls: vec![],
    }
}

fn push_row(out: &mut Trajectory, r: &ReferenceSolution, t: f64, x: Vec<f64>, u: Vec<f64>) {
    out.t.push(t);
    out.tau.push(t / r.tf);
    out.lambda.push(1.0 / r.tf);
    out.states.push(x);
    let mut c = u;
    c.extend(r.trajectory.control_linear(t));
    out.controls.push(c);
}

/// Rows at `t = 0`, the nodes and `t_f`: states from the node values, the Lagrange
/// controls `Tx..Tz` (the node values at the nodes) and the clipped piecewise-linear ones.
fn node_table(r: &ReferenceSolution) -> Trajectory {
    let tr = &r.trajectory;
    let mut out = reference_table();
    push_row(
        &mut out,
        r,
        0.0,
        tr.support_states[0].clone(),
        tr.control_lagrange(0.0),
    );
    for k in 0..tr.node_t.len() {
        push_row(
            &mut out,
            r,
            tr.node_t[k],
            tr.node_states[k].clone(),
            tr.node_controls[k].clone(),
        );
    }
    if tr.node_t.last().is_some_and(|&t| t < r.tf) {
        push_row(
            &mut out,
            r,
            r.tf,
            tr.final_state.clone(),
            tr.control_lagrange(r.tf),
        );
    }
    out
}

/// Rows at `t = tau t_f`: the state polynomial (the final state at `tau = 1`) and both
/// control interpolants.
pub(super) fn reference_at(r: &ReferenceSolution, taus: &[f64]) -> Trajectory {
    let tr = &r.trajectory;
    let mut out = reference_table();
    for &tau in taus {
        let t = r.tf * tau;
        let x = if tau >= 1.0 {
            tr.final_state.clone()
        } else {
            tr.state(t)
        };
        push_row(&mut out, r, t, x, tr.control_lagrange(t));
    }
    out
}

/// The pseudospectral SQP's progress on stderr, one line per iteration that solved a QP.
struct Progress;

impl Observe<SqpIterState> for Progress {
    fn observe_iter(&mut self, state: &SqpIterState, kv: &KV) -> Result<(), ArgminError> {
        let get = |key: &str| kv.get(key).and_then(|v| v.get_float());
        if let (Some(f), Some(feas), Some(stat)) =
            (get("f"), get("feasibility"), get("stationarity"))
        {
            eprintln!(
                "  iter {:4}  t_f {f:.6}  infeasibility {feas:.2e}  stationarity {stat:.2e}",
                state.get_iter()
            );
        }
        Ok(())
    }
}
