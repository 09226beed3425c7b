//! The reverse-mode tangent of a [`crate::QuatBezier`]'s jet: `q, q', q''` at one point
//! together with the derivatives of any linear functional of them with respect to the
//! rotation vectors `omega_i` of the factors, in plain `f64` ([`Tangent`]), and the
//! torque's linearisation along the jet ([`TorqueTangent`], Eqs. 21-23 corrected). They are
//! the inner loop of the hand-written Jacobians of the models built on the attitude curve
//! (the slew's torque rows, the docking's force and torque rows).
//!
//! Forward-mode duals over all the NLP's variables carry every derivative component
//! through every quaternion product of the curve, although factor `i` depends on `omega_i`
//! only. Here the jet of the curve of Eq. 7 is the product `q0 * E_1 * ... * E_n` of factor
//! jets `E_i = [E, b1 E W, b2 E W - rho b1^2 E]` (Eqs. 15-16 with the half-angle exp of
//! Eq. 9, errata item 3: `E = exp(b0 omega_i / 2)`, `W = omega_i / 2`,
//! `rho = |omega_i|^2 / 4`; truncated Taylor products, Leibniz rule), so
//! `d jet / d omega_i = P_{i-1} * dE_i * S_{i+1}` with the prefix products `P` and the suffix
//! products `S`. A model's row is a covector on the jet (its derivative with respect to
//! `q, q', q''`, e.g. [`TorqueTangent::covector`]), pulled back through the prefix and suffix to the factors
//! ([`Tangent::pullback`]): 12 quaternion products per factor and row instead of 36 per
//! factor for the three forward directions. The chain to the NLP's variables
//! (`d omega / dx`, from duals through the boundary matching, once per Jacobian) is the
//! model's. Tested against forward-mode duals through the generic curve, and the reverse
//! mode against the forward tangents.
use crate::quaternion::cross;
use crate::{Quat, RigidBody};

/// A jet `[q, q', q'']` in `tau`.
pub type Jet2 = [Quat<f64>; 3];

const ZERO: Quat<f64> = Quat {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 0.0,
};

/// Truncated product of two jets (Leibniz rule to second order).
#[inline]
fn jmul(a: &Jet2, b: &Jet2) -> Jet2 {
    [
        a[0] * b[0],
        a[0] * b[1] + a[1] * b[0],
        a[0] * b[2] + (a[1] * b[1]) * 2.0 + a[2] * b[0],
    ]
}

/// `exp` of a half-angle vector, `[sin|v| v/|v|, cos|v|]`, and its derivatives with respect
/// to `v_c` (series below `|v| = 0.02`, where `(a cos a - sin a) / a^3` cancels).
fn exp_half(v: [f64; 3]) -> (Quat<f64>, [Quat<f64>; 3]) {
    let a2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let a = a2.sqrt();
    let (sin, cos) = a.sin_cos();
    // s = sin(a) / a, t = s'(a) / a
    let (s, t) = if a < 0.02 {
        (
            1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0)),
            -1.0 / 3.0 + a2 / 30.0 - a2 * a2 / 840.0 + a2 * a2 * a2 / 45360.0,
        )
    } else {
        (sin / a, (a * cos - sin) / (a2 * a))
    };
    let e = Quat::new(s * v[0], s * v[1], s * v[2], cos);
    let d = std::array::from_fn(|c| {
        let mut q = Quat::new(t * v[c] * v[0], t * v[c] * v[1], t * v[c] * v[2], -s * v[c]);
        match c {
            0 => q.x += s,
            1 => q.y += s,
            _ => q.z += s,
        }
        q
    });
    (e, d)
}

/// The `f64` factors of a curve (those not structurally the identity).
pub struct Tangent {
    q0: Quat<f64>,
    /// `(index in the curve, omega_i)`.
    factors: Vec<(usize, [f64; 3])>,
}

/// Reused per-point storage of [`Tangent::prepare`] for [`Tangent::pullback`].
#[derive(Default)]
pub struct Scratch {
    factor: Vec<Jet2>,
    dfactor: Vec<[Jet2; 3]>,
    prefix: Vec<Jet2>,
    suffix: Vec<Jet2>,
}

impl Tangent {
    /// Factors `omega` (curve order), skipping those flagged in `identity`.
    pub fn new(q0: Quat<f64>, omega: &[[f64; 3]], identity: &[bool]) -> Self {
        let factors = omega
            .iter()
            .enumerate()
            .filter(|(i, _)| !identity.get(*i).copied().unwrap_or(false))
            .map(|(i, &w)| (i, w))
            .collect();
        Self { q0, factors }
    }

