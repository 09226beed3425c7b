//! `idvd reproduce`: the eigenaxis and IDVD rows of the paper's Tables 2-6, re-solved.
//!
//! Each IDVD row is solved in the paper's setting (torque bound at `linspace(0, 1, N)`,
//! Eq. 20 with `a..e >= 0`) and, beside it, with the free positive quadratic (Eq. 36 with
//! `lambda > 0` on `[0, 1]`). Point counts are solved in the order 25, 50, 100 with the
//! previous solution as an extra (warm) start. The paper's numbers are the reference
//! columns; ours are computed here.
use super::output::Outputs;
use super::CliError;
use crate::paper::{PaperCase, BILIMORIA_WIE, PAPER};
use attitude::slew::SlewSolution;
use attitude::slew::{solve, Feasibility, Maneuver, SlewSettings};
use attitude::time_optimal::{self, Guess, ReferenceSettings, Verification};
use attitude::EigenaxisSlew;
use flatness_core::SpeedLawKind;
use serde::Serialize;
use solvers::argmin_sqp::SqpObservers;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

/// One reproduced row.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Table number.
    pub table: usize,
    /// `"eigenaxis"` or `"idvd"`.
    pub method: String,
    /// Bezier order.
    pub order: Option<usize>,
    /// Evaluation points.
    pub points: Option<usize>,
    /// Paper's `t_f`.
    pub paper_tf: f64,
    /// Paper's computation time (s, MATLAB 2009).
    pub paper_time_s: Option<f64>,
    /// Our `t_f` in the paper's setting (Eq. 20, bound at the points).
    pub tf: f64,
    /// `(tf - paper_tf) / paper_tf`.
    pub rel_diff: f64,
    /// Our solve time (s).
    pub solve_time_s: f64,
    /// Solver status.
    pub status: String,
    /// Starts run and the winner.
    pub starts: usize,
    /// Winning start.
    pub best_start: usize,
    /// Largest relative overshoot of the bound on the 10x dense grid.
    pub dense_overshoot: f64,
    /// `t_f` with the free positive quadratic (Eq. 36, `lambda > 0`).
    pub tf_free: Option<f64>,
    /// Pseudospectral rows: the initial guess (`idvd`, `eigenaxis`, ...).
    pub start: Option<String>,
    /// Pseudospectral rows: SQP iterations (coarse and fine solves).
    pub iterations: Option<usize>,
    /// Pseudospectral rows: forward-integration checks of the controls.
    pub verification: Option<Verification>,
}

