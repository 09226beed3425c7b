//! The multi-start staging of the planner: exploration on a coarse grid, polish, the fine
//! solves on the evaluation points, and the exchange rounds of the continuous mode.
use super::dense::{dense_check, exchange, DenseCheck, DenseGrid, CONTINUOUS_TOL};
use super::layout::Layout;
use super::nlp::{DecisionCurves, Derivatives, Duals, HandWritten, IdvdNlp, MovingRow, MAX_FREE};
use super::parallel::{par_map, pipelined};
use super::starts::starts;
use super::{Feasibility, Objective, Plan, PlanError, PlanSettings, QpBackend};
use crate::{ClarabelQp, PenaltyRule, Scaled, Sqp, SqpProblem, SqpSettings, SqpStatus};
use flatness_core::problem::{FlatProblem, SlackJacobian};
use flatness_core::trajectory::linspace;
use flatness_core::{SpeedLaw, SpeedLawKind};
use std::sync::OnceLock;

/// Evaluation points of the exploration stage.
const EXPLORE_POINTS: usize = 25;
/// Exchange rounds of the continuous mode (with fixed points only, the exchange converges
/// linearly, about 4x per round).
const MAX_ROUNDS: usize = 30;
/// Optimality tolerance of the coarse polish.
const COARSE_TOL: f64 = 1e-6;
/// Iteration limit of the coarse polish.
const COARSE_MAX_ITER: usize = 200;
/// The coarse polish stops as stalled after this many consecutive short line-search steps
/// with the objective stagnant to [`COARSE_STALL_CHANGE`] (a creep along a bound as the
/// active points switch between neighbours: the fine solve on the evaluation points takes
/// over from the best feasible iterate).
const COARSE_STALL_WINDOW: usize = 5;
/// Relative objective change below which the coarse polish counts as stagnant.
const COARSE_STALL_CHANGE: f64 = 1e-6;
/// A round with moving rows stops as stalled after this many consecutive short line-search
/// steps with the objective stagnant to [`ROW_STALL_CHANGE`]: where a row's maximiser
/// switches between neighbouring peaks (a saturated arc), the SQP reaches the optimum in a
/// few dozen iterations but cannot certify it, and the rounds go on with fixed points.
const ROW_STALL_WINDOW: usize = 5;
/// Relative objective change below which a round with moving rows counts as stagnant.
const ROW_STALL_CHANGE: f64 = 1e-9;
/// The exchange rounds restart their warm-started quasi-Newton model after this many
/// consecutive cut line-search steps (`SqpSettings::restart_after_cuts`): new moving rows
/// curve where the fine solve's model is flat, and with it the docking's port mode at
/// order 7 crept 730 steps cut to 1e-2 (docs/docking.md).
const ROUND_RESTART_AFTER_CUTS: usize = 10;
/// Coarse-grid branches within this relative objective of the coarse winner are also
/// solved on the evaluation points.
const REFINE_MARGIN: f64 = 2e-3;
/// Converged runs closer than this in every scaled variable are the same KKT point. (Runs
/// at the same objective but elsewhere, e.g. mirror images of a symmetric maneuver, are all
/// kept: their fine solves can differ.)
const SAME_POINT: f64 = 1e-7;

/// One SQP solve's outcome.
#[derive(Clone)]
pub(crate) struct StartSolve {
    pub violation: f64,
    /// The last iterate (where `hessian` belongs).
    pub last: Vec<f64>,
    pub hessian: Vec<f64>,
    pub status: SqpStatus,
    pub x: Vec<f64>,
    pub f: f64,
    pub iterations: usize,
}

/// The typical magnitude of each NLP variable, from the model's hints.
fn variable_scale<M: FlatProblem>(model: &M, layout: &Layout) -> Vec<f64> {
    let h = model.hints();
    let nb = layout.boundary_len();
    layout
        .free()
        .iter()
        .map(|&i| {
            if i < nb {
                h.boundary_scale[i]
            } else {
                h.speed_scale
            }
        })
        .collect()
}

/// What one planner run shares between its solves.
struct Context<'a, D: Derivatives> {
    d: &'a D,
    layout: &'a Layout,
    objective: Objective,
    scale: Vec<f64>,
    qp: QpBackend,
}

