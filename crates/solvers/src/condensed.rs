//! Condensing of QPs whose equality rows fix some variables: the states of a direct
//! transcription, fixed by its collocation rows once the controls and `t_f` are chosen.
//!
//! The QP `min 1/2 x'Px + q'x`, `A x + s = b` (Clarabel's form, [`solve_csc`]) is split into
//! dependent variables `x_D` (the states), their rows `R` (as many, with a nonsingular block
//! `C = A[R, D]`), the free variables `z = x_F` and the other rows `O`. Then
//! `x_D = p + M z` with `p = C^-1 b_R`, `M = -C^-1 A[R, F]`, and the QP in `z` alone has the
//! Hessian `[M; I]' P [M; I]`, the gradient `[M; I]' (P [p; 0] + q)` and the rows
//! `A[O, F] + A[O, D] M`, right-hand side `b_O - A[O, D] p`. The multipliers of the rows `R`
//! follow from the stationarity of the full QP in `x_D`:
//! `z_R = -C^-T ((P x + q)_D + A[O, D]' z_O)`.
//!
//! This is the condensing of model-predictive control. For the Gauss pseudospectral method
//! it pays twice over: the global differentiation matrix makes the full KKT system nearly
//! dense in states and multipliers (its sparse LDL factorisation costs about as much as a
//! dense one of that size), while the condensed QP has only the controls and `t_f` as
//! variables, and the dense LU of `C` is computed once per QP, not once per interior-point
//! iteration.
use crate::clarabel_qp::{solve_csc, CscSolution};
use crate::nlp::LowRankHessian;
use crate::SolverError;
use clarabel::algebra::CscMatrix;
use faer::linalg::solvers::{PartialPivLu, Solve};
use faer::{Accum, Mat, MatRef, Par};

/// Dependent variables and the equality rows that fix them (as many of each; the block of
/// the constraint matrix they form must be nonsingular), given to
/// [`crate::SparseSqp::condensing`] so that it condenses its QPs onto the other variables.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Condensing {
    /// The dependent variables (e.g. the states at the collocation nodes).
    pub variables: Vec<usize>,
    /// The equality rows that fix them (e.g. the collocation equations).
    pub rows: Vec<usize>,
}

impl Condensing {
    /// Check the declaration against the problem size: as many distinct variables as
    /// distinct rows, every row an equality row, every index in range.
    pub fn validate(&self, n: usize, m_eq: usize) -> Result<(), SolverError> {
        let distinct = |v: &[usize], limit: usize| {
            let mut seen = vec![false; limit];
            v.iter()
                .all(|&i| i < limit && !std::mem::replace(&mut seen[i], true))
        };
        if self.variables.len() != self.rows.len()
            || self.variables.len() >= n
            || !distinct(&self.variables, n)
            || !distinct(&self.rows, m_eq)
        {
            return Err(SolverError::Invalid(format!(
                "condensing needs as many distinct dependent variables ({}) as distinct \
                 equality rows ({}), fewer than the {n} variables",
                self.variables.len(),
                self.rows.len()
            )));
        }
        Ok(())
    }
}

/// The curvature [`CondensedQp::convexified`] adds along each equality row and active
/// inequality row, relative to the largest entry of the condensed Hessian: enough to cover
/// the negative curvature those rows remove from the step on the Tables 2-6 slews and the
/// docking (10 left some uncovered, 100 made the docking's QPs too ill-conditioned for the
/// interior point, docs/reference.md).
const AUGMENTATION: f64 = 30.0;

/// The smallest eigenvalue [`CondensedQp::convexified`] leaves, relative to the largest
/// entry of the condensed Hessian. Raising a positive but small curvature slows the SQP to
/// linear convergence: with 1e-6 the docking reference's free controls had curvatures near
/// 3e-7 raised fivefold, and its iterations contracted by only 0.8 each (docs/reference.md).
const RELATIVE_FLOOR: f64 = 1e-8;

/// Relative slack below which an augmented inequality row counts as holding with equality
/// in the condensed QP's solution (its multiplier then corrected).
const ACTIVE_SLACK: f64 = 1e-7;

/// Where a variable went: `Dep(i)` is `x_D[i]`, `Free(i)` is `z[i]`.
#[derive(Clone, Copy)]
enum Slot {
    Dep(usize),
    Free(usize),
}

/// A QP condensed onto its free variables, for one Hessian and constraint matrix; solve it
/// for any `q` and `b` ([`CondensedQp::solve`]; the second-order correction of an SQP step
/// reuses it).
pub struct CondensedQp {
    n: usize,
    m_eq: usize,
    slots: Vec<Slot>,
    dep_rows: Vec<usize>,
    other_rows: Vec<usize>,
    lu: PartialPivLu<f64>,
    /// `M'` (free x dependent): column `j` is row `j` of `M`.
    mt: Mat<f64>,
    p: CscMatrix<f64>,
    /// Entries of `A[O, D]`: (position in `other_rows`, dependent index, value).
    a_od: Vec<(usize, usize, f64)>,
    reduced_p: CscMatrix<f64>,
    reduced_a: CscMatrix<f64>,
    /// What [`CondensedQp::convexified`] added to the condensed Hessian (free x free).
    shift: Option<Mat<f64>>,
    /// The rows of the condensed QP that [`CondensedQp::convexified`] augmented: (row,
    /// `gamma`, the row `a`); their multipliers are corrected by `gamma (a'z - b)`.
    augmented: Vec<(usize, f64, Vec<f64>)>,
    /// A term `G' W G` of `P` ([`CondensedQp::with_low_rank`]): `G` with its columns in
    /// the order `[dependent..., free...]`, and `W`.
    low_rank: Option<(Mat<f64>, Mat<f64>)>,
}

