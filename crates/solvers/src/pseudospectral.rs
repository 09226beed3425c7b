//! Direct transcription of an [`OptimalControlProblem`] by the **Gauss pseudospectral
//! method** (Benson, Huntington, Rao et al.; the method inside GPOPS), with its
//! Legendre-Gauss-Radau variant beside it.
//!
//! Time is `t = (tau + 1) t_f / 2`, `tau in [-1, 1]`.
//!
//! * **Gauss** ([`Collocation::Gauss`]): `N` Legendre-Gauss (LG) nodes `tau_1..tau_N` in
//!   `(-1, 1)`. The state is the Lagrange polynomial through `tau_0 = -1` and the LG nodes
//!   (degree `N`); the dynamics are collocated at the LG nodes,
//!   `sum_i D_ki X_i = (t_f / 2) f(X_k, U_k)`, and the final state comes from Gauss
//!   quadrature, `X_f = X_0 + (t_f / 2) sum_k w_k f(X_k, U_k)`. Controls live at the LG
//!   nodes only.
//! * **Radau** ([`Collocation::Radau`]): `N` LGR nodes including `-1`; the state polynomial
//!   runs through the LGR nodes and `+1` (degree `N`), the dynamics are collocated at the
//!   LGR nodes and the final state is the support value `X(+1)`.
//!
//! In both, the final state `X_f` is a variable constrained by the problem's final
//! conditions `psi(X_f) = 0` ([`OptimalControlProblem::final_residual`]), so a problem can
//! impose fewer conditions than states (an attitude: 3 quaternion components, not 4).
//!
//! Variables are node-major, `[x_1, u_1, x_2, u_2, ..., X_f, t_f]` (the fixed initial state
//! is not a variable), so each node's derivatives form one dense block: a `DualSVec64`
//! Jacobian and a `Dual2SVec64` Hessian of `s . f(x, u)` per node (and one for `psi`),
//! scattered into the sparse matrices of [`SparseJacobian`] and [`BlockHessian`].
use crate::argmin_sqp::{ArgminSparseSqp, SqpIterState, SqpObservers};
use crate::collocation::{
    barycentric_weights, differentiation_matrix, legendre_gauss, legendre_gauss_radau,
};
use crate::condensed::Condensing;
use crate::nlp::{BlockHessian, Gradient, LowRankHessian, Nlp, NlpDims, SparseJacobian};
use crate::ocp::OptimalControlProblem;
use crate::sparse_sqp::{SparseSqp, SparseSqpSettings};
use crate::sqp::{KktResiduals, SqpStatus};
use crate::SolverError;
use argmin::core::observers::ObserverMode;
use argmin::core::Executor;
use nalgebra::{Const, DMatrix, U1};
use num_dual::{Derivative, Dual2SVec64, DualSVec64};
use serde::{Deserialize, Serialize};

/// `values` as first-order duals seeded with unit derivatives `e_0, e_1, ...`.
fn seed<const N: usize>(values: impl Iterator<Item = f64>) -> Vec<DualSVec64<N>> {
    values
        .enumerate()
        .map(|(i, v)| DualSVec64::<N>::new(v, Derivative::derivative_generic(Const::<N>, U1, i)))
        .collect()
}

/// `values` as second-order duals seeded with unit first derivatives.
fn seed2<const N: usize>(values: impl Iterator<Item = f64>) -> Vec<Dual2SVec64<N>> {
    values
        .enumerate()
        .map(|(i, v)| {
            Dual2SVec64::<N>::new(
                v,
                Derivative::derivative_generic(U1, Const::<N>, i),
                Derivative::none(),
            )
        })
        .collect()
}

/// Call `$f::<N>` with the smallest instantiated dual size `N >= $n`.
macro_rules! dispatch {
    ($n:expr, $self:ident . $f:ident :: <N> ( $($arg:expr),* )) => {
        match $n {
            0..=4 => $self.$f::<4>($($arg),*),
            5..=6 => $self.$f::<6>($($arg),*),
            7..=8 => $self.$f::<8>($($arg),*),
            9..=10 => $self.$f::<10>($($arg),*),
            11..=12 => $self.$f::<12>($($arg),*),
            13..=16 => $self.$f::<16>($($arg),*),
            17..=24 => $self.$f::<24>($($arg),*),
            _ => $self.$f::<32>($($arg),*),
        }
    };
}

/// Which collocation points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Collocation {
    /// Legendre-Gauss nodes, final state by Gauss quadrature (the Gauss pseudospectral
    /// method, as in GPOPS).
    Gauss,
    /// Legendre-Gauss-Radau nodes (including `-1`), final state the support point `+1`.
    Radau,
}

/// Where a support point's state comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Support {
    Initial,
    /// A variable starting at this column.
    Free(usize),
}

/// The largest `state_dim + control_dim` the per-node dual numbers are instantiated for.
pub const MAX_NODE_DIM: usize = 32;

/// The transcribed NLP of a minimum-time problem.
#[derive(Debug, Clone)]
pub struct PseudospectralNlp<'a, P: OptimalControlProblem> {
    problem: &'a P,
    collocation: Collocation,
    nx: usize,
    nu: usize,
    /// Collocation nodes on `[-1, 1]`.
    tau: Vec<f64>,
    /// Quadrature weights of the nodes.
    weights: Vec<f64>,
    /// Support points of the state polynomial.
    support_tau: Vec<f64>,
    supports: Vec<Support>,
    /// `d[k][s]`: derivative of the `s`-th Lagrange basis polynomial at node `k`.
    d: Vec<Vec<f64>>,
    /// Support index of each node's state.
    node_support: Vec<usize>,
    /// First control column of each node.
    u_col: Vec<usize>,
    /// Radau: first column of the final-state variables `X_f` (Gauss: `X_f` is the
    /// quadrature of the dynamics, not a variable).
    xf_col: Option<usize>,
    /// Number of final conditions.
    nf: usize,
    /// Path constraints per node.
    np: usize,
    n: usize,
    x0: Vec<f64>,
}

/// Per-node values and Jacobians `df/d(x, u)` (row-major `nx x nz`), and those of the path
/// constraints (`np x nz`).
struct NodeDerivs {
    f: Vec<f64>,
    jac: Vec<f64>,
    gjac: Vec<f64>,
}