    /// Curve indices of the kept factors, in the order of [`Tangent::pullback`]'s output.
    pub fn indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.factors.iter().map(|f| f.0)
    }

    /// `[q, q', q'']` at the point with cumulative basis `basis`; keeps the factor jets,
    /// their derivatives and the prefix and suffix products in `s` for
    /// [`Tangent::pullback`].
    pub fn prepare(&self, basis: &[[f64; 4]], s: &mut Scratch) -> Jet2 {
        let nf = self.factors.len();
        s.factor.clear();
        s.dfactor.clear();
        for &(index, w) in &self.factors {
            let [b0, b1, b2, _] = basis[index];
            let half = 0.5 * b0;
            let (e, de_v) = exp_half([w[0] * half, w[1] * half, w[2] * half]);
            let ww = Quat::pure([0.5 * w[0], 0.5 * w[1], 0.5 * w[2]]);
            let rho = 0.25 * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            let ew = e * ww;
            s.factor.push([e, ew * b1, ew * b2 - e * (rho * b1 * b1)]);
            s.dfactor.push(std::array::from_fn(|c| {
                let de = de_v[c] * half;
                let mut unit = ZERO;
                match c {
                    0 => unit.x = 0.5,
                    1 => unit.y = 0.5,
                    _ => unit.z = 0.5,
                }
                let dew = de * ww + e * unit;
                [
                    de,
                    dew * b1,
                    dew * b2 - (e * (0.5 * w[c]) + de * rho) * (b1 * b1),
                ]
            }));
        }
        // (the first prefix is the constant q0 and the last suffix the identity: their
        // products skip the zero derivative terms)
        s.prefix.clear();
        s.prefix.push([self.q0, ZERO, ZERO]);
        for f in 0..nf {
            let next = if f == 0 {
                let q0 = self.q0;
                s.factor[0].map(|x| q0 * x)
            } else {
                jmul(&s.prefix[f], &s.factor[f])
            };
            s.prefix.push(next);
        }
        s.suffix.clear();
        s.suffix.resize(nf + 1, [ZERO; 3]);
        s.suffix[nf] = [Quat::identity(), ZERO, ZERO];
        for f in (0..nf).rev() {
            s.suffix[f] = if f + 1 == nf {
                s.factor[f]
            } else {
                jmul(&s.factor[f], &s.suffix[f + 1])
            };
        }
        s.prefix[nf]
    }

    /// Reverse mode through the jet product: with a covector `cov` on `[q, q', q'']` (a
    /// linear functional `sum_o <cov_o, d q^(o)>`, e.g. one torque component's linearisation,
    /// [`TorqueTangent::covector`]), `out[3 f + c]` is its derivative with respect to
    /// component `c` of the `f`-th kept factor at the point of the last [`Tangent::prepare`].
    ///
    /// `<g, P D S> = <P* g S*, D>` for quaternions (`<a, b>` the 4-vector dot), so on jets
    /// of derivatives (Leibniz: `(P D S)_o = sum o! / (a! b! e!) P_a D_b S_e`)
    /// `sum_o <g_o, (P D S)_o> = sum_b <K_b, D_b>` with `L_j = sum_a C(a+j, a) P_a* g_(a+j)`
    /// and `K_b = sum_e C(b+e, b) L_(b+e) S_e*`: 12 quaternion products per factor and
    /// functional, against 36 for the three forward directions of a factor.
    pub fn pullback(&self, s: &Scratch, cov: &Jet2, out: &mut Vec<f64>) {
        let nf = self.factors.len();
        out.clear();
        for f in 0..nf {
            let p = &s.prefix[f];
            let l = if f == 0 {
                cov.map(|g| p[0].conj() * g)
            } else {
                let pc = p.map(|x| x.conj());
                [
                    pc[0] * cov[0] + pc[1] * cov[1] + pc[2] * cov[2],
                    pc[0] * cov[1] + (pc[1] * cov[2]) * 2.0,
                    pc[0] * cov[2],
                ]
            };
            let k = if f + 1 == nf {
                l
            } else {
                let sc = s.suffix[f + 1].map(|x| x.conj());
                [
                    l[0] * sc[0] + l[1] * sc[1] + l[2] * sc[2],
                    l[1] * sc[0] + (l[2] * sc[1]) * 2.0,
                    l[2] * sc[0],
                ]
            };
            for d in &s.dfactor[f] {
                out.push(k[0].dot(&d[0]) + k[1].dot(&d[1]) + k[2].dot(&d[2]));
            }
        }
    }

    /// The jet at the point and in `g[3 f + c]` its derivative with respect to component `c`
    /// of the `f`-th kept factor (forward mode: `P_(i-1) dE_i S_(i+1)`; the reference for
    /// [`Tangent::pullback`]).
    #[cfg(test)]
    pub fn jet2(&self, basis: &[[f64; 4]], g: &mut Vec<Jet2>, s: &mut Scratch) -> Jet2 {
        let jet = self.prepare(basis, s);
        let nf = self.factors.len();
        g.clear();
        for f in 0..nf {
            for c in 0..3 {
                let d = &s.dfactor[f][c];
                let right = if f + 1 == nf {
                    *d
                } else {
                    jmul(d, &s.suffix[f + 1])
                };
                g.push(if f == 0 {
                    right.map(|x| self.q0 * x)
                } else {
                    jmul(&s.prefix[f], &right)
                });
            }
        }
        jet
    }
}

