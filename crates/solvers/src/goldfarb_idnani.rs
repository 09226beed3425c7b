//! The dual active-set method of Goldfarb & Idnani (1983) for strictly convex dense QPs,
//! following the structure of QuadProg++ (Di Gaspero): a Cholesky factor of `G`, the
//! factorisation `J = L^{-T} Q`, `R` upper triangular, updated by Givens rotations as
//! constraints enter and leave the active set. Exact in finitely many steps, no starting
//! point needed, and fast for the small, mostly inactive systems of IDVD.
#![allow(clippy::needless_range_loop)] // index-based dense linear algebra reads as the paper
use crate::qp::{DenseQp, QpSolution, QpSolver};
use crate::SolverError;
use nalgebra::{DMatrix, DVector};

/// Goldfarb-Idnani dense QP solver.
#[derive(Debug, Clone, Default)]
pub struct GoldfarbIdnani {
    /// Iteration cap (default: `10 (n + m)`).
    pub max_iter: Option<usize>,
}

const EPS: f64 = f64::EPSILON;

/// `sqrt(a^2 + b^2)`: the plain formula inside the range where the squares can neither
/// overflow nor underflow (every Givens rotation of the IDVD QPs; libm's `hypot` showed in
/// profiles), `f64::hypot` outside it.
#[inline]
fn hypot(a: f64, b: f64) -> f64 {
    let m = a.abs().max(b.abs());
    if m > 1e-150 && m < 1e150 {
        (a * a + b * b).sqrt()
    } else {
        a.hypot(b)
    }
}

struct Work {
    n: usize,
    j: DMatrix<f64>,
    r: DMatrix<f64>,
    r_norm: f64,
}

impl Work {
    fn add_constraint(&mut self, d: &mut DVector<f64>, iq: &mut usize) -> bool {
        let n = self.n;
        for jj in ((*iq + 1)..n).rev() {
            let (mut cc, mut ss) = (d[jj - 1], d[jj]);
            let h = hypot(cc, ss);
            if h.abs() < EPS {
                continue;
            }
            d[jj] = 0.0;
            ss /= h;
            cc /= h;
            if cc < 0.0 {
                cc = -cc;
                ss = -ss;
                d[jj - 1] = -h;
            } else {
                d[jj - 1] = h;
            }
            let xny = ss / (1.0 + cc);
            // columns jj - 1 and jj of the column-major J, side by side
            let (c1, c2) = self.j.as_mut_slice()[(jj - 1) * n..(jj + 1) * n].split_at_mut(n);
            for (a, b) in c1.iter_mut().zip(c2.iter_mut()) {
                let (t1, t2) = (*a, *b);
                *a = t1 * cc + t2 * ss;
                *b = xny * (t1 + *a) - t2;
            }
        }
        *iq += 1;
        for i in 0..*iq {
            self.r[(i, *iq - 1)] = d[i];
        }
        if d[*iq - 1].abs() <= EPS * self.r_norm {
            return false;
        }
        self.r_norm = self.r_norm.max(d[*iq - 1].abs());
        true
    }