impl<'a, P: OptimalControlProblem> PseudospectralNlp<'a, P> {
    /// Transcribe `problem` with `nodes` collocation points.
    pub fn new(
        problem: &'a P,
        collocation: Collocation,
        nodes: usize,
    ) -> Result<Self, SolverError> {
        let (nx, nu) = (problem.state_dim(), problem.control_dim());
        if nx == 0 || nodes < 2 {
            return Err(SolverError::Invalid(
                "a transcription needs states and at least 2 nodes".into(),
            ));
        }
        if nx + nu > MAX_NODE_DIM {
            return Err(SolverError::Invalid(format!(
                "state_dim + control_dim = {} exceeds {MAX_NODE_DIM}",
                nx + nu
            )));
        }
        let x0 = problem.initial_state();
        let xf = problem.final_state();
        let (ulb, uub) = problem.control_bounds();
        let (xlb, xub) = problem.state_bounds();
        let (tlb, tub) = problem.final_time_bounds();
        if x0.len() != nx
            || xf.len() != nx
            || ulb.len() != nu
            || uub.len() != nu
            || xlb.len() != nx
            || xub.len() != nx
        {
            return Err(SolverError::Dimension(
                "boundary states or bounds do not match the problem dimensions".into(),
            ));
        }
        if x0.iter().chain(&xf).any(|v| !v.is_finite()) {
            return Err(SolverError::Invalid("non-finite boundary state".into()));
        }
        if !(tlb > 0.0 && tub > tlb && tlb.is_finite()) {
            return Err(SolverError::Invalid(format!(
                "final-time bounds [{tlb}, {tub}] must satisfy 0 < lower < upper"
            )));
        }
        if ulb
            .iter()
            .zip(&uub)
            .any(|(l, u)| l.is_nan() || u.is_nan() || l > u)
        {
            return Err(SolverError::Invalid(
                "control bounds: lower above upper".into(),
            ));
        }
        let quad = match collocation {
            Collocation::Gauss => legendre_gauss(nodes)?,
            Collocation::Radau => legendre_gauss_radau(nodes)?,
        };
        let tau = quad.nodes.clone();
        let mut support_tau = Vec::with_capacity(nodes + 1);
        let mut supports = Vec::with_capacity(nodes + 1);
        let mut node_support = Vec::with_capacity(nodes);
        let mut u_col = Vec::with_capacity(nodes);
        let mut col = 0;
        match collocation {
            Collocation::Gauss => {
                support_tau.push(-1.0);
                supports.push(Support::Initial);
                for &t in &tau {
                    support_tau.push(t);
                    supports.push(Support::Free(col));
                    node_support.push(supports.len() - 1);
                    u_col.push(col + nx);
                    col += nx + nu;
                }
            }
            Collocation::Radau => {
                for (k, &t) in tau.iter().enumerate() {
                    support_tau.push(t);
                    if k == 0 {
                        supports.push(Support::Initial);
                        u_col.push(col);
                        col += nu;
                    } else {
                        supports.push(Support::Free(col));
                        u_col.push(col + nx);
                        col += nx + nu;
                    }
                    node_support.push(k);
                }
                support_tau.push(1.0);
                supports.push(Support::Free(col));
            }
        }
        // the final state is a variable (after the nodes, before t_f) in both schemes
        let xf_col = if collocation == Collocation::Gauss {
            None
        } else {
            let c = col;
            col += nx;
            Some(c)
        };
        let nf = problem.final_dim();
        if nf > nx {
            return Err(SolverError::Invalid(format!(
                "{nf} final conditions for {nx} states"
            )));
        }
        let d = differentiation_matrix(&support_tau, &tau);
        Ok(Self {
            problem,
            collocation,
            nx,
            nu,
            tau,
            weights: quad.weights,
            support_tau,
            supports,
            d,
            node_support,
            u_col,
            xf_col,
            nf,
            np: problem.path_dim(),
            n: col + 1,
            x0,
        })
    }

    /// Number of collocation nodes.
    pub fn nodes(&self) -> usize {
        self.tau.len()
    }

    /// Collocation nodes on `[-1, 1]`.
    pub fn tau(&self) -> &[f64] {
        &self.tau
    }

    /// Column of `t_f`.
    pub fn tf_col(&self) -> usize {
        self.n - 1
    }

    fn x_col(&self, k: usize) -> Option<usize> {
        match self.supports[self.node_support[k]] {
            Support::Free(c) => Some(c),
            _ => None,
        }
    }

    fn support_state<'b>(&'b self, x: &'b [f64], s: usize) -> &'b [f64] {
        match self.supports[s] {
            Support::Initial => &self.x0,
            Support::Free(c) => &x[c..c + self.nx],
        }
    }

    fn node_state<'b>(&'b self, x: &'b [f64], k: usize) -> &'b [f64] {
        self.support_state(x, self.node_support[k])
    }