impl<D: Derivatives> Context<'_, D> {
    /// One SQP solve on the grid `taus` with the moving rows `rows`, screened, with the
    /// exact Lagrangian Hessian when `exact` (BFGS otherwise).
    fn run(
        &self,
        taus: &[f64],
        rows: &[MovingRow],
        x0: &[f64],
        hessian: Option<&[f64]>,
        settings: &SqpSettings,
        exact: bool,
    ) -> StartSolve {
        let mut nlp = IdvdNlp::new(self.d, self.layout, self.objective, taus.to_vec())
            .with_moving_rows(rows.to_vec());
        let mut scaled = Scaled {
            inner: &mut nlp,
            scale: self.scale.clone(),
        };
        let z0 = scaled.rescale(x0);
        let r = {
            let problem = SqpProblem::new(&mut scaled).screened();
            let problem = if exact {
                problem.exact_hessian()
            } else {
                problem
            };
            match self.qp {
                QpBackend::GoldfarbIdnani => {
                    Sqp::new(settings.clone()).solve_with(problem, &z0, hessian)
                }
                QpBackend::Clarabel => Sqp::with_qp(settings.clone(), ClarabelQp::default())
                    .solve_with(problem, &z0, hessian),
            }
        };
        StartSolve {
            status: r.status,
            x: scaled.unscale(&r.x),
            f: r.f,
            iterations: r.iterations,
            violation: r.kkt.feasibility,
            last: scaled.unscale(&r.last),
            hessian: r.hessian,
        }
    }
}

/// Whether two converged runs ended at the same point (within [`SAME_POINT`] in the
/// variables scaled by `scale`).
fn same_point(a: &StartSolve, b: &StartSolve, scale: &[f64]) -> bool {
    a.status.is_converged()
        && b.status.is_converged()
        && a.x.len() == b.x.len()
        && a.x
            .iter()
            .zip(&b.x)
            .zip(scale)
            .all(|((u, v), s)| (u - v).abs() <= SAME_POINT * s)
}

/// The polished runs (positions in `done`, which is in start order) that get a fine solve,
/// best first: the runs ranked by [`rank`] (feasible ones by objective, converged or not: a
/// loose polish may stop short on the best branch), the winner and every feasible one within
/// [`REFINE_MARGIN`] of it, without repeats of a converged point ([`same_point`]).
fn refine_set(done: &[(usize, &(usize, StartSolve))], scale: &[f64]) -> Vec<usize> {
    let mut order: Vec<(usize, &StartSolve)> = done.iter().map(|(j, c)| (*j, &c.1)).collect();
    // (stable: ties stay in start order)
    order.sort_by(|a, b| rank(a.1).total_cmp(&rank(b.1)));
    let Some(lead) = order.first().map(|c| c.1.f) else {
        return vec![];
    };
    let mut keep: Vec<(usize, &StartSolve)> = Vec::with_capacity(order.len());
    for (k, (j, run)) in order.into_iter().enumerate() {
        let close = run.violation <= 1e-6 && run.f <= lead * (1.0 + REFINE_MARGIN);
        if (k == 0 || close) && !keep.iter().any(|d| same_point(run, d.1, scale)) {
            keep.push((j, run));
        }
    }
    keep.into_iter().map(|c| c.0).collect()
}

/// Ranking of explored starts: feasible ones by objective, then infeasible ones by
/// violation.
fn rank(r: &StartSolve) -> f64 {
    if r.violation <= 1e-6 {
        r.f
    } else {
        1e6 + r.violation
    }
}

/// Converged beats not converged; then the lower objective.
fn better(a: &StartSolve, b: &StartSolve) -> bool {
    match (a.status.is_converged(), b.status.is_converged()) {
        (true, false) => true,
        (false, true) => false,
        _ => a.f < b.f,
    }
}

/// Plan with forward-mode dual-number derivatives of the model's slacks.
pub fn plan<M: FlatProblem>(model: &M, s: &PlanSettings) -> Result<Plan, PlanError> {
    run(&Duals(model), s)
}

/// Plan with the model's hand-written [`SlackJacobian`].
pub fn plan_with_jacobian<M: SlackJacobian>(
    model: &M,
    s: &PlanSettings,
) -> Result<Plan, PlanError> {
    run(&HandWritten(model), s)
}