    fn delete_constraint(&mut self, a: &mut [isize], u: &mut [f64], iq: &mut usize, l: isize) {
        let n = self.n;
        let Some(qq) = (0..*iq).find(|&i| a[i] == l) else {
            return;
        };
        for i in qq..(*iq - 1) {
            a[i] = a[i + 1];
            u[i] = u[i + 1];
            for jj in 0..n {
                self.r[(jj, i)] = self.r[(jj, i + 1)];
            }
        }
        a[*iq - 1] = a[*iq];
        u[*iq - 1] = u[*iq];
        a[*iq] = -1;
        u[*iq] = 0.0;
        for jj in 0..*iq {
            self.r[(jj, *iq - 1)] = 0.0;
        }
        *iq -= 1;
        if *iq == 0 {
            return;
        }
        for jj in qq..*iq {
            let (mut cc, mut ss) = (self.r[(jj, jj)], self.r[(jj + 1, jj)]);
            let h = hypot(cc, ss);
            if h.abs() < EPS {
                continue;
            }
            cc /= h;
            ss /= h;
            self.r[(jj + 1, jj)] = 0.0;
            if cc < 0.0 {
                self.r[(jj, jj)] = -h;
                cc = -cc;
                ss = -ss;
            } else {
                self.r[(jj, jj)] = h;
            }
            let xny = ss / (1.0 + cc);
            for k in (jj + 1)..*iq {
                let t1 = self.r[(jj, k)];
                let t2 = self.r[(jj + 1, k)];
                self.r[(jj, k)] = t1 * cc + t2 * ss;
                self.r[(jj + 1, k)] = xny * (t1 + self.r[(jj, k)]) - t2;
            }
            let (c1, c2) = self.j.as_mut_slice()[jj * n..(jj + 2) * n].split_at_mut(n);
            for (a, b) in c1.iter_mut().zip(c2.iter_mut()) {
                let (t1, t2) = (*a, *b);
                *a = t1 * cc + t2 * ss;
                *b = xny * (*a + t1) - t2;
            }
        }
    }

    /// `d = J' np`, `z = J2 d2`, `r = R^{-1} d1`.
    fn directions(
        &self,
        np: &[f64],
        iq: usize,
        d: &mut DVector<f64>,
        z: &mut DVector<f64>,
        r: &mut [f64],
    ) {
        let n = self.n;
        for (i, col) in self.j.as_slice().chunks_exact(n).enumerate() {
            d[i] = col.iter().zip(np).map(|(a, b)| a * b).sum();
        }
        // z = sum over the inactive columns of J, column by column (contiguous)
        z.fill(0.0);
        for (k, col) in self.j.as_slice().chunks_exact(n).enumerate().skip(iq) {
            let dk = d[k];
            for (zi, &c) in z.as_mut_slice().iter_mut().zip(col) {
                *zi += c * dk;
            }
        }
        for i in (0..iq).rev() {
            let mut s = d[i];
            for k in (i + 1)..iq {
                s -= self.r[(i, k)] * r[k];
            }
            r[i] = s / self.r[(i, i)];
        }
    }
}

