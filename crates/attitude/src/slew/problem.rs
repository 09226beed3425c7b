//! The attitude IDVD problem as an [`Nlp`]: decision vector, constraints and exact
//! derivatives (forward-mode num-dual, `DualSVec64<N>`).
use super::extremum;
use super::fast::Prepared;
use super::tangent::{Scratch, Tangent, TorqueTangent};
use super::{Maneuver, Pin};
use crate::bernstein::{cumulative, cumulative_into, STACK_ORDER};
use crate::boundary::{
    close_rotation, end_factors, match_boundary, start_factors, BoundaryCondition, EndFactors,
};
use crate::rigid_body::body_rates;
use crate::{AttitudeError, Quat, QuatBezier};
use flatness_core::time_map::virtual_to_time;
use flatness_core::{Jet, Quadratic, Scalar, SpeedLaw, SpeedLawKind};
use nalgebra::{Const, DMatrix, U1};
use num_dual::{Derivative, Dual2SVec64, DualSVec64};
use solvers::{Nlp, NlpDims, SolverError};
use std::borrow::Cow;

/// Margin of the speed-law positivity rows, `g_i(p) >= LAMBDA_MARGIN`.
pub const LAMBDA_MARGIN: f64 = 1e-8;

/// Where each decision lives in the full parameter vector
/// `[start derivs (orders 1..k-1), end derivs (orders 1..k-1), speed-law params]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Bezier order `n = 2k + 1`.
    pub order: usize,
    /// Speed law the optimiser works on: Eq. 20 is replaced by [`SpeedLawKind::Eq20Cone`],
    /// the same admissible set without Eq. 20's two redundant directions (which make a
    /// quasi-Newton Hessian singular).
    pub law: SpeedLawKind,
    /// Speed law of the user's decision vectors.
    pub user_law: SpeedLawKind,
    /// Full vector with pinned values filled in.
    pub template: Vec<f64>,
    /// Indices of the free entries of the full vector (the NLP variables).
    pub free: Vec<usize>,
}

impl Layout {
    /// Number of boundary-derivative orders varied per end, `k - 1`.
    pub fn orders_per_end(&self) -> usize {
        (self.order - 1) / 2 - 1
    }

    /// Build the layout, pinning the requested boundary derivatives.
    pub fn new(order: usize, user_law: SpeedLawKind, pins: &[Pin]) -> Result<Self, AttitudeError> {
        let law = if user_law == SpeedLawKind::Eq20 {
            SpeedLawKind::Eq20Cone
        } else {
            user_law
        };
        if order < 3 || order % 2 == 0 {
            return Err(AttitudeError::BadOrder(order));
        }
        let per_end = (order - 1) / 2 - 1;
        let nb = 6 * per_end;
        let mut template = vec![0.0; nb + law.n_params()];
        let mut pinned = vec![false; template.len()];
        for pin in pins {
            if pin.derivative == 0 || pin.derivative > per_end {
                return Err(AttitudeError::Unmatchable(format!(
                    "order {order} varies body-rate derivatives 1..={per_end} at each end; cannot pin derivative {}",
                    pin.derivative
                )));
            }
            if pin.value.iter().any(|v| !v.is_finite()) {
                return Err(AttitudeError::NotFinite("pinned boundary derivative"));
            }
            let base = if pin.at_end { 3 * per_end } else { 0 } + 3 * (pin.derivative - 1);
            for i in 0..3 {
                template[base + i] = pin.value[i];
                pinned[base + i] = true;
            }
        }
        let free = (0..template.len()).filter(|&i| !pinned[i]).collect();
        Ok(Self {
            order,
            law,
            user_law,
            template,
            free,
        })
    }

    /// Full vector from the NLP variables.
    pub fn full<T: Scalar>(&self, x: &[T]) -> Vec<T> {
        let mut f: Vec<T> = self.template.iter().map(|&v| T::cst(v)).collect();
        for (k, &i) in self.free.iter().enumerate() {
            f[i] = x[k];
        }
        f
    }

    /// NLP variables from a full vector.
    pub fn reduce(&self, full: &[f64]) -> Vec<f64> {
        self.free.iter().map(|&i| full[i]).collect()
    }

    /// A full vector in the user's speed law from the optimiser's.
    pub fn to_user(&self, full: &[f64]) -> Vec<f64> {
        let nb = 6 * self.orders_per_end();
        let q = self.law.quadratic(&full[nb..]);
        let mut out = full[..nb].to_vec();
        let p = self
            .user_law
            .from_quadratic(q)
            .unwrap_or_else(|| full[nb..].to_vec());
        out.extend(p);
        out
    }

    /// A full vector in the optimiser's speed law from the user's (`None` when the law is
    /// outside the admissible set or the length is wrong).
    pub fn from_user(&self, full: &[f64]) -> Option<Vec<f64>> {
        let nb = 6 * self.orders_per_end();
        if full.len() != nb + self.user_law.n_params() {
            return None;
        }
        let q = self.user_law.quadratic(&full[nb..]);
        let mut out = full[..nb].to_vec();
        out.extend(self.law.from_quadratic(q)?);
        Some(out)
    }

    /// Speed-law parameters within a full vector.
    pub fn law_params<'a, T>(&self, full: &'a [T]) -> &'a [T] {
        &full[6 * self.orders_per_end()..]
    }

    /// Variable bounds of the NLP: Eq. 20's `a..e` are bounded below by 0 (the paper's
    /// sign conditions) in addition to the positivity rows.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let nb = 6 * self.orders_per_end();
        let mut lb = vec![f64::NEG_INFINITY; self.free.len()];
        let ub = vec![f64::INFINITY; self.free.len()];
        if matches!(self.law, SpeedLawKind::Eq20 | SpeedLawKind::Eq20Cone) {
            for (k, &i) in self.free.iter().enumerate() {
                if i >= nb {
                    lb[k] = 0.0;
                }
            }
        }
        (lb, ub)
    }
}

