//! The IDVD transcription of a [`FlatProblem`] as an [`Nlp`]: the decision vector of a
//! [`Layout`], the objective, the constraint rows at the evaluation points (and the moving
//! maxima of the continuous mode), and their exact derivatives.
use super::extremum::brent_min;
use super::layout::Layout;
use super::Objective;
use crate::collocation::legendre_gauss;
use crate::{Gradient, Jacobian, LagrangianHessian, Nlp, NlpDims, Screening, SolverError};
use flatness_core::problem::{effective_duals, FlatProblem, SlackJacobian};
use flatness_core::{CoreError, Quadratic, Scalar, SpeedLaw, SpeedLawKind, SpeedProfile};
use nalgebra::{Const, DMatrix, U1};
use num_dual::{Derivative, Dual2SVec64, DualSVec64};

/// Margin of the speed-law positivity rows, `g_i(p) >= LAMBDA_MARGIN`.
pub const LAMBDA_MARGIN: f64 = 1e-8;

/// Largest number of free variables the exact-derivative paths support.
pub const MAX_FREE: usize = 48;

/// Quadrature nodes of the effort integral `int_0^1 |u|^2 / lambda dtau`.
const EFFORT_NODES: usize = 48;

/// How the transcription differentiates the slacks of its model: forward-mode dual numbers
/// through [`FlatProblem::slacks`] ([`Duals`]) or the model's own [`SlackJacobian`]
/// ([`HandWritten`]).
pub trait Derivatives: Sync {
    /// The model.
    type Model: FlatProblem;
    /// One decision vector's prepared derivatives.
    type Tangent<const N: usize>;
    /// The model.
    fn model(&self) -> &Self::Model;
    /// Prepare the derivatives at one decision vector (see [`SlackJacobian::tangent`]).
    fn tangent<const N: usize>(
        &self,
        boundary: &[f64],
        free: &[usize],
        law: &Quadratic<f64>,
    ) -> Result<Self::Tangent<N>, CoreError>;
    /// The derivatives of the flagged series at `tau` (see
    /// [`SlackJacobian::slack_derivatives`]).
    fn slack_derivatives<const N: usize>(
        &self,
        tangent: &mut Self::Tangent<N>,
        point: &<Self::Model as FlatProblem>::Point,
        tau: f64,
        series: &[bool],
        out: &mut [[f64; N]],
    );
}

/// Derivatives by forward-mode dual numbers through the model's generic code.
#[derive(Debug, Clone, Copy)]
pub struct Duals<'a, M>(pub &'a M);

/// Derivatives by the model's hand-written [`SlackJacobian`].
#[derive(Debug, Clone, Copy)]
pub struct HandWritten<'a, M>(pub &'a M);

/// The seeded dual of `v` in component `i`.
fn seed<const N: usize>(v: f64, i: usize) -> DualSVec64<N> {
    DualSVec64::<N>::new(v, Derivative::derivative_generic(Const::<N>, U1, i))
}

/// The dual derivatives of a value.
fn eps<const N: usize>(d: &DualSVec64<N>) -> [f64; N] {
    let e = d.eps.unwrap_generic(Const::<N>, U1);
    std::array::from_fn(|k| e[k])
}

impl<M: FlatProblem> Derivatives for Duals<'_, M> {
    type Model = M;
    type Tangent<const N: usize> = (
        M::Curves<DualSVec64<N>>,
        SpeedProfile<DualSVec64<N>>,
        Vec<DualSVec64<N>>,
    );
    fn model(&self) -> &M {
        self.0
    }
    fn tangent<const N: usize>(
        &self,
        boundary: &[f64],
        free: &[usize],
        law: &Quadratic<f64>,
    ) -> Result<Self::Tangent<N>, CoreError> {
        let (b, q) = effective_duals::<N>(boundary, free, law);
        let q = SpeedProfile::from(q);
        let c = self.0.curves(&b, &q)?;
        Ok((c, q, vec![DualSVec64::from(0.0); self.0.n_series()]))
    }
    fn slack_derivatives<const N: usize>(
        &self,
        t: &mut Self::Tangent<N>,
        point: &M::Point,
        tau: f64,
        series: &[bool],
        out: &mut [[f64; N]],
    ) {
        let (c, q, buf) = t;
        let lam = q.jet(DualSVec64::from(tau));
        if self.0.slacks(c, point, tau, lam, buf).is_ok() {
            for (s, o) in out.iter_mut().enumerate() {
                if series[s] {
                    *o = eps(&buf[s]);
                }
            }
        }
    }
}

