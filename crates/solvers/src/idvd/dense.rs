//! The continuous feasibility of a solution: its slacks on a dense grid, refined at their
//! local minima to the continuous ones (Brent's method), and the exchange step of the
//! continuous mode that turns violated or near-active maxima into moving rows.
use super::extremum::brent_min;
use super::layout::Layout;
use super::nlp::{DecisionCurves, MovingRow};
use super::{PlanError, PlanSettings};
use flatness_core::problem::FlatProblem;
use flatness_core::trajectory::linspace;

/// Relative violation the continuous mode accepts on its dense grid (refined at the maxima).
pub(crate) const CONTINUOUS_TOL: f64 = 1e-7;
/// Maxima within this slack of the bound get a moving-maximum row.
const NEAR_ACTIVE: f64 = 1e-3;
/// Grid maxima of a control within this fraction of its largest grid value are refined to
/// the continuous maximum.
const REFINE_NEAR: f64 = 1e-4;
/// Grid maxima of a series' violation within this (relative) distance of its bound are
/// refined to the continuous maximum: a peak of a few grid intervals' width can rise several
/// percent above its highest grid value.
const REFINE_WINDOW: f64 = 0.1;
/// Fewest intervals of the dense grid of the continuous check (its spacing in `tau` at most
/// 1/240, what `dense_factor = 10` gives at 25 evaluation points).
const MIN_DENSE_INTERVALS: usize = 240;

/// The dense grid of the continuous check, its points, and the width of a moving row.
pub(crate) struct DenseGrid<P> {
    pub taus: Vec<f64>,
    points: Vec<P>,
    pub spacing: f64,
}

impl<P> DenseGrid<P> {
    /// The grid of the settings: `dense_factor` points per evaluation interval, but never
    /// coarser than [`MIN_DENSE_INTERVALS`] (nor the model's
    /// [`Hints::dense_intervals`](flatness_core::problem::Hints)), so that the check does not depend on how few evaluation points were
    /// asked for: each local maximum of the grid is refined to the continuous one, which
    /// finds every maximum wider than a few grid intervals. Moving rows span one evaluation
    /// interval, at most ten grid intervals.
    pub fn new<M: FlatProblem<Point = P>>(model: &M, s: &PlanSettings) -> Self {
        let intervals = (s.dense_factor.max(1) * (s.points - 1))
            .max(MIN_DENSE_INTERVALS)
            .max(model.hints().dense_intervals);
        let spacing = (1.0 / (s.points - 1) as f64).min(10.0 / intervals as f64);
        let taus = linspace(intervals + 1);
        let points = taus.iter().map(|&t| model.point(t)).collect();
        Self {
            taus,
            points,
            spacing,
        }
    }
}

/// A solution's continuous feasibility: the largest `|u_i|` and the largest violation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DenseCheck {
    /// Largest `|u_i|` per control on the grid and at the refined maxima.
    pub max_abs_controls: Vec<f64>,
    /// Largest violation `-slack` over every series (0 when within).
    pub violation: f64,
}

/// The slacks of every series at every grid point, series-major (`[s][j]`).
fn grid_slacks<M: FlatProblem>(
    profile: &DecisionCurves<M>,
    grid: &DenseGrid<M::Point>,
    ns: usize,
) -> Result<Vec<Vec<f64>>, PlanError> {
    let mut out = vec![vec![0.0; grid.taus.len()]; ns];
    let mut s = vec![0.0; ns];
    for (j, (&tau, p)) in grid.taus.iter().zip(&grid.points).enumerate() {
        profile
            .slacks_at(p, tau, &mut s)
            .map_err(PlanError::Model)?;
        for k in 0..ns {
            out[k][j] = s[k];
        }
    }
    Ok(out)
}