impl QpSolver for GoldfarbIdnani {
    fn name(&self) -> &'static str {
        "goldfarb-idnani"
    }

    fn solve(&mut self, qp: &DenseQp) -> Result<QpSolution, SolverError> {
        self.solve_hinted(qp, &[])
    }

    /// The dual method may add any violated constraint (each full step raises the dual
    /// objective); it takes the most violated of the `likely` rows while one is violated,
    /// then the most violated of all. Rows likely active enter first, so fewer rows enter
    /// only to be dropped again when the active set changes little between SQP iterations.
    fn solve_hinted(&mut self, qp: &DenseQp, likely: &[bool]) -> Result<QpSolution, SolverError> {
        qp.check()?;
        let n = qp.n();
        let me = qp.a_eq.nrows();
        let mi = qp.a_in.nrows();
        let max_iter = self.max_iter.unwrap_or(10 * (n + me + mi) + 50);
        if qp
            .g
            .as_slice()
            .iter()
            .chain(qp.c.as_slice())
            .chain(qp.a_eq.as_slice())
            .chain(qp.a_in.as_slice())
            .any(|v| !v.is_finite())
        {
            return Err(SolverError::NotFinite("QP data"));
        }
        let Some(chol) = qp.g.clone().cholesky() else {
            return Err(SolverError::NotPositiveDefinite);
        };
        // J = L^{-T}: the upper triangular solve L^T J = I
        let j = chol
            .l()
            .transpose()
            .solve_upper_triangular(&DMatrix::identity(n, n))
            .ok_or(SolverError::NotPositiveDefinite)?;
        let mut w = Work {
            n,
            j,
            r: DMatrix::zeros(n, n),
            r_norm: 1.0,
        };
        // unconstrained minimum
        let mut x = -chol.solve(&qp.c);
        let mut f = 0.5 * qp.c.dot(&x);
        let total = me + mi;
        let mut a = vec![-1isize; n + 1];
        let mut u = vec![0.0; n + 1];
        let mut r = vec![0.0; n + 1];
        let mut d = DVector::zeros(n);
        let mut z = DVector::zeros(n);
        let mut iq = 0usize;
        let mut iters = 0usize;
        // the constraint rows as contiguous columns (column-major storage)
        let a_eq_t = qp.a_eq.transpose();
        let a_in_t = qp.a_in.transpose();
        let row = |k: usize| -> &[f64] {
            let (m, k) = if k < me {
                (&a_eq_t, k)
            } else {
                (&a_in_t, k - me)
            };
            &m.as_slice()[k * n..(k + 1) * n]
        };
        let row_norm: Vec<f64> = (0..mi)
            .map(|i| row(me + i).iter().fold(0.0f64, |m, v| m.max(v.abs())))
            .collect();
        let mut slacks = DVector::zeros(mi);
        // equality constraints: a' x - b = 0, added one by one
        for i in 0..me {
            let np = row(i);
            w.directions(np, iq, &mut d, &mut z, &mut r);
            let znp: f64 = z.as_slice().iter().zip(np).map(|(a, b)| a * b).sum();
            let viol = np.iter().zip(x.as_slice()).map(|(a, b)| a * b).sum::<f64>() - qp.b_eq[i];
            let t2 = if znp.abs() > EPS { -viol / znp } else { 0.0 };
            x.axpy(t2, &z, 1.0);
            u[iq] = t2;
            for k in 0..iq {
                u[k] -= t2 * r[k];
            }
            f += 0.5 * t2 * t2 * znp;
            a[iq] = i as isize;
            if !w.add_constraint(&mut d, &mut iq) {
                return Err(SolverError::QpFailed(
                    "equality constraints are linearly dependent".into(),
                ));
            }
        }
        let mut active = vec![false; mi];
        let mut excluded = vec![false; mi];
        let slack = |x: &DVector<f64>, i: usize| -> f64 {
            row(me + i)
                .iter()
                .zip(x.as_slice())
                .map(|(a, b)| a * b)
                .sum::<f64>()
                - qp.b_in[i]
        };
        'outer: loop {
            iters += 1;
            if iters > max_iter {
                return Err(SolverError::QpFailed(format!(
                    "more than {max_iter} iterations"
                )));
            }
            // a row counts as violated beyond round-off of its own terms
            let xn = x.amax();
            let viol_tol = |i: usize| 1e-13 * (1.0 + qp.b_in[i].abs() + row_norm[i] * xn);
            // every slack in one matrix-vector product (the rows of a column-major matrix
            // are strided: one pass instead of a dot product per row and test)
            slacks.copy_from(&qp.b_in);
            slacks.gemv(1.0, &qp.a_in, &x, -1.0);
            if (0..mi).all(|i| slacks[i] >= -viol_tol(i)) {
                break;
            }
            excluded.iter_mut().for_each(|e| *e = false);
            {
                // step 2: most violated constraint not active and not excluded
                let mut ip = None;
                for preferred in [true, false] {
                    let mut ss = 0.0;
                    for i in 0..mi {
                        let si = slacks[i];
                        if (!preferred || likely.get(i).copied().unwrap_or(false))
                            && !active[i]
                            && !excluded[i]
                            && si < ss
                            && si < -viol_tol(i)
                        {
                            ss = si;
                            ip = Some(i);
                        }
                    }
                    if ip.is_some() {
                        break;
                    }
                }
                let Some(ip) = ip else { break 'outer };
                let np = row(me + ip);
                u[iq] = 0.0;
                a[iq] = (me + ip) as isize;
                loop {
                    iters += 1;
                    if iters > max_iter {
                        return Err(SolverError::QpFailed(format!(
                            "more than {max_iter} iterations"
                        )));
                    }
                    w.directions(np, iq, &mut d, &mut z, &mut r);
                    // partial step: largest dual step keeping active inequality multipliers >= 0
                    let mut t1 = f64::INFINITY;
                    let mut lq: isize = -1;
                    for k in me..iq {
                        if r[k] > 0.0 && u[k] / r[k] < t1 {
                            t1 = u[k] / r[k];
                            lq = a[k];
                        }
                    }
                    let znp: f64 = z.as_slice().iter().zip(np).map(|(a, b)| a * b).sum();
                    let zz = z.norm_squared();
                    let sp = slack(&x, ip);
                    let t2 = if zz > EPS { -sp / znp } else { f64::INFINITY };
                    let t2 = if t2 < 0.0 { f64::INFINITY } else { t2 };
                    let t = t1.min(t2);
                    if !t.is_finite() {
                        return Err(SolverError::QpInfeasible);
                    }
                    if !t2.is_finite() {
                        // step in dual space only
                        for k in 0..iq {
                            u[k] -= t * r[k];
                        }
                        u[iq] += t;
                        active[(lq as usize) - me] = false;
                        w.delete_constraint(&mut a, &mut u, &mut iq, lq);
                        a[iq] = (me + ip) as isize;
                        continue;
                    }
                    x.axpy(t, &z, 1.0);
                    f += t * znp * (0.5 * t + u[iq]);
                    for k in 0..iq {
                        u[k] -= t * r[k];
                    }
                    u[iq] += t;
                    if (t - t2).abs() <= EPS * t2.max(1.0) || t == t2 {
                        // full step: add ip
                        if !w.add_constraint(&mut d, &mut iq) {
                            // linearly dependent: exclude it and restore
                            excluded[ip] = true;
                            // rebuild from scratch without the dependent row
                            return self.resolve_with_exclusion(qp, &excluded);
                        }
                        active[ip] = true;
                        continue 'outer;
                    }
                    // partial step: drop lq and retry ip
                    active[(lq as usize) - me] = false;
                    w.delete_constraint(&mut a, &mut u, &mut iq, lq);
                    a[iq] = (me + ip) as isize;
                }
            }
        }
        let mut y_eq = DVector::zeros(me);
        let mut y_in = DVector::zeros(mi);
        for k in 0..iq {
            let idx = a[k] as usize;
            if idx < me {
                y_eq[idx] = u[k];
            } else {
                y_in[idx - me] = u[k];
            }
        }
        let _ = total;
        Ok(QpSolution {
            x,
            y_eq,
            y_in,
            objective: f,
            iterations: iters,
        })
    }
}