/// Validate the settings against the model.
fn check(model_boundary: usize, s: &PlanSettings, layout: &Layout) -> Result<(), PlanError> {
    let bad = |m: String| Err(PlanError::Settings(m));
    if s.points < 2 {
        return bad(format!("points: need at least 2, got {}", s.points));
    }
    if layout.free().len() > MAX_FREE {
        return bad(format!(
            "{} free variables (boundary block of {model_boundary}), at most {MAX_FREE} supported",
            layout.free().len()
        ));
    }
    match s.objective {
        Objective::Effort { tf } if !(tf.is_finite() && tf > 0.0) => bad(format!(
            "objective: the fixed t_f must be finite and positive, got {tf}"
        )),
        Objective::TimeAndEffort { effort_weight }
            if !(effort_weight.is_finite() && effort_weight >= 0.0) =>
        {
            bad(format!(
                "objective: the effort weight must be finite and nonnegative, got {effort_weight}"
            ))
        }
        _ => Ok(()),
    }
}

/// A plan in the user's law. A Bernstein or B-spline law (which contains every positive
/// quadratic) is started from the converged free quadratic (Eq. 36) of the same problem,
/// embedded exactly ([`SpeedLawKind::from_quadratic`]), together with one generated start:
/// the multi-start's exploration of the curve's branches is done once, with the cheap law.
fn run<D: Derivatives>(d: &D, s: &PlanSettings) -> Result<Plan, PlanError> {
    if s.speed_law.is_quadratic() {
        return run_law(d, s);
    }
    Layout::new(d.model().boundary_len(), s.speed_law, &s.pins)?;
    let base = run_law(
        d,
        &PlanSettings {
            speed_law: SpeedLawKind::Eq36,
            warm_starts: vec![],
            ..s.clone()
        },
    )?;
    let mut rich = PlanSettings {
        starts: 1,
        polish: 2,
        ..s.clone()
    };
    let nb = base.layout.boundary_len();
    let embedded = SpeedLawKind::Eq36
        .quadratic(&base.decision[nb..])
        .and_then(|q| s.speed_law.from_quadratic(q))
        .map(|p| {
            let mut w = base.decision[..nb].to_vec();
            w.extend(p);
            w
        });
    if let Some(w) = &embedded {
        rich.warm_starts.insert(0, w.clone());
    }
    let mut p = run_law(d, &rich)?;
    p.iterations += base.iterations;
    p.starts += base.starts;
    // A richer law never does worse: when its own solve ends above the converged quadratic
    // plan, or does not converge, the quadratic plan is returned in the richer law (the
    // same trajectory to rounding: the embedding is exact), with the quadratic solve's
    // status and checks.
    let worse = !p.status.is_converged() || p.tf > base.tf * (1.0 + 1e-12);
    if let (true, true, Some(w)) = (worse, base.status.is_converged(), embedded) {
        let layout = Layout::new(d.model().boundary_len(), s.speed_law, &s.pins)?;
        if let Some(full) = layout.from_user(&w) {
            return Ok(Plan {
                decision: w,
                full,
                layout,
                iterations: p.iterations,
                starts: p.starts,
                best_start: 0,
                ..base
            });
        }
    }
    Ok(p)
}