impl CondensedQp {
    /// Condense the QP with upper-triangular Hessian `p` and constraint matrix `a` (its
    /// first `m_eq` rows equalities). Fails when the dependent block is singular.
    pub fn new(
        p: &CscMatrix<f64>,
        a: &CscMatrix<f64>,
        m_eq: usize,
        c: &Condensing,
    ) -> Result<Self, SolverError> {
        let n = a.n;
        c.validate(n, m_eq)?;
        let nd = c.variables.len();
        let nf = n - nd;
        let mut slots = vec![Slot::Free(usize::MAX); n];
        for (i, &v) in c.variables.iter().enumerate() {
            slots[v] = Slot::Dep(i);
        }
        let mut next = 0;
        for s in slots.iter_mut() {
            if let Slot::Free(f) = s {
                *f = next;
                next += 1;
            }
        }
        // row -> Dep(i) for the rows R, Free(k) for the k-th other row
        let mut row_slot = vec![Slot::Free(usize::MAX); a.m];
        for (i, &r) in c.rows.iter().enumerate() {
            row_slot[r] = Slot::Dep(i);
        }
        let mut other_rows = Vec::with_capacity(a.m - nd);
        for (r, s) in row_slot.iter_mut().enumerate() {
            if let Slot::Free(k) = s {
                *k = other_rows.len();
                other_rows.push(r);
            }
        }
        let mut cmat = Mat::<f64>::zeros(nd, nd);
        let mut cz = Mat::<f64>::zeros(nd, nf);
        let mut a_od = Vec::new();
        let mut a_of = Vec::new();

        for (j, &slot) in slots.iter().enumerate() {
            for idx in a.colptr[j]..a.colptr[j + 1] {
                let (r, v) = (a.rowval[idx], a.nzval[idx]);
                match (row_slot[r], slot) {
                    (Slot::Dep(i), Slot::Dep(d)) => cmat[(i, d)] += v,
                    (Slot::Dep(i), Slot::Free(f)) => cz[(i, f)] += v,
                    (Slot::Free(o), Slot::Dep(d)) => a_od.push((o, d, v)),
                    (Slot::Free(o), Slot::Free(f)) => a_of.push((o, f, v)),
                }
            }
        }
        let lu = cmat.as_ref().partial_piv_lu();
        // M = -C^-1 A[R, F]
        lu.solve_in_place(cz.as_mut());
        if (0..nf).any(|f| cz.col_as_slice(f).iter().any(|v| !v.is_finite())) {
            return Err(SolverError::Invalid(
                "condensing: the dependent block is singular".into(),
            ));
        }
        let mt = Mat::<f64>::from_fn(nf, nd, |f, d| -cz[(d, f)]);
        // P [M; I] transposed, columns ordered [dependent..., free...]
        let mut pmt = Mat::<f64>::zeros(nf, n);
        let col_of = |s: Slot| match s {
            Slot::Dep(d) => d,
            Slot::Free(f) => nd + f,
        };
        for j in 0..n {
            for idx in p.colptr[j]..p.colptr[j + 1] {
                let (i, v) = (p.rowval[idx], p.nzval[idx]);
                // P_sym[i][j] (and [j][i]) times row j (row i) of [M; I]
                let mut add = |target: usize, source: usize| match slots[source] {
                    Slot::Dep(d) => {
                        for f in 0..nf {
                            let m = mt[(f, d)];
                            pmt[(f, col_of(slots[target]))] += v * m;
                        }
                    }
                    Slot::Free(f) => pmt[(f, col_of(slots[target]))] += v,
                };
                add(i, j);
                if i != j {
                    add(j, i);
                }
            }
        }
        // reduced Hessian M' (P[M; I])_D + (P[M; I])_F
        let mut pr = pmt.as_ref().subcols(nd, nf).transpose().to_owned();
        faer::linalg::matmul::matmul(
            pr.as_mut(),
            Accum::Add,
            mt.as_ref(),
            pmt.as_ref().subcols(0, nd).transpose(),
            1.0,
            Par::Seq,
        );
        let mut colptr = Vec::with_capacity(nf + 1);
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        colptr.push(0);
        for j in 0..nf {
            for i in 0..=j {
                rowval.push(i);
                nzval.push(0.5 * (pr[(i, j)] + pr[(j, i)]));
            }
            colptr.push(rowval.len());
        }
        let reduced_p = CscMatrix::new(nf, nf, colptr, rowval, nzval);
        // reduced rows A[O, F] + A[O, D] M: dense where a row touches a dependent variable
        let mut dense_rows: Vec<Option<Vec<f64>>> = vec![None; other_rows.len()];
        for &(o, d, v) in &a_od {
            let row = dense_rows[o].get_or_insert_with(|| vec![0.0; nf]);
            for (f, rf) in row.iter_mut().enumerate() {
                *rf += v * mt[(f, d)];
            }
        }
        let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
        for &(o, f, v) in &a_of {
            match dense_rows[o].as_mut() {
                Some(row) => row[f] += v,
                None => triplets.push((o, f, v)),
            }
        }
        for (o, row) in dense_rows.iter().enumerate() {
            if let Some(row) = row {
                triplets.extend(row.iter().enumerate().map(|(f, &v)| (o, f, v)));
            }
        }
        let reduced_a = csc_from_triplets(other_rows.len(), nf, triplets);
        Ok(Self {
            n,
            m_eq,
            slots,
            dep_rows: c.rows.clone(),
            other_rows,
            lu,
            mt,
            p: p.clone(),
            a_od,
            reduced_p,
            reduced_a,
            shift: None,
            augmented: Vec::new(),
            low_rank: None,
        })
    }