/// Check the continuous slacks of `profile`: the dense grid, refined at the local maxima of
/// the violation (the largest over all series at each point).
pub(crate) fn dense_check<M: FlatProblem>(
    model: &M,
    profile: &DecisionCurves<M>,
    grid: &DenseGrid<M::Point>,
) -> Result<DenseCheck, PlanError> {
    let ns = model.n_series();
    let nc = model.n_controls();
    let mut max_abs = vec![0.0f64; nc];
    let mut u = vec![0.0; nc];
    let mut s = vec![0.0; ns];
    let mut viol = Vec::with_capacity(grid.taus.len());
    // |u_i| on the grid, control-major
    let mut abs_u = vec![Vec::with_capacity(grid.taus.len()); nc];
    for (&tau, p) in grid.taus.iter().zip(&grid.points) {
        profile
            .slacks_and_controls_at(p, tau, &mut s, &mut u)
            .map_err(PlanError::Model)?;
        for (k, v) in u.iter().enumerate() {
            max_abs[k] = max_abs[k].max(v.abs());
            abs_u[k].push(v.abs());
        }
        viol.push(s.iter().map(|v| -v).fold(f64::NEG_INFINITY, f64::max));
    }
    // the continuous maximum of each |u_i|: its grid maxima near the largest, refined
    let mut uu = vec![0.0; nc];
    for (k, a) in abs_u.iter().enumerate() {
        let top = max_abs[k];
        let n = a.len();
        for j in 0..n {
            let local = (j == 0 || a[j] >= a[j - 1]) && (j + 1 == n || a[j] >= a[j + 1]);
            if !local || a[j] < top * (1.0 - REFINE_NEAR) {
                continue;
            }
            let (lo, hi) = (
                grid.taus[j.saturating_sub(1)],
                grid.taus[(j + 1).min(n - 1)],
            );
            let (_, v) = brent_min(
                |t| {
                    let p = model.point(t);
                    match profile.controls_at(&p, t, &mut uu) {
                        Ok(()) => -uu[k].abs(),
                        Err(_) => f64::NEG_INFINITY,
                    }
                },
                lo,
                hi,
                1e-11,
            );
            max_abs[k] = max_abs[k].max(-v);
        }
    }
    let mut worst = viol.iter().copied().fold(0.0, f64::max);
    // each series' own maxima (the largest violation over all series would hide a series'
    // peak next to another series that is active)
    let slacks = grid_slacks(profile, grid, ns)?;
    for (series, sl) in slacks.iter().enumerate() {
        let series_viol: Vec<f64> = sl.iter().map(|v| -v).collect();
        let violation_at = |tau: f64| {
            profile.slacks(tau, &mut s);
            -s[series]
        };
        for (t, v) in continuous_maxima(&series_viol, &grid.taus, violation_at) {
            worst = worst.max(v);
            profile
                .controls_at(&model.point(t), t, &mut u)
                .map_err(PlanError::Model)?;
            for (m, x) in max_abs.iter_mut().zip(&u) {
                *m = m.max(x.abs());
            }
        }
    }
    Ok(DenseCheck {
        max_abs_controls: max_abs,
        violation: worst,
    })
}

/// One exchange step of the continuous mode at `x`: every near-active continuous maximum of
/// a series not yet inside a moving row of its series gets one over +-1 row width (which
/// then tracks the maximum as the solution moves); where rows exist but a maximum still
/// violates (or `allow_rows` is false), it joins `taus` as a fixed point. Returns whether
/// anything was added (`false`: within [`CONTINUOUS_TOL`] on the refined dense grid).
pub(crate) fn exchange<M: FlatProblem>(
    model: &M,
    layout: &Layout,
    x: &[f64],
    grid: &DenseGrid<M::Point>,
    taus: &mut Vec<f64>,
    rows: &mut Vec<MovingRow>,
    allow_rows: bool,
) -> Result<bool, PlanError> {
    let profile = DecisionCurves::new(model, layout, &layout.full(x)).map_err(PlanError::Model)?;
    let ns = model.n_series();
    let slacks = grid_slacks(&profile, grid, ns)?;
    let mut maxima = Vec::new();
    let mut buf = vec![0.0; ns];
    for (series, sl) in slacks.iter().enumerate() {
        let viol: Vec<f64> = sl.iter().map(|v| -v).collect();
        let f = |tau: f64| {
            profile.slacks(tau, &mut buf);
            -buf[series]
        };
        for (t, v) in continuous_maxima(&viol, &grid.taus, f) {
            maxima.push((series, t, v));
        }
    }
    let worst = maxima.iter().map(|c| c.2).fold(0.0f64, f64::max);
    if worst <= CONTINUOUS_TOL {
        return Ok(false);
    }
    let mut added = false;
    for &(series, t, v) in &maxima {
        let covered = rows
            .iter()
            .any(|b| b.series == series && b.a <= t && t <= b.b);
        if allow_rows && v > -NEAR_ACTIVE && !covered {
            rows.push(MovingRow {
                a: (t - grid.spacing).max(0.0),
                b: (t + grid.spacing).min(1.0),
                series,
            });
            added = true;
        }
    }
    if !added {
        for &(_, t, v) in &maxima {
            if v > CONTINUOUS_TOL && !taus.iter().any(|&x| (x - t).abs() < 1e-9) {
                taus.push(t);
                added = true;
            }
        }
        taus.sort_by(|a, b| a.total_cmp(b));
    }
    Ok(added)
}

/// Local maxima of the violation between dense-grid points, refined by Brent's method to
/// the continuous maximum: `(tau, violation)` for each candidate within [`REFINE_WINDOW`]
/// of the bound, plus the end points when they violate.
pub(crate) fn continuous_maxima(
    viol: &[f64],
    dense: &[f64],
    mut f: impl FnMut(f64) -> f64,
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let n = dense.len();
    for j in 0..n {
        let left = j == 0 || viol[j] >= viol[j - 1];
        let right = j + 1 == n || viol[j] >= viol[j + 1];
        if !(left && right) || viol[j] < -REFINE_WINDOW {
            continue;
        }
        let (a, b) = (dense[j.saturating_sub(1)], dense[(j + 1).min(n - 1)]);
        let t = brent_min(|t| -f(t), a, b, 1e-11).0;
        let v = f(t);
        if v >= viol[j] {
            out.push((t, v));
        } else {
            out.push((dense[j], viol[j]));
        }
    }
    out
}