/// The torque of a `tau`-jet and speed law `[lambda, lambda']` (as
/// `torque_of_jet`: `omega = 2 lambda vec(q* q')`,
/// `alpha = 2 vec(q* (lambda^2 q'' + lambda lambda' q'))`, `T = I alpha + omega x I omega`),
/// prepared for directional derivatives.
pub struct TorqueTangent<'a> {
    body: &'a RigidBody,
    jet: Jet2,
    lam: [f64; 2],
    a: [f64; 3],
    b: [f64; 3],
    omega: [f64; 3],
    i_omega: [f64; 3],
}

fn vec_mul(p: Quat<f64>, q: Quat<f64>) -> [f64; 3] {
    (p * q).vec()
}

impl<'a> TorqueTangent<'a> {
    /// The linearisation point.
    pub fn new(body: &'a RigidBody, jet: Jet2, lam: [f64; 2]) -> Self {
        let qc = jet[0].conj();
        let a = vec_mul(qc, jet[1]);
        let b = vec_mul(qc, jet[2]);
        let omega = a.map(|v| 2.0 * lam[0] * v);
        Self {
            body,
            jet,
            lam,
            a,
            b,
            omega,
            i_omega: body.apply(omega),
        }
    }

    /// The torque (the linearisation point's value; the NLP takes values from the faster
    /// [`crate::prepared::PreparedCurve`]).
    #[cfg(test)]
    pub fn torque(&self) -> [f64; 3] {
        let [l, l1] = self.lam;
        let alpha: [f64; 3] =
            std::array::from_fn(|k| 2.0 * (l * l * self.b[k] + l * l1 * self.a[k]));
        self.body.torque(self.omega, alpha)
    }

    /// Derivative of the torque along `(d jet, d lambda, d lambda')` (forward mode; the
    /// reference for [`TorqueTangent::covector`]).
    #[cfg(test)]
    pub fn along(&self, dj: &Jet2, dl: [f64; 2]) -> [f64; 3] {
        let [l, l1] = self.lam;
        let qc = self.jet[0].conj();
        let dqc = dj[0].conj();
        let da: [f64; 3] =
            std::array::from_fn(|k| vec_mul(dqc, self.jet[1])[k] + vec_mul(qc, dj[1])[k]);
        let (x1, x2) = (vec_mul(dqc, self.jet[2]), vec_mul(qc, dj[2]));
        let db: [f64; 3] = std::array::from_fn(|k| x1[k] + x2[k]);
        self.combine(da, db, dl, l, l1)
    }