/// The curve of a full parameter vector (boundary matching, any scalar).
pub fn curve_of<T: Scalar>(
    m: &Maneuver,
    layout: &Layout,
    full: &[T],
) -> Result<QuatBezier<T>, AttitudeError> {
    let nb = 6 * layout.orders_per_end();
    curve_from_parts(m, layout, &full[..nb], &layout.law.quadratic(&full[nb..]))
}

/// The curve from the boundary derivatives `[start..., end...]` and the speed law's
/// polynomial (what the torque really depends on).
pub fn curve_from_parts<T: Scalar>(
    m: &Maneuver,
    layout: &Layout,
    boundary: &[T],
    q: &Quadratic<T>,
) -> Result<QuatBezier<T>, AttitudeError> {
    let per_end = layout.orders_per_end();
    let k = per_end + 1;
    let rates = |w: [f64; 3], off: usize| -> Vec<[T; 3]> {
        let mut r = vec![w.map(T::cst)];
        for j in 0..per_end {
            r.push([
                boundary[off + 3 * j],
                boundary[off + 3 * j + 1],
                boundary[off + 3 * j + 2],
            ]);
        }
        r
    };
    let start = BoundaryCondition {
        q: crate::Quat::from_f64(m.q0),
        rates: rates(m.w0, 0),
    };
    let end = BoundaryCondition {
        q: crate::Quat::from_f64(m.qf),
        rates: rates(m.wf, 3 * per_end),
    };
    match_boundary(
        layout.order,
        &start,
        &end,
        &q.taylor(T::zero(), k),
        &q.taylor(T::one(), k),
    )
}

/// Torque at a virtual argument with a precomputed basis (Eqs. 21-23 corrected).
pub fn torque_with_basis<T: Scalar>(
    m: &Maneuver,
    law: SpeedLawKind,
    p: &[T],
    curve: &QuatBezier<T>,
    tau: f64,
    basis: &[[f64; 4]],
) -> [T; 3] {
    let jet = curve.jet_with_basis(basis, 2);
    let y = virtual_to_time(&jet, law.lambda(p, T::cst(tau)));
    let r = body_rates(&y);
    m.body.torque(r.omega, r.alpha)
}

/// The torque of one `f64` trajectory at any `tau`, on the fast evaluator (the dense-grid
/// checks and the continuous maxima of the torque).
pub(super) struct Profile<'a> {
    man: &'a Maneuver,
    prep: Prepared<f64>,
    q: Quadratic<f64>,
    order: usize,
}

impl<'a> Profile<'a> {
    /// The trajectory of a full decision vector.
    pub fn new(man: &'a Maneuver, layout: &Layout, full: &[f64]) -> Result<Self, AttitudeError> {
        let curve = curve_of(man, layout, full)?;
        Ok(Self {
            man,
            prep: Prepared::new(&curve, &identity_factors(man, layout.order)),
            q: layout.law.quadratic(layout.law_params(full)),
            order: layout.order,
        })
    }

    /// Torque at `tau` with its cumulative basis.
    pub fn torque_with_basis(&self, tau: f64, basis: &[[f64; 4]]) -> [f64; 3] {
        torque_of_jet(self.man, self.prep.jet2(basis), self.q.eval(tau))
    }

    /// `f` of the cumulative basis at `tau` (on the stack up to [`STACK_ORDER`]).
    fn with_basis<R>(&self, tau: f64, f: impl FnOnce(&[[f64; 4]]) -> R) -> R {
        if self.order <= STACK_ORDER {
            let mut buf = [[0.0; 4]; STACK_ORDER];
            cumulative_into(self.order, tau, &mut buf[..self.order]);
            f(&buf[..self.order])
        } else {
            f(&cumulative(self.order, tau))
        }
    }

    /// Torque at `tau`.
    pub fn torque(&self, tau: f64) -> [f64; 3] {
        self.with_basis(tau, |b| self.torque_with_basis(tau, b))
    }

    /// Relative slacks of the six torque-row series at `tau` (`2 * axis + side`, see
    /// [`slack_rows`]); negative outside the bounds.
    pub fn slacks(&self, tau: f64) -> [f64; 6] {
        self.with_basis(tau, |b| self.slacks_with_basis(tau, b))
    }

    /// [`Profile::slacks`] with the cumulative basis of `tau`.
    pub fn slacks_with_basis(&self, tau: f64, basis: &[[f64; 4]]) -> [f64; 6] {
        let mut six = [0.0; 6];
        slack_rows(self.man, self.torque_with_basis(tau, basis), &mut six);
        six
    }

    /// The smallest slack of one series on `[a, b]` (Brent's method): `(tau*, slack)`.
    pub fn min_slack(&self, br: &Bracket) -> (f64, f64) {
        extremum::brent_min(|tau| self.slacks(tau)[br.series], br.a, br.b, BRACKET_TOL)
    }
}

/// The torque rows of one point, normalised by the bounds: `(T_max - T_i) / T_max` at
/// `2 i` and `(T_i - T_min) / (-T_min)` at `2 i + 1`.
fn slack_rows<T: Scalar>(man: &Maneuver, t: [T; 3], out: &mut [T]) {
    for i in 0..3 {
        out[2 * i] = (T::cst(man.bounds.max[i]) - t[i]) * T::cst(1.0 / man.bounds.max[i]);
        out[2 * i + 1] = (t[i] - T::cst(man.bounds.min[i])) * T::cst(-1.0 / man.bounds.min[i]);
    }
}

/// Factors that are exactly the identity for the maneuver: `omega_1 = 0` when `w0 = 0`,
/// `omega_n = 0` when `wf = 0` (boundary matching, first order).
fn identity_factors(man: &Maneuver, order: usize) -> Vec<bool> {
    let mut identity = vec![false; order];
    identity[0] = man.w0 == [0.0; 3];
    identity[order - 1] = man.wf == [0.0; 3];
    identity
}

/// Torque from `[q, q', q'']` and `[lambda, lambda', lambda'']` (Eqs. 21-23 corrected).
fn torque_of_jet<T: Scalar>(m: &Maneuver, jet: [crate::Quat<T>; 3], lam: [T; 3]) -> [T; 3] {
    let zero = crate::Quat::new(T::zero(), T::zero(), T::zero(), T::zero());
    let y = virtual_to_time(&Jet::new([jet[0], jet[1], jet[2], zero], 2), lam);
    let r = body_rates(&y);
    m.body.torque(r.omega, r.alpha)
}

