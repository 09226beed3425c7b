//! The attitude IDVD problem as an [`Nlp`]: decision vector, constraints and exact
//! derivatives (forward-mode num-dual, `DualSVec64<N>`).
use super::{Maneuver, Pin};
use crate::bernstein::cumulative;
use crate::boundary::{match_boundary, BoundaryCondition};
use crate::rigid_body::body_rates;
use crate::{AttitudeError, QuatBezier};
use flatness_core::time_map::virtual_to_time;
use flatness_core::{Scalar, SpeedLaw, SpeedLawKind};
use nalgebra::{Const, DMatrix, U1};
use num_dual::{Derivative, DualSVec64};
use solvers::{Nlp, NlpDims, SolverError};

/// Margin of the speed-law positivity rows, `g_i(p) >= LAMBDA_MARGIN`.
pub const LAMBDA_MARGIN: f64 = 1e-8;

/// Where each decision lives in the full parameter vector
/// `[start derivs (orders 1..k-1), end derivs (orders 1..k-1), speed-law params]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Bezier order `n = 2k + 1`.
    pub order: usize,
    /// Speed law.
    pub law: SpeedLawKind,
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
    pub fn new(order: usize, law: SpeedLawKind, pins: &[Pin]) -> Result<Self, AttitudeError> {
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
    let per_end = layout.orders_per_end();
    let k = per_end + 1;
    let p = layout.law_params(full);
    let rates = |w: [f64; 3], off: usize| -> Vec<[T; 3]> {
        let mut r = vec![w.map(T::cst)];
        for j in 0..per_end {
            r.push([
                full[off + 3 * j],
                full[off + 3 * j + 1],
                full[off + 3 * j + 2],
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
    let lam0 = layout.law.taylor(p, T::zero(), k);
    let lam1 = layout.law.taylor(p, T::one(), k);
    match_boundary(layout.order, &start, &end, &lam0, &lam1)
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

/// The NLP over the free decision variables: `min t_f` s.t. torque bounds at `taus`
/// (two rows per axis and point, normalised by the bound) and speed-law positivity.
pub struct SlewNlp<'a> {
    man: &'a Maneuver,
    layout: &'a Layout,
    taus: Vec<f64>,
    basis: Vec<Vec<[f64; 4]>>,
    n_law_rows: usize,
    /// Screening threshold of the working set.
    pub screen: f64,
}

impl<'a> SlewNlp<'a> {
    /// The problem at the evaluation points `taus`.
    pub fn new(man: &'a Maneuver, layout: &'a Layout, taus: Vec<f64>) -> Self {
        let basis = taus.iter().map(|&t| cumulative(layout.order, t)).collect();
        let n_law_rows = layout.law.positivity(&layout.law.constant(1.0)).len();
        Self {
            man,
            layout,
            taus,
            basis,
            n_law_rows,
            screen: 0.5,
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

    fn jacobian_n<const N: usize>(
        &self,
        x: &[f64],
        rows: &[usize],
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        let nf = x.len();
        let xd: Vec<DualSVec64<N>> = (0..nf)
            .map(|i| DualSVec64::<N>::new(x[i], Derivative::derivative_generic(Const::<N>, U1, i)))
            .collect();
        let full = self.layout.full(&xd);
        let p = self.layout.law_params(&full).to_vec();
        let curve = curve_of(self.man, self.layout, &full)
            .map_err(|e| SolverError::Invalid(e.to_string()))?;
        let grad = |d: &DualSVec64<N>, out: &mut [f64]| {
            let e = d.eps.unwrap_generic(Const::<N>, U1);
            out[..nf].copy_from_slice(&e.as_slice()[..nf]);
        };
        let law = self.law_rows(&p);
        let nt = self.n_torque_rows();
        let mut cache: Option<(usize, [DualSVec64<N>; 6])> = None;
        let mut buf = vec![0.0; nf];
        for (k, &r) in rows.iter().enumerate() {
            let d = if r < nt {
                let j = r / 6;
                if cache.as_ref().is_none_or(|c| c.0 != j) {
                    let t = torque_with_basis(
                        self.man,
                        self.layout.law,
                        &p,
                        &curve,
                        self.taus[j],
                        &self.basis[j],
                    );
                    let mut six = [DualSVec64::<N>::from(0.0); 6];
                    self.rows_of_torque(t, &mut six);
                    cache = Some((j, six));
                }
                cache
                    .as_ref()
                    .map(|c| c.1[r % 6])
                    .unwrap_or(DualSVec64::<N>::from(0.0))
            } else {
                law[r - nt]
            };
            grad(&d, &mut buf);
            for c in 0..nf {
                j_in[(k, c)] = buf[c];
            }
        }
        Ok(())
    }

    fn gradient_n<const N: usize>(&self, x: &[f64], g: &mut [f64]) {
        let nf = x.len();
        let xd: Vec<DualSVec64<N>> = (0..nf)
            .map(|i| DualSVec64::<N>::new(x[i], Derivative::derivative_generic(Const::<N>, U1, i)))
            .collect();
        let full = self.layout.full(&xd);
        let tf = self.layout.law.final_time(self.layout.law_params(&full));
        let e = tf.eps.unwrap_generic(Const::<N>, U1);
        g.copy_from_slice(&e.as_slice()[..nf]);
    }
}

macro_rules! dispatch {
    ($n:expr, $self:ident . $f:ident :: <N> ( $($arg:expr),* )) => {
        match $n {
            0..=4 => $self.$f::<4>($($arg),*),
            5..=8 => $self.$f::<8>($($arg),*),
            9..=12 => $self.$f::<12>($($arg),*),
            13..=16 => $self.$f::<16>($($arg),*),
            17..=20 => $self.$f::<20>($($arg),*),
            21..=24 => $self.$f::<24>($($arg),*),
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
        // outside the admissible speed laws the curve is undefined: report rows only
        if self.layout.law.min_on_unit(p).0 <= 0.0 {
            return Err(SolverError::Invalid("speed law not positive".into()));
        }
        let curve = curve_of(self.man, self.layout, &full)
            .map_err(|e| SolverError::Invalid(e.to_string()))?;
        for j in 0..self.taus.len() {
            let t = torque_with_basis(
                self.man,
                self.layout.law,
                p,
                &curve,
                self.taus[j],
                &self.basis[j],
            );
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
        dispatch!(x.len(), self.jacobian_n::<N>(x, rows, j_in))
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