    fn node_control<'b>(&self, x: &'b [f64], k: usize) -> &'b [f64] {
        &x[self.u_col[k]..self.u_col[k] + self.nu]
    }

    fn rhs(&self, x: &[f64], k: usize) -> Vec<f64> {
        let mut dx = vec![0.0; self.nx];
        self.problem
            .dynamics(self.node_state(x, k), self.node_control(x, k), &mut dx);
        dx
    }

    fn derivs_n<const N: usize>(&self, x: &[f64]) -> Vec<NodeDerivs> {
        let nz = self.nx + self.nu;
        (0..self.nodes())
            .map(|k| {
                let z: Vec<DualSVec64<N>> = seed(
                    self.node_state(x, k)
                        .iter()
                        .chain(self.node_control(x, k))
                        .copied(),
                );
                let mut dx = vec![DualSVec64::<N>::from(0.0); self.nx];
                self.problem.dynamics(&z[..self.nx], &z[self.nx..], &mut dx);
                let mut jac = vec![0.0; self.nx * nz];
                for (i, di) in dx.iter().enumerate() {
                    let e = di.eps.unwrap_generic(Const::<N>, U1);
                    jac[i * nz..(i + 1) * nz].copy_from_slice(&e.as_slice()[..nz]);
                }
                let mut g = vec![DualSVec64::<N>::from(0.0); self.np];
                self.problem.path(&z[..self.nx], &z[self.nx..], &mut g);
                let mut gjac = vec![0.0; self.np * nz];
                for (i, gi) in g.iter().enumerate() {
                    let e = gi.eps.unwrap_generic(Const::<N>, U1);
                    gjac[i * nz..(i + 1) * nz].copy_from_slice(&e.as_slice()[..nz]);
                }
                NodeDerivs {
                    f: dx.iter().map(|v| v.re).collect(),
                    jac,
                    gjac,
                }
            })
            .collect()
    }

    /// Hessian of `y . g(x_k, u_k)` (the path constraints) over `(x_k, u_k)`.
    fn path_hessian_n<const N: usize>(&self, x: &[f64], k: usize, y: &[f64]) -> Vec<f64> {
        let nz = self.nx + self.nu;
        let z: Vec<Dual2SVec64<N>> = seed2(
            self.node_state(x, k)
                .iter()
                .chain(self.node_control(x, k))
                .copied(),
        );
        let mut g = vec![Dual2SVec64::<N>::from(0.0); self.np];
        self.problem.path(&z[..self.nx], &z[self.nx..], &mut g);
        let mut phi = Dual2SVec64::<N>::from(0.0);
        for (gi, &yi) in g.iter().zip(y) {
            phi += *gi * yi;
        }
        let h = phi.v2.unwrap_generic(Const::<N>, Const::<N>);
        let mut hess = vec![0.0; nz * nz];
        for r in 0..nz {
            for c in 0..nz {
                hess[r * nz + c] = h[(r, c)];
            }
        }
        hess
    }

    fn path_hessian(&self, x: &[f64], k: usize, y: &[f64]) -> Vec<f64> {
        dispatch!(self.nx + self.nu, self.path_hessian_n::<N>(x, k, y))
    }

    /// Gradient and Hessian of `s . f(x_k, u_k)` over `(x_k, u_k)`.
    fn weighted_hessian_n<const N: usize>(
        &self,
        x: &[f64],
        k: usize,
        s: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let nz = self.nx + self.nu;
        let z: Vec<Dual2SVec64<N>> = seed2(
            self.node_state(x, k)
                .iter()
                .chain(self.node_control(x, k))
                .copied(),
        );
        let mut dx = vec![Dual2SVec64::<N>::from(0.0); self.nx];
        self.problem.dynamics(&z[..self.nx], &z[self.nx..], &mut dx);
        let mut phi = Dual2SVec64::<N>::from(0.0);
        for (di, &si) in dx.iter().zip(s) {
            phi += *di * si;
        }
        let g = phi.v1.unwrap_generic(U1, Const::<N>);
        let h = phi.v2.unwrap_generic(Const::<N>, Const::<N>);
        let grad = (0..nz).map(|i| g[i]).collect();
        let mut hess = vec![0.0; nz * nz];
        for r in 0..nz {
            for c in 0..nz {
                hess[r * nz + c] = h[(r, c)];
            }
        }
        (grad, hess)
    }

    /// `psi(X_f)` and its Jacobian (row-major `nf x nx`).
    fn final_jacobian_n<const N: usize>(&self, xf: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let z: Vec<DualSVec64<N>> = seed(xf.iter().copied());
        let mut r = vec![DualSVec64::<N>::from(0.0); self.nf];
        self.problem.final_residual(&z, &mut r);
        let mut jac = vec![0.0; self.nf * self.nx];
        for (i, ri) in r.iter().enumerate() {
            let e = ri.eps.unwrap_generic(Const::<N>, U1);
            jac[i * self.nx..(i + 1) * self.nx].copy_from_slice(&e.as_slice()[..self.nx]);
        }
        (r.iter().map(|v| v.re).collect(), jac)
    }

    /// Hessian of `nu . psi(X_f)` (row-major `nx x nx`).
    fn final_hessian_n<const N: usize>(&self, xf: &[f64], nu: &[f64]) -> Vec<f64> {
        let z: Vec<Dual2SVec64<N>> = seed2(xf.iter().copied());
        let mut r = vec![Dual2SVec64::<N>::from(0.0); self.nf];
        self.problem.final_residual(&z, &mut r);
        let mut phi = Dual2SVec64::<N>::from(0.0);
        for (ri, &w) in r.iter().zip(nu) {
            phi += *ri * w;
        }
        let h = phi.v2.unwrap_generic(Const::<N>, Const::<N>);
        let mut out = vec![0.0; self.nx * self.nx];
        for a in 0..self.nx {
            for b in 0..self.nx {
                out[a * self.nx + b] = h[(a, b)];
            }
        }
        out
    }

    fn final_jacobian(&self, xf: &[f64]) -> (Vec<f64>, Vec<f64>) {
        dispatch!(self.nx + self.nu, self.final_jacobian_n::<N>(xf))
    }

    fn final_hessian(&self, xf: &[f64], nu: &[f64]) -> Vec<f64> {
        dispatch!(self.nx + self.nu, self.final_hessian_n::<N>(xf, nu))
    }

    /// First row of the final conditions `psi`.
    fn psi_row(&self) -> usize {
        self.nodes() * self.nx
    }

    /// The final state: the Radau support variable, or for Gauss the quadrature
    /// `X_f = X_0 + (t_f / 2) sum_k w_k f(X_k, U_k)` (Eq. of the Gauss pseudospectral
    /// method; substituting it keeps `X_f` out of the variables, whose extra couplings
    /// tripled Clarabel's factorisation cost at 100 nodes).
    fn final_state_of(&self, x: &[f64]) -> Vec<f64> {
        match self.xf_col {
            Some(c) => x[c..c + self.nx].to_vec(),
            None => {
                let tf = x[self.tf_col()];
                let mut xf = self.x0.clone();
                for k in 0..self.nodes() {
                    let f = self.rhs(x, k);
                    for i in 0..self.nx {
                        xf[i] += 0.5 * tf * self.weights[k] * f[i];
                    }
                }
                xf
            }
        }
    }

    fn derivs(&self, x: &[f64]) -> Vec<NodeDerivs> {
        dispatch!(self.nx + self.nu, self.derivs_n::<N>(x))
    }

    fn weighted_hessian(&self, x: &[f64], k: usize, s: &[f64]) -> (Vec<f64>, Vec<f64>) {
        dispatch!(self.nx + self.nu, self.weighted_hessian_n::<N>(x, k, s))
    }

    /// Emit the Jacobian triplets in a fixed order (values from `nd`, `tf`, or zeros).
    fn jacobian_entries(
        &self,
        nd: Option<(&[NodeDerivs], f64, &[f64])>,
        emit: &mut impl FnMut(usize, usize, f64),
    ) {
        let (nx, nu) = (self.nx, self.nu);
        let nz = nx + nu;
        let tfc = self.tf_col();
        let tf = nd.map(|v| v.1).unwrap_or(0.0);
        let val = |k: usize, i: usize, l: usize| nd.map(|v| v.0[k].jac[i * nz + l]).unwrap_or(0.0);
        let fval = |k: usize, i: usize| nd.map(|v| v.0[k].f[i]).unwrap_or(0.0);
        for k in 0..self.nodes() {
            let xk = self.x_col(k);
            let uk = self.u_col[k];
            for i in 0..nx {
                let row = k * nx + i;
                for (s, sup) in self.supports.iter().enumerate() {
                    if let Support::Free(c) = sup {
                        emit(row, c + i, self.d[k][s]);
                    }
                }
                if let Some(c) = xk {
                    for l in 0..nx {
                        emit(row, c + l, -0.5 * tf * val(k, i, l));
                    }
                }
                for l in 0..nu {
                    emit(row, uk + l, -0.5 * tf * val(k, i, nx + l));
                }
                emit(row, tfc, -0.5 * fval(k, i));
            }
        }
        let base = self.psi_row();
        let jpsi = |r: usize, i: usize| nd.map(|v| v.2[r * nx + i]).unwrap_or(0.0);
        match self.xf_col {
            Some(c) => {
                for r in 0..self.nf {
                    for l in 0..nx {
                        emit(base + r, c + l, jpsi(r, l));
                    }
                }
            }
            None => {
                // psi(x_0 + (t_f / 2) sum_k w_k f_k): chain rule through the quadrature
                for r in 0..self.nf {
                    let row = base + r;
                    let mut ft = 0.0;
                    for k in 0..self.nodes() {
                        let w = self.weights[k];
                        let dot = |l: usize| -> f64 {
                            (0..nx).map(|i| jpsi(r, i) * val(k, i, l)).sum::<f64>()
                        };
                        if let Some(c) = self.x_col(k) {
                            for l in 0..nx {
                                emit(row, c + l, 0.5 * tf * w * dot(l));
                            }
                        }
                        for l in 0..nu {
                            emit(row, self.u_col[k] + l, 0.5 * tf * w * dot(nx + l));
                        }
                        ft += w * (0..nx).map(|i| jpsi(r, i) * fval(k, i)).sum::<f64>();
                    }
                    emit(row, tfc, 0.5 * ft);
                }
            }
        }
        // path constraints g(x_k, u_k) >= 0, after the equalities
        let m_eq = base + self.nf;
        let gval =
            |k: usize, j: usize, l: usize| nd.map(|v| v.0[k].gjac[j * nz + l]).unwrap_or(0.0);
        for k in 0..self.nodes() {
            for j in 0..self.np {
                let row = m_eq + k * self.np + j;
                if let Some(c) = self.x_col(k) {
                    for l in 0..nx {
                        emit(row, c + l, gval(k, j, l));
                    }
                }
                for l in 0..nu {
                    emit(row, self.u_col[k] + l, gval(k, j, nx + l));
                }
            }
        }
    }

    /// Node values of states and controls as a decision vector, from time functions
    /// (`t in [0, tf]`); fixed boundary states are not variables.
    pub fn initial_point(
        &self,
        tf: f64,
        state: &dyn Fn(f64) -> Vec<f64>,
        control: &dyn Fn(f64) -> Vec<f64>,
    ) -> Vec<f64> {
        let mut x = vec![0.0; self.n];
        for k in 0..self.nodes() {
            let t = 0.5 * (self.tau[k] + 1.0) * tf;
            if let Some(c) = self.x_col(k) {
                let s = state(t);
                x[c..c + self.nx].copy_from_slice(&s[..self.nx]);
            }
            let u = control(t);
            x[self.u_col[k]..self.u_col[k] + self.nu].copy_from_slice(&u[..self.nu]);
        }
        if let Some(c) = self.xf_col {
            let xf = state(tf);
            x[c..c + self.nx].copy_from_slice(&xf[..self.nx]);
        }
        x[self.tf_col()] = tf;
        x
    }

    /// The solution as node values and interpolants.
    pub fn solution(&self, x: &[f64]) -> NodeTrajectory {
        let tf = x[self.tf_col()];
        let time = |tau: f64| 0.5 * (tau + 1.0) * tf;
        let support_states: Vec<Vec<f64>> = (0..self.supports.len())
            .map(|s| self.support_state(x, s).to_vec())
            .collect();
        // (Gauss: the quadrature value, not on the state polynomial)
        let final_state = self.final_state_of(x);
        let (ulb, uub) = self.problem.control_bounds();
        NodeTrajectory {
            collocation: self.collocation,
            tf,
            node_tau: self.tau.clone(),
            node_t: self.tau.iter().map(|&t| time(t)).collect(),
            node_states: (0..self.nodes())
                .map(|k| self.node_state(x, k).to_vec())
                .collect(),
            node_controls: (0..self.nodes())
                .map(|k| self.node_control(x, k).to_vec())
                .collect(),
            support_tau: self.support_tau.clone(),
            support_states,
            final_state,
            control_lower: ulb,
            control_upper: uub,
        }
    }
}