    /// The same QP with `G' W G` added to its Hessian `P`: the condensed Hessian gains
    /// `(G [M; I])' W (G [M; I])`, and the multipliers and [`CondensedQp::curvature`] see
    /// it as part of `P`. Call it before [`CondensedQp::convexified`], which makes the sum
    /// positive definite.
    pub fn with_low_rank(mut self, term: &LowRankHessian) -> Result<Self, SolverError> {
        let (n, nd) = (self.n, self.dep_rows.len());
        let nf = n - nd;
        let k = term.w.nrows();
        if term.w.ncols() != k || term.g.iter().any(|&(r, c, _)| r >= k || c >= n) {
            return Err(SolverError::Dimension(format!(
                "low-rank Hessian: W is {}x{}, G needs {k} rows and at most {n} columns",
                term.w.nrows(),
                term.w.ncols()
            )));
        }
        let mut g = Mat::<f64>::zeros(k, n);
        for &(r, c, v) in &term.g {
            g[(r, position(self.slots[c], nd))] += v;
        }
        let w = Mat::<f64>::from_fn(k, k, |i, j| 0.5 * (term.w[(i, j)] + term.w[(j, i)]));
        // G [M; I] = G_D M + G_F, with M = mt'
        let mut gz = g.as_ref().subcols(nd, nf).to_owned();
        faer::linalg::matmul::matmul(
            gz.as_mut(),
            Accum::Add,
            g.as_ref().subcols(0, nd),
            self.mt.as_ref().transpose(),
            1.0,
            Par::Seq,
        );
        let add = product(
            gz.as_ref().transpose(),
            product(w.as_ref(), gz.as_ref()).as_ref(),
        );
        let rp = &mut self.reduced_p;
        for j in 0..nf {
            for idx in rp.colptr[j]..rp.colptr[j + 1] {
                let i = rp.rowval[idx];
                rp.nzval[idx] += 0.5 * (add[(i, j)] + add[(j, i)]);
            }
        }
        self.low_rank = Some((g, w));
        Ok(self)
    }