/// Solve every row (only the 25-point rows when `quick`).
pub fn rows(quick: bool, mut progress: impl FnMut(&Row)) -> Vec<Row> {
    let mut out = Vec::new();
    for case in PAPER.iter() {
        let m = case.maneuver();
        if let Some(e) = case.eigenaxis {
            let t = Instant::now();
            let slew =
                EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf).expect("eigenaxis");
            let row = Row {
                table: case.table,
                method: "eigenaxis".into(),
                order: None,
                points: None,
                paper_tf: e,
                paper_time_s: None,
                tf: slew.tf,
                rel_diff: (slew.tf - e) / e,
                solve_time_s: t.elapsed().as_secs_f64(),
                status: "ClosedForm".into(),
                starts: 0,
                best_start: 0,
                dense_overshoot: 0.0,
                tf_free: None,
                start: None,
                iterations: None,
                verification: None,
            };
            progress(&row);
            out.push(row);
        }
        let mut best_idvd: Option<SlewSolution> = None;
        for order in [5usize, 7] {
            let mut warm: [Option<Vec<f64>>; 2] = [None, None];
            for &(o, n, paper_tf, paper_time) in case.idvd.iter().filter(|r| r.0 == order) {
                if quick && n != 25 {
                    continue;
                }
                let mut tfs = [0.0; 2];
                let mut main = None;
                for (li, law) in [SpeedLawKind::Eq20, SpeedLawKind::Eq36]
                    .into_iter()
                    .enumerate()
                {
                    let mut warm_starts: Vec<Vec<f64>> = warm[li].iter().cloned().collect();
                    if law == SpeedLawKind::Eq36 {
                        // the paper-setting optimum is admissible for the free law: start there too
                        if let Some((sol, _)) = &main {
                            let sol: &attitude::slew::SlewSolution = sol;
                            let nb = sol.decision.len() - sol.speed_params.len();
                            let q = flatness_core::speed_law::Eq20::quadratic(&sol.speed_params);
                            let mut w = sol.decision[..nb].to_vec();
                            w.extend([q.c0, q.c1, q.c2]);
                            warm_starts.push(w);
                        }
                    }
                    let s = SlewSettings {
                        order: o,
                        points: n,
                        speed_law: law,
                        feasibility: Feasibility::Points,
                        warm_starts,
                        ..SlewSettings::default()
                    };
                    let t = Instant::now();
                    let sol = solve(&m, &s);
                    let el = t.elapsed().as_secs_f64();
                    match sol {
                        Ok(sol) => {
                            tfs[li] = sol.tf;
                            warm[li] = Some(sol.decision.clone());
                            if li == 0 {
                                main = Some((sol, el));
                            }
                        }
                        Err(e) => {
                            eprintln!("table {} order {o} N {n} {law:?}: {e}", case.table);
                            tfs[li] = f64::NAN;
                        }
                    }
                }
                let (tf, el, status, starts, best_start, dense_overshoot) = match &main {
                    Some((sol, el)) => (
                        sol.tf,
                        *el,
                        // converged only when the forward flight agrees
                        match (sol.status.is_converged(), sol.verify().map(|c| c.passed)) {
                            (true, Ok(true)) | (false, _) => format!("{:?}", sol.status),
                            (true, _) => "Unverified".to_string(),
                        },
                        sol.starts,
                        sol.best_start,
                        sol.dense_violation,
                    ),
                    None => (f64::NAN, 0.0, "Error".to_string(), 0, 0, f64::NAN),
                };
                let row = Row {
                    table: case.table,
                    method: "idvd".into(),
                    order: Some(o),
                    points: Some(n),
                    paper_tf,
                    paper_time_s: Some(paper_time),
                    tf,
                    rel_diff: (tf - paper_tf) / paper_tf,
                    solve_time_s: el,
                    status,
                    starts,
                    best_start,
                    dense_overshoot,
                    tf_free: Some(tfs[1]),
                    start: None,
                    iterations: main.as_ref().map(|(s, _)| s.iterations),
                    verification: None,
                };
                progress(&row);
                out.push(row);
                if let Some((sol, _)) = main {
                    if sol.status.is_converged() && best_idvd.as_ref().is_none_or(|b| sol.tf < b.tf)
                    {
                        best_idvd = Some(sol);
                    }
                }
            }
        }
        let Some(warm) = best_idvd else { continue };
        let Ok(guess) = Guess::idvd(&warm, 400) else {
            continue;
        };
        for &(nodes, paper_time, paper_tf) in &case.gpops {
            if quick && nodes != 25 {
                continue;
            }
            let row = pseudospectral_row(case, &m, &guess, nodes, paper_tf, Some(paper_time));
            progress(&row);
            out.push(row);
            if case.table == 2 && nodes == 100 {
                let mut bw = row_clone_as(&out[out.len() - 1], "optimal");
                bw.paper_tf = BILIMORIA_WIE;
                bw.paper_time_s = None;
                bw.rel_diff = (bw.tf - BILIMORIA_WIE) / BILIMORIA_WIE;
                progress(&bw);
                out.push(bw);
            }
        }
        if case.table == 2 {
            // the other initial guess: the eigenaxis slew, as is (a symmetric KKT point of
            // the transcription) and with a symmetry-breaking perturbation
            for pert in [0.0, 0.2] {
                let Ok(g) = Guess::eigenaxis(&m, pert) else {
                    continue;
                };
                let row = pseudospectral_row(case, &m, &g, 25, case.gpops[0].2, None);
                progress(&row);
                out.push(row);
            }
        }
    }
    out
}