impl<P: OptimalControlProblem> Nlp for PseudospectralNlp<'_, P> {
    fn dims(&self) -> NlpDims {
        let quad = self.nf;
        NlpDims {
            n: self.n,
            m_eq: self.nodes() * self.nx + quad,
            m_in: self.nodes() * self.np,
        }
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (ulb, uub) = self.problem.control_bounds();
        let (xlb, xub) = self.problem.state_bounds();
        let (tlb, tub) = self.problem.final_time_bounds();
        let mut lb = vec![f64::NEG_INFINITY; self.n];
        let mut ub = vec![f64::INFINITY; self.n];
        for k in 0..self.nodes() {
            if let Some(c) = self.x_col(k) {
                lb[c..c + self.nx].copy_from_slice(&xlb);
                ub[c..c + self.nx].copy_from_slice(&xub);
            }
            let u = self.u_col[k];
            lb[u..u + self.nu].copy_from_slice(&ulb);
            ub[u..u + self.nu].copy_from_slice(&uub);
        }
        if let Some(c) = self.xf_col {
            lb[c..c + self.nx].copy_from_slice(&xlb);
            ub[c..c + self.nx].copy_from_slice(&xub);
        }
        lb[self.tf_col()] = tlb;
        ub[self.tf_col()] = tub;
        (lb, ub)
    }
    fn eval(&mut self, x: &[f64], c_eq: &mut [f64], c_in: &mut [f64]) -> Result<f64, SolverError> {
        let nx = self.nx;
        for k in 0..self.nodes() {
            self.problem.path(
                self.node_state(x, k),
                self.node_control(x, k),
                &mut c_in[k * self.np..(k + 1) * self.np],
            );
        }
        let tf = x[self.tf_col()];
        let f: Vec<Vec<f64>> = (0..self.nodes()).map(|k| self.rhs(x, k)).collect();
        for k in 0..self.nodes() {
            for i in 0..nx {
                let mut acc = -0.5 * tf * f[k][i];
                for s in 0..self.supports.len() {
                    acc += self.d[k][s] * self.support_state(x, s)[i];
                }
                c_eq[k * nx + i] = acc;
            }
        }
        let xf = match self.xf_col {
            Some(c) => x[c..c + nx].to_vec(),
            None => {
                let mut xf = self.x0.clone();
                for (k, fk) in f.iter().enumerate() {
                    for i in 0..nx {
                        xf[i] += 0.5 * tf * self.weights[k] * fk[i];
                    }
                }
                xf
            }
        };
        let base = self.psi_row();
        self.problem
            .final_residual(&xf, &mut c_eq[base..base + self.nf]);
        Ok(tf)
    }
}

impl<P: OptimalControlProblem> Gradient for PseudospectralNlp<'_, P> {
    fn gradient(&mut self, _x: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
        g.iter_mut().for_each(|v| *v = 0.0);
        g[self.tf_col()] = 1.0;
        Ok(())
    }
}

impl<P: OptimalControlProblem> SparseJacobian for PseudospectralNlp<'_, P> {
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        let mut e = Vec::new();
        self.jacobian_entries(None, &mut |r, c, _| e.push((r, c)));
        e
    }
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> Result<(), SolverError> {
        let nd = self.derivs(x);
        let (_, fj) = self.final_jacobian(&self.final_state_of(x));
        let mut k = 0;
        self.jacobian_entries(Some((&nd, x[self.tf_col()], &fj)), &mut |_, _, v| {
            values[k] = v;
            k += 1;
        });
        Ok(())
    }
}