impl<M: SlackJacobian> Derivatives for HandWritten<'_, M> {
    type Model = M;
    type Tangent<const N: usize> = M::Tangent<N>;
    fn model(&self) -> &M {
        self.0
    }
    fn tangent<const N: usize>(
        &self,
        boundary: &[f64],
        free: &[usize],
        law: &Quadratic<f64>,
    ) -> Result<Self::Tangent<N>, CoreError> {
        self.0.tangent::<N>(boundary, free, law)
    }
    fn slack_derivatives<const N: usize>(
        &self,
        t: &mut Self::Tangent<N>,
        point: &M::Point,
        tau: f64,
        series: &[bool],
        out: &mut [[f64; N]],
    ) {
        self.0.slack_derivatives::<N>(t, point, tau, series, out)
    }
}

/// A moving-maximum row of the continuous mode: the smallest slack of one series over
/// `[a, b]`, located by Brent's method at every evaluation. Its gradient is the partial
/// gradient at the minimiser `tau*` (envelope theorem), so the row is smooth while `tau*`
/// stays interior and unique.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingRow {
    /// Start of the interval.
    pub a: f64,
    /// End of the interval.
    pub b: f64,
    /// The constraint series.
    pub series: usize,
}

/// Argument tolerance of the moving-maximum search.
const MOVING_TOL: f64 = 1e-9;

/// One decision vector's curves in `f64`, with the speed law.
pub(crate) struct DecisionCurves<'m, M: FlatProblem> {
    model: &'m M,
    curves: M::Curves<f64>,
    q: SpeedProfile<f64>,
}

impl<'m, M: FlatProblem> DecisionCurves<'m, M> {
    /// The curves of a full decision vector.
    pub fn new(model: &'m M, layout: &Layout, full: &[f64]) -> Result<Self, CoreError> {
        Self::with_law(
            model,
            layout,
            full,
            layout.law().profile(layout.law_params(full)),
        )
    }

    /// The curves of a full decision vector whose speed law `q` is already evaluated.
    pub fn with_law(
        model: &'m M,
        layout: &Layout,
        full: &[f64],
        q: SpeedProfile<f64>,
    ) -> Result<Self, CoreError> {
        let curves = model.curves(layout.boundary(full), &q)?;
        Ok(Self { model, curves, q })
    }

    /// The slacks at `tau` with its precomputed point.
    pub fn slacks_at(&self, point: &M::Point, tau: f64, out: &mut [f64]) -> Result<(), CoreError> {
        self.model
            .slacks(&self.curves, point, tau, self.q.jet(tau), out)
    }

    /// The slacks at `tau` (NaN where the model is singular).
    pub fn slacks(&self, tau: f64, out: &mut [f64]) {
        if self.slacks_at(&self.model.point(tau), tau, out).is_err() {
            out.fill(f64::NAN);
        }
    }

    /// The controls at `tau` with its precomputed point.
    pub fn controls_at(
        &self,
        point: &M::Point,
        tau: f64,
        out: &mut [f64],
    ) -> Result<(), CoreError> {
        self.model
            .controls(&self.curves, point, tau, self.q.jet(tau), out)
    }

    /// The slacks and controls at `tau` with its precomputed point.
    pub fn slacks_and_controls_at(
        &self,
        point: &M::Point,
        tau: f64,
        slacks: &mut [f64],
        controls: &mut [f64],
    ) -> Result<(), CoreError> {
        self.model
            .slacks_and_controls(&self.curves, point, tau, self.q.jet(tau), slacks, controls)
    }

    /// The smallest slack of a moving row's series on its interval: `(tau*, slack)`.
    pub fn min_slack(&self, row: &MovingRow) -> (f64, f64) {
        let mut out = vec![0.0; self.model.n_series()];
        brent_min(
            |tau| {
                self.slacks(tau, &mut out);
                // (a singular point is as bad as it gets)
                if out[row.series].is_nan() {
                    f64::NEG_INFINITY
                } else {
                    out[row.series]
                }
            },
            row.a,
            row.b,
            MOVING_TOL,
        )
    }

    /// The speed law.
    pub fn law(&self) -> &SpeedProfile<f64> {
        &self.q
    }
}