    /// The QP with its condensed Hessian `H` made positive definite where it matters least
    /// for the step. `P` may be indefinite, as an exact Lagrangian Hessian is; condensed, only
    /// its curvature along the dependent rows' null space is left. Then:
    ///
    /// 1. each remaining equality row `a'd = b`, and each inequality row `a'd <= b` in
    ///    `active_rows` (the full QP's row indices, from the previous QP), adds
    ///    `gamma (a'd - b)^2 / 2` (an augmented Lagrangian term: zero wherever the row holds
    ///    with equality, so the minimiser on that face does not change, and the row's
    ///    multiplier is returned corrected by `gamma (a'd - b)`), with
    ///    `gamma = 30 max|H_ij| / |a|^2`;
    /// 2. the free variables split into `I` and the variables `A` at an active bound
    ///    (`at_bound`, the full QP's variable indices, from the previous QP): `H_II` gets its
    ///    eigenvalues raised to at least `f = max(floor, 1e-8 max|H_ij|)`, and `H_AA` becomes
    ///    `H_AI H_II^-1 H_IA + S'`, where `S'` is the Schur complement
    ///    `H_AA - H_AI H_II^-1 H_IA` with its eigenvalues raised to at least `f`.
    ///
    /// Where `H_II` is positive definite and the active set is right, the QP's step is that
    /// of the exact Hessian: the variables at their bounds stay there, and the others see
    /// the exact curvature (a Newton step on the active set). The QP solved is that of
    /// `P + E`, `E` the change on the free block alone, so the multipliers of the rows `R`
    /// still follow from `P`.
    pub fn convexified(
        mut self,
        floor: f64,
        at_bound: &[usize],
        active_rows: &[usize],
    ) -> Result<Self, SolverError> {
        let nf = self.reduced_p.n;
        let rp = &self.reduced_p;
        let mut h = Mat::<f64>::zeros(nf, nf);
        for j in 0..nf {
            for idx in rp.colptr[j]..rp.colptr[j + 1] {
                let (i, v) = (rp.rowval[idx], rp.nzval[idx]);
                h[(i, j)] = v;
                h[(j, i)] = v;
            }
        }
        let original = h.clone();
        // 1. the equality rows of the condensed QP and the active inequality rows, augmented
        let hmax = (0..nf)
            .flat_map(|j| (0..nf).map(move |i| (i, j)))
            .fold(0.0f64, |a, (i, j)| a.max(h[(i, j)].abs()));
        let m_eq_r = self.m_eq - self.dep_rows.len();
        let mut chosen: Vec<usize> = (0..m_eq_r).collect();
        for &r in active_rows {
            // (the other rows keep the full QP's order, the equality rows first)
            if let Ok(o) = self.other_rows.binary_search(&r) {
                if o >= m_eq_r {
                    chosen.push(o);
                }
            }
        }
        chosen.sort_unstable();
        chosen.dedup();
        let ra = &self.reduced_a;
        let mut slot = vec![usize::MAX; ra.m];
        for (k, &o) in chosen.iter().enumerate() {
            slot[o] = k;
        }
        let mut rows = Mat::<f64>::zeros(chosen.len(), nf);
        for j in 0..nf {
            for idx in ra.colptr[j]..ra.colptr[j + 1] {
                let k = slot[ra.rowval[idx]];
                if k != usize::MAX {
                    rows[(k, j)] += ra.nzval[idx];
                }
            }
        }
        let mut augmented = Vec::with_capacity(chosen.len());
        for (k, &o) in chosen.iter().enumerate() {
            let nn: f64 = (0..nf).map(|j| rows[(k, j)] * rows[(k, j)]).sum();
            if nn > 0.0 {
                let gamma = AUGMENTATION * hmax / nn;
                let row = rows.row(k).transpose().to_owned();
                augmented.push((o, gamma, (0..nf).map(|j| row[j]).collect()));
                faer::linalg::matmul::matmul(
                    h.as_mut(),
                    Accum::Add,
                    row.as_mat(),
                    row.as_mat().transpose(),
                    gamma,
                    Par::Seq,
                );
            }
        }
        let floor = floor.max(RELATIVE_FLOOR * hmax);
        // 2. the split into I and A
        let mut is_bound = vec![false; nf];
        for &v in at_bound {
            if let Some(Slot::Free(f)) = self.slots.get(v) {
                is_bound[*f] = true;
            }
        }
        let (ii, aa): (Vec<usize>, Vec<usize>) = (0..nf).partition(|&f| !is_bound[f]);
        let sub = |m: &Mat<f64>, r: &[usize], c: &[usize]| {
            Mat::<f64>::from_fn(r.len(), c.len(), |i, j| m[(r[i], c[j])])
        };
        let hia = sub(&h, &ii, &aa);
        // L = H_II'^-1 H_IA, and H_AI L
        let (hii, l) = raised(&sub(&h, &ii, &ii), floor, &hia)?;
        let mut hal = Mat::<f64>::zeros(aa.len(), aa.len());
        faer::linalg::matmul::matmul(
            hal.as_mut(),
            Accum::Replace,
            hia.as_ref().transpose(),
            l.as_ref(),
            1.0,
            Par::Seq,
        );
        let schur = Mat::<f64>::from_fn(aa.len(), aa.len(), |i, j| {
            h[(aa[i], aa[j])] - 0.5 * (hal[(i, j)] + hal[(j, i)])
        });
        let (schur, _) = raised(&schur, floor, &Mat::zeros(aa.len(), 0))?;
        if let Some(hii) = hii {
            for (a, &i) in ii.iter().enumerate() {
                for (b, &j) in ii.iter().enumerate() {
                    h[(i, j)] = hii[(a, b)];
                }
            }
        }
        if let Some(schur) = schur {
            for a in 0..aa.len() {
                for b in 0..aa.len() {
                    h[(aa[a], aa[b])] = 0.5 * (hal[(a, b)] + hal[(b, a)]) + schur[(a, b)];
                }
            }
        }
        let e = Mat::<f64>::from_fn(nf, nf, |i, j| h[(i, j)] - original[(i, j)]);
        let mut nzval = Vec::with_capacity(rp.nzval.len());
        for j in 0..nf {
            for idx in rp.colptr[j]..rp.colptr[j + 1] {
                let i = rp.rowval[idx];
                nzval.push(0.5 * (h[(i, j)] + h[(j, i)]));
            }
        }
        self.reduced_p = CscMatrix::new(nf, nf, rp.colptr.clone(), rp.rowval.clone(), nzval);
        self.shift = Some(e);
        self.augmented = augmented;
        Ok(self)
    }

    /// `d' (P + E) d`: the curvature of the QP solved along a full-space step `d` (`E` from
    /// [`CondensedQp::convexified`], zero otherwise).
    pub fn curvature(&self, d: &[f64]) -> f64 {
        let nd = self.dep_rows.len();
        let mut pd = vec![0.0; self.n];
        self.sym_times(|j| d[j], &mut pd);
        let mut c: f64 = self
            .slots
            .iter()
            .enumerate()
            .map(|(i, &s)| d[i] * pd[position(s, nd)])
            .sum();
        if let Some(e) = &self.shift {
            let mut z = vec![0.0; e.nrows()];
            for (i, &s) in self.slots.iter().enumerate() {
                if let Slot::Free(f) = s {
                    z[f] = d[i];
                }
            }
            for j in 0..z.len() {
                for i in 0..z.len() {
                    c += z[i] * e[(i, j)] * z[j];
                }
            }
        }
        c
    }