impl<P: OptimalControlProblem> BlockHessian for PseudospectralNlp<'_, P> {
    fn hessian_blocks(&self) -> Vec<Vec<usize>> {
        let mut blocks: Vec<Vec<usize>> = (0..self.nodes())
            .map(|k| {
                let mut b: Vec<usize> = match self.x_col(k) {
                    Some(c) => (c..c + self.nx).collect(),
                    None => Vec::new(),
                };
                b.extend(self.u_col[k]..self.u_col[k] + self.nu);
                b.push(self.tf_col());
                b
            })
            .collect();
        // Radau: the final conditions psi(X_f) on the support variable
        if let Some(c) = self.xf_col {
            blocks.push((c..c + self.nx).collect());
        }
        blocks
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        _sigma: f64,
        y_eq: &[f64],
        y_in: &[f64],
        values: &mut [f64],
    ) -> Result<(), SolverError> {
        // L = sigma t_f - y . c: the node terms are (t_f / 2) s_k . f(x_k, u_k) with
        // s_k = y_k (defects) - w_k mu, where for Gauss mu = J_psi' nu carries the final
        // conditions through the quadrature (the curvature of psi itself couples every
        // node: `hessian_low_rank`).
        let (nx, nu) = (self.nx, self.nu);
        let nz = nx + nu;
        let tf = x[self.tf_col()];
        let base = self.psi_row();
        let nu_psi = &y_eq[base..base + self.nf];
        let mu: Vec<f64> = if self.xf_col.is_none() {
            let (_, jpsi) = self.final_jacobian(&self.final_state_of(x));
            (0..nx)
                .map(|i| (0..self.nf).map(|r| jpsi[r * nx + i] * nu_psi[r]).sum())
                .collect()
        } else {
            vec![0.0; nx]
        };
        let mut off = 0;
        for k in 0..self.nodes() {
            let mut s: Vec<f64> = y_eq[k * nx..(k + 1) * nx].to_vec();
            for i in 0..nx {
                s[i] -= self.weights[k] * mu[i];
            }
            let (grad, mut hess) = self.weighted_hessian(x, k, &s);
            // - y_in . g(x_k, u_k), without the factor t_f / 2 of the defect terms
            let yk = &y_in[k * self.np..(k + 1) * self.np];
            if yk.iter().any(|&v| v != 0.0) {
                let hg = self.path_hessian(x, k, yk);
                for (h, g) in hess.iter_mut().zip(&hg) {
                    *h -= 2.0 / tf * g;
                }
            }
            // block variables: free part of z, then t_f
            let zs: Vec<usize> = if self.x_col(k).is_some() {
                (0..nz).collect()
            } else {
                (nx..nz).collect()
            };
            let nb = zs.len() + 1;
            for (r, &zr) in zs.iter().enumerate() {
                for (c, &zc) in zs.iter().enumerate() {
                    values[off + r * nb + c] = 0.5 * tf * hess[zr * nz + zc];
                }
                values[off + r * nb + nb - 1] = 0.5 * grad[zr];
                values[off + (nb - 1) * nb + r] = 0.5 * grad[zr];
            }
            values[off + nb * nb - 1] = 0.0;
            off += nb * nb;
        }
        // Radau: - nu_psi . psi(X_f) on the support variable
        if let Some(c) = self.xf_col {
            let h = self.final_hessian(&x[c..c + nx], nu_psi);
            for (v, hv) in values[off..off + nx * nx].iter_mut().zip(&h) {
                *v = -hv;
            }
        }
        Ok(())
    }

    /// Gauss: the curvature of the final conditions through the quadrature,
    /// `- J_Xf' (sum_r nu_r grad^2 psi_r(X_f)) J_Xf` with
    /// `J_Xf = d/dz [X_0 + (t_f / 2) sum_k w_k f(x_k, u_k)]` (`nx` rows over every node's
    /// states and controls and `t_f`): the part of `- nu . psi(X_f(z))` the node blocks
    /// cannot hold, its weight projected on the null space of `J_psi`. `None` for Radau
    /// (`X_f` is a variable, its block exact) and where psi is affine (its Hessian is zero,
    /// as for `x - x_f`).
    fn hessian_low_rank(
        &mut self,
        x: &[f64],
        _sigma: f64,
        y_eq: &[f64],
        _y_in: &[f64],
    ) -> Result<Option<LowRankHessian>, SolverError> {
        if self.xf_col.is_some() {
            return Ok(None);
        }
        let (nx, nu) = (self.nx, self.nu);
        let nz = nx + nu;
        let base = self.psi_row();
        let xf = self.final_state_of(x);
        let h = self.final_hessian(&xf, &y_eq[base..base + self.nf]);
        if h.iter().all(|&v| v == 0.0) {
            return Ok(None);
        }
        // only the curvature along the final conditions' null space matters: a term
        // J_psi' S J_psi adds a constant to every QP whose psi rows hold, and the cross
        // terms vanish with psi, so P_N W P_N keeps the Newton step near the solution and
        // leaves out curvature across the conditions, which only the convexification sees
        let (_, jpsi) = self.final_jacobian(&xf);
        let svd = DMatrix::from_row_slice(self.nf, nx, &jpsi).svd(false, true);
        let v_t = svd
            .v_t
            .ok_or_else(|| SolverError::Invalid("final conditions: no SVD".into()))?;
        let smax = svd.singular_values.max();
        let mut p_n = DMatrix::<f64>::identity(nx, nx);
        for (r, &sv) in svd.singular_values.iter().enumerate() {
            if sv > 1e-12 * smax {
                let v = v_t.row(r).transpose();
                p_n -= &v * v.transpose();
            }
        }
        let w = &p_n * DMatrix::from_fn(nx, nx, |a, b| -h[a * nx + b]) * &p_n;
        let tf = x[self.tf_col()];
        let nd = self.derivs(x);
        let mut g = Vec::with_capacity(nx * (self.nodes() * nz + 1));
        for i in 0..nx {
            let mut ft = 0.0;
            for (k, dk) in nd.iter().enumerate() {
                let scale = 0.5 * tf * self.weights[k];
                if let Some(c) = self.x_col(k) {
                    g.extend((0..nx).map(|l| (i, c + l, scale * dk.jac[i * nz + l])));
                }
                let u = self.u_col[k];
                g.extend((0..nu).map(|l| (i, u + l, scale * dk.jac[i * nz + nx + l])));
                ft += self.weights[k] * dk.f[i];
            }
            g.push((i, self.tf_col(), 0.5 * ft));
        }
        Ok(Some(LowRankHessian { g, w }))
    }
}

impl<P: OptimalControlProblem> PseudospectralNlp<'_, P> {
    /// The states (node values, and Radau's `X_f`) are fixed by the collocation rows once
    /// the controls and `t_f` are chosen: the QPs are condensed onto those.
    pub fn condensing(&self) -> Condensing {
        let mut variables: Vec<usize> = (0..self.nodes())
            .filter_map(|k| self.x_col(k))
            .chain(self.xf_col)
            .flat_map(|c| c..c + self.nx)
            .collect();
        variables.sort_unstable();
        let rows = (0..self.nodes() * self.nx).collect();
        Condensing { variables, rows }
    }
}

/// A transcribed solution: node values and the interpolants of the method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeTrajectory {
    /// Collocation method.
    pub collocation: Collocation,
    /// Final time.
    pub tf: f64,
    /// Collocation nodes on `[-1, 1]`.
    pub node_tau: Vec<f64>,
    /// Node times.
    pub node_t: Vec<f64>,
    /// States at the nodes.
    pub node_states: Vec<Vec<f64>>,
    /// Controls at the nodes.
    pub node_controls: Vec<Vec<f64>>,
    /// Support points of the state polynomial on `[-1, 1]`.
    pub support_tau: Vec<f64>,
    /// States at the support points.
    pub support_states: Vec<Vec<f64>>,
    /// Final state (the Gauss quadrature value for [`Collocation::Gauss`]).
    pub final_state: Vec<f64>,
    /// Control lower bounds.
    pub control_lower: Vec<f64>,
    /// Control upper bounds.
    pub control_upper: Vec<f64>,
}

fn lagrange(points: &[f64], values: &[Vec<f64>], t: f64) -> Vec<f64> {
    let w = barycentric_weights(points);
    let dim = values.first().map(|v| v.len()).unwrap_or(0);
    if let Some(i) = points.iter().position(|&p| p == t) {
        return values[i].clone();
    }
    let mut num = vec![0.0; dim];
    let mut den = 0.0;
    for (j, &p) in points.iter().enumerate() {
        let a = w[j] / (t - p);
        den += a;
        for i in 0..dim {
            num[i] += a * values[j][i];
        }
    }
    num.iter().map(|v| v / den).collect()
}

impl NodeTrajectory {
    fn tau_of(&self, t: f64) -> f64 {
        2.0 * t / self.tf - 1.0
    }

    /// State at time `t` from the method's state polynomial.
    pub fn state(&self, t: f64) -> Vec<f64> {
        lagrange(&self.support_tau, &self.support_states, self.tau_of(t))
    }

    /// Control at `t` from the global Lagrange polynomial through the node controls (the
    /// method's own interpolant; it overshoots the bounds between nodes).
    pub fn control_lagrange(&self, t: f64) -> Vec<f64> {
        lagrange(&self.node_tau, &self.node_controls, self.tau_of(t))
    }