fn run_law<D: Derivatives>(d: &D, s: &PlanSettings) -> Result<Plan, PlanError> {
    let model = d.model();
    let layout = Layout::new(model.boundary_len(), s.speed_law, &s.pins)?;
    check(model.boundary_len(), s, &layout)?;
    let h = model.hints();
    if h.boundary_scale.len() != model.boundary_len() {
        return Err(PlanError::Settings(format!(
            "the model's hints give {} boundary scales for a block of {}",
            h.boundary_scale.len(),
            model.boundary_len()
        )));
    }
    // (in the continuous mode the evaluation points only discretise the bounds that the
    // dense check and the moving rows enforce everywhere: never fewer than the exploration
    // grid, where fewer leave the fine problem nearly unbounded between them)
    let mut taus = linspace(if s.feasibility == Feasibility::Continuous {
        s.points.max(EXPLORE_POINTS)
    } else {
        s.points
    });
    let mut start_points: Vec<Vec<f64>> = Vec::new();
    for w in &s.warm_starts {
        if w.iter().any(|v| !v.is_finite()) {
            return Err(PlanError::Settings("warm_starts: not finite".into()));
        }
        match layout.from_user(w) {
            Some(full) => start_points.push(layout.reduce(&full)),
            None => {
                return Err(PlanError::Settings(format!(
                    "warm_starts: {} entries are not an admissible {} decision vector",
                    w.len(),
                    s.speed_law.name()
                )))
            }
        }
    }
    let mut generated = starts(model, &layout, s.starts.max(1), s.seed, s.paper_guess)?;
    // with a fixed t_f (effort) every start has that t_f
    if let Objective::Effort { tf } = s.objective {
        for x in &mut generated {
            let mut full = layout.full(x);
            let nb = layout.boundary_len();
            let f = layout.law().final_time(&full[nb..]) / tf;
            let p = layout.law().scaled(&full[nb..], f);
            full[nb..].copy_from_slice(&p);
            *x = layout.reduce(&full);
        }
    }
    start_points.extend(generated);
    let ctx = Context {
        d,
        layout: &layout,
        objective: s.objective,
        scale: variable_scale(model, &layout),
        qp: s.qp,
    };
    // stage 1: every start for a few SQP iterations; stage 2: the most promising ones to
    // convergence (all of them when `explore_iterations == 0`)
    let mut iterations = 0;
    let polish_sqp = s.sqp.clone();
    let explore = SqpSettings {
        max_iter: if s.explore_iterations == 0 {
            s.sqp.max_iter
        } else {
            s.explore_iterations
        },
        ..s.sqp.clone()
    };
    // the coarse polish only ranks branches and warm-starts the fine solve
    let coarse_sqp = SqpSettings {
        tol: s.sqp.tol.max(COARSE_TOL),
        max_iter: polish_sqp.max_iter.min(COARSE_MAX_ITER),
        // (on the evaluation points themselves the polish is the fine solve's start)
        stall_window: if s.points > EXPLORE_POINTS && s.explore_iterations > 0 {
            COARSE_STALL_WINDOW
        } else {
            0
        },
        stall_change: COARSE_STALL_CHANGE,
        // a generated start's first QPs can have multipliers far above the solution's (7e3
        // against 15 on the docking at order 7): with the monotone penalty the merit then
        // holds every later step to a small fraction, and the polish creeps to its
        // iteration limit; the descent bound lets the penalty come down with them (the
        // fine solves and the exchange rounds keep the user's rule: at their degenerate
        // points, many more active rows than variables, the monotone one is measured to
        // converge where the descent bound runs on, docs/docking.md)
        penalty: PenaltyRule::DescentBound,
        ..polish_sqp.clone()
    };
    // exploration on a coarse grid (the ranking barely depends on N), polishing on `taus`
    // (in the continuous mode never on fewer than `EXPLORE_POINTS`: on a handful of points
    // the slacks hold at those points only, and the coarse problem is unbounded below)
    let coarse = if s.explore_iterations > 0 {
        let continuous = s.feasibility == Feasibility::Continuous;
        linspace(if continuous {
            EXPLORE_POINTS
        } else {
            s.points.min(EXPLORE_POINTS)
        })
    } else {
        taus.clone()
    };
    let threads = s.threads;
    let explore_start = |x0: &[f64]| ctx.run(&coarse, &[], x0, None, &explore, false);
    // The starts to polish, with their explored runs. When every start is polished the
    // ranking is not needed: each is explored and polished in one task (`None` below),
    // without waiting for the other explorations.
    let cands: Vec<(usize, Option<StartSolve>)> = if s.polish.max(1) >= start_points.len() {
        (0..start_points.len()).map(|i| (i, None)).collect()
    } else {
        let explored = par_map(threads, &start_points, |x0| explore_start(x0));
        let mut ranked: Vec<(usize, StartSolve)> = explored.into_iter().enumerate().collect();
        ranked.sort_by(|a, b| rank(&a.1).total_cmp(&rank(&b.1)));
        iterations += ranked.iter().map(|c| c.1.iterations).sum::<usize>();
        ranked.truncate(s.polish.max(1));
        ranked.into_iter().map(|(i, r)| (i, Some(r))).collect()
    };
    // polish the most promising to convergence on the coarse grid (warm quasi-Newton model)
    let polish = |(i, explored): &(usize, Option<StartSolve>)| -> (usize, StartSolve) {
        let fresh;
        let run = match explored {
            Some(r) => r,
            None => {
                fresh = explore_start(&start_points[*i]);
                &fresh
            }
        };
        if run.status.is_converged() {
            return (*i, run.clone());
        }
        let mut r = ctx.run(
            &coarse,
            &[],
            &run.last,
            Some(&run.hessian),
            &coarse_sqp,
            s.exact_hessian,
        );
        r.iterations += run.iterations;
        (*i, r)
    };
    // then on the evaluation points: the coarse winner and every branch within
    // `REFINE_MARGIN` of it (the ranking of close branches can change with the grid), one
    // per coarse KKT point
    let select = |done: &[(usize, &(usize, StartSolve))]| refine_set(done, &ctx.scale);
    let refine = |rows: &[MovingRow], (i, run): &(usize, StartSolve)| -> (usize, StartSolve) {
        let r = ctx.run(
            &taus,
            rows,
            &run.x,
            Some(&run.hessian),
            &polish_sqp,
            s.exact_hessian,
        );
        (*i, r)
    };
    // the dense grid, built on first use (in the paper's setting by the first fine solve's
    // worker, while the other may still be polishing)
    let grid_cell: OnceLock<DenseGrid<<D::Model as FlatProblem>::Point>> = OnceLock::new();
    let grid = || grid_cell.get_or_init(|| DenseGrid::new(model, s));
    // the dense check of a fine result (`None` if its curves cannot be built: then the final
    // report below gives the error)
    let check_run = |run: &StartSolve| -> Option<DenseCheck> {
        let full = layout.full(&run.x);
        let profile = DecisionCurves::new(model, &layout, &full).ok()?;
        dense_check(model, &profile, grid()).ok()
    };
    // Continuous mode: when the evaluation points are the coarse grid (or coarser), the
    // coarse winner's near-active maxima seed the moving rows of the fine solve. On a finer
    // grid they are not seeded: the fine solves are on the evaluation points alone and the
    // rows come from the fine winner's maxima in the exchange rounds below (seeds from the
    // coarse grid find only some of them, and every branch's fine solve would pay for the
    // Brent searches while the round still re-solves for the rest).
    let mut rows: Vec<MovingRow> = Vec::new();
    let (polished, fine) = if s.feasibility == Feasibility::Continuous && coarse.len() >= taus.len()
    {
        let polished = par_map(threads, &cands, polish);
        let done: Vec<_> = polished.iter().enumerate().collect();
        let keep = select(&done);
        if let Some(&j) = keep.first() {
            let mut none = taus.clone();
            exchange(
                model,
                &layout,
                &polished[j].1.x,
                grid(),
                &mut none,
                &mut rows,
                true,
            )?;
        }
        let kept: Vec<(usize, StartSolve)> = keep.iter().map(|&j| polished[j].clone()).collect();
        let fine = par_map(threads, &kept, |c| (refine(&rows, c), None));
        (polished, fine)
    } else {
        // (an idle worker starts the fine solves of the runs polished so far; in the
        // paper's setting a fine result is returned as is, so its worker also checks it on
        // the dense grid: the winner's check is then often done before the last polish)
        let points = s.feasibility == Feasibility::Points;
        let (polished, kept) = pipelined(threads, &cands, polish, select, |c| {
            let r = refine(&[], c);
            let checked = if points { check_run(&r.1) } else { None };
            (r, checked)
        });
        (polished, kept.into_iter().map(|(_, r)| r).collect())
    };
    // (the explored iterations are counted again inside the polished runs)
    let explored: usize = cands.iter().flat_map(|c| &c.1).map(|r| r.iterations).sum();
    iterations = iterations + polished.iter().map(|c| c.1.iterations).sum::<usize>() - explored
        + fine.iter().map(|c| c.0 .1.iterations).sum::<usize>();
    let mut best: Option<((usize, StartSolve), Option<DenseCheck>)> = None;
    for c in fine {
        if best.as_ref().is_none_or(|b| better(&c.0 .1, &b.0 .1)) {
            best = Some(c);
        }
    }
    let ((best_start, mut run), mut checked) = best.ok_or(PlanError::NoStart)?;
    let mut refinements = 0;
    if s.feasibility == Feasibility::Continuous {
        // The rounds' solves end at degenerate points (a moving row's neighbours active
        // with it, maxima on saturated arcs) where the QP multipliers' residual stays above
        // the tolerance: they also accept the least-squares multipliers' certificate (the
        // exploration, polish and fine solves do not, so that a start may still go on to a
        // better branch: docs/docking.md)
        // Their warm start's quasi-Newton model was built with other active rows: where its
        // steps keep being cut, it restarts (the user's own run length where one is set).
        let round_sqp = SqpSettings {
            least_squares_kkt: true,
            restart_after_cuts: match s.sqp.restart_after_cuts {
                0 => ROUND_RESTART_AFTER_CUTS,
                n => n,
            },
            ..s.sqp.clone()
        };
        let mut row_sqp = round_sqp.clone();
        // (the user's own stall test where one is set)
        if row_sqp.stall_window == 0 {
            row_sqp.stall_window = ROW_STALL_WINDOW;
            row_sqp.stall_change = ROW_STALL_CHANGE;
        }
        let mut allow_rows = true;
        for _ in 0..MAX_ROUNDS {
            if !exchange(
                model,
                &layout,
                &run.x,
                grid(),
                &mut taus,
                &mut rows,
                allow_rows,
            )? {
                break;
            }
            refinements += 1;
            checked = None;
            // warm start: the previous solution and its quasi-Newton Hessian
            let mut next = ctx.run(
                &taus,
                &rows,
                &run.x.clone(),
                Some(&run.hessian),
                if rows.is_empty() {
                    &round_sqp
                } else {
                    &row_sqp
                },
                false,
            );
            iterations += next.iterations;
            if !next.status.is_converged() && !rows.is_empty() {
                // A moving row is smooth only while its maximiser is unique; where the SQP
                // cannot converge with the rows (a saturated arc, say), their maximisers at
                // the previous solution become fixed points, and the rounds go on with fixed
                // points only.
                let profile = DecisionCurves::new(model, &layout, &layout.full(&run.x))?;
                for b in rows.drain(..) {
                    let t = profile.min_slack(&b).0;
                    if !taus.iter().any(|&x| (x - t).abs() < 1e-12) {
                        taus.push(t);
                    }
                }
                taus.sort_by(|a, b| a.total_cmp(b));
                allow_rows = false;
                next = ctx.run(
                    &taus,
                    &[],
                    &run.x.clone(),
                    Some(&run.hessian),
                    &round_sqp,
                    false,
                );
                iterations += next.iterations;
            }
            run = next;
        }
    }
    let full = layout.full(&run.x);
    let profile = DecisionCurves::new(model, &layout, &full)?;
    // the maximisers of the moving rows are evaluation points of the returned solution
    for b in &rows {
        let t = profile.min_slack(b).0;
        if !taus.iter().any(|&x| (x - t).abs() < 1e-12) {
            taus.push(t);
        }
    }
    taus.sort_by(|a, b| a.total_cmp(b));
    let mut nodes = vec![0.0f64; model.n_controls()];
    let mut u = vec![0.0; model.n_controls()];
    for &tau in &taus {
        profile.controls_at(&model.point(tau), tau, &mut u)?;
        for (m, v) in nodes.iter_mut().zip(&u) {
            *m = m.max(v.abs());
        }
    }
    let DenseCheck {
        max_abs_controls,
        violation,
    } = match checked {
        Some(c) => c,
        None => dense_check(model, &profile, grid())?,
    };
    let tf = profile.law().final_time();
    let decision = layout.to_user(&full);
    // converged only where the bounds are met as asked: in the continuous mode, on the dense
    // check
    let status = if s.feasibility == Feasibility::Continuous
        && violation > CONTINUOUS_TOL
        && run.status.is_converged()
    {
        SqpStatus::RoundLimit
    } else {
        run.status
    };
    Ok(Plan {
        status,
        tf,
        objective: run.f,
        decision,
        full,
        layout,
        taus,
        iterations,
        starts: start_points.len(),
        best_start,
        refinements,
        max_abs_controls_nodes: nodes,
        max_abs_controls_dense: max_abs_controls,
        dense_violation: violation,
    })
}