    /// Torque component `axis`'s derivative with respect to the jet at a fixed speed law, as
    /// a covector `[g0, g1, g2]`: `dT_axis = sum_o <g_o, d q^(o)>`. With `a = vec(q* q')`,
    /// `b = vec(q* q'')`: `dT = M_a da + M_b db`, `M_b = 2 lambda^2 I`,
    /// `M_a = 2 lambda lambda' I + 2 lambda ([omega]x I - [I omega]x)` (the `combine` of the
    /// tests' forward-mode `along` written as matrices); for a pure `U = [u, 0]`,
    /// `<u, vec(p* x)> = <-x U, p>` and `<u, vec(q* y)> = <q U, y>`, so with `U_a, U_b` the
    /// rows `axis` of `M_a, M_b`: `g0 = -q' U_a - q'' U_b`, `g1 = q U_a`, `g2 = q U_b`.
    pub fn covector(&self, axis: usize) -> Jet2 {
        let [l, l1] = self.lam;
        let inertia = self.body.inertia();
        // row `axis` of [omega]x I - [I omega]x
        let (w, iw) = (self.omega, self.i_omega);
        let (i1, i2) = ((axis + 1) % 3, (axis + 2) % 3);
        let mut ma: [f64; 3] =
            std::array::from_fn(|c| w[i1] * inertia[i2][c] - w[i2] * inertia[i1][c]);
        ma[i1] += iw[i2];
        ma[i2] -= iw[i1];
        let ma: [f64; 3] =
            std::array::from_fn(|c| 2.0 * l * l1 * inertia[axis][c] + 2.0 * l * ma[c]);
        let mb: [f64; 3] = std::array::from_fn(|c| 2.0 * l * l * inertia[axis][c]);
        let (ua, ub) = (Quat::pure(ma), Quat::pure(mb));
        let [q, q1, q2] = self.jet;
        [-(q1 * ua) - q2 * ub, q * ua, q * ub]
    }

    /// Derivative along a change of the speed law only.
    pub fn along_law(&self, dl: [f64; 2]) -> [f64; 3] {
        let [l, l1] = self.lam;
        self.combine([0.0; 3], [0.0; 3], dl, l, l1)
    }