fn row_clone_as(r: &Row, method: &str) -> Row {
    let mut c = r.clone();
    c.method = method.into();
    c
}

/// Nodes of the coarse solve that starts the finer ones (mesh continuation).
pub const COARSE_NODES: usize = 25;

/// One Gauss pseudospectral row: solve, then verify by forward integration.
fn pseudospectral_row(
    case: &PaperCase,
    m: &Maneuver,
    guess: &Guess,
    nodes: usize,
    paper_tf: f64,
    paper_time_s: Option<f64>,
) -> Row {
    let settings = ReferenceSettings {
        nodes,
        coarse_nodes: (nodes > COARSE_NODES).then_some(COARSE_NODES),
        sqp: solvers::SparseSqpSettings::default().max_iter(150),
        ..ReferenceSettings::default()
    };
    let sol = time_optimal::solve(m, guess, &settings, &SqpObservers::new());
    let (tf, status, time, iterations, verification) = match &sol {
        Ok(s) => {
            let v = time_optimal::verify(m, s, 2000).ok();
            let status = if s.status.is_success() && !v.is_some_and(|v| v.passed) {
                "Unverified".to_string()
            } else {
                format!("{:?}", s.status)
            };
            (s.tf, status, s.solve_time_s, Some(s.iterations), v)
        }
        Err(e) => (f64::NAN, format!("Error({e})"), 0.0, None, None),
    };
    Row {
        table: case.table,
        method: "gauss-ps".into(),
        order: None,
        points: Some(nodes),
        paper_tf,
        paper_time_s,
        tf,
        rel_diff: (tf - paper_tf) / paper_tf,
        solve_time_s: time,
        status,
        starts: 1,
        best_start: 0,
        dense_overshoot: verification
            .map(|v| v.lagrange_overshoot)
            .unwrap_or(f64::NAN),
        tf_free: None,
        start: Some(guess.name.clone()),
        iterations,
        verification,
    }
}

