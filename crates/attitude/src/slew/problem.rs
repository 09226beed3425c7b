//! The attitude IDVD problem as an [`Nlp`]: decision vector, constraints and exact
//! derivatives (forward-mode num-dual, `DualSVec64<N>`).
use super::fast::Prepared;
use super::{Maneuver, Pin};
use crate::bernstein::cumulative;
use crate::boundary::{match_boundary, BoundaryCondition};
use crate::rigid_body::body_rates;
use crate::{AttitudeError, QuatBezier};
use flatness_core::time_map::virtual_to_time;
use flatness_core::{Jet, Quadratic, Scalar, SpeedLaw, SpeedLawKind};
use nalgebra::{Const, DMatrix, U1};
use num_dual::{Derivative, Dual2SVec64, DualSVec64};
use solvers::{Nlp, NlpDims, SolverError};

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
/// Jacobians use forward-mode duals over the *effective* variables -- the free boundary
/// derivatives and the three polynomial coefficients of the speed law -- and the constant
/// map from the law's parameters to its coefficients (all laws here are linear in `p`).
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
}

impl<'a> SlewNlp<'a> {
    /// The problem at the evaluation points `taus`.
    pub fn new(man: &'a Maneuver, layout: &'a Layout, taus: Vec<f64>) -> Self {
        let basis = taus.iter().map(|&t| cumulative(layout.order, t)).collect();
        let n_law_rows = layout.law.positivity(&layout.law.constant(1.0)).len();
        let mut identity = vec![false; layout.order];
        identity[0] = man.w0 == [0.0; 3];
        identity[layout.order - 1] = man.wf == [0.0; 3];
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
        for i in 0..3 {
            out[2 * i] =
                (T::cst(self.man.bounds.max[i]) - t[i]) * T::cst(1.0 / self.man.bounds.max[i]);
            out[2 * i + 1] =
                (t[i] - T::cst(self.man.bounds.min[i])) * T::cst(-1.0 / self.man.bounds.min[i]);
        }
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

    fn jacobian_n<const N: usize>(
        &self,
        x: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        let nf = x.len();
        let nb = 6 * self.layout.orders_per_end();
        let full = self.layout.full(x);
        // effective variables: free boundary derivatives, then c0, c1, c2
        let nbf = self.free_boundary.len();
        let mut boundary: Vec<DualSVec64<N>> = full[..nb]
            .iter()
            .map(|&v| DualSVec64::<N>::from(v))
            .collect();
        for (e, &k) in self.free_boundary.iter().enumerate() {
            let i = self.layout.free[k];
            boundary[i] = Self::seed::<N>(full[i], e);
        }
        let q = self.layout.law.quadratic(&full[nb..]);
        let qd = Quadratic {
            c0: Self::seed::<N>(q.c0, nbf),
            c1: Self::seed::<N>(q.c1, nbf + 1),
            c2: Self::seed::<N>(q.c2, nbf + 2),
        };
        let curve = curve_from_parts(self.man, self.layout, &boundary, &qd)
            .map_err(|e| SolverError::Invalid(e.to_string()))?;
        let prep = Prepared::new(&curve, &self.identity);
        // law rows: duals over the free law parameters directly (cheap, no curve)
        let mut pl: Vec<DualSVec64<N>> = full[nb..]
            .iter()
            .map(|&v| DualSVec64::<N>::from(v))
            .collect();
        for (e, &k) in self.free_law.iter().enumerate() {
            pl[self.layout.free[k] - nb] = Self::seed::<N>(full[self.layout.free[k]], e);
        }
        let law = self.law_rows(&pl);
        let nt = self.n_torque_rows();
        let mut cache: Option<(usize, [DualSVec64<N>; 6])> = None;
        for (row, &r) in rows.iter().enumerate() {
            for c in 0..nf {
                j_in[(row, c)] = 0.0;
            }
            if r < nt {
                let j = r / 6;
                if cache.as_ref().is_none_or(|c| c.0 != j) {
                    let t = torque_of_jet(
                        self.man,
                        prep.jet2(&self.basis[j]),
                        qd.eval(DualSVec64::<N>::from(self.taus[j])),
                    );
                    let mut six = [DualSVec64::<N>::from(0.0); 6];
                    self.rows_of_torque(t, &mut six);
                    cache = Some((j, six));
                }
                let Some((_, six)) = cache.as_ref() else {
                    continue;
                };
                let e = six[r % 6].eps.unwrap_generic(Const::<N>, U1);
                for (ei, &k) in self.free_boundary.iter().enumerate() {
                    j_in[(row, k)] = e[ei];
                }
                for (li, &k) in self.free_law.iter().enumerate() {
                    let m = self.coeff_map[li];
                    j_in[(row, k)] = e[nbf] * m[0] + e[nbf + 1] * m[1] + e[nbf + 2] * m[2];
                }
            } else {
                let e = law[r - nt].eps.unwrap_generic(Const::<N>, U1);
                for (li, &k) in self.free_law.iter().enumerate() {
                    j_in[(row, k)] = e[li];
                }
            }
        }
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
        let mut boundary: Vec<Dual2SVec64<N>> = full[..nb]
            .iter()
            .map(|&v| Dual2SVec64::<N>::from(v))
            .collect();
        for (e, &k) in self.free_boundary.iter().enumerate() {
            let i = self.layout.free[k];
            boundary[i] = seed(full[i], e);
        }
        let q = self.layout.law.quadratic(&full[nb..]);
        let qd = Quadratic {
            c0: seed(q.c0, nbf),
            c1: seed(q.c1, nbf + 1),
            c2: seed(q.c2, nbf + 2),
        };
        let hess = |d: &Dual2SVec64<N>| d.v2.unwrap_generic(Const::<N>, Const::<N>);
        let mut he = hess(&qd.time(Dual2SVec64::<N>::from(1.0))) * sigma;
        let nt = self.n_torque_rows();
        let active: Vec<usize> = (0..y_in.len()).filter(|&r| y_in[r] != 0.0).collect();
        if active.iter().any(|&r| r < nt) {
            let curve = curve_from_parts(self.man, self.layout, &boundary, &qd)
                .map_err(|e| SolverError::Invalid(e.to_string()))?;
            let prep = Prepared::new(&curve, &self.identity);
            let mut j_last = usize::MAX;
            let mut six = [Dual2SVec64::<N>::from(0.0); 6];
            for &r in active.iter().filter(|&&r| r < nt) {
                let j = r / 6;
                if j != j_last {
                    let t = torque_of_jet(
                        self.man,
                        prep.jet2(&self.basis[j]),
                        qd.eval(Dual2SVec64::<N>::from(self.taus[j])),
                    );
                    self.rows_of_torque(t, &mut six);
                    j_last = j;
                }
                he -= hess(&six[r % 6]) * y_in[r];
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

impl Nlp for SlewNlp<'_> {
    fn dims(&self) -> NlpDims {
        NlpDims {
            n: self.layout.free.len(),
            m_eq: 0,
            m_in: self.n_torque_rows() + self.n_law_rows,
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
        c_in[nt..].copy_from_slice(&law);
        // outside the admissible speed laws the curve is undefined
        if self.layout.law.min_on_unit(p).0 <= 0.0 {
            return Err(SolverError::Invalid("speed law not positive".into()));
        }
        let q = self.layout.law.quadratic(p);
        let curve = curve_of(self.man, self.layout, &full)
            .map_err(|e| SolverError::Invalid(e.to_string()))?;
        let prep = Prepared::new(&curve, &self.identity);
        for j in 0..self.taus.len() {
            let t = torque_of_jet(self.man, prep.jet2(&self.basis[j]), q.eval(self.taus[j]));
            self.rows_of_torque(t, &mut c_in[6 * j..6 * j + 6]);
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
        dispatch!(
            ne.max(self.free_law.len()),
            self.jacobian_n::<N>(x, rows, j_in)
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
        dispatch!(ne, self.hessian_n::<N>(x, sigma, y_in, h))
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
        out.extend(nt..nt + self.n_law_rows);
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
