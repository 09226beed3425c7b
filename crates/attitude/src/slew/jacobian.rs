//! The slew's hand-written Jacobian ([`SlackJacobian`]): forward-mode duals give
//! `d omega / d(effective variables)` through the boundary matching once per Jacobian; at
//! each point the derivatives of the torque components its working rows need with respect
//! to the factors' `omega` are plain `f64`, in reverse mode through the jet product
//! ([`crate::curve_tangent`]): about 4x cheaper per point than carrying 15 dual components through
//! every quaternion product (order 7).
use super::model::SlewProblem;
use crate::boundary::{close_rotation, end_factors, start_factors, BoundaryCondition, EndFactors};
use crate::curve_tangent::{Scratch, Tangent, TorqueTangent};
use crate::{AttitudeError, Quat, QuatBezier};
use flatness_core::problem::{effective_duals, SlackJacobian};
use flatness_core::{CoreError, Quadratic};
use nalgebra::{Const, U1};
use num_dual::{Derivative, DualSVec64};

/// One decision vector's derivatives: the `f64` factors, `d omega / d(effective)` of each
/// factor component, and the speed law.
pub struct SlewTangent<const N: usize> {
    tangent: Tangent,
    domega: Vec<[f64; N]>,
    law: Quadratic<f64>,
    /// Free boundary entries: the law's coefficients follow them.
    n_free: usize,
    scratch: Scratch,
    g: Vec<f64>,
}

impl SlewProblem {
    /// The curve with duals over the effective variables (the free boundary entries `free`,
    /// then `c0, c1, c2`).
    ///
    /// Each end's factors depend only on that end's boundary derivatives and the speed law
    /// ([`EndFactors`]), so they are matched with duals over those alone (order 5: 6
    /// components instead of 9, order 7: 9 instead of 15) and lifted to all `N` for the
    /// middle factor, which closes the rotation.
    fn dual_curve<const N: usize>(
        &self,
        boundary: &[f64],
        free: &[usize],
        q: &Quadratic<f64>,
    ) -> Result<QuatBezier<DualSVec64<N>>, AttitudeError> {
        let half = 3 * self.orders_per_end();
        // (the widest end, with the law's three coefficients)
        let side = (0..2)
            .map(|end| free.iter().filter(|&&i| i / half == end).count())
            .max();
        let ends = match side.unwrap_or(0) + 3 {
            m if m > N => None,
            0..=3 => self.end_factors_lifted::<3, N>(boundary, free, q),
            4..=6 => self.end_factors_lifted::<6, N>(boundary, free, q),
            7..=9 => self.end_factors_lifted::<9, N>(boundary, free, q),
            10..=12 => self.end_factors_lifted::<12, N>(boundary, free, q),
            13..=15 => self.end_factors_lifted::<15, N>(boundary, free, q),
            16..=18 => self.end_factors_lifted::<18, N>(boundary, free, q),
            19..=24 => self.end_factors_lifted::<24, N>(boundary, free, q),
            _ => None,
        };
        match ends {
            Some((start, end)) => {
                close_rotation(self.order(), Quat::from_f64(self.maneuver().q0), start, end)
            }
            // (wider ends than the dispatch covers: the whole matching in N components)
            None => {
                let (b, qd) = effective_duals::<N>(boundary, free, q);
                self.curve(&b, &qd.into())
            }
        }
    }