/// The NLP over the free decision variables: `min t_f` s.t. torque bounds at `taus`
/// (two rows per axis and point, normalised by the bound) and speed-law positivity.
///
/// Jacobians are taken over the *effective* variables -- the free boundary derivatives and
/// the three polynomial coefficients of the speed law -- and mapped to the law's parameters
/// by the constant coefficient map (all laws here are linear in `p`). Forward-mode duals
/// give `d omega / d(effective)` through the boundary matching once per Jacobian; at each
/// point the derivatives of the torque components its working rows need with respect to the
/// factors' `omega` are plain `f64`, in reverse mode through the jet product (the private
/// `tangent` module): about 4x cheaper per point than carrying 15 dual components through
/// every quaternion product (order 7).
pub struct SlewNlp<'a> {
    man: &'a Maneuver,
    layout: &'a Layout,
    taus: Vec<f64>,
    basis: Vec<Vec<[f64; 4]>>,
    n_law_rows: usize,
    identity: Vec<bool>,
    /// Free variables that are boundary derivatives (positions in `x`) and law parameters.
    free_boundary: Vec<usize>,
    free_law: Vec<usize>,
    /// `d(c0, c1, c2) / d(free law parameter)`.
    coeff_map: Vec<[f64; 3]>,
    /// Screening threshold of the working set.
    pub screen: f64,
    /// Moving-maximum rows (see [`Bracket`]).
    moving: Vec<Bracket>,
    /// `(x, tau*)` of the last evaluation of the moving rows.
    moving_cache: Option<(Vec<f64>, Vec<f64>)>,
}

/// A moving-maximum row of the continuous torque bound: the smallest slack of one
/// torque-row series (`series = 2 * axis + side`, side 0 the upper bound, 1 the lower) over
/// `[a, b]`, located by Brent's method at every evaluation. Its gradient is the partial
/// gradient at the minimiser `tau*` (envelope theorem), so the row is smooth while
/// `tau*` stays interior and unique.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bracket {
    /// Start of the interval.
    pub a: f64,
    /// End of the interval.
    pub b: f64,
    /// Torque-row series.
    pub series: usize,
}

/// Argument tolerance of the moving-maximum search.
const BRACKET_TOL: f64 = 1e-9;

impl<'a> SlewNlp<'a> {
    /// The problem at the evaluation points `taus`.
    pub fn new(man: &'a Maneuver, layout: &'a Layout, taus: Vec<f64>) -> Self {
        let basis = taus.iter().map(|&t| cumulative(layout.order, t)).collect();
        let n_law_rows = layout.law.positivity(&layout.law.constant(1.0)).len();
        let identity = identity_factors(man, layout.order);
        let nb = 6 * layout.orders_per_end();
        let (mut free_boundary, mut free_law, mut coeff_map) = (vec![], vec![], vec![]);
        for (k, &i) in layout.free.iter().enumerate() {
            if i < nb {
                free_boundary.push(k);
            } else {
                free_law.push(k);
                let mut e = vec![0.0; layout.law.n_params()];
                e[i - nb] = 1.0;
                let q = layout.law.quadratic(&e);
                coeff_map.push([q.c0, q.c1, q.c2]);
            }
        }
        Self {
            man,
            layout,
            taus,
            basis,
            n_law_rows,
            identity,
            free_boundary,
            free_law,
            coeff_map,
            screen: 0.1,
            moving: vec![],
            moving_cache: None,
        }
    }

    /// The problem with moving-maximum rows after the grid rows.
    pub fn with_brackets(mut self, brackets: Vec<Bracket>) -> Self {
        self.moving = brackets;
        self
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
        let profile = Profile::new(self.man, self.layout, &self.layout.full(x))
            .map_err(|e| SolverError::Invalid(e.to_string()))?;
        Ok(self.moving.iter().map(|b| profile.min_slack(b).0).collect())
    }

    /// Rows before the speed-law rows: grid torque rows, then moving rows.
    fn n_point_rows(&self) -> usize {
        self.n_torque_rows() + self.moving.len()
    }

    /// `(point key, series)` of a torque or moving row; the key indexes `taus` for grid
    /// rows and `taus.len() + k` for moving row `k`.
    fn point_of_row(&self, r: usize) -> (usize, usize) {
        let nt = self.n_torque_rows();
        if r < nt {
            (r / 6, r % 6)
        } else {
            (self.taus.len() + r - nt, self.moving[r - nt].series)
        }
    }

    /// `tau` and its cumulative basis for a point key.
    /// (The grid's bases are borrowed, not copied: this is on the Jacobian's hot path.)
    fn point(&self, key: usize, moving_taus: &[f64]) -> (f64, Cow<'_, [[f64; 4]]>) {
        match self.taus.get(key) {
            Some(&t) => (t, Cow::Borrowed(&self.basis[key])),
            None => {
                let t = moving_taus[key - self.taus.len()];
                (t, Cow::Owned(cumulative(self.layout.order, t)))
            }
        }
    }

    /// Evaluation points.
    pub fn taus(&self) -> &[f64] {
        &self.taus
    }

    fn n_torque_rows(&self) -> usize {
        6 * self.taus.len()
    }

    fn rows_of_torque<T: Scalar>(&self, t: [T; 3], out: &mut [T]) {
        slack_rows(self.man, t, out);
    }

    fn law_rows<T: Scalar>(&self, p: &[T]) -> Vec<T> {
        self.layout
            .law
            .positivity(p)
            .into_iter()
            .map(|g| g - T::cst(LAMBDA_MARGIN))
            .collect()
    }

    fn seed<const N: usize>(v: f64, i: usize) -> DualSVec64<N> {
        DualSVec64::<N>::new(v, Derivative::derivative_generic(Const::<N>, U1, i))
    }