/// The page `docs/results.md`: an introduction and Markdown tables, one per paper table.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "# Results: the paper's Tables 2-6\n\n\
Generated by `cargo run --release -- reproduce --markdown docs/results.md`; the times are those \
of the machine that ran it (single solves, all starts included) beside the paper's MATLAB \
times (a 2009 laptop). \"our t_f\" is the paper's setting (Eq. 20 with `a..e >= 0`, the torque \
bound at `tau = linspace(0, 1, N)`), \"t_f, free lambda > 0\" the same with Eq. 36 and only \
`lambda > 0` on `[0, 1]`, \"dense overshoot\" the largest relative excess of the continuous \
torque over the bound between the points, \"status (start)\" the status, the winning start and \
the number of starts. A status is `Converged` only when the result also passed its check by \
forward integration. The Gauss pseudospectral rows are the true minimum-time slews of the \
same maneuvers (`docs/reference.md`), started from the best IDVD row; \"final error\" is the \
attitude error at `t_f` of a forward integration of their Lagrange-polynomial and of their \
clipped piecewise-linear controls.\n",
    );
    for case in PAPER.iter() {
        let what = if case.rates {
            ", w0 = -wf = 0.1 [1,1,1]"
        } else {
            ", rest to rest"
        };
        let _ = writeln!(
            s,
            "\n### Table {}: {:.0} deg about z, Case {}{what}\n",
            case.table, case.angle_deg, case.case
        );
        let _ = writeln!(s, "| method | N | paper t_f | paper time (s) | our t_f | diff | our time (ms) | dense overshoot | status (start) | t_f, free lambda > 0 |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
        for r in rows
            .iter()
            .filter(|r| r.table == case.table && r.start.is_none())
        {
            let name = match r.order {
                Some(o) => format!("IDVD order {o}"),
                None => "eigenaxis".into(),
            };
            let _ =
                writeln!(
                s,
                "| {name} | {} | {:.4} | {} | {:.4} | {:+.2}% | {:.1} | {:.2e} | {} ({}/{}) | {} |",
                r.points.map(|n| n.to_string()).unwrap_or_else(|| "-".into()),
                r.paper_tf,
                r.paper_time_s.map(|t| format!("{t:.1}")).unwrap_or_else(|| "-".into()),
                r.tf,
                100.0 * r.rel_diff,
                1e3 * r.solve_time_s,
                r.dense_overshoot,
                r.status,
                r.best_start,
                r.starts,
                r.tf_free.map(|t| format!("{t:.4}")).unwrap_or_else(|| "-".into()),
            );
        }
        let ps: Vec<&Row> = rows
            .iter()
            .filter(|r| r.table == case.table && r.start.is_some())
            .collect();
        if ps.is_empty() {
            continue;
        }
        let _ = writeln!(s, "\nGauss pseudospectral (our GPOPS rows; `optimal` compares our 100-node value with Bilimoria-Wie):\n");
        let _ = writeln!(s, "| row | guess | nodes | paper t_f | paper time (s) | our t_f | diff | our time (s) | SQP iterations | status | Lagrange overshoot | final error, Lagrange controls (deg) | clipped linear (deg) |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        for r in ps {
            let v = r.verification;
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.4} | {} | {:.4} | {:+.2}% | {:.2} | {} | {} | {} | {} | {} |",
                if r.method == "optimal" {
                    "optimal (Bilimoria-Wie)"
                } else {
                    "GPOPS"
                },
                r.start.as_deref().unwrap_or("-"),
                r.points.unwrap_or(0),
                r.paper_tf,
                r.paper_time_s
                    .map(|t| format!("{t:.1}"))
                    .unwrap_or_else(|| "-".into()),
                r.tf,
                100.0 * r.rel_diff,
                r.solve_time_s,
                r.iterations
                    .map(|i| i.to_string())
                    .unwrap_or_else(|| "-".into()),
                r.status,
                v.map(|v| format!("{:+.1}%", 100.0 * v.lagrange_overshoot))
                    .unwrap_or_else(|| "-".into()),
                v.map(|v| format!("{:.1e}", v.lagrange_attitude_error_deg))
                    .unwrap_or_else(|| "-".into()),
                v.map(|v| format!("{:.1e}", v.linear_attitude_error_deg))
                    .unwrap_or_else(|| "-".into()),
            );
        }
    }
    s
}

/// Options of `idvd reproduce`.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReproduceOptions<'a> {
    /// Write the rows as JSON here.
    pub json: Option<&'a Path>,
    /// Write the tables as Markdown here.
    pub markdown: Option<&'a Path>,
    /// Only the 25-point rows.
    pub quick: bool,
    /// Fail unless every row is within its tolerance of the paper.
    pub check: bool,
    /// Draw one comparison figure per table into this (existing) directory.
    pub figures: Option<&'a Path>,
}

/// Samples of each trajectory in a figure.
const FIGURE_SAMPLES: usize = 1001;

/// The file of table `table`'s figure in `dir`.
fn figure_path(dir: &Path, table: usize) -> std::path::PathBuf {
    dir.join(format!("table{table}.svg"))
}