/// The NLP of one IDVD solve: `min t_f` (or the effort objective) subject to the slacks of
/// every series at the evaluation points (and on the moving rows) and the speed law's
/// positivity, over the free entries of the [`Layout`].
///
/// Jacobians are taken over the *effective* variables -- the free boundary entries and the
/// law's effective coordinates (the three polynomial coefficients of a quadratic law, the
/// parameters themselves of a Bernstein or B-spline law) -- and mapped to the law's
/// parameters by the constant coefficient map (all laws here are linear in `p`).
pub struct IdvdNlp<'a, D: Derivatives> {
    d: &'a D,
    layout: &'a Layout,
    objective: Objective,
    taus: Vec<f64>,
    points: Vec<<D::Model as FlatProblem>::Point>,
    n_series: usize,
    n_law_rows: usize,
    /// Free variables that are boundary entries (positions in `x`), their indices in the
    /// block, and the free law parameters.
    free_boundary: Vec<usize>,
    free_boundary_index: Vec<usize>,
    free_law: Vec<usize>,
    /// `d(effective law coordinates) / d(free law parameter)`.
    coeff_map: Vec<Vec<f64>>,
    /// Number of effective law coordinates.
    n_eff_law: usize,
    /// Screening threshold of the working set.
    screen: f64,
    moving: Vec<MovingRow>,
    /// `(x, tau*)` of the last evaluation of the moving rows.
    moving_cache: Option<(Vec<f64>, Vec<f64>)>,
    /// Effort quadrature `(tau, weight)` on `[0, 1]` with its points.
    effort_nodes: Vec<(f64, f64)>,
    effort_points: Vec<<D::Model as FlatProblem>::Point>,
}

impl<'a, D: Derivatives> IdvdNlp<'a, D> {
    /// The problem at the evaluation points `taus`.
    pub fn new(d: &'a D, layout: &'a Layout, objective: Objective, taus: Vec<f64>) -> Self {
        let model = d.model();
        let points = taus.iter().map(|&t| model.point(t)).collect();
        let law = layout.law();
        let n_law_rows = law.positivity(&law.constant(1.0)).len();
        let nb = layout.boundary_len();
        let (mut free_boundary, mut free_boundary_index) = (vec![], vec![]);
        let (mut free_law, mut coeff_map) = (vec![], vec![]);
        for (k, &i) in layout.free().iter().enumerate() {
            if i < nb {
                free_boundary.push(k);
                free_boundary_index.push(i);
            } else {
                free_law.push(k);
                let mut e = vec![0.0; law.n_params()];
                e[i - nb] = 1.0;
                coeff_map.push(match law.quadratic(&e) {
                    Some(q) => vec![q.c0, q.c1, q.c2],
                    None => e,
                });
            }
        }
        let n_eff_law = if law.is_quadratic() {
            3
        } else {
            law.n_params()
        };
        let effort_nodes = if matches!(objective, Objective::Time) {
            vec![]
        } else {
            // (a fixed node count: the quadrature cannot fail)
            let q = legendre_gauss(EFFORT_NODES).expect("Gauss nodes");
            q.nodes
                .iter()
                .zip(&q.weights)
                .map(|(x, w)| (0.5 * (x + 1.0), 0.5 * w))
                .collect()
        };
        let effort_points = effort_nodes.iter().map(|&(t, _)| model.point(t)).collect();
        Self {
            d,
            layout,
            objective,
            taus,
            points,
            n_series: model.n_series(),
            n_law_rows,
            free_boundary,
            free_boundary_index,
            free_law,
            coeff_map,
            n_eff_law,
            screen: 0.1,
            moving: vec![],
            moving_cache: None,
            effort_nodes,
            effort_points,
        }
    }

    /// The problem with moving-maximum rows after the grid rows.
    pub fn with_moving_rows(mut self, rows: Vec<MovingRow>) -> Self {
        self.moving = rows;
        self
    }

    /// The screening threshold of the working set: the local minima of each series' slack
    /// below it (and their neighbours) are linearised (default 0.1).
    pub fn with_screen(mut self, screen: f64) -> Self {
        self.screen = screen;
        self
    }

    /// Evaluation points.
    pub fn taus(&self) -> &[f64] {
        &self.taus
    }

    fn model(&self) -> &D::Model {
        self.d.model()
    }

    fn invalid(e: CoreError) -> SolverError {
        SolverError::Invalid(e.to_string())
    }