    /// Solve the condensed QP for gradient `q` and right-hand side `b` and expand the
    /// solution and multipliers to the full QP, in the conventions of the sparse Clarabel solve.
    pub fn solve(
        &self,
        q: &[f64],
        b: &[f64],
        max_iter: Option<u32>,
        tol: Option<f64>,
    ) -> Result<CscSolution, SolverError> {
        let (n, nd) = (self.n, self.dep_rows.len());
        let nf = n - nd;
        // particular solution p = C^-1 b_R
        let mut p0 = Mat::<f64>::from_fn(nd, 1, |i, _| b[self.dep_rows[i]]);
        self.lu.solve_in_place(p0.as_mut());
        let p0 = p0.col_as_slice(0).to_vec();
        // v = P [p; 0] + q, split into dependent and free parts
        let mut v = vec![0.0; n];
        for (i, slot) in self.slots.iter().enumerate() {
            v[position(*slot, nd)] = q[i];
        }
        self.sym_times(
            |j| match self.slots[j] {
                Slot::Dep(d) => p0[d],
                Slot::Free(_) => 0.0,
            },
            &mut v,
        );
        let mut qr = v[nd..].to_vec();
        for (f, qf) in qr.iter_mut().enumerate() {
            *qf += (0..nd).map(|d| self.mt[(f, d)] * v[d]).sum::<f64>();
        }
        let mut br: Vec<f64> = self.other_rows.iter().map(|&r| b[r]).collect();
        for &(o, d, val) in &self.a_od {
            br[o] -= val * p0[d];
        }
        let m_eq_r = self.m_eq - nd;
        // an augmented row's term is 1/2 gamma (a'z - b)^2: zero where the row holds with
        // equality, so its gradient part -gamma b a joins q
        for (o, gamma, a) in &self.augmented {
            for (qf, af) in qr.iter_mut().zip(a) {
                *qf -= gamma * br[*o] * af;
            }
        }
        let sol = solve_csc(
            &self.reduced_p,
            &qr,
            &self.reduced_a,
            &br,
            m_eq_r,
            max_iter,
            tol,
        )?;
        // expand x
        let mut x = vec![0.0; n];
        for (i, slot) in self.slots.iter().enumerate() {
            x[i] = match *slot {
                Slot::Free(f) => sol.x[f],
                Slot::Dep(d) => p0[d] + (0..nf).map(|f| self.mt[(f, d)] * sol.x[f]).sum::<f64>(),
            };
        }
        // Clarabel's duals of the other rows, then z_R = -C^-T ((P x + q)_D + A[O,D]' z_O)
        let mut z_o: Vec<f64> = sol
            .y_eq
            .iter()
            .map(|v| -v)
            .chain(sol.y_in.iter().copied())
            .collect();
        // an augmented row's term moved gamma a (a'z - b) from its multiplier into the QP:
        // P z + q + A' y = 0 for the QP without it needs y_r + gamma (a'z - b) (zero up to
        // the QP's accuracy where the row holds; an inequality row off its face keeps its
        // zero multiplier, the step then not the exact one anyway)
        for (o, gamma, a) in &self.augmented {
            let az: f64 = a.iter().zip(&sol.x).map(|(u, v)| u * v).sum();
            if *o < m_eq_r || br[*o] - az <= ACTIVE_SLACK * (1.0 + br[*o].abs()) {
                z_o[*o] += gamma * (az - br[*o]);
            }
        }
        let mut r = vec![0.0; n];
        for (i, slot) in self.slots.iter().enumerate() {
            r[position(*slot, nd)] = q[i];
        }
        self.sym_times(|j| x[j], &mut r);
        let mut rd = Mat::<f64>::from_fn(nd, 1, |d, _| r[d]);
        for &(o, d, val) in &self.a_od {
            rd[(d, 0)] += val * z_o[o];
        }
        self.lu.solve_transpose_in_place(rd.as_mut());
        let mut z = vec![0.0; self.dep_rows.len() + self.other_rows.len()];
        for (i, &row) in self.dep_rows.iter().enumerate() {
            z[row] = -rd[(i, 0)];
        }
        for (o, &row) in self.other_rows.iter().enumerate() {
            z[row] = z_o[o];
        }
        if x.iter().chain(&z).any(|v| !v.is_finite()) {
            return Err(SolverError::QpFailed(
                "condensed QP: non-finite expansion".into(),
            ));
        }
        Ok(CscSolution {
            x,
            y_eq: z[..self.m_eq].iter().map(|v| -v).collect(),
            y_in: z[self.m_eq..].to_vec(),
            iterations: sol.iterations,
        })
    }

    /// `out[position(slot(i))] += sum_j P_sym[i][j] x(j)` over the stored upper triangle,
    /// and the low-rank term's `G' W G x`.
    fn sym_times(&self, x: impl Fn(usize) -> f64, out: &mut [f64]) {
        let nd = self.dep_rows.len();
        if let Some((g, w)) = &self.low_rank {
            let xp = {
                let mut v = vec![0.0; self.n];
                for (i, &s) in self.slots.iter().enumerate() {
                    v[position(s, nd)] = x(i);
                }
                v
            };
            let gx: Vec<f64> = (0..g.nrows())
                .map(|r| (0..self.n).map(|c| g[(r, c)] * xp[c]).sum())
                .collect();
            let wgx: Vec<f64> = (0..w.nrows())
                .map(|r| (0..w.ncols()).map(|c| w[(r, c)] * gx[c]).sum())
                .collect();
            for (c, o) in out.iter_mut().enumerate() {
                *o += (0..g.nrows()).map(|r| g[(r, c)] * wgx[r]).sum::<f64>();
            }
        }
        let p = &self.p;
        for j in 0..p.n {
            let xj = x(j);
            for idx in p.colptr[j]..p.colptr[j + 1] {
                let (i, v) = (p.rowval[idx], p.nzval[idx]);
                out[position(self.slots[i], nd)] += v * xj;
                if i != j {
                    out[position(self.slots[j], nd)] += v * x(i);
                }
            }
        }
    }
}