    /// Both ends' factors ([`start_factors`], [`end_factors`]) with duals over the end's
    /// own `M` variables (its free boundary derivatives, then `c0, c1, c2`), lifted to duals
    /// over the `N` effective variables.
    #[allow(clippy::type_complexity)]
    fn end_factors_lifted<const M: usize, const N: usize>(
        &self,
        boundary: &[f64],
        free: &[usize],
        q: &Quadratic<f64>,
    ) -> Option<(EndFactors<DualSVec64<N>>, EndFactors<DualSVec64<N>>)> {
        let per_end = self.orders_per_end();
        let (n, k) = (self.order(), per_end + 1);
        let nf = free.len();
        // (inputs the checked matching would reject take that path, for its error)
        if boundary.iter().any(|v| !v.is_finite())
            || ![q.c0, q.c1, q.c2].iter().all(|v| v.is_finite())
        {
            return None;
        }
        let m = self.maneuver();
        let mut out = Vec::with_capacity(2);
        for end in 0..2 {
            let off = 3 * per_end * end;
            let range = off..off + 3 * per_end;
            // (effective index, block index) of this end's free entries
            let vars: Vec<(usize, usize)> = free
                .iter()
                .enumerate()
                .map(|(e, &i)| (e, i))
                .filter(|(_, i)| range.contains(i))
                .collect();
            let ns = vars.len();
            // component j of the end's duals -> effective variable map[j]
            let map: Vec<usize> = vars.iter().map(|v| v.0).chain(nf..nf + 3).collect();
            let seed_m = |v: f64, j: usize| {
                DualSVec64::<M>::new(v, Derivative::derivative_generic(Const::<M>, U1, j))
            };
            let mut flat: Vec<DualSVec64<M>> = boundary[range.clone()]
                .iter()
                .map(|&v| DualSVec64::<M>::from(v))
                .collect();
            for (j, &(_, i)) in vars.iter().enumerate() {
                flat[i - off] = seed_m(boundary[i], j);
            }
            let qm = Quadratic {
                c0: seed_m(q.c0, ns),
                c1: seed_m(q.c1, ns + 1),
                c2: seed_m(q.c2, ns + 2),
            };
            let (q_end, w, at) = if end == 0 {
                (m.q0, m.w0, 0.0)
            } else {
                (m.qf, m.wf, 1.0)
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
}

impl SlackJacobian for SlewProblem {
    type Tangent<const N: usize> = SlewTangent<N>;

    fn tangent<const N: usize>(
        &self,
        boundary: &[f64],
        free: &[usize],
        law: &Quadratic<f64>,
    ) -> Result<SlewTangent<N>, CoreError> {
        let curve = self
            .dual_curve::<N>(boundary, free, law)
            .map_err(|e| CoreError::Singular(e.to_string()))?;
        // the factors in f64 and d omega / d(effective variables), once per Jacobian
        let omega: Vec<[f64; 3]> = curve.omega().iter().map(|w| w.map(|v| v.re)).collect();
        let tangent = Tangent::new(curve.q0().re(), &omega, self.identity());
        let domega: Vec<[f64; N]> = tangent
            .indices()
            .flat_map(|i| curve.omega()[i])
            .map(|v| {
                let e = v.eps.unwrap_generic(Const::<N>, U1);
                std::array::from_fn(|k| e[k])
            })
            .collect();
        Ok(SlewTangent {
            tangent,
            domega,
            law: *law,
            n_free: free.len(),
            scratch: Scratch::default(),
            g: Vec::new(),
        })
    }

    fn slack_derivatives<const N: usize>(
        &self,
        t: &mut SlewTangent<N>,
        basis: &Vec<[f64; 4]>,
        tau: f64,
        series: &[bool],
        out: &mut [[f64; N]],
    ) {
        let m = self.maneuver();
        let axes: [bool; 3] = std::array::from_fn(|a| series[2 * a] || series[2 * a + 1]);
        let jet = t.tangent.prepare(basis, &mut t.scratch);
        let lam = t.law.eval(tau);
        let tt = TorqueTangent::new(&m.body, jet, [lam[0], lam[1]]);
        // d T / d x_eff: through the factors (reverse mode, one pull-back per torque axis a
        // row of this point needs), then the law's direct part
        let mut dt = [[0.0; N]; 3];
        for axis in (0..3).filter(|&a| axes[a]) {
            t.tangent.pullback(&t.scratch, &tt.covector(axis), &mut t.g);
            for (&d, dw) in t.g.iter().zip(&t.domega) {
                for (acc, &w) in dt[axis].iter_mut().zip(dw) {
                    *acc += d * w;
                }
            }
        }
        // lambda = c0 + c1 tau + c2 tau^2: the law's coefficients are the last three
        // effective variables, after the free boundary entries
        let nf = t.n_free;
        let dlaw = [[1.0, 0.0], [tau, 1.0], [tau * tau, 2.0 * tau]];
        for (k, dl) in dlaw.iter().enumerate() {
            let d = tt.along_law(*dl);
            for axis in 0..3 {
                dt[axis][nf + k] += d[axis];
            }
        }
        // the slack rows are affine in T (see `slack_rows`)
        for axis in 0..3 {
            let (hi, lo) = (-1.0 / m.bounds.max[axis], -1.0 / m.bounds.min[axis]);
            for k in 0..N {
                out[2 * axis][k] = dt[axis][k] * hi;
                out[2 * axis + 1][k] = dt[axis][k] * lo;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::model::slack_rows;
    use super::super::{Maneuver, Pin};
    use super::*;
    use crate::bernstein::cumulative;
    use crate::{RigidBody, TorqueBounds};
    use flatness_core::problem::FlatProblem;
    use flatness_core::trajectory::linspace;
    use flatness_core::SpeedLawKind;
    use nalgebra::DMatrix;
    use solvers::idvd::{HandWritten, IdvdNlp, Layout, MovingRow, Objective};
    use solvers::{Gradient, Jacobian, LagrangianHessian, Nlp};

    /// The layout of a slew with pins.
    fn layout_of(p: &SlewProblem, law: SpeedLawKind, pins: &[Pin]) -> Layout {
        let pins: Vec<(usize, f64)> = pins
            .iter()
            .flat_map(|q| {
                (0..3).map(move |i| (p.boundary_index(q.at_end, q.derivative, i), q.value[i]))
            })
            .collect();
        Layout::new(p.boundary_len(), law, &pins).unwrap()
    }

    /// The torque of a full decision vector at `tau` through the generic curve's jet.
    fn torque_at<T: flatness_core::Scalar>(
        p: &SlewProblem,
        layout: &Layout,
        full: &[T],
        tau: f64,
    ) -> [T; 3] {
        let q = layout.law().profile(layout.law_params(full));
        let curve = p.curve(layout.boundary(full), &q).unwrap();
        let jet = curve.jet_with_basis(&cumulative(p.order(), tau), 2);
        let y = flatness_core::time_map::virtual_to_time(&jet, q.jet(T::cst(tau)));
        let r = crate::rigid_body::body_rates(&y);
        p.maneuver().body.torque(r.omega, r.alpha)
    }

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
        let p = SlewProblem::new(&m, 5).unwrap();
        let layout = layout_of(&p, SpeedLawKind::Eq20, &[]);
        let nf = layout.free().len();
        let nb = layout.boundary_len();
        let mut x: Vec<f64> = (0..nf).map(|i| 0.4 * ((i as f64) * 1.3).cos()).collect();
        for (k, &i) in layout.free().iter().enumerate() {
            if i >= nb {
                x[k] = [0.15, 0.12, 0.1][(i - nb) % 3];
            }
        }
        let brackets: Vec<MovingRow> = (0..6)
            .map(|series| MovingRow {
                a: 0.1 + 0.1 * series as f64,
                b: 0.25 + 0.1 * series as f64,
                series,
            })
            .collect();
        let taus = linspace(11);
        let hand = HandWritten(&p);
        let mut nlp = IdvdNlp::new(&hand, &layout, Objective::Time, taus.clone())
            .with_moving_rows(brackets.clone());
        let dims = nlp.dims();
        let mut c = vec![0.0; dims.m_in];
        nlp.eval(&x, &mut [], &mut c).unwrap();
        let full = layout.full(&x);
        for (k, b) in brackets.iter().enumerate() {
            let v = c[6 * taus.len() + k];
            // no sample of the bracket has a smaller slack
            for j in 0..=200 {
                let tau = b.a + (b.b - b.a) * j as f64 / 200.0;
                let mut six = [0.0; 6];
                slack_rows(&m, torque_at(&p, &layout, &full, tau), &mut six);
                assert!(six[b.series] >= v - 1e-12, "bracket {k}");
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
            let p = SlewProblem::new(&m, order).unwrap();
            let layout = layout_of(&p, law, &pins);
            let nf = layout.free().len();
            let nb = layout.boundary_len();
            let mut x: Vec<f64> = (0..nf).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
            for (k, &i) in layout.free().iter().enumerate() {
                if i >= nb {
                    x[k] = [0.2, 0.25, 0.3][(i - nb) % 3];
                }
            }
            let taus = linspace(13);
            let hand = HandWritten(&p);
            let mut nlp = IdvdNlp::new(&hand, &layout, Objective::Time, taus.clone());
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
            for (k, &tau) in taus.iter().enumerate() {
                let t = torque_at(&p, &layout, &full, tau);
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
            let p = SlewProblem::new(&m, 7).unwrap();
            let layout = layout_of(&p, law, &[]);
            let hand = HandWritten(&p);
            let mut nlp = IdvdNlp::new(&hand, &layout, Objective::Time, linspace(20));
            let nf = layout.free().len();
            let mut x: Vec<f64> = (0..nf).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
            let nb = layout.boundary_len();
            for (k, &i) in layout.free().iter().enumerate() {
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
            let grad_l = |nlp: &mut IdvdNlp<HandWritten<SlewProblem>>, x: &[f64]| -> Vec<f64> {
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