#[cfg(test)]
mod tests {
    use super::{same_point, StartSolve, SAME_POINT};
    use crate::SqpStatus;

    fn run(x: Vec<f64>, status: SqpStatus) -> StartSolve {
        StartSolve {
            violation: 0.0,
            last: x.clone(),
            hessian: vec![],
            status,
            x,
            f: 1.0,
            iterations: 1,
        }
    }

    #[test]
    fn only_converged_runs_at_one_scaled_point_are_the_same() {
        let scale = [10.0, 0.01];
        let a = run(vec![1.0, 0.5], SqpStatus::Converged);
        let near = run(
            vec![1.0 + 0.5 * SAME_POINT * 10.0, 0.5],
            SqpStatus::Converged,
        );
        // the same absolute distance is far in the second (small-scale) variable
        let far = run(
            vec![1.0, 0.5 + 0.5 * SAME_POINT * 10.0],
            SqpStatus::Converged,
        );
        let stopped = run(vec![1.0, 0.5], SqpStatus::MaxIterations);
        assert!(same_point(&a, &near, &scale));
        assert!(!same_point(&a, &far, &scale));
        assert!(!same_point(&a, &stopped, &scale));
        assert!(!same_point(
            &a,
            &run(vec![1.0], SqpStatus::Converged),
            &scale
        ));
    }
}