    /// `tau*` of the moving rows at `x` (from the last evaluation when it was at `x`).
    fn moving_taus(&self, x: &[f64]) -> Result<Vec<f64>, SolverError> {
        if self.moving.is_empty() {
            return Ok(vec![]);
        }
        if let Some((cx, taus)) = &self.moving_cache {
            if cx.as_slice() == x {
                return Ok(taus.clone());
            }
        }
        let profile = DecisionCurves::new(self.model(), self.layout, &self.layout.full(x))
            .map_err(Self::invalid)?;
        Ok(self.moving.iter().map(|b| profile.min_slack(b).0).collect())
    }

    fn n_grid_rows(&self) -> usize {
        self.n_series * self.taus.len()
    }

    /// Rows before the speed-law rows: grid rows, then moving rows.
    fn n_point_rows(&self) -> usize {
        self.n_grid_rows() + self.moving.len()
    }

    /// `(point key, series)` of a point row; the key indexes `taus` for grid rows and
    /// `taus.len() + k` for moving row `k`.
    fn point_of_row(&self, r: usize) -> (usize, usize) {
        let ng = self.n_grid_rows();
        if r < ng {
            (r / self.n_series, r % self.n_series)
        } else {
            (self.taus.len() + r - ng, self.moving[r - ng].series)
        }
    }

    fn law_rows<T: Scalar>(&self, p: &[T]) -> Vec<T> {
        self.layout
            .law()
            .positivity(p)
            .into_iter()
            .map(|g| g - T::cst(LAMBDA_MARGIN))
            .collect()
    }

    /// Fill the Jacobian rows `rows` given `point_rows(tau, point, series)`: the derivatives
    /// of a point's slacks with respect to the effective variables, needed for the flagged
    /// series (the others may be left as they are). Law rows: duals over the free law
    /// parameters directly.
    fn fill_jacobian<const N: usize>(
        &self,
        full: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
        moving_taus: &[f64],
        mut point_rows: impl FnMut(f64, Option<usize>, &[bool], &mut [[f64; N]]),
    ) {
        let nb = self.layout.boundary_len();
        let n_free = self.free_boundary.len();
        let free = self.layout.free();
        let mut pl: Vec<DualSVec64<N>> = full[nb..].iter().map(|&v| DualSVec64::from(v)).collect();
        for (e, &k) in self.free_law.iter().enumerate() {
            pl[free[k] - nb] = seed::<N>(full[free[k]], e);
        }
        let law = self.law_rows(&pl);
        let np = self.n_point_rows();
        let ns = self.n_series;
        let mut buf = vec![[0.0; N]; ns];
        let mut flags = vec![false; ns];
        // rows of one point are adjacent
        let mut current: Option<usize> = None;
        for (row, &r) in rows.iter().enumerate() {
            for c in 0..j_in.ncols() {
                j_in[(row, c)] = 0.0;
            }
            if r < np {
                let (j, series) = self.point_of_row(r);
                if current != Some(j) {
                    flags.fill(false);
                    for &r2 in &rows[row..] {
                        if r2 >= np || self.point_of_row(r2).0 != j {
                            break;
                        }
                        flags[self.point_of_row(r2).1] = true;
                    }
                    let (tau, grid) = match self.taus.get(j) {
                        Some(&t) => (t, Some(j)),
                        None => (moving_taus[j - self.taus.len()], None),
                    };
                    point_rows(tau, grid, &flags, &mut buf);
                    current = Some(j);
                }
                let e = &buf[series];
                for (ei, &k) in self.free_boundary.iter().enumerate() {
                    j_in[(row, k)] = e[ei];
                }
                for (li, &k) in self.free_law.iter().enumerate() {
                    j_in[(row, k)] = self.coeff_map[li]
                        .iter()
                        .enumerate()
                        .map(|(c, m)| e[n_free + c] * m)
                        .sum();
                }
            } else {
                let e = eps(&law[r - np]);
                for (li, &k) in self.free_law.iter().enumerate() {
                    j_in[(row, k)] = e[li];
                }
            }
        }
    }