    fn combine(&self, da: [f64; 3], db: [f64; 3], dl: [f64; 2], l: f64, l1: f64) -> [f64; 3] {
        let (a, b) = (self.a, self.b);
        let domega: [f64; 3] = std::array::from_fn(|k| 2.0 * (dl[0] * a[k] + l * da[k]));
        let dalpha: [f64; 3] = std::array::from_fn(|k| {
            2.0 * (2.0 * l * dl[0] * b[k]
                + l * l * db[k]
                + (dl[0] * l1 + l * dl[1]) * a[k]
                + l * l1 * da[k])
        });
        let ida = self.body.apply(dalpha);
        let c1 = cross(domega, self.i_omega);
        let c2 = cross(self.omega, self.body.apply(domega));
        std::array::from_fn(|k| ida[k] + c1[k] + c2[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bernstein::cumulative;
    use crate::QuatBezier;
    use flatness_core::time_map::virtual_to_time;
    use flatness_core::Jet;
    use nalgebra::{Const, U1};
    use num_dual::{Derivative, DualSVec64};

    fn omega_of(x: &[DualSVec64<9>]) -> Vec<[DualSVec64<9>; 3]> {
        let z = DualSVec64::<9>::from(0.0);
        vec![
            [z; 3],
            [x[0], x[1], x[2]],
            [x[3] * 1e-9, x[4] * 1e-9, x[5] * 0.0], // a tiny factor: the series branch
            [x[6], x[7], x[8]],
            [z; 3],
        ]
    }

    #[test]
    fn factor_derivatives_match_duals() {
        let vals = [0.3, -0.2, 1.1, 0.7, 0.4, 0.0, -0.5, 0.9, 0.2];
        let x: Vec<DualSVec64<9>> = (0..9)
            .map(|i| DualSVec64::new(vals[i], Derivative::derivative_generic(Const::<9>, U1, i)))
            .collect();
        let q0 = crate::exp_log::exp([0.2, 0.1, -0.3]);
        let wd = omega_of(&x);
        let curve = QuatBezier::new(Quat::from_f64(q0), wd.clone()).unwrap();
        let wf: Vec<[f64; 3]> = wd.iter().map(|w| w.map(|v| v.re)).collect();
        let identity = [true, false, false, false, true];
        let t = Tangent::new(q0, &wf, &identity);
        assert_eq!(t.indices().collect::<Vec<_>>(), vec![1, 2, 3]);
        let (mut g, mut s) = (Vec::new(), Scratch::default());
        for &tau in &[0.0, 0.13, 0.5, 0.97, 1.0] {
            let b = cumulative(5, tau);
            let jet = t.jet2(&b, &mut g, &mut s);
            // reverse mode: a covector pulled back equals it applied to the forward tangents
            let cov = [
                Quat::new(0.3, -1.2, 0.5, 0.8),
                Quat::new(-0.7, 0.1, 2.0, -0.4),
                Quat::new(0.9, 0.6, -0.3, 1.5),
            ];
            let mut back = Vec::new();
            t.pullback(&s, &cov, &mut back);
            assert_eq!(back.len(), g.len());
            for (dir, gd) in g.iter().enumerate() {
                let fwd: f64 = (0..3).map(|o| cov[o].dot(&gd[o])).sum();
                assert!(
                    (back[dir] - fwd).abs() < 1e-13 * (1.0 + fwd.abs()),
                    "tau {tau} direction {dir}: {} vs {fwd}",
                    back[dir]
                );
            }
            let want = curve.jet_with_basis(&b, 2);
            for k in 0..3 {
                let w = want.d[k];
                let v = Quat::new(w.x.re, w.y.re, w.z.re, w.w.re);
                assert!((jet[k] - v).norm_sq().sqrt() < 1e-14, "tau {tau} order {k}");
                // d/dx_j = sum over factor components of g * d omega / dx_j
                for j in 0..9 {
                    let mut d = ZERO;
                    for (f, idx) in t.indices().enumerate() {
                        for c in 0..3 {
                            let dw = wd[idx][c].eps.unwrap_generic(Const::<9>, U1)[j];
                            d = d + g[3 * f + c][k] * dw;
                        }
                    }
                    let e = |v: DualSVec64<9>| v.eps.unwrap_generic(Const::<9>, U1)[j];
                    let dw = Quat::new(e(w.x), e(w.y), e(w.z), e(w.w));
                    assert!(
                        (d - dw).norm_sq().sqrt() < 1e-12,
                        "tau {tau} order {k} var {j}: {d:?} vs {dw:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn torque_linearisation_matches_duals() {
        let body = RigidBody::new([[3.0, 0.1, -0.2], [0.1, 1.0, 0.05], [-0.2, 0.05, 2.0]]).unwrap();
        // a jet and speed law whose 14 numbers are all seeded
        let vals = [
            0.1, -0.3, 0.2, 0.92, 0.4, 0.1, -0.2, 0.3, -0.5, 0.7, 0.2, 0.1, 1.3, -0.4,
        ];
        type D = DualSVec64<14>;
        let x: Vec<D> = (0..14)
            .map(|i| D::new(vals[i], Derivative::derivative_generic(Const::<14>, U1, i)))
            .collect();
        let q = |o: usize| Quat::new(x[o], x[o + 1], x[o + 2], x[o + 3]);
        let y = virtual_to_time(
            &Jet::new(
                [
                    q(0),
                    q(4),
                    q(8),
                    Quat::new(x[0] * 0.0, x[0] * 0.0, x[0] * 0.0, x[0] * 0.0),
                ],
                2,
            ),
            [x[12], x[13], x[0] * 0.0, x[0] * 0.0],
        );
        let r = crate::body_rates(&y);
        let want = body.torque(r.omega, r.alpha);
        let qf = |o: usize| Quat::new(vals[o], vals[o + 1], vals[o + 2], vals[o + 3]);
        let tt = TorqueTangent::new(&body, [qf(0), qf(4), qf(8)], [vals[12], vals[13]]);
        let got = tt.torque();
        for k in 0..3 {
            assert!((got[k] - want[k].re).abs() < 1e-13);
        }
        for j in 0..14 {
            let mut dj = [ZERO; 3];
            let mut dl = [0.0; 2];
            if j < 12 {
                let c = [
                    &mut dj[j / 4].x,
                    &mut dj[j / 4].y,
                    &mut dj[j / 4].z,
                    &mut dj[j / 4].w,
                ];
                *c.into_iter().nth(j % 4).unwrap() = 1.0;
            } else {
                dl[j - 12] = 1.0;
            }
            let d = if j < 12 {
                tt.along(&dj, dl)
            } else {
                tt.along_law(dl)
            };
            if j < 12 {
                for k in 0..3 {
                    let cov = tt.covector(k);
                    let back: f64 = (0..3).map(|o| cov[o].dot(&dj[o])).sum();
                    assert!((back - d[k]).abs() < 1e-12, "covector {k} var {j}");
                }
            }
            for k in 0..3 {
                let e = want[k].eps.unwrap_generic(Const::<14>, U1)[j];
                assert!(
                    (d[k] - e).abs() < 1e-12,
                    "var {j} axis {k}: {} vs {e}",
                    d[k]
                );
            }
        }
    }
}