    /// Control at `t`, piecewise linear between the nodes (constant beyond the first and
    /// last node) and clipped to the bounds: a bounded control for simulation.
    pub fn control_linear(&self, t: f64) -> Vec<f64> {
        let nt = &self.node_t;
        let n = nt.len();
        let u = if t <= nt[0] {
            self.node_controls[0].clone()
        } else if t >= nt[n - 1] {
            self.node_controls[n - 1].clone()
        } else {
            let j = nt.partition_point(|&v| v <= t).clamp(1, n - 1);
            let s = (t - nt[j - 1]) / (nt[j] - nt[j - 1]);
            self.node_controls[j - 1]
                .iter()
                .zip(&self.node_controls[j])
                .map(|(a, b)| a + s * (b - a))
                .collect()
        };
        u.iter()
            .enumerate()
            .map(|(i, v)| v.clamp(self.control_lower[i], self.control_upper[i]))
            .collect()
    }
}

/// Result of [`Pseudospectral::solve`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PseudospectralSolution {
    /// SQP status.
    pub status: SqpStatus,
    /// Final time.
    pub tf: f64,
    /// The solution (or the best iterate when not converged).
    pub trajectory: NodeTrajectory,
    /// SQP iterations.
    pub iterations: usize,
    /// KKT residuals at the returned point.
    pub kkt: KktResiduals,
    /// NLP variables.
    pub variables: usize,
    /// NLP equality constraints.
    pub constraints: usize,
    /// Costate estimates at the nodes, `y_k / w_k` (defect multipliers over the weights).
    pub costates: Vec<Vec<f64>>,
    /// Multipliers of the final conditions.
    pub final_multipliers: Vec<f64>,
}

/// Multiplier warm start for [`Pseudospectral::solve_warm`].
pub struct MultiplierGuess<'a> {
    /// Costate as a function of `tau in [-1, 1]`.
    pub costate: &'a dyn Fn(f64) -> Vec<f64>,
    /// Multipliers of the final conditions.
    pub final_multipliers: &'a [f64],
}

impl PseudospectralSolution {
    /// The costate interpolated in `tau` (Lagrange through the nodes).
    pub fn costate(&self, tau: f64) -> Vec<f64> {
        lagrange(&self.trajectory.node_tau, &self.costates, tau)
    }
}

/// The Gauss pseudospectral (or Radau) solver: transcription plus sparse SQP.
#[derive(Debug, Clone)]
pub struct Pseudospectral {
    /// Collocation points.
    pub collocation: Collocation,
    /// Number of collocation nodes.
    pub nodes: usize,
    /// SQP settings.
    pub sqp: SparseSqpSettings,
}

impl Pseudospectral {
    /// Gauss pseudospectral method with `nodes` LG nodes and default SQP settings.
    pub fn gauss(nodes: usize) -> Self {
        Self {
            collocation: Collocation::Gauss,
            nodes,
            sqp: SparseSqpSettings::default(),
        }
    }

    /// Radau variant with `nodes` LGR nodes.
    pub fn radau(nodes: usize) -> Self {
        Self {
            collocation: Collocation::Radau,
            nodes,
            sqp: SparseSqpSettings::default(),
        }
    }

    /// Solve from an initial guess given as time functions on `[0, tf]`.
    pub fn solve<P: OptimalControlProblem>(
        &self,
        problem: &P,
        tf: f64,
        state: &dyn Fn(f64) -> Vec<f64>,
        control: &dyn Fn(f64) -> Vec<f64>,
        observers: &SqpObservers,
    ) -> Result<PseudospectralSolution, SolverError> {
        self.solve_warm(problem, tf, state, control, None, observers)
    }

    /// Mesh continuation: solve on `coarse` nodes first (cheap, and it fixes the switching
    /// structure), then on `self.nodes` from its state and (linear) control interpolants and
    /// its costates, which give the fine QPs a Lagrangian Hessian from the start (with the
    /// proximal term at most 1e-3); the iterations of both are summed and the observers see
    /// the fine solve. Without `coarse`, or with `coarse >= self.nodes`, one solve.
    pub fn solve_continued<P: OptimalControlProblem>(
        &self,
        problem: &P,
        tf: f64,
        state: &dyn Fn(f64) -> Vec<f64>,
        control: &dyn Fn(f64) -> Vec<f64>,
        coarse: Option<usize>,
        observers: &SqpObservers,
    ) -> Result<PseudospectralSolution, SolverError> {
        let Some(c) = coarse.filter(|&c| c < self.nodes) else {
            return self.solve(problem, tf, state, control, observers);
        };
        let first = Pseudospectral {
            nodes: c,
            ..self.clone()
        }
        .solve(problem, tf, state, control, &SqpObservers::new())?;
        let tr = &first.trajectory;
        let state = |t: f64| tr.state(t);
        let control = |t: f64| tr.control_linear(t);
        let costate = |tau: f64| first.costate(tau);
        let warm = MultiplierGuess {
            costate: &costate,
            final_multipliers: &first.final_multipliers,
        };
        let fine = Pseudospectral {
            sqp: SparseSqpSettings {
                prox: self.sqp.prox.min(1e-3),
                ..self.sqp.clone()
            },
            ..self.clone()
        };
        let mut r = fine.solve_warm(problem, first.tf, &state, &control, Some(warm), observers)?;
        r.iterations += first.iterations;
        Ok(r)
    }

    /// [`Pseudospectral::solve`] with multipliers from a related solve (a coarser mesh):
    /// defect multipliers `w_k lambda(tau_k)` from the costate, the final ones as given.
    pub fn solve_warm<P: OptimalControlProblem>(
        &self,
        problem: &P,
        tf: f64,
        state: &dyn Fn(f64) -> Vec<f64>,
        control: &dyn Fn(f64) -> Vec<f64>,
        multipliers: Option<MultiplierGuess<'_>>,
        observers: &SqpObservers,
    ) -> Result<PseudospectralSolution, SolverError> {
        let nlp = PseudospectralNlp::new(problem, self.collocation, self.nodes)?;
        let x0 = nlp.initial_point(tf, state, control);
        if x0.iter().any(|v| !v.is_finite()) {
            return Err(SolverError::NotFinite("initial guess"));
        }
        let dims = nlp.dims();
        let y0 = multipliers.map(|mg| {
            let mut y = Vec::with_capacity(dims.m_eq);
            for k in 0..nlp.nodes() {
                let l = (mg.costate)(nlp.tau[k]);
                y.extend(l.iter().take(nlp.nx).map(|v| v * nlp.weights[k]));
            }
            y.extend(mg.final_multipliers.iter().take(nlp.nf));
            y.resize(dims.m_eq + dims.m_in, 0.0);
            y
        });
        // the SQP under argmin's executor: its observers and its iteration limit
        let mut solver =
            ArgminSparseSqp::new(SparseSqp::new(self.sqp.clone()).condensing(nlp.condensing()));
        if let Some(y0) = y0 {
            solver = solver.with_multipliers(y0);
        }
        let max_iter = self.sqp.max_iter as u64;
        let run = Executor::new(nlp, solver)
            .configure(|s: SqpIterState| s.param(x0).max_iters(max_iter))
            .add_observer(observers.clone(), ObserverMode::Always)
            .timer(false)
            .run()
            .map_err(|e| SolverError::Invalid(format!("argmin executor: {e}")))?;
        let nlp = run
            .problem
            .problem
            .ok_or(SolverError::Invalid("argmin executor: no problem".into()))?;
        let r = run.solver.result().ok_or(SolverError::Invalid(
            "argmin executor: no SQP result".into(),
        ))?;
        let nx = nlp.nx;
        let costates = (0..nlp.nodes())
            .map(|k| {
                r.y_eq
                    .get(k * nx..(k + 1) * nx)
                    .map(|v| v.iter().map(|y| y / nlp.weights[k]).collect())
                    .unwrap_or_else(|| vec![0.0; nx])
            })
            .collect();
        let final_multipliers = r
            .y_eq
            .get(nlp.psi_row()..nlp.psi_row() + nlp.nf)
            .map(|v| v.to_vec())
            .unwrap_or_default();
        Ok(PseudospectralSolution {
            status: r.status,
            tf: r.x[nlp.tf_col()],
            trajectory: nlp.solution(&r.x),
            iterations: r.iterations,
            kkt: r.kkt,
            variables: dims.n,
            constraints: dims.m_eq,
            costates,
            final_multipliers,
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use flatness_core::Scalar;

    /// Double integrator `x'' = u`, `|u| <= 1`, rest to rest over distance 1: `t_f = 2`.
    #[derive(Debug)]
    pub(crate) struct DoubleIntegrator;
    impl OptimalControlProblem for DoubleIntegrator {
        fn state_dim(&self) -> usize {
            2
        }
        fn control_dim(&self) -> usize {
            1
        }
        fn dynamics<T: Scalar>(&self, x: &[T], u: &[T], dx: &mut [T]) {
            dx[0] = x[1];
            dx[1] = u[0];
        }
        fn control_bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-1.0], vec![1.0])
        }
        fn initial_state(&self) -> Vec<f64> {
            vec![0.0, 0.0]
        }
        fn final_state(&self) -> Vec<f64> {
            vec![1.0, 0.0]
        }
        fn final_time_bounds(&self) -> (f64, f64) {
            (0.1, 10.0)
        }
    }

