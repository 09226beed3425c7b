//! The tumbling target: a torque-free rigid body (Euler's equations with the quaternion
//! kinematics, Eqs. 1-3 with `T = 0`) propagated once by a Taylor-series method and evaluated
//! at any time, over any scalar (so that end conditions at a free `t_f` have exact
//! derivatives with respect to it).
//!
//! The equations are quadratic in the state (`omega_t = I^-1 (-omega x I omega)`,
//! `p_t = p [omega, 0] / 2`), so the Taylor coefficients of the solution about a point follow
//! by Cauchy products, to any order, without a step-size control: each segment of length `h`
//! holds [`ORDER`] coefficients, with `h |omega| <= 0.1` (a truncation below 1e-20 of the
//! segment's terms), and the next segment starts from its end.
use crate::transfer::TransferError;
use attitude::{Quat, RigidBody};
use flatness_core::Scalar;

/// Taylor order of each segment.
pub const ORDER: usize = 24;

/// Most segments a target is propagated over (about 140 MB of coefficients; each segment
/// covers at most 0.1 rad of the target's rotation, so about 1600 revolutions in all).
pub const MAX_SEGMENTS: usize = 100_000;

/// One segment: the Taylor coefficients of `[p (4, scalar last), omega (3)]` about `t0`.
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    t0: f64,
    coeffs: Vec<[f64; 7]>,
}

/// A torque-free rigid body's attitude and body rate as functions of time on `[0, span]`.
#[derive(Debug, Clone, PartialEq)]
pub struct TumblingTarget {
    body: RigidBody,
    segments: Vec<Segment>,
    h: f64,
    span: f64,
}

/// Taylor coefficients of the torque-free motion from the state `x0 = [p, omega]`.
fn taylor(body: &RigidBody, x0: [f64; 7], order: usize) -> Vec<[f64; 7]> {
    let mut c: Vec<[f64; 7]> = vec![x0];
    for k in 0..order - 1 {
        // (omega x I omega)_k and (p [omega, 0])_k by Cauchy products of the series
        let mut gyro_rate = [0.0; 3];
        let mut pw = [0.0; 4];
        for j in 0..=k {
            let (a, b) = (&c[j], &c[k - j]);
            let w = [a[4], a[5], a[6]];
            let wb = [b[4], b[5], b[6]];
            // the k-th coefficient of -I^-1 (omega x I omega)
            let d = inv_product(body, w, wb);
            for i in 0..3 {
                gyro_rate[i] += d[i];
            }
            let p = Quat::new(a[0], a[1], a[2], a[3]);
            let q = p * Quat::pure(wb);
            let qa = q.to_array();
            for i in 0..4 {
                pw[i] += qa[i];
            }
        }
        let s = 1.0 / (k + 1) as f64;
        c.push([
            0.5 * pw[0] * s,
            0.5 * pw[1] * s,
            0.5 * pw[2] * s,
            0.5 * pw[3] * s,
            gyro_rate[0] * s,
            gyro_rate[1] * s,
            gyro_rate[2] * s,
        ]);
    }
    c
}

/// `-I^-1 (a x I b)`: one term of the Cauchy product of Euler's torque-free equations.
fn inv_product(body: &RigidBody, a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let ib = body.apply(b);
    let g = [
        a[1] * ib[2] - a[2] * ib[1],
        a[2] * ib[0] - a[0] * ib[2],
        a[0] * ib[1] - a[1] * ib[0],
    ];
    body.euler([0.0; 3], [-g[0], -g[1], -g[2]])
}

