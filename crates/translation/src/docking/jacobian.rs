//! The docking's hand-written Jacobian ([`SlackJacobian`]), by the chain rule through the
//! curves' jets at each point.
//!
//! Forward-mode duals over all the NLP's variables (33 at order 7 in the port mode) would
//! carry every derivative component through every quaternion product of the attitude
//! curve. Here duals over the NLP's variables stop at the curves, once per Jacobian: the
//! attitude factors' `d omega / dx` (through the boundary matching and the
//! `t_f`-dependent end state) and the position polynomial's coefficients. At each point a
//! row is a linear functional of the changes of the attitude jet `[q, q', q'']`, the
//! position jet `[r, r', r'']`, the speed law and the time:
//!
//! * the slacks' derivatives with respect to the body force `F_b`, the torque `T` and the
//!   position `r` come from duals through [`DockingProblem`]'s own slack values;
//! * the torque's covector on the attitude jet and its law derivatives are
//!   [`TorqueTangent`]'s (Eqs. 21-23 corrected);
//! * the body force `F_b = R(q)^T F` (with `F = R_f(t) F_cw` under `frame_rotation`,
//!   `F_cw = m (a - K_r r - K_v v)`, `v = lambda r'`, `a = lambda^2 r'' + lambda lambda' r'`,
//!   the drift `K_r r + K_v v` linear) has, for axis `i` with `w_i = m R_f^T R(q) e_i`:
//!   `dF_b,i = <-2 F q e_i, dq>` (quaternion products of the pure `F` and `e_i`, from
//!   `d vec(q* F q) = vec(dq* F q + q* F dq)`), `w_i . (-K_r dr + (lambda lambda' - lambda
//!   K_v) dr' + lambda^2 dr'')`, `w_i . (2 lambda r'' + lambda' r' - K_v r') dlambda`,
//!   `w_i . lambda r' dlambda'` and, with the frame turning at `n` about z,
//!   `(R(q) e_i) . (n z x F) dt`.
//!
//! The attitude covector is pulled back to the factors in reverse mode
//! ([`Tangent::pullback`]) and chained with `d omega / dx`. Tested against forward-mode
//! duals through the generic model.
use super::model::DockingProblem;
use crate::PolynomialCurve;
use attitude::curve_tangent::{Jet2, Scratch, Tangent, TorqueTangent};
use attitude::Quat;
use flatness_core::problem::{effective_duals, FlatProblem, SlackJacobian};
use flatness_core::{CoreError, Quadratic};
use nalgebra::{Const, Matrix3, Vector3, U1};
use num_dual::{Derivative, DualSVec64};

/// One decision vector's derivatives: the attitude factors in `f64` with
/// `d omega / d(effective variables)`, the position polynomial's power-basis coefficients
/// with theirs, and the speed law (whose coefficients are the last three effective
/// variables).
pub struct DockingTangent<const N: usize> {
    attitude: Tangent,
    domega: Vec<[f64; N]>,
    position: PolynomialCurve<f64, 3>,
    /// `d c_j[i] / d(effective variables)` of the position's coefficients.
    dcoeffs: Vec<[[f64; N]; 3]>,
    law: Quadratic<f64>,
    /// Free boundary entries: the law's coefficients follow them.
    n_free: usize,
    /// The drift's matrices `(K_r, K_v)`.
    drift: (Matrix3<f64>, Matrix3<f64>),
    scratch: Scratch,
    pulled: Vec<f64>,
    /// The slacks with duals over `(r, F_b, T)`.
    slacks: Vec<DualSVec64<9>>,
}

fn seed<const N: usize>(v: f64, i: usize) -> DualSVec64<N> {
    DualSVec64::<N>::new(v, Derivative::derivative_generic(Const::<N>, U1, i))
}

fn eps<const N: usize>(d: &DualSVec64<N>) -> [f64; N] {
    let e = d.eps.unwrap_generic(Const::<N>, U1);
    std::array::from_fn(|k| e[k])
}

/// `acc += a * b`.
fn axpy<const N: usize>(acc: &mut [f64; N], a: f64, b: &[f64; N]) {
    if a != 0.0 {
        for (o, &v) in acc.iter_mut().zip(b) {
            *o += a * v;
        }
    }
}