    /// A double integrator with a spring `x'' = u - 0.3 x^2` whose single final condition
    /// is curved, `x^2 + x v + v^2 = 1`.
    struct CurvedEnd;
    impl OptimalControlProblem for CurvedEnd {
        fn state_dim(&self) -> usize {
            2
        }
        fn control_dim(&self) -> usize {
            1
        }
        fn dynamics<T: Scalar>(&self, x: &[T], u: &[T], dx: &mut [T]) {
            DoubleIntegrator.dynamics(x, u, dx);
            dx[1] -= x[0] * x[0] * 0.3;
        }
        fn control_bounds(&self) -> (Vec<f64>, Vec<f64>) {
            DoubleIntegrator.control_bounds()
        }
        fn initial_state(&self) -> Vec<f64> {
            DoubleIntegrator.initial_state()
        }
        fn final_state(&self) -> Vec<f64> {
            DoubleIntegrator.final_state()
        }
        fn final_dim(&self) -> usize {
            1
        }
        fn final_residual<T: Scalar>(&self, x: &[T], r: &mut [T]) {
            r[0] = x[0] * x[0] + x[0] * x[1] + x[1] * x[1] - T::cst(1.0);
        }
        fn final_time_bounds(&self) -> (f64, f64) {
            DoubleIntegrator.final_time_bounds()
        }
    }

    /// Gauss: the element blocks plus the low-rank term are the Lagrangian Hessian (central
    /// differences of `g - J' y`) on the null space of the final condition's row, the only
    /// directions its curvature acts on in a QP step; the blocks alone are not.
    #[test]
    fn blocks_and_low_rank_term_are_the_hessian_along_the_final_conditions() {
        let p = CurvedEnd;
        let mut nlp = PseudospectralNlp::new(&p, Collocation::Gauss, 5).unwrap();
        let d = nlp.dims();
        let n = d.n;
        let x: Vec<f64> = (0..n).map(|i| 0.4 + 0.2 * (1.7 * i as f64).sin()).collect();
        let y: Vec<f64> = (0..d.m_eq).map(|r| 0.5 + (0.9 * r as f64).cos()).collect();
        let st = nlp.jacobian_structure();
        let mut jac = |x: &[f64]| {
            let mut v = vec![0.0; st.len()];
            nlp.jacobian_values(x, &mut v).unwrap();
            let mut j = DMatrix::<f64>::zeros(d.m_eq, n);
            for (&(r, c), &val) in st.iter().zip(&v) {
                j[(r, c)] += val;
            }
            j
        };
        // the objective t_f is linear: grad L = g - J' y differs from -J' y by a constant
        let yv = nalgebra::DVector::from_vec(y.clone());
        let h = 1e-5;
        let mut fd = DMatrix::<f64>::zeros(n, n);
        for c in 0..n {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[c] += h;
            xm[c] -= h;
            let col = -(jac(&xp).transpose() * &yv - jac(&xm).transpose() * &yv) / (2.0 * h);
            fd.set_column(c, &col);
        }
        let row = jac(&x).row(nlp.psi_row()).transpose();
        let mut blocks = DMatrix::<f64>::zeros(n, n);
        let mut values = vec![0.0; nlp.hessian_blocks().iter().map(|b| b.len().pow(2)).sum()];
        nlp.hessian_values(&x, 1.0, &y, &[], &mut values).unwrap();
        let mut off = 0;
        for b in nlp.hessian_blocks() {
            for (r, &i) in b.iter().enumerate() {
                for (c, &j) in b.iter().enumerate() {
                    blocks[(i, j)] += values[off + r * b.len() + c];
                }
            }
            off += b.len() * b.len();
        }
        let term = nlp
            .hessian_low_rank(&x, 1.0, &y, &[])
            .unwrap()
            .expect("curved psi");
        let mut g = DMatrix::<f64>::zeros(term.w.nrows(), n);
        for &(r, c, v) in &term.g {
            g[(r, c)] += v;
        }
        let low_rank = g.transpose() * &term.w * &g;
        // directions along the row's null space
        let e: Vec<nalgebra::DVector<f64>> = (0..4)
            .map(|k| {
                let u = nalgebra::DVector::from_fn(n, |i, _| (0.37 * (i * (k + 2)) as f64).sin());
                &u - &row * (row.dot(&u) / row.norm_squared())
            })
            .collect();
        let (mut worst, mut without) = (0.0f64, 0.0f64);
        for a in &e {
            for b in &e {
                let reference = a.dot(&(&fd * b));
                let scale = 1.0 + reference.abs();
                worst = worst.max((reference - a.dot(&((&blocks + &low_rank) * b))).abs() / scale);
                without = without.max((reference - a.dot(&(&blocks * b))).abs() / scale);
            }
        }
        assert!(worst < 1e-6, "blocks + low rank off by {worst:e}");
        assert!(
            without > 1e-3,
            "the blocks alone are already exact ({without:e})"
        );
        // an affine final condition has no such term; Radau's X_f block holds it
        let mut affine = PseudospectralNlp::new(&DoubleIntegrator, Collocation::Gauss, 5).unwrap();
        let ya = vec![1.0; affine.dims().m_eq];
        let xa = vec![0.5; affine.dims().n];
        assert!(affine
            .hessian_low_rank(&xa, 1.0, &ya, &[])
            .unwrap()
            .is_none());
        let mut radau = PseudospectralNlp::new(&p, Collocation::Radau, 5).unwrap();
        let yr = vec![1.0; radau.dims().m_eq];
        let xr = vec![0.5; radau.dims().n];
        assert!(radau
            .hessian_low_rank(&xr, 1.0, &yr, &[])
            .unwrap()
            .is_none());
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for col in [Collocation::Gauss, Collocation::Radau] {
            let p = DoubleIntegrator;
            let mut nlp = PseudospectralNlp::new(&p, col, 6).unwrap();
            let x: Vec<f64> = (0..nlp.n).map(|i| 0.3 + 0.1 * (i as f64).sin()).collect();
            let d = nlp.dims();
            let st = nlp.jacobian_structure();
            let mut v = vec![0.0; st.len()];
            nlp.jacobian_values(&x, &mut v).unwrap();
            let mut dense = vec![vec![0.0; d.n]; d.m_eq];
            for (&(r, c), &val) in st.iter().zip(&v) {
                dense[r][c] += val;
            }
            let h = 1e-6;
            for c in 0..d.n {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += h;
                xm[c] -= h;
                let (mut cp, mut cm) = (vec![0.0; d.m_eq], vec![0.0; d.m_eq]);
                nlp.eval(&xp, &mut cp, &mut []).unwrap();
                nlp.eval(&xm, &mut cm, &mut []).unwrap();
                for r in 0..d.m_eq {
                    let fd = (cp[r] - cm[r]) / (2.0 * h);
                    assert!(
                        (fd - dense[r][c]).abs() < 1e-6 * (1.0 + fd.abs()),
                        "{col:?} ({r},{c})"
                    );
                }
            }
        }
    }