    /// The curve and speed-law polynomial with duals over the effective variables (free
    /// boundary derivatives, then `c0, c1, c2`).
    ///
    /// Each end's factors depend only on that end's boundary derivatives and the speed law
    /// ([`EndFactors`]), so they are matched with duals over those alone (order 5: 6
    /// components instead of 9, order 7: 9 instead of 15) and lifted to all `N` for the
    /// middle factor, which closes the rotation.
    #[allow(clippy::type_complexity)]
    fn dual_curve<const N: usize>(
        &self,
        full: &[f64],
    ) -> Result<(QuatBezier<DualSVec64<N>>, Quadratic<DualSVec64<N>>), SolverError> {
        let nb = 6 * self.layout.orders_per_end();
        let nbf = self.free_boundary.len();
        let q = self.layout.law.quadratic(&full[nb..]);
        let qd = Quadratic {
            c0: Self::seed::<N>(q.c0, nbf),
            c1: Self::seed::<N>(q.c1, nbf + 1),
            c2: Self::seed::<N>(q.c2, nbf + 2),
        };
        let invalid = |e: AttitudeError| SolverError::Invalid(e.to_string());
        // (the widest end, with the law's three coefficients)
        let side = (0..2).map(|end| self.end_variables(end).len()).max();
        let ends = match side.unwrap_or(0) + 3 {
            m if m > N => None,
            0..=3 => self.end_factors_lifted::<3, N>(full, &q),
            4..=6 => self.end_factors_lifted::<6, N>(full, &q),
            7..=9 => self.end_factors_lifted::<9, N>(full, &q),
            10..=12 => self.end_factors_lifted::<12, N>(full, &q),
            13..=15 => self.end_factors_lifted::<15, N>(full, &q),
            16..=18 => self.end_factors_lifted::<18, N>(full, &q),
            19..=24 => self.end_factors_lifted::<24, N>(full, &q),
            _ => None,
        };
        let curve = match ends {
            Some((start, end)) => {
                close_rotation(self.layout.order, Quat::from_f64(self.man.q0), start, end)
            }
            // (wider ends than the dispatch covers: the whole matching in N components)
            None => {
                let boundary = self.seeded_boundary(full, Self::seed::<N>);
                curve_from_parts(self.man, self.layout, &boundary, &qd)
            }
        };
        Ok((curve.map_err(invalid)?, qd))
    }

    /// The boundary derivatives of `full` as `D`, each free one seeded by `seed(value, e)`
    /// (`e` its index among the free boundary derivatives).
    fn seeded_boundary<D: Scalar>(&self, full: &[f64], seed: impl Fn(f64, usize) -> D) -> Vec<D> {
        let nb = 6 * self.layout.orders_per_end();
        let mut boundary: Vec<D> = full[..nb].iter().map(|&v| D::cst(v)).collect();
        for (e, &k) in self.free_boundary.iter().enumerate() {
            let i = self.layout.free[k];
            boundary[i] = seed(full[i], e);
        }
        boundary
    }

    /// The effective indices of the free boundary derivatives of one end (0: start, 1: end),
    /// with their positions in the full vector.
    fn end_variables(&self, end: usize) -> Vec<(usize, usize)> {
        let half = 3 * self.layout.orders_per_end();
        let range = end * half..(end + 1) * half;
        self.free_boundary
            .iter()
            .enumerate()
            .map(|(e, &k)| (e, self.layout.free[k]))
            .filter(|(_, i)| range.contains(i))
            .collect()
    }