/// The body force's linearisation at one point (see the module docs).
struct ForceTangent {
    /// `-2 F q e_i`: axis `i`'s covector on `q`.
    dq: [Quat<f64>; 3],
    /// `w_i = m R_f^T R(q) e_i`.
    w: [Vector3<f64>; 3],
    /// `(R(q) e_i) . (n z x F)`: the derivative with respect to the time.
    dt: [f64; 3],
}

impl SlackJacobian for DockingProblem {
    type Tangent<const N: usize> = DockingTangent<N>;

    fn tangent<const N: usize>(
        &self,
        boundary: &[f64],
        free: &[usize],
        law: &Quadratic<f64>,
    ) -> Result<DockingTangent<N>, CoreError> {
        let (b, q) = effective_duals::<N>(boundary, free, law);
        let nf = free.len();
        let curves = self.curves_of(&b, &q.into())?;
        let omega: Vec<[f64; 3]> = curves
            .attitude
            .omega()
            .iter()
            .map(|w| w.map(|v| v.re))
            .collect();
        let attitude = Tangent::new(curves.attitude.q0().re(), &omega, &self.identity());
        let domega = attitude
            .indices()
            .flat_map(|i| curves.attitude.omega()[i])
            .map(|v| eps(&v))
            .collect();
        let coeffs = curves.position.coefficients();
        let position = PolynomialCurve::new(coeffs.iter().map(|c| c.map(|v| v.re)).collect())?;
        let dcoeffs = coeffs
            .iter()
            .map(|c| std::array::from_fn(|i| eps(&c[i])))
            .collect();
        Ok(DockingTangent {
            attitude,
            domega,
            position,
            dcoeffs,
            law: *law,
            n_free: nf,
            drift: drift_matrices(self),
            scratch: Scratch::default(),
            pulled: Vec::new(),
            slacks: vec![DualSVec64::from(0.0); self.n_series()],
        })
    }

    fn slack_derivatives<const N: usize>(
        &self,
        t: &mut DockingTangent<N>,
        basis: &Vec<[f64; 4]>,
        tau: f64,
        series: &[bool],
        out: &mut [[f64; N]],
    ) {
        let d = self.docking();
        let jet = t.attitude.prepare(basis, &mut t.scratch);
        let p = t.position.jet(tau, 2);
        let (r, r1, r2) = (p.d[0], p.d[1], p.d[2]);
        let lam = t.law.jet(tau);
        let [l, l1, _, _] = lam;
        // the time and its derivatives with respect to the law's coefficients
        let (time, dtime) = if d.frame_rotation {
            let l = &t.law;
            let time = Quadratic {
                c0: seed::<3>(l.c0, 0),
                c1: seed::<3>(l.c1, 1),
                c2: seed::<3>(l.c2, 2),
            }
            .time(DualSVec64::from(tau));
            (time.re, eps(&time))
        } else {
            (0.0, [0.0; 3])
        };
        let (q, _, r_cw, _, f_b, torque) = self.state_of_jets(jet, [r, r1, r2], lam, time);
        // d slack / d(r, F_b, T) through the model's slack values
        let z = |v: f64, i: usize| seed::<9>(v, i);
        self.slack_values(
            std::array::from_fn(|i| z(r_cw[i], i)),
            std::array::from_fn(|i| z(f_b[i], 3 + i)),
            std::array::from_fn(|i| z(torque[i], 6 + i)),
            &mut t.slacks,
        );
        let force = force_tangent(self, q, [r, r1, r2], [l, l1], time);
        let tt = TorqueTangent::new(&d.chaser_body, jet, [l, l1]);
        let dt_law = [tt.along_law([1.0, 0.0]), tt.along_law([0.0, 1.0])];
        let k = t.drift;
        let nf = t.n_free;
        let zero = Quat::new(0.0, 0.0, 0.0, 0.0);
        for (s, o) in out.iter_mut().enumerate() {
            if !series[s] {
                continue;
            }
            let c = eps(&t.slacks[s]);
            let (cr, cf, ct) = (&c[..3], &c[3..6], &c[6..]);
            let mut row = [0.0; N];
            // the attitude jet: force (through q) and torque covectors, pulled back
            let mut cov: Jet2 = [zero; 3];
            for i in 0..3 {
                if cf[i] != 0.0 {
                    cov[0] = cov[0] + force.dq[i] * cf[i];
                }
                if ct[i] != 0.0 {
                    let g = tt.covector(i);
                    for o in 0..3 {
                        cov[o] = cov[o] + g[o] * ct[i];
                    }
                }
            }
            if cov.iter().any(|g| g.norm_sq() != 0.0) {
                t.attitude.pullback(&t.scratch, &cov, &mut t.pulled);
                for (&g, dw) in t.pulled.iter().zip(&t.domega) {
                    axpy(&mut row, g, dw);
                }
            }
            // the position jet
            let mut dr = [
                Vector3::new(cr[0], cr[1], cr[2]),
                Vector3::zeros(),
                Vector3::zeros(),
            ];
            let (mut dl, mut dl1, mut dtf) = (0.0, 0.0, 0.0);
            for i in 0..3 {
                dl += ct[i] * dt_law[0][i];
                dl1 += ct[i] * dt_law[1][i];
                if cf[i] == 0.0 {
                    continue;
                }
                let w = force.w[i] * cf[i];
                dr[0] -= k.0.transpose() * w;
                dr[1] += w * (l * l1) - k.1.transpose() * w * l;
                dr[2] += w * (l * l);
                dl += w.dot(&(r2 * (2.0 * l) + r1 * l1 - k.1 * r1));
                dl1 += w.dot(&(r1 * l));
                dtf += force.dt[i] * cf[i];
            }
            if dr.iter().any(|v| v.norm_squared() != 0.0) {
                // r^(o)(tau) = sum_j j! / (j - o)! tau^(j - o) c_j
                let mut power = [1.0, 0.0, 0.0];
                for (j, dc) in t.dcoeffs.iter().enumerate() {
                    let jf = j as f64;
                    let b = [power[0], jf * power[1], jf * (jf - 1.0) * power[2]];
                    for (i, dci) in dc.iter().enumerate() {
                        axpy(
                            &mut row,
                            b[0] * dr[0][i] + b[1] * dr[1][i] + b[2] * dr[2][i],
                            dci,
                        );
                    }
                    // tau^j, tau^(j-1), tau^(j-2) of the next j
                    power = [power[0] * tau, power[0], power[1]];
                }
            }
            // the law: lambda = c0 + c1 tau + c2 tau^2, lambda' = c1 + 2 c2 tau
            let dlam = [[1.0, tau, tau * tau], [0.0, 1.0, 2.0 * tau]];
            for c in 0..3 {
                row[nf + c] += dl * dlam[0][c] + dl1 * dlam[1][c] + dtf * dtime[c];
            }
            *o = row;
        }
    }
}