/// A symmetric matrix with its eigenvalues raised to at least `floor` (`None`: it already
/// has them, which one Cholesky factorisation of `m - floor I` shows), and `m'^-1 b` for
/// the matrix `m'` returned (or `m` itself).
fn raised(
    m: &Mat<f64>,
    floor: f64,
    b: &Mat<f64>,
) -> Result<(Option<Mat<f64>>, Mat<f64>), SolverError> {
    let n = m.nrows();
    if n == 0 {
        return Ok((None, Mat::zeros(0, b.ncols())));
    }
    let shifted = Mat::<f64>::from_fn(n, n, |i, j| m[(i, j)] - if i == j { floor } else { 0.0 });
    if shifted.llt(faer::Side::Lower).is_ok() {
        if let Ok(llt) = m.llt(faer::Side::Lower) {
            let mut x = b.clone();
            llt.solve_in_place(x.as_mut());
            return Ok((None, x));
        }
    }
    let evd = m
        .self_adjoint_eigen(faer::Side::Lower)
        .map_err(|e| SolverError::QpFailed(format!("condensed Hessian: {e:?}")))?;
    let (u, s) = (evd.U(), evd.S().column_vector());
    let d: Vec<f64> = (0..n).map(|k| s[k].max(floor)).collect();
    let ud = Mat::<f64>::from_fn(n, n, |i, k| u[(i, k)] * d[k]);
    let ui = Mat::<f64>::from_fn(n, n, |i, k| u[(i, k)] / d[k]);
    let utb = product(u.transpose(), b.as_ref());
    Ok((
        Some(product(ud.as_ref(), u.transpose())),
        product(ui.as_ref(), utb.as_ref()),
    ))
}

/// `left right`.
fn product(left: MatRef<'_, f64>, right: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(left.nrows(), right.ncols());
    faer::linalg::matmul::matmul(out.as_mut(), Accum::Replace, left, right, 1.0, Par::Seq);
    out
}

/// Index in a vector ordered `[dependent..., free...]`.
fn position(s: Slot, nd: usize) -> usize {
    match s {
        Slot::Dep(d) => d,
        Slot::Free(f) => nd + f,
    }
}