    fn jacobian_n<const N: usize>(
        &self,
        x: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
        moving_taus: &[f64],
    ) -> Result<(), SolverError> {
        let full = self.layout.full(x);
        let q = self
            .layout
            .law()
            .quadratic(self.layout.law_params(&full))
            .ok_or_else(|| {
                SolverError::Invalid("hand-written Jacobian of a non-quadratic law".into())
            })?;
        let mut t = self
            .d
            .tangent::<N>(self.layout.boundary(&full), &self.free_boundary_index, &q)
            .map_err(Self::invalid)?;
        let model = self.model();
        self.fill_jacobian::<N>(
            &full,
            rows,
            j_in,
            moving_taus,
            |tau, grid, flags, out| match grid {
                Some(j) => self
                    .d
                    .slack_derivatives::<N>(&mut t, &self.points[j], tau, flags, out),
                None => {
                    let p = model.point(tau);
                    self.d.slack_derivatives::<N>(&mut t, &p, tau, flags, out)
                }
            },
        );
        Ok(())
    }

    /// The Jacobian of `rows` with forward-mode duals through the model's generic code,
    /// whatever [`Derivatives`] the problem uses: the reference a hand-written
    /// [`SlackJacobian`] is tested and benchmarked against.
    pub fn jacobian_with_duals(
        &mut self,
        x: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        let taus = self.moving_taus(x)?;
        dispatch!(
            self.n_dual(),
            self.jacobian_duals_n::<N>(x, rows, j_in, &taus)
        )
    }

    /// Number of effective variables (free boundary entries, effective law coordinates).
    fn n_dual(&self) -> usize {
        self.free_boundary.len() + self.n_eff_law
    }

    /// The boundary block and the speed law of a full vector with duals of type `T` seeded
    /// (by `seed(value, component)`) at the effective variables.
    fn effective<T: Scalar>(
        &self,
        full: &[f64],
        seed: impl Fn(f64, usize) -> T,
    ) -> (Vec<T>, SpeedProfile<T>) {
        let nb = self.layout.boundary_len();
        let mut b: Vec<T> = full[..nb].iter().map(|&v| T::cst(v)).collect();
        for (e, &i) in self.free_boundary_index.iter().enumerate() {
            b[i] = seed(full[i], e);
        }
        let nf = self.free_boundary.len();
        (
            b,
            seeded_law(self.layout.law(), &full[nb..], |v, c| seed(v, nf + c)),
        )
    }

    fn jacobian_duals_n<const N: usize>(
        &self,
        x: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
        moving_taus: &[f64],
    ) -> Result<(), SolverError> {
        let duals = Duals(self.model());
        let full = self.layout.full(x);
        let model = self.model();
        let (b, q) = self.effective(&full, seed::<N>);
        let c = model.curves(&b, &q).map_err(Self::invalid)?;
        let mut t = (c, q, vec![DualSVec64::from(0.0); model.n_series()]);
        self.fill_jacobian::<N>(
            &full,
            rows,
            j_in,
            moving_taus,
            |tau, grid, flags, out| match grid {
                Some(j) => duals.slack_derivatives::<N>(&mut t, &self.points[j], tau, flags, out),
                None => {
                    let p = model.point(tau);
                    duals.slack_derivatives::<N>(&mut t, &p, tau, flags, out)
                }
            },
        );
        Ok(())
    }

    /// The effort `int_0^1 |u|^2 / lambda dtau` of curves over any scalar.
    fn effort<T: Scalar>(
        &self,
        curves: &<D::Model as FlatProblem>::Curves<T>,
        q: &SpeedProfile<T>,
    ) -> Result<T, CoreError> {
        let model = self.model();
        let mut u = vec![T::zero(); model.n_controls()];
        let mut sum = T::zero();
        for (&(tau, w), p) in self.effort_nodes.iter().zip(&self.effort_points) {
            let lam = q.jet(T::cst(tau));
            model.controls(curves, p, tau, lam, &mut u)?;
            let uu = u.iter().fold(T::zero(), |a, &v| a + v * v);
            sum += uu * lam[0].recip() * T::cst(w);
        }
        Ok(sum)
    }

    /// The objective over any scalar, from the curves (effort) and the law (time).
    fn objective_of<T: Scalar>(
        &self,
        curves: Option<&<D::Model as FlatProblem>::Curves<T>>,
        q: &SpeedProfile<T>,
    ) -> Result<T, CoreError> {
        let tf = q.final_time();
        let effort = |c: Option<&<D::Model as FlatProblem>::Curves<T>>| match c {
            Some(c) => self.effort(c, q),
            None => Err(CoreError::NotFinite("effort without curves")),
        };
        match self.objective {
            Objective::Time => Ok(tf),
            Objective::Effort { .. } => effort(curves),
            Objective::TimeAndEffort { effort_weight } => {
                Ok(tf + effort(curves)? * T::cst(effort_weight))
            }
        }
    }