    /// The double integrator with the speed bound `v <= 1/2` as a path constraint:
    /// accelerate for 0.5 s, cruise at 1/2, decelerate: `t_f = 2.5`.
    struct SpeedLimited;
    impl OptimalControlProblem for SpeedLimited {
        fn state_dim(&self) -> usize {
            2
        }
        fn control_dim(&self) -> usize {
            1
        }
        fn dynamics<T: Scalar>(&self, x: &[T], u: &[T], dx: &mut [T]) {
            DoubleIntegrator.dynamics(x, u, dx)
        }
        fn control_bounds(&self) -> (Vec<f64>, Vec<f64>) {
            DoubleIntegrator.control_bounds()
        }
        fn initial_state(&self) -> Vec<f64> {
            DoubleIntegrator.initial_state()
        }
        fn final_state(&self) -> Vec<f64> {
            DoubleIntegrator.final_state()
        }
        fn final_time_bounds(&self) -> (f64, f64) {
            DoubleIntegrator.final_time_bounds()
        }
        fn path_dim(&self) -> usize {
            1
        }
        fn path<T: Scalar>(&self, x: &[T], u: &[T], g: &mut [T]) {
            // (nonlinear in the control too, so that its Hessian is exercised)
            g[0] = (T::cst(0.5) - x[1]) * T::cst(2.0) + u[0] * u[0] * T::cst(1e-3);
        }
    }

    #[test]
    fn path_constraints_have_exact_derivatives_and_bind() {
        for col in [Collocation::Gauss, Collocation::Radau] {
            let p = SpeedLimited;
            let mut nlp = PseudospectralNlp::new(&p, col, 6).unwrap();
            let x: Vec<f64> = (0..nlp.n).map(|i| 0.3 + 0.1 * (i as f64).sin()).collect();
            let d = nlp.dims();
            assert_eq!(d.m_in, 6);
            let st = nlp.jacobian_structure();
            let mut v = vec![0.0; st.len()];
            nlp.jacobian_values(&x, &mut v).unwrap();
            let m = d.m_eq + d.m_in;
            let mut dense = vec![vec![0.0; d.n]; m];
            for (&(r, c), &val) in st.iter().zip(&v) {
                dense[r][c] += val;
            }
            let h = 1e-6;
            let all = |nlp: &mut PseudospectralNlp<SpeedLimited>, x: &[f64]| {
                let (mut ce, mut ci) = (vec![0.0; d.m_eq], vec![0.0; d.m_in]);
                nlp.eval(x, &mut ce, &mut ci).unwrap();
                ce.extend(ci);
                ce
            };
            for c in 0..d.n {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += h;
                xm[c] -= h;
                let (cp, cm) = (all(&mut nlp, &xp), all(&mut nlp, &xm));
                for r in 0..m {
                    let fd = (cp[r] - cm[r]) / (2.0 * h);
                    assert!(
                        (fd - dense[r][c]).abs() < 1e-6 * (1.0 + fd.abs()),
                        "{col:?} ({r},{c})"
                    );
                }
            }
            let ps = Pseudospectral {
                collocation: col,
                nodes: 40,
                sqp: SparseSqpSettings::default(),
            };
            let r = ps
                .solve(
                    &p,
                    3.0,
                    &|t| vec![t / 3.0, 1.0 / 3.0],
                    &|_| vec![0.0],
                    &SqpObservers::new(),
                )
                .unwrap();
            assert!(r.status.is_success(), "{col:?}: {:?}", r.status);
            assert!((r.tf - 2.5).abs() < 2e-2, "{col:?}: {}", r.tf);
            let tr = &r.trajectory;
            for (xk, uk) in tr.node_states.iter().zip(&tr.node_controls) {
                let mut g = [0.0];
                p.path(xk, uk, &mut g);
                assert!(g[0] >= -1e-8, "{col:?}: {xk:?} {uk:?}");
            }
        }
    }

    /// The two QP paths differ in their Hessian's convexification (the condensed QP keeps the
    /// exact curvature off the active bounds, the whole QP clamps each block), not in the
    /// solution they reach.
    #[test]
    fn condensed_and_whole_qps_reach_the_same_optimum() {
        for col in [Collocation::Gauss, Collocation::Radau] {
            let run = |condense: bool| {
                let ps = Pseudospectral {
                    collocation: col,
                    nodes: 20,
                    sqp: SparseSqpSettings::default().condense(condense),
                };
                ps.solve(
                    &DoubleIntegrator,
                    3.0,
                    &|t| vec![t / 3.0, 1.0 / 3.0],
                    &|_| vec![0.0],
                    &SqpObservers::new(),
                )
                .unwrap()
            };
            let (c, w) = (run(true), run(false));
            assert!(c.status.is_converged() && w.status.is_converged());
            assert!((c.tf - w.tf).abs() < 1e-8, "{col:?}: {} vs {}", c.tf, w.tf);
            let (cs, ws) = (&c.trajectory.node_states, &w.trajectory.node_states);
            for (a, b) in cs.iter().flatten().zip(ws.iter().flatten()) {
                assert!((a - b).abs() < 1e-6, "{col:?}: states {a} vs {b}");
            }
        }
    }

    #[test]
    fn double_integrator_is_bang_bang_in_two_seconds() {
        for col in [Collocation::Gauss, Collocation::Radau] {
            let ps = Pseudospectral {
                collocation: col,
                nodes: 30,
                sqp: SparseSqpSettings::default(),
            };
            let s = ps
                .solve(
                    &DoubleIntegrator,
                    3.0,
                    &|t| vec![t / 3.0, 1.0 / 3.0],
                    &|_| vec![0.0],
                    &SqpObservers::new(),
                )
                .unwrap();
            assert!(s.status.is_converged(), "{col:?}: {:?}", s.status);
            // a switch between nodes costs O(1/N^2) in t_f
            assert!((s.tf - 2.0).abs() < 3e-3, "{col:?}: tf = {}", s.tf);
            assert!(s.iterations < 60, "{col:?}: {} iterations", s.iterations);
            let tr = &s.trajectory;
            // bang-bang: +1 before t = 1, -1 after (away from the switch)
            for (t, u) in tr.node_t.iter().zip(&tr.node_controls) {
                if *t < 0.8 {
                    assert!((u[0] - 1.0).abs() < 1e-6, "u({t}) = {}", u[0]);
                }
                if *t > 1.2 {
                    assert!((u[0] + 1.0).abs() < 1e-6, "u({t}) = {}", u[0]);
                }
            }
        }
    }
}