impl GoldfarbIdnani {
    /// Rare path: a constraint that is linearly dependent on the active set was met; solve
    /// again without the excluded rows and check them afterwards.
    fn resolve_with_exclusion(
        &mut self,
        qp: &DenseQp,
        excluded: &[bool],
    ) -> Result<QpSolution, SolverError> {
        let keep: Vec<usize> = (0..qp.a_in.nrows()).filter(|&i| !excluded[i]).collect();
        if keep.len() == qp.a_in.nrows() {
            return Err(SolverError::QpFailed("degenerate active set".into()));
        }
        let sub = DenseQp {
            g: qp.g.clone(),
            c: qp.c.clone(),
            a_eq: qp.a_eq.clone(),
            b_eq: qp.b_eq.clone(),
            a_in: qp.a_in.select_rows(keep.iter()),
            b_in: DVector::from_iterator(keep.len(), keep.iter().map(|&i| qp.b_in[i])),
        };
        let sol = self.solve(&sub)?;
        for i in 0..qp.a_in.nrows() {
            if excluded[i] {
                let s = qp
                    .a_in
                    .row(i)
                    .iter()
                    .zip(sol.x.iter())
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    - qp.b_in[i];
                if s < -1e-9 * (1.0 + qp.b_in[i].abs()) {
                    return Err(SolverError::QpInfeasible);
                }
            }
        }
        let mut y_in = DVector::zeros(qp.a_in.nrows());
        for (k, &i) in keep.iter().enumerate() {
            y_in[i] = sol.y_in[k];
        }
        Ok(QpSolution { y_in, ..sol })
    }
}