/// One table's comparison figure: the eigenaxis slew (rest to rest only), IDVD orders 5 and 7
/// (50 points, the bound met on the continuous torque) and the Gauss pseudospectral optimum
/// (50 nodes, started from the better IDVD slew), each sampled at 1001 points.
pub fn figure(case: &PaperCase) -> Result<String, CliError> {
    use super::plot::{asymmetric, comparison, Curve};
    let m = case.maneuver();
    let taus = flatness_core::trajectory::linspace(FIGURE_SAMPLES);
    let fail = |what: &str, e: &dyn std::fmt::Display| {
        CliError::Failed(format!("table {} figure, {what}: {e}", case.table))
    };
    let mut curves = Vec::new();
    if case.eigenaxis.is_some() {
        let e = EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf)
            .map_err(|e| fail("eigenaxis", &e))?;
        curves.push(Curve {
            label: format!("eigenaxis, t_f = {:.4} s", e.tf),
            trajectory: e.trajectory_at(&taus),
        });
    }
    let mut best: Option<SlewSolution> = None;
    for order in [5usize, 7] {
        let s = SlewSettings {
            order,
            points: 50,
            ..SlewSettings::default()
        };
        let sol = solve(&m, &s).map_err(|e| fail("IDVD", &e))?;
        let verified = sol.status.is_converged() && sol.verify().is_ok_and(|c| c.passed);
        if !verified {
            return Err(fail(
                &format!("IDVD order {order}"),
                &format!("{:?}", sol.status),
            ));
        }
        curves.push(Curve {
            label: format!("IDVD order {order}, t_f = {:.4} s", sol.tf),
            trajectory: sol.trajectory_at(&taus).map_err(|e| fail("IDVD", &e))?,
        });
        if best.as_ref().is_none_or(|b| sol.tf < b.tf) {
            best = Some(sol);
        }
    }
    let best = best.ok_or_else(|| fail("IDVD", &"no solution"))?;
    let guess = Guess::idvd(&best, 400).map_err(|e| fail("pseudospectral guess", &e))?;
    let settings = ReferenceSettings {
        nodes: 50,
        coarse_nodes: Some(COARSE_NODES),
        sqp: solvers::SparseSqpSettings::default().max_iter(150),
        ..ReferenceSettings::default()
    };
    let r = time_optimal::solve(&m, &guess, &settings, &SqpObservers::new())
        .map_err(|e| fail("pseudospectral", &e))?;
    let verified =
        r.status.is_success() && time_optimal::verify(&m, &r, 2000).is_ok_and(|v| v.passed);
    let status = if verified {
        String::new()
    } else {
        format!(" ({:?}, not verified)", r.status)
    };
    curves.push(Curve {
        label: format!(
            "Gauss pseudospectral (Lagrange controls), t_f = {:.4} s{status}",
            r.tf
        ),
        trajectory: super::solve::reference_at(&r, &taus),
    });
    let title = format!(
        "Table {}: {} deg about z, case {}{} (idvd reproduce --figures)",
        case.table,
        case.angle_deg,
        case.case,
        if case.rates {
            ", with boundary rates"
        } else {
            ", rest to rest"
        }
    );
    let bounds = asymmetric(&["Tx", "Ty", "Tz"], &m.bounds.min, &m.bounds.max);
    comparison(&curves, &bounds, &title)
}