/// The drift's matrices `(K_r, K_v)`: the drift is linear in `(r, v)`.
fn drift_matrices(p: &DockingProblem) -> (Matrix3<f64>, Matrix3<f64>) {
    let dynamics = p.docking().dynamics();
    let z = Vector3::zeros();
    let kr = Matrix3::from_fn(|i, j| dynamics.drift(&Vector3::ith(j, 1.0), &z)[i]);
    let kv = Matrix3::from_fn(|i, j| dynamics.drift(&z, &Vector3::ith(j, 1.0))[i]);
    (kr, kv)
}

/// The body force's linearisation at the attitude `q`, the position jet, the law
/// `[lambda, lambda']` and the time. (`F` is formed again from the jets, as in
/// [`DockingProblem::state`], rather than turned back from `F_b`: the two differ by
/// round-off, which the multi-start plans are sensitive to.)
fn force_tangent(
    p: &DockingProblem,
    q: Quat<f64>,
    rj: [Vector3<f64>; 3],
    lam: [f64; 2],
    time: f64,
) -> ForceTangent {
    let d = p.docking();
    let [l, l1] = lam;
    let v = rj[1] * l;
    let a = rj[2] * (l * l) + rj[1] * (l * l1);
    let f_cw = (a - d.dynamics().drift(&rj[0], &v)) * d.mass;
    let frame = p.frame_at(time);
    let f = frame.rotate([f_cw[0], f_cw[1], f_cw[2]]);
    let fq = Quat::pure(f) * q;
    let axis = |i: usize| {
        let mut e = [0.0; 3];
        e[i] = 1.0;
        e
    };
    let n = d.mean_motion;
    ForceTangent {
        dq: std::array::from_fn(|i| fq * Quat::pure(axis(i)) * -2.0),
        w: std::array::from_fn(|i| {
            let w = frame.conj().rotate(q.rotate(axis(i)));
            Vector3::new(w[0], w[1], w[2]) * d.mass
        }),
        dt: std::array::from_fn(|i| {
            if d.frame_rotation {
                let re = q.rotate(axis(i));
                // n z x F
                re[0] * (-n * f[1]) + re[1] * (n * f[0])
            } else {
                0.0
            }
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Docking, DockingMode};
    use super::*;
    use flatness_core::trajectory::linspace;
    use flatness_core::SpeedLawKind;
    use nalgebra::DMatrix;
    use solvers::idvd::{HandWritten, IdvdNlp, Layout, MovingRow, Objective};
    use solvers::{Jacobian, Nlp};

    /// The hand-written Jacobian equals forward-mode duals through the generic model on
    /// every row (force, torque, keep-out, moving and law rows), in both modes, with and
    /// without the frame rotation and a start at rest, at orders 5 and 7.
    #[test]
    fn jacobian_equals_duals_through_the_model() {
        let q_dock = Quat::new(0.0, 0.0, 1.0, 0.0);
        for (order, port, rotation, spinning) in [
            (5, false, false, false),
            (5, true, true, true),
            (7, true, false, false),
            (7, false, true, true),
        ] {
            let mut d = Docking::literature(if port {
                DockingMode::Port { q_dock }
            } else {
                DockingMode::Full { q_dock }
            });
            d.frame_rotation = rotation;
            if spinning {
                d.w0 = [0.01, -0.02, 0.005];
                d.v0 = [0.01, 0.0, -0.02];
            }
            let p = DockingProblem::new(&d, order, 600.0).unwrap();
            let layout = Layout::new(p.boundary_len(), SpeedLawKind::Eq20, &[]).unwrap();
            let (nb, nf) = (layout.boundary_len(), layout.free().len());
            let h = p.hints();
            let x: Vec<f64> = layout
                .free()
                .iter()
                .enumerate()
                .map(|(k, &i)| {
                    let wave = (1.7 * k as f64).sin();
                    if i < nb {
                        0.3 * h.boundary_scale[i] * wave
                    } else {
                        h.speed * (1.0 + 0.1 * wave)
                    }
                })
                .collect();
            let taus = linspace(17);
            let moving: Vec<MovingRow> = (0..p.n_series())
                .map(|series| MovingRow {
                    a: 0.05 * series as f64,
                    b: 0.05 * series as f64 + 0.2,
                    series,
                })
                .collect();
            let hand = HandWritten(&p);
            let mut nlp =
                IdvdNlp::new(&hand, &layout, Objective::Time, taus).with_moving_rows(moving);
            let m = nlp.dims().m_in;
            let rows: Vec<usize> = (0..m).collect();
            let (mut je, mut j, mut jr) = (
                DMatrix::zeros(0, nf),
                DMatrix::zeros(m, nf),
                DMatrix::zeros(m, nf),
            );
            let mut c = vec![0.0; m];
            nlp.eval(&x, &mut [], &mut c).unwrap();
            nlp.jacobian(&x, &rows, &mut je, &mut j).unwrap();
            nlp.jacobian_with_duals(&x, &rows, &mut jr).unwrap();
            // (relative to the row, with a floor from the column for entries that are zero
            // but for round-off, as the keep-out row at the docked end in full mode)
            let col: Vec<f64> = (0..nf)
                .map(|k| (0..m).map(|r| jr[(r, k)].abs()).fold(0.0, f64::max))
                .collect();
            for r in 0..m {
                let scale = (0..nf).map(|k| jr[(r, k)].abs()).fold(0.0, f64::max);
                for k in 0..nf {
                    assert!(
                        (j[(r, k)] - jr[(r, k)]).abs() <= 1e-9 * scale + 1e-12 * col[k],
                        "order {order} port {port} rotation {rotation} row {r} col {k}: {} vs {}",
                        j[(r, k)],
                        jr[(r, k)]
                    );
                }
            }
            // a working set of single rows: the same as the full Jacobian's
            let some: Vec<usize> = (0..m).filter(|r| r % 5 == 2).collect();
            let mut js = DMatrix::zeros(some.len(), nf);
            nlp.jacobian(&x, &some, &mut je, &mut js).unwrap();
            for (i, &r) in some.iter().enumerate() {
                for k in 0..nf {
                    assert_eq!(js[(i, k)], j[(r, k)], "subset row {r} col {k}");
                }
            }
        }
    }
}