/// A CSC matrix from triplets (duplicates summed).
fn csc_from_triplets(m: usize, n: usize, mut t: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    t.sort_unstable_by_key(|e| (e.1, e.0));
    let mut colptr = vec![0usize; n + 1];
    let (mut rowval, mut nzval): (Vec<usize>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut last = None;
    for (r, c, v) in t {
        if last == Some((r, c)) {
            *nzval.last_mut().expect("a previous entry") += v;
        } else {
            rowval.push(r);
            nzval.push(v);
            colptr[c + 1] += 1;
            last = Some((r, c));
        }
    }
    for j in 0..n {
        colptr[j + 1] += colptr[j];
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clarabel_qp::dense_to_csc;
    use nalgebra::DMatrix;

    /// A transcription-like QP: 4 "states" fixed by 4 equality rows, 3 "controls" with
    /// bounds, one more equality row over everything; then also a bound on a state.
    #[test]
    fn condensed_solution_and_multipliers_equal_the_full_qp() {
        let n = 7;
        let h = DMatrix::from_fn(n, n, |i, j| {
            let base = if i == j { 2.0 + i as f64 * 0.3 } else { 0.0 };
            base + 0.1 * ((i * 7 + j * 3) % 5) as f64 * 0.1
                + 0.1 * ((j * 7 + i * 3) % 5) as f64 * 0.1
        });
        let h = 0.5 * (&h + h.transpose());
        let p = dense_to_csc(&h, true);
        let q: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).sin()).collect();
        // rows: 4 state rows (dependent block lower-triangular plus couplings), 1 final
        // equality, bounds -0.2 <= u <= 0.2 on variables 4..7 (as A x + s = b rows) and,
        // in the second round, a lower bound on the state x_3 just above its first value
        let mut state_bound: Option<f64> = None;
        for round in 0..2 {
            let rows = 5 + 6 + usize::from(state_bound.is_some());
            let mut a = DMatrix::<f64>::zeros(rows, n);
            for i in 0..4 {
                a[(i, i)] = 1.5;
                if i > 0 {
                    a[(i, i - 1)] = -1.0;
                }
                a[(i, 4 + i % 3)] = 0.7;
            }
            for j in 0..n {
                a[(4, j)] = 0.3 + 0.1 * j as f64;
            }
            for k in 0..3 {
                a[(5 + 2 * k, 4 + k)] = 1.0;
                a[(6 + 2 * k, 4 + k)] = -1.0;
            }
            let mut b = vec![0.5, -0.2, 0.3, 0.1, 0.4, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2];
            if let Some(ub) = state_bound {
                a[(11, 3)] = -1.0;
                b.push(ub);
            }
            let ac = dense_to_csc(&a, false);
            let full = solve_csc(&p, &q, &ac, &b, 5, None, None).expect("full QP");
            let cond = Condensing {
                variables: vec![0, 1, 2, 3],
                rows: vec![0, 1, 2, 3],
            };
            let cq = CondensedQp::new(&p, &ac, 5, &cond).unwrap();
            // convexified (P is positive definite: only the final row's augmentation), the
            // same solution and, corrected for the augmentation, the same multipliers
            let cx = CondensedQp::new(&p, &ac, 5, &cond)
                .unwrap()
                .convexified(1e-12, &[], &[])
                .unwrap();
            let cv = cx.solve(&q, &b, None, None).unwrap();
            for (u, v) in full.x.iter().zip(&cv.x) {
                assert!(
                    (u - v).abs() < 1e-6,
                    "convexified x {:?} vs {:?}",
                    full.x,
                    cv.x
                );
            }
            for (u, v) in full.y_eq.iter().zip(&cv.y_eq) {
                assert!(
                    (u - v).abs() < 1e-6,
                    "convexified y_eq {:?} vs {:?}",
                    full.y_eq,
                    cv.y_eq
                );
            }
            let c = cq.solve(&q, &b, None, None).unwrap();
            // some bound must be active for the test to mean something
            assert!(full.y_in.iter().any(|&z| z > 1e-3), "{:?}", full.y_in);
            if round == 1 {
                assert!(full.y_in[6] > 1e-4, "state bound inactive: {:?}", full.y_in);
            }
            for (u, v) in full.x.iter().zip(&c.x) {
                assert!((u - v).abs() < 1e-6, "x {:?} vs {:?}", full.x, c.x);
            }
            for (u, v) in full.y_eq.iter().zip(&c.y_eq) {
                assert!((u - v).abs() < 1e-6, "y_eq {:?} vs {:?}", full.y_eq, c.y_eq);
            }
            for (u, v) in full.y_in.iter().zip(&c.y_in) {
                assert!((u - v).abs() < 1e-6, "y_in {:?} vs {:?}", full.y_in, c.y_in);
            }
            state_bound = Some(-(full.x[3] + 0.01));
        }
    }

    /// A low-rank term `G' W G` (two rows over states and controls, `W` indefinite) given to
    /// the condensed QP gives the solution and multipliers of the full QP whose Hessian
    /// holds it; left out, the condensed QP's solution differs.
    #[test]
    fn a_low_rank_term_condenses_like_the_full_qp_that_holds_it() {
        let n = 7;
        let h = DMatrix::from_fn(n, n, |i, j| if i == j { 3.0 + i as f64 } else { 0.2 });
        let g_rows = [
            [0.5, -0.3, 0.8, 0.4, -0.6, 0.2, 0.9],
            [0.1, 0.9, -0.2, 0.7, 0.3, -0.5, -0.4],
        ];
        let w = DMatrix::from_row_slice(2, 2, &[1.5, -0.7, -0.7, -0.4]);
        let gm = DMatrix::from_fn(2, n, |r, c| g_rows[r][c]);
        let with = &h + gm.transpose() * &w * &gm;
        let q: Vec<f64> = (0..n).map(|i| (i as f64 * 0.9).cos()).collect();
        // 3 state rows fixing x0..x2 from the controls x3..x6, a final equality row, and
        // bounds x3 <= -0.2, x4 >= 0.2
        let mut a = DMatrix::<f64>::zeros(6, n);
        for i in 0..3 {
            a[(i, i)] = 1.0;
            if i > 0 {
                a[(i, i - 1)] = -0.8;
            }
            a[(i, 3 + i)] = -0.5;
        }
        for j in 0..n {
            a[(3, j)] = 0.2 + 0.1 * j as f64;
        }
        a[(4, 3)] = 1.0;
        a[(5, 4)] = -1.0;
        let b = vec![0.3, -0.1, 0.2, 0.25, -0.2, -0.2];
        let ac = dense_to_csc(&a, false);
        let full = solve_csc(
            &dense_to_csc(&with, true),
            &q,
            &ac,
            &b,
            4,
            None,
            Some(1e-11),
        )
        .expect("full QP");
        assert!(
            full.y_in.iter().any(|&z| z > 1e-3),
            "no bound active: {:?}",
            full.y_in
        );
        let cond = Condensing {
            variables: vec![0, 1, 2],
            rows: vec![0, 1, 2],
        };
        let term = LowRankHessian {
            g: (0..2)
                .flat_map(|r| (0..n).map(move |c| (r, c, g_rows[r][c])))
                .collect(),
            w,
        };
        let p = dense_to_csc(&h, true);
        let c = CondensedQp::new(&p, &ac, 4, &cond)
            .and_then(|cq| cq.with_low_rank(&term))
            .and_then(|cq| cq.convexified(1e-12, &[], &[]))
            .unwrap()
            .solve(&q, &b, None, Some(1e-11))
            .unwrap();
        let close = |u: &[f64], v: &[f64]| u.iter().zip(v).all(|(a, b)| (a - b).abs() < 1e-7);
        assert!(close(&full.x, &c.x), "x {:?} vs {:?}", full.x, c.x);
        assert!(
            close(&full.y_eq, &c.y_eq),
            "y_eq {:?} vs {:?}",
            full.y_eq,
            c.y_eq
        );
        assert!(
            close(&full.y_in, &c.y_in),
            "y_in {:?} vs {:?}",
            full.y_in,
            c.y_in
        );
        // x' (P + G'WG) x, the curvature the SQP's merit function takes
        let cq = CondensedQp::new(&p, &ac, 4, &cond)
            .and_then(|cq| cq.with_low_rank(&term))
            .unwrap();
        let xv = nalgebra::DVector::from_vec(full.x.clone());
        let exact = xv.dot(&(&with * &xv));
        assert!((cq.curvature(&full.x) - exact).abs() < 1e-12, "{exact}");
        let without = CondensedQp::new(&p, &ac, 4, &cond)
            .and_then(|cq| cq.convexified(1e-12, &[], &[]))
            .unwrap()
            .solve(&q, &b, None, Some(1e-11))
            .unwrap();
        assert!(!close(&full.x, &without.x), "the term changes nothing");
    }

    /// Three variables, `x0` dependent through row 0 (`x0 - z1 = 0`) and `z1, z2` free:
    /// the Hessian `diag(1, 1, h22)` with `P_12 = h12`, the constraint matrix row 0 then
    /// `others` (inequality rows).
    fn one_dependent(
        h22: f64,
        h12: f64,
        others: &[[f64; 3]],
    ) -> (CscMatrix<f64>, CscMatrix<f64>, Condensing) {
        let mut h = DMatrix::<f64>::zeros(3, 3);
        h[(0, 0)] = 1.0;
        h[(1, 1)] = 1.0;
        h[(2, 2)] = h22;
        h[(1, 2)] = h12;
        h[(2, 1)] = h12;
        let mut a = DMatrix::<f64>::zeros(1 + others.len(), 3);
        a[(0, 0)] = 1.0;
        a[(0, 1)] = -1.0;
        for (i, r) in others.iter().enumerate() {
            for (j, v) in r.iter().enumerate() {
                a[(1 + i, j)] = *v;
            }
        }
        let cond = Condensing {
            variables: vec![0],
            rows: vec![0],
        };
        (dense_to_csc(&h, true), dense_to_csc(&a, false), cond)
    }

    /// An indefinite Hessian whose exact step exists only on an inequality row's face: the
    /// row, active in the previous QP, is augmented, and its negative curvature is not
    /// raised.
    #[test]
    fn an_active_inequality_row_is_augmented_not_raised() {
        // x0 dependent (row 0: x0 - z1 = 0), free z1, z2; the condensed Hessian is
        // diag(2, -0.5), q = (0, -2, 0.5) and one inequality row z1 - z2 <= 0.3. On its face
        // z1 = z2 + 0.3 the curvature is 1.5 and the exact step is (0.9, 0.9, 0.6), the
        // row's multiplier 0.2; with -0.5 raised instead the face's curvature is 2 and z2
        // goes to 0.45.
        let (p, ac, cond) = one_dependent(-0.5, 0.0, &[[0.0, 1.0, -1.0]]);
        let q = [0.0, -2.0, 0.5];
        let b = [0.0, 0.3];
        let convexified = |active: &[usize]| {
            CondensedQp::new(&p, &ac, 1, &cond)
                .unwrap()
                .convexified(1e-8, &[], active)
                .unwrap()
                .solve(&q, &b, None, None)
                .unwrap()
        };
        let sol = convexified(&[1]);
        for (x, e) in sol.x.iter().zip([0.9, 0.9, 0.6]) {
            assert!((x - e).abs() < 1e-6, "{:?}", sol.x);
        }
        assert!((sol.y_in[0] - 0.2).abs() < 1e-6, "{:?}", sol.y_in);
        // without the row in the active set, the negative curvature is raised
        let raised = convexified(&[]);
        assert!((raised.x[2] - 0.45).abs() < 1e-4, "{:?}", raised.x);
    }

    /// An indefinite Hessian whose negative curvature lies along a variable at its bound:
    /// the convexified QP keeps that variable at the bound and takes the exact Newton step
    /// in the other, and its Hessian is positive definite.
    #[test]
    fn convexified_keeps_the_exact_step_off_the_active_bounds() {
        // x0 dependent (row 0: x0 - z1 = 0), free z1, z2 in [-1, 1]; the condensed Hessian
        // is [[2, 1], [1, -3]] (P = diag(1, 1, -3) plus P_12 = 1), q = (0, 0.4, -1)
        // (z2 <= 1, -z2 <= 1)
        let (p, ac, cond) = one_dependent(-3.0, 1.0, &[[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]);
        let q = [0.0, 0.4, -1.0];
        let b = [0.0, 1.0, 1.0];
        let cq = CondensedQp::new(&p, &ac, 1, &cond)
            .unwrap()
            .convexified(1e-8, &[2], &[])
            .unwrap();
        let sol = cq.solve(&q, &b, None, None).unwrap();
        // on the active set z2 = 1 the exact step is 2 z1 + 1 + 0.4 = 0
        assert!((sol.x[2] - 1.0).abs() < 1e-7, "{:?}", sol.x);
        assert!((sol.x[1] + 0.7).abs() < 1e-7, "{:?}", sol.x);
        assert!((sol.x[0] - sol.x[1]).abs() < 1e-7, "{:?}", sol.x);
        // the QP solved is convex on the dependent rows' null space (d0 = d1)
        for (u, v) in [(1.0, 0.0), (0.0, 1.0), (1.0, -1.0), (0.3, 2.0), (-2.0, 0.7)] {
            assert!(cq.curvature(&[u, u, v]) > 0.0, "({u}, {v})");
        }
        // the exact Hessian curves down along z2
        assert!(
            CondensedQp::new(&p, &ac, 1, &cond)
                .unwrap()
                .curvature(&[0.0, 0.0, 1.0])
                < 0.0
        );
    }

    #[test]
    fn a_singular_dependent_block_or_bad_declaration_is_an_error() {
        let p = dense_to_csc(&DMatrix::identity(3, 3), true);
        let mut a = DMatrix::<f64>::zeros(2, 3);
        a[(0, 2)] = 1.0; // row 0 does not touch the dependent variable 0
        a[(1, 1)] = 1.0;
        let ac = dense_to_csc(&a, false);
        let c = Condensing {
            variables: vec![0],
            rows: vec![0],
        };
        assert!(CondensedQp::new(&p, &ac, 2, &c).is_err());
        let twice = Condensing {
            variables: vec![0, 0],
            rows: vec![0, 1],
        };
        assert!(CondensedQp::new(&p, &ac, 2, &twice).is_err());
        let inequality_row = Condensing {
            variables: vec![0],
            rows: vec![1],
        };
        assert!(CondensedQp::new(&p, &ac, 1, &inequality_row).is_err());
    }
}