impl TumblingTarget {
    /// Propagate the body from attitude `p0` (unit, scalar last) and body rate `w0` over
    /// `[0, span]`; an error when that needs more than [`MAX_SEGMENTS`] segments (memory
    /// grows with the span times the rate).
    pub fn new(
        body: &RigidBody,
        p0: Quat<f64>,
        w0: [f64; 3],
        span: f64,
    ) -> Result<Self, TransferError> {
        let wmax = (w0[0] * w0[0] + w0[1] * w0[1] + w0[2] * w0[2]).sqrt();
        // |omega| <= |I omega0| / I_min <= |omega0| I_max / I_min (the angular momentum is
        // conserved); a step of 0.1 over that keeps every segment's series well inside its
        // radius of convergence
        // (the eigenvalues by Gershgorin's discs)
        let d = body.inertia();
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for i in 0..3 {
            let off: f64 = (0..3).filter(|&j| j != i).map(|j| d[i][j].abs()).sum();
            lo = lo.min(d[i][i] - off);
            hi = hi.max(d[i][i] + off);
        }
        let bound = wmax * hi / lo.max(1e-3 * hi);
        let h = if bound > 0.0 {
            (0.1 / bound).min(span.max(1e-9))
        } else {
            span.max(1e-9)
        };
        let n = (span / h).ceil().max(1.0);
        if n.is_nan() || n > MAX_SEGMENTS as f64 {
            return Err(TransferError::TargetSpan {
                span,
                turns: span * bound / std::f64::consts::TAU,
            });
        }
        let n = n as usize;
        let mut x = [p0.x, p0.y, p0.z, p0.w, w0[0], w0[1], w0[2]];
        let mut segments = Vec::with_capacity(n);
        for s in 0..n {
            let coeffs = taylor(body, x, ORDER);
            // the next start: the series at h (Horner), renormalised
            let mut y = [0.0; 7];
            for c in coeffs.iter().rev() {
                for i in 0..7 {
                    y[i] = y[i] * h + c[i];
                }
            }
            let norm = (y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3]).sqrt();
            for v in &mut y[..4] {
                *v /= norm;
            }
            segments.push(Segment {
                t0: s as f64 * h,
                coeffs,
            });
            x = y;
        }
        Ok(Self {
            body: *body,
            segments,
            h,
            span: n as f64 * h,
        })
    }

    /// The propagated time span.
    pub fn span(&self) -> f64 {
        self.span
    }

    /// The target's body.
    pub fn body(&self) -> &RigidBody {
        &self.body
    }

    /// Attitude (unit, scalar last) and body rate at time `t` (clamped to the span), over any
    /// scalar.
    pub fn state<T: Scalar>(&self, t: T) -> (Quat<T>, [T; 3]) {
        let tr = t.re().clamp(0.0, self.span);
        let i = ((tr / self.h) as usize).min(self.segments.len() - 1);
        let seg = &self.segments[i];
        let dt = t - T::cst(seg.t0);
        let mut y = [T::zero(); 7];
        for c in seg.coeffs.iter().rev() {
            for k in 0..7 {
                y[k] = y[k] * dt + T::cst(c[k]);
            }
        }
        let q = Quat::new(y[0], y[1], y[2], y[3]);
        let q = q * q.norm_sq().sqrt().recip();
        (q, [y[4], y[5], y[6]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatness_core::integrate::{integrate, Tolerances};

    /// The Taylor propagation against a tight Dormand-Prince integration of the same body,
    /// and its derivative in time against the equations of motion.
    #[test]
    fn the_taylor_propagation_matches_an_integration() {
        let body = RigidBody::principal([1000.0, 2000.0, 1000.0]).unwrap();
        let p0 = Quat::unit([0.05, 0.0, 0.0, (1.0f64 - 0.0025).sqrt()], "p0").unwrap();
        let w0 = [0.0, 0.0349, 0.017453];
        let t = TumblingTarget::new(&body, p0, w0, 600.0).unwrap();
        let mut x = p0.to_array().to_vec();
        x.extend(w0);
        let mut t_prev = 0.0;
        for &tt in &[37.0, 150.0, 333.3, 599.0] {
            x = integrate(
                |_, x, dx| body.state_derivative(x, [0.0; 3], dx),
                t_prev,
                &x,
                tt,
                Tolerances {
                    rtol: 1e-13,
                    atol: 1e-15,
                    max_steps: 1_000_000,
                },
            )
            .unwrap();
            t_prev = tt;
            let (q, w) = t.state(tt);
            let qa = q.to_array();
            let s = if qa[3] * x[3] < 0.0 { -1.0 } else { 1.0 };
            for i in 0..4 {
                assert!((qa[i] - s * x[i]).abs() < 1e-10, "t {tt}: {qa:?} vs {x:?}");
            }
            for i in 0..3 {
                assert!((w[i] - x[4 + i]).abs() < 1e-12, "t {tt}: {w:?}");
            }
        }
        // d/dt of the dual evaluation is the right-hand side of the equations
        type D = num_dual::Dual64;
        let (q, w) = t.state(D::new(250.0, 1.0));
        let qf = Quat::new(q.x.re, q.y.re, q.z.re, q.w.re);
        let wf = [w[0].re, w[1].re, w[2].re];
        let mut dx = [0.0; 7];
        let mut xs = qf.to_array().to_vec();
        xs.extend(wf);
        body.state_derivative(&xs, [0.0; 3], &mut dx);
        let dq = [q.x.eps, q.y.eps, q.z.eps, q.w.eps];
        for i in 0..4 {
            assert!((dq[i] - dx[i]).abs() < 1e-10, "{dq:?} vs {dx:?}");
        }
        for i in 0..3 {
            assert!((w[i].eps - dx[4 + i]).abs() < 1e-12);
        }
    }

    /// A span times a rate beyond MAX_SEGMENTS is refused before anything is allocated.
    #[test]
    fn a_span_beyond_the_segment_budget_is_refused() {
        let body = RigidBody::principal([1000.0, 2000.0, 1000.0]).unwrap();
        let p0 = Quat::unit([0.0, 0.0, 0.0, 1.0], "p0").unwrap();
        let started = std::time::Instant::now();
        let e = TumblingTarget::new(&body, p0, [0.0, 0.0, 1000.0], 2000.0)
            .err()
            .unwrap();
        assert!(matches!(e, TransferError::TargetSpan { .. }), "{e}");
        assert!(started.elapsed().as_secs_f64() < 1.0);
        assert!(TumblingTarget::new(&body, p0, [0.0, 0.0, 0.2], 2000.0).is_ok());
    }
}