    fn gradient_n<const N: usize>(&self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
        let full = self.layout.full(x);
        let n_free = self.free_boundary.len();
        let (b, qd) = self.effective(&full, seed::<N>);
        let curves = match self.objective {
            Objective::Time => None,
            _ => Some(self.model().curves(&b, &qd).map_err(Self::invalid)?),
        };
        let f = self
            .objective_of(curves.as_ref(), &qd)
            .map_err(Self::invalid)?;
        let e = eps(&f);
        g.fill(0.0);
        for (ei, &k) in self.free_boundary.iter().enumerate() {
            g[k] = e[ei];
        }
        for (li, &k) in self.free_law.iter().enumerate() {
            g[k] = self.coeff_map[li]
                .iter()
                .enumerate()
                .map(|(c, m)| e[n_free + c] * m)
                .sum();
        }
        Ok(())
    }

    /// Lagrangian Hessian over the effective variables with second-order duals
    /// (`Dual2SVec64`), mapped to the free variables by the linear coefficient map.
    fn hessian_n<const N: usize>(
        &self,
        x: &[f64],
        sigma: f64,
        y_eq: &[f64],
        y_in: &[f64],
        h: &mut DMatrix<f64>,
        moving_taus: &[f64],
    ) -> Result<bool, SolverError> {
        let full = self.layout.full(x);
        let n_free = self.free_boundary.len();
        let n_dual = self.n_dual();
        let sd = |v: f64, i: usize| {
            Dual2SVec64::<N>::new(
                v,
                Derivative::derivative_generic(U1, Const::<N>, i),
                Derivative::none(),
            )
        };
        let (boundary, qd) = self.effective(&full, sd);
        let hess = |d: &Dual2SVec64<N>| d.v2.unwrap_generic(Const::<N>, Const::<N>);
        let np = self.n_point_rows();
        let active: Vec<usize> = (0..y_in.len()).filter(|&r| y_in[r] != 0.0).collect();
        let needs_curves =
            !matches!(self.objective, Objective::Time) || active.iter().any(|&r| r < np);
        let model = self.model();
        let curves = if needs_curves {
            Some(model.curves(&boundary, &qd).map_err(Self::invalid)?)
        } else {
            None
        };
        let f = self
            .objective_of(curves.as_ref(), &qd)
            .map_err(Self::invalid)?;
        let mut he = hess(&f) * sigma;
        if let (Objective::Effort { tf }, Some(&y)) = (self.objective, y_eq.first()) {
            he -= hess(&qd.final_time()) * (y / tf);
        }
        // moving rows: the partial Hessian at tau* (the coupling through tau*(x) is left out)
        if let Some(curves) = &curves {
            let mut j_last = usize::MAX;
            let mut s = vec![Dual2SVec64::<N>::from(0.0); self.n_series];
            for &r in active.iter().filter(|&&r| r < np) {
                let (j, series) = self.point_of_row(r);
                if j != j_last {
                    let tau = match self.taus.get(j) {
                        Some(&t) => t,
                        None => moving_taus[j - self.taus.len()],
                    };
                    let lam = qd.jet(Dual2SVec64::from(tau));
                    let res = match self.points.get(j) {
                        Some(p) => model.slacks(curves, p, tau, lam, &mut s),
                        None => model.slacks(curves, &model.point(tau), tau, lam, &mut s),
                    };
                    res.map_err(Self::invalid)?;
                    j_last = j;
                }
                he -= hess(&s[series]) * y_in[r];
            }
        }
        let law_kind = self.layout.law();
        if !law_kind.is_quadratic() {
            // the rows of the Bernstein and B-spline laws are their (linear) coefficients
        } else if let Some(p) = qd
            .as_quadratic()
            .and_then(|q| law_kind.params_of_quadratic(q))
        {
            let law = self.law_rows(&p);
            for &r in active.iter().filter(|&&r| r >= np) {
                he -= hess(&law[r - np]) * y_in[r];
            }
        } else if active.iter().any(|&r| r >= np) {
            return Ok(false);
        }
        // H_x = M' H_e M with M the map from free variables to effective ones
        let nf = x.len();
        let mut m = DMatrix::zeros(n_dual, nf);
        for (ei, &k) in self.free_boundary.iter().enumerate() {
            m[(ei, k)] = 1.0;
        }
        for (li, &k) in self.free_law.iter().enumerate() {
            for (c, &v) in self.coeff_map[li].iter().enumerate() {
                m[(n_free + c, k)] = v;
            }
        }
        let he = DMatrix::from_fn(n_dual, n_dual, |i, j| he[(i, j)]);
        *h = m.transpose() * he * &m;
        Ok(true)
    }