/// The `reproduce` subcommand: 0 on success, 1 when a row failed or a check did not hold.
pub fn command(o: &ReproduceOptions) -> Result<u8, CliError> {
    let mut requested: Vec<(&'static str, &Path)> = Vec::new();
    if let Some(p) = o.json {
        requested.push(("--json", p));
    }
    if let Some(p) = o.markdown {
        requested.push(("--markdown", p));
    }
    let figure_paths: Vec<(usize, std::path::PathBuf)> = match o.figures {
        Some(dir) if !dir.is_dir() => {
            return Err(CliError::Usage(format!(
                "--figures {}: not an existing directory",
                dir.display()
            )))
        }
        Some(dir) => PAPER
            .iter()
            .map(|c| (c.table, figure_path(dir, c.table)))
            .collect(),
        None => Vec::new(),
    };
    for (_, p) in &figure_paths {
        requested.push(("--figures", p));
    }
    // every output is checked (and staged) before the long run
    let mut outputs = Outputs::stage(&[], &requested)?;
    let mut report = outputs.report();
    let _ = writeln!(report, "Reproducing Tables 2-6 (IDVD in the paper's setting: Eq. 20 with a..e >= 0, torque bound at tau = linspace(0, 1, N));");
    let _ = writeln!(report, "'free' = Eq. 36 with only lambda > 0 on [0, 1]. Times are ours (this machine) beside the paper's MATLAB times.");
    let _ = writeln!(report, "Gauss pseudospectral rows: LG collocation, final state by Gauss quadrature, sparse SQP with Clarabel QPs, started from our best IDVD solution (nodes > 25: from the 25-node solution).");
    let rows = rows(o.quick, |r| {
        if r.start.is_some() {
            let _ = writeln!(report,
                "table {} {:>9} {:>12} {:>4} nodes: paper {:.4}  ours {:.4} ({:+.2}%)  {:.2} s  {} iterations  {}",
                r.table,
                r.method,
                r.start.as_deref().unwrap_or(""),
                r.points.unwrap_or(0),
                r.paper_tf,
                r.tf,
                100.0 * r.rel_diff,
                r.solve_time_s,
                r.iterations.unwrap_or(0),
                r.status,
            );
            return;
        }
        let _ = writeln!(report,
            "table {} {:>9} {:>5} {:>4}: paper {:.4}  ours {:.4} ({:+.2}%)  {:.1} ms  {}  overshoot {:.1e}  free {}",
            r.table,
            r.method,
            r.order.map(|o| format!("n={o}")).unwrap_or_default(),
            r.points.map(|n| n.to_string()).unwrap_or_default(),
            r.paper_tf,
            r.tf,
            100.0 * r.rel_diff,
            1e3 * r.solve_time_s,
            r.status,
            r.dense_overshoot,
            r.tf_free.map(|t| format!("{t:.4}")).unwrap_or_default()
        );
    });
    let md_text = markdown(&rows);
    let _ = writeln!(report, "{md_text}");
    let json = serde_json::to_string_pretty(&rows)
        .map_err(|e| CliError::Failed(format!("--json: {e}")))?;
    outputs.write_text("--json", &json)?;
    outputs.write_text("--markdown", &md_text)?;
    for (case, (_, path)) in PAPER.iter().zip(&figure_paths) {
        let svg = figure(case)?;
        if let Some(w) = outputs.writer_at(path) {
            w.write_all(svg.as_bytes())
                .map_err(|e| CliError::Io(format!("--figures {}: {e}", path.display())))?;
        }
        let _ = writeln!(
            report,
            "figure of table {} drawn: {}",
            case.table,
            path.display()
        );
    }
    outputs.commit()?;
    let failed = rows
        .iter()
        .filter(|r| r.method == "idvd" && r.status != "Converged")
        .count();
    let ps_failed = rows
        .iter()
        .filter(|r| {
            r.start.as_deref() == Some("idvd")
                && r.status != "Converged"
                && r.status != "Acceptable"
        })
        .count();
    if failed + ps_failed > 0 {
        eprintln!(
            "error: {failed} IDVD rows and {ps_failed} IDVD-started pseudospectral rows did not converge"
        );
        return Ok(1);
    }
    if o.check {
        let within = |r: &Row| {
            if r.method == "idvd" {
                r.rel_diff <= 0.005
            } else if r.start.is_some() {
                // pseudospectral: the 100-node rows within 0.2 % of the paper's GPOPS
                // (and of Bilimoria-Wie); eigenaxis-started rows are reported only
                r.start.as_deref() != Some("idvd") || r.points != Some(100) || r.rel_diff <= 0.002
            } else {
                r.rel_diff.abs() < 2e-5
            }
        };
        let bad: Vec<&Row> = rows.iter().filter(|r| !within(r)).collect();
        for r in &bad {
            eprintln!(
                "check failed: table {} {} order {:?} N {:?}: t_f {} vs paper {}",
                r.table, r.method, r.order, r.points, r.tf, r.paper_tf
            );
        }
        if !bad.is_empty() {
            return Ok(1);
        }
        let _ = writeln!(report, "check: every IDVD row within 0.5 % of the paper, every eigenaxis row at the closed form, every 100-node pseudospectral row within 0.2 % of the paper");
    }
    Ok(0)
}