    /// Both ends' factors ([`start_factors`], [`end_factors`]) with duals over the end's
    /// own `M` variables (its free boundary derivatives, then `c0, c1, c2`), lifted to duals
    /// over the `N` effective variables.
    #[allow(clippy::type_complexity)]
    fn end_factors_lifted<const M: usize, const N: usize>(
        &self,
        full: &[f64],
        q: &Quadratic<f64>,
    ) -> Option<(EndFactors<DualSVec64<N>>, EndFactors<DualSVec64<N>>)> {
        let per_end = self.layout.orders_per_end();
        let (n, k) = (self.layout.order, per_end + 1);
        let nbf = self.free_boundary.len();
        // (inputs the checked matching would reject take that path, for its error)
        if full.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mut out = Vec::with_capacity(2);
        for end in 0..2 {
            let vars = self.end_variables(end);
            let ns = vars.len();
            // component j of the end's duals -> effective variable map[j]
            let map: Vec<usize> = vars.iter().map(|v| v.0).chain(nbf..nbf + 3).collect();
            let seed = |v: f64, j: usize| {
                DualSVec64::<M>::new(v, Derivative::derivative_generic(Const::<M>, U1, j))
            };
            let off = 3 * per_end * end;
            let mut flat: Vec<DualSVec64<M>> = full[off..off + 3 * per_end]
                .iter()
                .map(|&v| DualSVec64::<M>::from(v))
                .collect();
            for (j, &(_, i)) in vars.iter().enumerate() {
                flat[i - off] = seed(full[i], j);
            }
            let qm = Quadratic {
                c0: seed(q.c0, ns),
                c1: seed(q.c1, ns + 1),
                c2: seed(q.c2, ns + 2),
            };
            let (q_end, w, at) = if end == 0 {
                (self.man.q0, self.man.w0, 0.0)
            } else {
                (self.man.qf, self.man.wf, 1.0)
            };
            let mut rates = vec![w.map(DualSVec64::<M>::from)];
            rates.extend(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
            let bc = BoundaryCondition {
                q: Quat::from_f64(q_end),
                rates,
            };
            let lambda = qm.taylor(DualSVec64::<M>::from(at), k);
            if lambda[0].re <= 0.0 {
                return None;
            }
            let factors = if end == 0 {
                start_factors(n, &bc, &lambda)
            } else {
                end_factors(n, &bc, &lambda)
            };
            out.push(factors.map(|d| {
                let e = d.eps.unwrap_generic(Const::<M>, U1);
                let mut lifted = nalgebra::SVector::<f64, N>::zeros();
                for (j, &to) in map.iter().enumerate() {
                    lifted[to] = e[j];
                }
                DualSVec64::<N>::new(d.re, Derivative::some(lifted))
            }));
        }
        let end = out.pop()?;
        Some((out.pop()?, end))
    }

    /// Fill the Jacobian of `rows`, given `six(tau, basis, axes)`: the derivatives of a
    /// point's torque rows with respect to the effective variables, needed for the rows of
    /// the torque axes flagged in `axes` (the others may be left zero; law rows: duals over
    /// the free law parameters directly, cheap, no curve).
    fn fill_jacobian<const N: usize>(
        &self,
        full: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
        moving_taus: &[f64],
        mut six: impl FnMut(f64, &[[f64; 4]], [bool; 3]) -> [[f64; N]; 6],
    ) {
        let nb = 6 * self.layout.orders_per_end();
        let nbf = self.free_boundary.len();
        let mut pl: Vec<DualSVec64<N>> = full[nb..]
            .iter()
            .map(|&v| DualSVec64::<N>::from(v))
            .collect();
        for (e, &k) in self.free_law.iter().enumerate() {
            pl[self.layout.free[k] - nb] = Self::seed::<N>(full[self.layout.free[k]], e);
        }
        let law = self.law_rows(&pl);
        let np = self.n_point_rows();
        // (point key, its six rows): rows of one point are adjacent
        let mut cache: Option<(usize, [[f64; N]; 6])> = None;
        for (row, &r) in rows.iter().enumerate() {
            for c in 0..j_in.ncols() {
                j_in[(row, c)] = 0.0;
            }
            if r < np {
                let (j, series) = self.point_of_row(r);
                if cache.as_ref().is_none_or(|c| c.0 != j) {
                    let (tau, basis) = self.point(j, moving_taus);
                    // the axes of this point's rows (they are adjacent in `rows`)
                    let mut axes = [false; 3];
                    for &r2 in &rows[row..] {
                        if r2 >= np || self.point_of_row(r2).0 != j {
                            break;
                        }
                        axes[self.point_of_row(r2).1 / 2] = true;
                    }
                    cache = Some((j, six(tau, &basis, axes)));
                }
                let Some((_, rows6)) = cache.as_ref() else {
                    continue;
                };
                let e = &rows6[series];
                for (ei, &k) in self.free_boundary.iter().enumerate() {
                    j_in[(row, k)] = e[ei];
                }
                for (li, &k) in self.free_law.iter().enumerate() {
                    let m = self.coeff_map[li];
                    j_in[(row, k)] = e[nbf] * m[0] + e[nbf + 1] * m[1] + e[nbf + 2] * m[2];
                }
            } else {
                let e = law[r - np].eps.unwrap_generic(Const::<N>, U1);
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
        let nb = 6 * self.layout.orders_per_end();
        let full = self.layout.full(x);
        let nbf = self.free_boundary.len();
        let (curve, _) = self.dual_curve::<N>(&full)?;
        let q = self.layout.law.quadratic(&full[nb..]);
        // the factors in f64 and d omega / d(effective variables), once per Jacobian
        let omega: Vec<[f64; 3]> = curve.omega().iter().map(|w| w.map(|v| v.re)).collect();
        let tangent = Tangent::new(curve.q0().re(), &omega, &self.identity);
        let domega: Vec<[f64; N]> = tangent
            .indices()
            .flat_map(|i| curve.omega()[i])
            .map(|v| {
                let e = v.eps.unwrap_generic(Const::<N>, U1);
                std::array::from_fn(|k| e[k])
            })
            .collect();
        let (mut g, mut scratch) = (Vec::new(), Scratch::default());
        self.fill_jacobian(&full, rows, j_in, moving_taus, |tau, basis, axes| {
            let jet = tangent.prepare(basis, &mut scratch);
            let lam = q.eval(tau);
            let tt = TorqueTangent::new(&self.man.body, jet, [lam[0], lam[1]]);
            // d T / d x_eff: through the factors (reverse mode, one pull-back per torque
            // axis a row of this point needs), then the law's direct part
            let mut dt = [[0.0; N]; 3];
            for axis in (0..3).filter(|&a| axes[a]) {
                tangent.pullback(&scratch, &tt.covector(axis), &mut g);
                for (&d, dw) in g.iter().zip(&domega) {
                    for (acc, &w) in dt[axis].iter_mut().zip(dw) {
                        *acc += d * w;
                    }
                }
            }
            // lambda = c0 + c1 tau + c2 tau^2
            let dlaw = [[1.0, 0.0], [tau, 1.0], [tau * tau, 2.0 * tau]];
            for (k, dl) in dlaw.iter().enumerate() {
                let d = tt.along_law(*dl);
                for axis in 0..3 {
                    dt[axis][nbf + k] += d[axis];
                }
            }
            // the slack rows are affine in T (see `slack_rows`)
            let mut six = [[0.0; N]; 6];
            for axis in 0..3 {
                let (hi, lo) = (
                    -1.0 / self.man.bounds.max[axis],
                    -1.0 / self.man.bounds.min[axis],
                );
                for k in 0..N {
                    six[2 * axis][k] = dt[axis][k] * hi;
                    six[2 * axis + 1][k] = dt[axis][k] * lo;
                }
            }
            six
        });
        Ok(())
    }

    /// The reference Jacobian: duals over the effective variables through every
    /// quaternion product of the curve (what [`SlewNlp::jacobian_with_duals`] runs).
    fn jacobian_dual_n<const N: usize>(
        &self,
        x: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
        moving_taus: &[f64],
    ) -> Result<(), SolverError> {
        let full = self.layout.full(x);
        let (curve, qd) = self.dual_curve::<N>(&full)?;
        let prep = Prepared::new(&curve, &self.identity);
        self.fill_jacobian::<N>(&full, rows, j_in, moving_taus, |tau, basis, _| {
            let t = torque_of_jet(
                self.man,
                prep.jet2(basis),
                qd.eval(DualSVec64::<N>::from(tau)),
            );
            let mut six = [DualSVec64::<N>::from(0.0); 6];
            self.rows_of_torque(t, &mut six);
            six.map(|v| {
                let e = v.eps.unwrap_generic(Const::<N>, U1);
                std::array::from_fn(|k| e[k])
            })
        });
        Ok(())
    }

    /// Lagrangian Hessian over the effective variables with second-order duals
    /// (`Dual2SVec64`), mapped to the free variables by the linear coefficient map.
    fn hessian_n<const N: usize>(
        &self,
        x: &[f64],
        sigma: f64,
        y_in: &[f64],
        h: &mut DMatrix<f64>,
        moving_taus: &[f64],
    ) -> Result<bool, SolverError> {
        let nb = 6 * self.layout.orders_per_end();
        let full = self.layout.full(x);
        let nbf = self.free_boundary.len();
        let ne = nbf + 3;
        let seed = |v: f64, i: usize| {
            Dual2SVec64::<N>::new(
                v,
                Derivative::derivative_generic(U1, Const::<N>, i),
                Derivative::none(),
            )
        };
        let boundary = self.seeded_boundary(full.as_slice(), seed);
        let q = self.layout.law.quadratic(&full[nb..]);
        let qd = Quadratic {
            c0: seed(q.c0, nbf),
            c1: seed(q.c1, nbf + 1),
            c2: seed(q.c2, nbf + 2),
        };
        let hess = |d: &Dual2SVec64<N>| d.v2.unwrap_generic(Const::<N>, Const::<N>);
        let mut he = hess(&qd.time(Dual2SVec64::<N>::from(1.0))) * sigma;
        // moving rows: the partial Hessian at tau* (the coupling through tau*(x) is left out)
        let nt = self.n_point_rows();
        let active: Vec<usize> = (0..y_in.len()).filter(|&r| y_in[r] != 0.0).collect();
        if active.iter().any(|&r| r < nt) {
            let curve = curve_from_parts(self.man, self.layout, &boundary, &qd)
                .map_err(|e| SolverError::Invalid(e.to_string()))?;
            let prep = Prepared::new(&curve, &self.identity);
            let mut j_last = usize::MAX;
            let mut six = [Dual2SVec64::<N>::from(0.0); 6];
            for &r in active.iter().filter(|&&r| r < nt) {
                let (j, series) = self.point_of_row(r);
                if j != j_last {
                    let (tau, basis) = self.point(j, moving_taus);
                    let t = torque_of_jet(
                        self.man,
                        prep.jet2(&basis),
                        qd.eval(Dual2SVec64::<N>::from(tau)),
                    );
                    self.rows_of_torque(t, &mut six);
                    j_last = j;
                }
                he -= hess(&six[series]) * y_in[r];
            }
        }
        if let Some(p) = self.layout.law.params_of_quadratic(&qd) {
            let law = self.law_rows(&p);
            for &r in active.iter().filter(|&&r| r >= nt) {
                he -= hess(&law[r - nt]) * y_in[r];
            }
        } else if active.iter().any(|&r| r >= nt) {
            return Ok(false);
        }
        // H_x = M' H_e M with M the map from free variables to effective ones
        let nf = x.len();
        let mut m = DMatrix::zeros(ne, nf);
        for (ei, &k) in self.free_boundary.iter().enumerate() {
            m[(ei, k)] = 1.0;
        }
        for (li, &k) in self.free_law.iter().enumerate() {
            for c in 0..3 {
                m[(nbf + c, k)] = self.coeff_map[li][c];
            }
        }
        let he = DMatrix::from_fn(ne, ne, |i, j| he[(i, j)]);
        *h = m.transpose() * he * &m;
        Ok(true)
    }

    fn gradient_n<const N: usize>(&self, x: &[f64], g: &mut [f64]) {
        let nf = x.len();
        let xd: Vec<DualSVec64<N>> = (0..nf).map(|i| Self::seed::<N>(x[i], i)).collect();
        let full = self.layout.full(&xd);
        let tf = self.layout.law.final_time(self.layout.law_params(&full));
        let e = tf.eps.unwrap_generic(Const::<N>, U1);
        g.copy_from_slice(&e.as_slice()[..nf]);
    }
}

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
            _ => $self.$f::<48>($($arg),*),
        }
    };
}