    /// The equality row of the effort objective, `t_f / t_f,target - 1`, and its gradient.
    fn tf_row<const N: usize>(&self, x: &[f64], target: f64, g: &mut [f64]) -> f64 {
        let xd: Vec<DualSVec64<N>> = (0..x.len()).map(|i| seed::<N>(x[i], i)).collect();
        let full = self.layout.full(&xd);
        let tf = self.layout.law().final_time(self.layout.law_params(&full));
        let e = eps(&tf);
        for (gi, ei) in g.iter_mut().zip(e) {
            *gi = ei / target;
        }
        tf.re / target - 1.0
    }
}

/// The speed law of the parameters `p` with its effective coordinates seeded by
/// `seed(value, coordinate)`: `c0, c1, c2` of a quadratic law, the parameters themselves
/// otherwise.
pub(crate) fn seeded_law<T: Scalar>(
    law: SpeedLawKind,
    p: &[f64],
    seed: impl Fn(f64, usize) -> T,
) -> SpeedProfile<T> {
    match law.quadratic(p) {
        Some(q) => Quadratic {
            c0: seed(q.c0, 0),
            c1: seed(q.c1, 1),
            c2: seed(q.c2, 2),
        }
        .into(),
        None => {
            let pd: Vec<T> = p.iter().enumerate().map(|(i, &v)| seed(v, i)).collect();
            law.profile(&pd)
        }
    }
}

/// Call `$self.$f::<N>(...)` with the smallest supported `N >= $n`: every multiple of 3 up to
/// 24, then 32, 36 and [`MAX_FREE`]. Every dual operation costs `O(N)`: the port-mode
/// docking at order 7 (33 effective variables) plans about 10 % faster at `N = 36` than at
/// 48 (`docs/performance.md`).
macro_rules! dispatch {
    ($n:expr, $self:ident . $f:ident :: <N> ( $($arg:expr),* )) => {
        match $n {
            0..=3 => $self.$f::<3>($($arg),*),
            4..=6 => $self.$f::<6>($($arg),*),
            7..=9 => $self.$f::<9>($($arg),*),
            10..=12 => $self.$f::<12>($($arg),*),
            13..=15 => $self.$f::<15>($($arg),*),
            16..=18 => $self.$f::<18>($($arg),*),
            19..=21 => $self.$f::<21>($($arg),*),
            22..=24 => $self.$f::<24>($($arg),*),
            25..=32 => $self.$f::<32>($($arg),*),
            33..=36 => $self.$f::<36>($($arg),*),
            _ => $self.$f::<48>($($arg),*),
        }
    };
}
use dispatch;

impl<D: Derivatives> Nlp for IdvdNlp<'_, D> {
    fn dims(&self) -> NlpDims {
        NlpDims {
            n: self.layout.free().len(),
            m_eq: usize::from(matches!(self.objective, Objective::Effort { .. })),
            m_in: self.n_point_rows() + self.n_law_rows,
        }
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.layout.bounds()
    }

    fn eval(&mut self, x: &[f64], c_eq: &mut [f64], c_in: &mut [f64]) -> Result<f64, SolverError> {
        let full = self.layout.full(x);
        let p = self.layout.law_params(&full);
        let law = self.law_rows(p);
        let ng = self.n_grid_rows();
        let np = self.n_point_rows();
        let ns = self.n_series;
        c_in[np..].copy_from_slice(&law);
        // outside the admissible speed laws the curves are undefined
        let q = self.layout.law().profile(p);
        if q.min_on_unit().0 <= 0.0 {
            return Err(SolverError::Invalid("speed law not positive".into()));
        }
        let tf = q.final_time();
        let d = self.d;
        let profile =
            DecisionCurves::with_law(d.model(), self.layout, &full, q).map_err(Self::invalid)?;
        for j in 0..self.taus.len() {
            profile
                .slacks_at(
                    &self.points[j],
                    self.taus[j],
                    &mut c_in[ns * j..ns * j + ns],
                )
                .map_err(Self::invalid)?;
        }
        if !self.moving.is_empty() {
            let minima: Vec<(f64, f64)> =
                self.moving.iter().map(|b| profile.min_slack(b)).collect();
            for (k, &(_, v)) in minima.iter().enumerate() {
                c_in[ng + k] = v;
            }
            self.moving_cache = Some((x.to_vec(), minima.iter().map(|m| m.0).collect()));
        }
        if let Objective::Effort { tf: target } = self.objective {
            c_eq[0] = tf / target - 1.0;
        }
        match self.objective {
            Objective::Time => Ok(tf),
            _ => {
                let e = self
                    .effort(&profile.curves, profile.law())
                    .map_err(Self::invalid)?;
                Ok(match self.objective {
                    Objective::TimeAndEffort { effort_weight } => tf + effort_weight * e,
                    _ => e,
                })
            }
        }
    }
}

impl<D: Derivatives> Gradient for IdvdNlp<'_, D> {
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
        match self.objective {
            Objective::Time => {
                dispatch!(x.len(), self.time_gradient_n::<N>(x, g));
                Ok(())
            }
            _ => dispatch!(self.n_dual(), self.gradient_n::<N>(x, g)),
        }
    }
}

impl<D: Derivatives> Jacobian for IdvdNlp<'_, D> {
    fn jacobian(
        &mut self,
        x: &[f64],
        rows: &[usize],
        j_eq: &mut DMatrix<f64>,
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        if let Objective::Effort { tf } = self.objective {
            let mut g = vec![0.0; x.len()];
            dispatch!(x.len(), self.tf_row::<N>(x, tf, &mut g));
            for (c, v) in g.iter().enumerate() {
                j_eq[(0, c)] = *v;
            }
        }
        let taus = self.moving_taus(x)?;
        if self.layout.law().is_quadratic() {
            dispatch!(self.n_dual(), self.jacobian_n::<N>(x, rows, j_in, &taus))
        } else {
            // (hand-written Jacobians know the quadratic laws only)
            dispatch!(
                self.n_dual(),
                self.jacobian_duals_n::<N>(x, rows, j_in, &taus)
            )
        }
    }
}

impl<D: Derivatives> LagrangianHessian for IdvdNlp<'_, D> {
    fn lagrangian_hessian(
        &mut self,
        x: &[f64],
        sigma: f64,
        y_eq: &[f64],
        y_in: &[f64],
        h: &mut DMatrix<f64>,
    ) -> Result<bool, SolverError> {
        let taus = self.moving_taus(x)?;
        dispatch!(
            self.n_dual(),
            self.hessian_n::<N>(x, sigma, y_eq, y_in, h, &taus)
        )
    }
}

impl<D: Derivatives> Screening for IdvdNlp<'_, D> {
    /// Semi-infinite screening: for each series the discrete local minima of the slack
    /// below the screening threshold and their neighbours, plus all law rows.
    fn working_set(&self, _x: &[f64], c_in: &[f64]) -> Vec<usize> {
        let np = self.taus.len();
        let ns = self.n_series;
        let mut out = Vec::new();
        for s in 0..ns {
            let v = |j: usize| c_in[ns * j + s];
            for j in 0..np {
                let c = v(j);
                if c > self.screen {
                    continue;
                }
                let left = j == 0 || v(j - 1) >= c;
                let right = j + 1 == np || v(j + 1) >= c;
                if left && right {
                    for jj in j.saturating_sub(1)..=(j + 1).min(np - 1) {
                        out.push(ns * jj + s);
                    }
                }
            }
        }
        let ng = self.n_grid_rows();
        out.extend(ng..self.n_point_rows() + self.n_law_rows);
        out.sort_unstable();
        out.dedup();
        out
    }
}

impl<D: Derivatives> IdvdNlp<'_, D> {
    /// The gradient of `t_f` over the free variables (duals over `x`).
    fn time_gradient_n<const N: usize>(&self, x: &[f64], g: &mut [f64]) {
        let nf = x.len();
        let xd: Vec<DualSVec64<N>> = (0..nf).map(|i| seed::<N>(x[i], i)).collect();
        let full = self.layout.full(&xd);
        let tf = self.layout.law().final_time(self.layout.law_params(&full));
        let e = eps(&tf);
        g.copy_from_slice(&e[..nf]);
    }
}