/// Largest number of free variables the exact-derivative path supports.
pub const MAX_FREE: usize = 48;

impl SlewNlp<'_> {
    /// The Jacobian of `rows` as [`Nlp::jacobian`] computes it, but with forward-mode duals
    /// over the effective variables carried through every quaternion product of the curve
    /// (the straightforward way, about 2.5x slower per point at order 7): the reference the
    /// tangent Jacobian is tested and benchmarked against.
    pub fn jacobian_with_duals(
        &mut self,
        x: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        let ne = self.free_boundary.len() + 3;
        let taus = self.moving_taus(x)?;
        dispatch!(
            ne.max(self.free_law.len()),
            self.jacobian_dual_n::<N>(x, rows, j_in, &taus)
        )
    }
}

impl Nlp for SlewNlp<'_> {
    fn dims(&self) -> NlpDims {
        NlpDims {
            n: self.layout.free.len(),
            m_eq: 0,
            m_in: self.n_point_rows() + self.n_law_rows,
        }
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.layout.bounds()
    }

    fn eval(&mut self, x: &[f64], _c_eq: &mut [f64], c_in: &mut [f64]) -> Result<f64, SolverError> {
        let full = self.layout.full(x);
        let p = self.layout.law_params(&full);
        let law = self.law_rows(p);
        let nt = self.n_torque_rows();
        let np = self.n_point_rows();
        c_in[np..].copy_from_slice(&law);
        // outside the admissible speed laws the curve is undefined
        if self.layout.law.min_on_unit(p).0 <= 0.0 {
            return Err(SolverError::Invalid("speed law not positive".into()));
        }
        let profile = Profile::new(self.man, self.layout, &full)
            .map_err(|e| SolverError::Invalid(e.to_string()))?;
        for j in 0..self.taus.len() {
            let t = profile.torque_with_basis(self.taus[j], &self.basis[j]);
            self.rows_of_torque(t, &mut c_in[6 * j..6 * j + 6]);
        }
        if !self.moving.is_empty() {
            let minima: Vec<(f64, f64)> =
                self.moving.iter().map(|b| profile.min_slack(b)).collect();
            for (k, &(_, v)) in minima.iter().enumerate() {
                c_in[nt + k] = v;
            }
            self.moving_cache = Some((x.to_vec(), minima.iter().map(|m| m.0).collect()));
        }
        Ok(self.layout.law.final_time(p))
    }

    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
        dispatch!(x.len(), self.gradient_n::<N>(x, g));
        Ok(())
    }

    fn jacobian(
        &mut self,
        x: &[f64],
        rows: &[usize],
        _j_eq: &mut DMatrix<f64>,
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        let ne = self.free_boundary.len() + 3;
        let taus = self.moving_taus(x)?;
        dispatch!(
            ne.max(self.free_law.len()),
            self.jacobian_n::<N>(x, rows, j_in, &taus)
        )
    }

    fn lagrangian_hessian(
        &mut self,
        x: &[f64],
        sigma: f64,
        _y_eq: &[f64],
        y_in: &[f64],
        h: &mut DMatrix<f64>,
    ) -> Result<bool, SolverError> {
        let ne = self.free_boundary.len() + 3;
        let taus = self.moving_taus(x)?;
        dispatch!(ne, self.hessian_n::<N>(x, sigma, y_in, h, &taus))
    }

    /// Semi-infinite screening: for each torque row sequence (axis, side) the discrete
    /// local minima of the slack below `screen` and their neighbours, plus all law rows.
    fn working_set(&self, _x: &[f64], c_in: &[f64]) -> Vec<usize> {
        let np = self.taus.len();
        let mut out = Vec::new();
        for s in 0..6 {
            let v = |j: usize| c_in[6 * j + s];
            for j in 0..np {
                let c = v(j);
                if c > self.screen {
                    continue;
                }
                let left = j == 0 || v(j - 1) >= c;
                let right = j + 1 == np || v(j + 1) >= c;
                if left && right {
                    for jj in j.saturating_sub(1)..=(j + 1).min(np - 1) {
                        out.push(6 * jj + s);
                    }
                }
            }
        }
        let nt = self.n_torque_rows();
        out.extend(nt..self.n_point_rows() + self.n_law_rows);
        out.sort_unstable();
        out.dedup();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RigidBody, TorqueBounds};
    use flatness_core::trajectory::linspace;

    /// A moving-maximum row is the smallest slack of its series over the bracket, and its
    /// Jacobian (the partial gradient at the minimiser) equals central differences of it.
    #[test]
    fn moving_rows_track_the_minimum_with_envelope_gradients() {
        let m = Maneuver::new(
            RigidBody::principal([3.0, 1.0, 2.0]).unwrap(),
            TorqueBounds::symmetric([1.0; 3]).unwrap(),
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0; 3],
            [0.0; 3],
        )
        .unwrap();
        let layout = Layout::new(5, SpeedLawKind::Eq20, &[]).unwrap();
        let nf = layout.free.len();
        let nb = 6 * layout.orders_per_end();
        let mut x: Vec<f64> = (0..nf).map(|i| 0.4 * ((i as f64) * 1.3).cos()).collect();
        for (k, &i) in layout.free.iter().enumerate() {
            if i >= nb {
                x[k] = [0.15, 0.12, 0.1][(i - nb) % 3];
            }
        }
        let brackets: Vec<Bracket> = (0..6)
            .map(|series| Bracket {
                a: 0.1 + 0.1 * series as f64,
                b: 0.25 + 0.1 * series as f64,
                series,
            })
            .collect();
        let taus = linspace(11);
        let mut nlp = SlewNlp::new(&m, &layout, taus.clone()).with_brackets(brackets.clone());
        let dims = nlp.dims();
        let mut c = vec![0.0; dims.m_in];
        nlp.eval(&x, &mut [], &mut c).unwrap();
        let profile = Profile::new(&m, &layout, &layout.full(&x)).unwrap();
        for (k, b) in brackets.iter().enumerate() {
            let v = c[6 * taus.len() + k];
            // no sample of the bracket has a smaller slack
            for j in 0..=200 {
                let tau = b.a + (b.b - b.a) * j as f64 / 200.0;
                assert!(profile.slacks(tau)[b.series] >= v - 1e-12, "bracket {k}");
            }
        }
        let rows: Vec<usize> = (0..6).map(|k| 6 * taus.len() + k).collect();
        let mut je = DMatrix::zeros(0, nf);
        let mut j = DMatrix::zeros(rows.len(), nf);
        nlp.jacobian(&x, &rows, &mut je, &mut j).unwrap();
        for col in 0..nf {
            let h = 1e-6;
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[col] += h;
            xm[col] -= h;
            let (mut cp, mut cm) = (c.clone(), c.clone());
            nlp.eval(&xp, &mut [], &mut cp).unwrap();
            nlp.eval(&xm, &mut [], &mut cm).unwrap();
            for (k, &r) in rows.iter().enumerate() {
                let fd = (cp[r] - cm[r]) / (2.0 * h);
                assert!(
                    (fd - j[(k, col)]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "row {k} col {col}: {} vs {fd}",
                    j[(k, col)]
                );
            }
        }
    }

    /// The Jacobian (f64 tangents of the factors, chained through d omega / dx) equals
    /// forward-mode duals over the free variables pushed through the generic curve and
    /// torque, for both orders and laws, rest and nonzero end rates, a full inertia and a
    /// pinned jerk.
    #[test]
    fn jacobian_equals_duals_over_the_free_variables() {
        type D = DualSVec64<17>;
        let body = RigidBody::new([[3.0, 0.1, -0.2], [0.1, 1.0, 0.05], [-0.2, 0.05, 2.0]]).unwrap();
        let pin = Pin {
            at_end: true,
            derivative: 2,
            value: [0.01, -0.02, 0.0],
        };
        for (order, law, w, pins) in [
            (5, SpeedLawKind::Eq20, 0.0, vec![]),
            (5, SpeedLawKind::Eq36, 0.1, vec![]),
            (7, SpeedLawKind::Eq20, 0.1, vec![]),
            (7, SpeedLawKind::Eq36, 0.0, vec![pin]),
        ] {
            let m = Maneuver::new(
                body,
                TorqueBounds::new([-0.9, -1.0, -1.1], [1.0, 0.8, 1.2]).unwrap(),
                [0.0, 0.0, 0.0, 1.0],
                [0.5, -0.5, 0.5, 0.5],
                [w, -w, 0.5 * w],
                [0.0, w, w],
            )
            .unwrap();
            let layout = Layout::new(order, law, &pins).unwrap();
            let nf = layout.free.len();
            let nb = 6 * layout.orders_per_end();
            let mut x: Vec<f64> = (0..nf).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
            for (k, &i) in layout.free.iter().enumerate() {
                if i >= nb {
                    x[k] = [0.2, 0.25, 0.3][(i - nb) % 3];
                }
            }
            let taus = linspace(13);
            let mut nlp = SlewNlp::new(&m, &layout, taus.clone());
            let dims = nlp.dims();
            let rows: Vec<usize> = (0..dims.m_in).collect();
            let mut je = DMatrix::zeros(0, nf);
            let mut j = DMatrix::zeros(rows.len(), nf);
            nlp.jacobian(&x, &rows, &mut je, &mut j).unwrap();
            // the dual-number reference Jacobian agrees on every row (torque and law rows)
            let mut jr = DMatrix::zeros(rows.len(), nf);
            nlp.jacobian_with_duals(&x, &rows, &mut jr).unwrap();
            for (a, b) in j.iter().zip(jr.iter()) {
                assert!((a - b).abs() < 1e-10 * (1.0 + b.abs()), "{a} vs {b}");
            }
            // a working set that needs one torque axis at some points and two at others
            // (reverse mode pulls back only those): the same rows as the full Jacobian
            let some: Vec<usize> = (0..dims.m_in)
                .filter(|&r| r >= 6 * taus.len() || (r % 6 == (r / 6) % 6) || r % 6 == 3)
                .collect();
            let mut js = DMatrix::zeros(some.len(), nf);
            nlp.jacobian(&x, &some, &mut je, &mut js).unwrap();
            for (i, &r) in some.iter().enumerate() {
                for c in 0..nf {
                    assert_eq!(js[(i, c)], j[(r, c)], "subset row {r} col {c}");
                }
            }
            let xd: Vec<D> = (0..nf)
                .map(|i| D::new(x[i], Derivative::derivative_generic(Const::<17>, U1, i)))
                .collect();
            let full = layout.full(&xd);
            let curve = curve_of(&m, &layout, &full).unwrap();
            let p = layout.law_params(&full);
            for (k, &tau) in taus.iter().enumerate() {
                let t = torque_with_basis(&m, layout.law, p, &curve, tau, &cumulative(order, tau));
                let mut six = [D::from(0.0); 6];
                slack_rows(&m, t, &mut six);
                for (series, v) in six.iter().enumerate() {
                    let e = v.eps.unwrap_generic(Const::<17>, U1);
                    for c in 0..nf {
                        let got = j[(6 * k + series, c)];
                        assert!(
                            (got - e[c]).abs() < 1e-10 * (1.0 + e[c].abs()),
                            "order {order} {law:?} tau {tau} row {series} col {c}: {got} vs {}",
                            e[c]
                        );
                    }
                }
            }
        }
    }

    /// The dual-number Lagrangian Hessian equals central differences of the exact
    /// Lagrangian gradient (objective gradient minus multiplier-weighted Jacobian rows).
    #[test]
    fn lagrangian_hessian_matches_differences_of_exact_gradients() {
        for (law, w) in [(SpeedLawKind::Eq20, 0.0), (SpeedLawKind::Eq36, 0.1)] {
            let m = Maneuver::new(
                RigidBody::principal([3.0, 1.0, 2.0]).unwrap(),
                TorqueBounds::symmetric([1.0; 3]).unwrap(),
                [0.0, 0.0, 0.0, 1.0],
                [0.0, 0.0, 1.0, 0.0],
                [w, -w, w],
                [0.0; 3],
            )
            .unwrap();
            let layout = Layout::new(7, law, &[]).unwrap();
            let mut nlp = SlewNlp::new(&m, &layout, linspace(20));
            let nf = layout.free.len();
            let mut x: Vec<f64> = (0..nf).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
            let nb = 6 * layout.orders_per_end();
            for (k, &i) in layout.free.iter().enumerate() {
                if i >= nb {
                    x[k] = [0.2, 0.25, 0.3][(i - nb) % 3];
                }
            }
            let dims = nlp.dims();
            let rows: Vec<usize> = vec![3, 17, 40, 61, 100, dims.m_in - 1];
            let mut y = vec![0.0; dims.m_in];
            for (k, &r) in rows.iter().enumerate() {
                y[r] = 0.3 + 0.1 * k as f64;
            }
            let grad_l = |nlp: &mut SlewNlp, x: &[f64]| -> Vec<f64> {
                let mut g = vec![0.0; nf];
                nlp.gradient(x, &mut g).unwrap();
                let mut je = DMatrix::zeros(0, nf);
                let mut ji = DMatrix::zeros(rows.len(), nf);
                nlp.jacobian(x, &rows, &mut je, &mut ji).unwrap();
                (0..nf)
                    .map(|c| {
                        g[c] - rows
                            .iter()
                            .enumerate()
                            .map(|(k, &r)| y[r] * ji[(k, c)])
                            .sum::<f64>()
                    })
                    .collect()
            };
            let mut h = DMatrix::zeros(nf, nf);
            assert!(nlp.lagrangian_hessian(&x, 1.0, &[], &y, &mut h).unwrap());
            for c in 0..nf {
                let step = 1e-5;
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += step;
                xm[c] -= step;
                let (gp, gm) = (grad_l(&mut nlp, &xp), grad_l(&mut nlp, &xm));
                for r in 0..nf {
                    let fd = (gp[r] - gm[r]) / (2.0 * step);
                    assert!(
                        (fd - h[(r, c)]).abs() < 1e-5 * (1.0 + fd.abs()),
                        "{law:?} H[{r},{c}] = {} vs {fd}",
                        h[(r, c)]
                    );
                }
            }
        }
    }
}
