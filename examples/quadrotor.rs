//! A quadrotor planned by IDVD, written outside the crates with their public items only:
//! the flat outputs `x, y, z, psi` (position and yaw, Mellinger & Kumar, "Minimum snap
//! trajectory generation and control for quadrotors", ICRA 2011) as one polynomial curve of
//! order 9 in four components, hover at both ends (velocity, acceleration and jerk zero),
//! the snap at both ends free; bounds on the collective thrust, the tilt, the body rates
//! and, through the snap (order-4 jets), the body torques.
//!
//! `cargo run --release --example quadrotor`
use idvd::core::problem::{FlatProblem, Hints};
use idvd::core::time_map::virtual_to_time;
use idvd::core::{CoreError, Jet, Scalar, SpeedProfile};
use idvd::solvers::idvd::{plan, Plan, PlanSettings};
use idvd::translation::{match_boundary, EndPoint, PolynomialCurve};
use nalgebra::{SVector, Vector3};

/// Gravity, m/s^2.
pub const G: f64 = 9.81;

/// The vehicle and its limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    /// Mass, kg.
    pub mass: f64,
    /// Principal moments of inertia, kg m^2.
    pub inertia: [f64; 3],
    /// Collective thrust bounds `(min, max)`, N.
    pub thrust: (f64, f64),
    /// Largest tilt of the thrust axis from the vertical, rad.
    pub tilt_max: f64,
    /// Largest body rate per axis, rad/s.
    pub rate_max: f64,
    /// Largest body torque per axis, N m.
    pub torque_max: [f64; 3],
}

/// A hover-to-hover move: position and yaw at both ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Move {
    /// The vehicle.
    pub vehicle: Quadrotor,
    /// Start position (m) and yaw (rad).
    pub start: [f64; 4],
    /// Final position and yaw.
    pub end: [f64; 4],
}

/// Polynomial order: 9 matches value, velocity, acceleration, jerk and snap at both ends.
const ORDER: usize = 9;
/// Time derivatives matched at each end (the value and four derivatives: order 9).
const MATCHED: usize = 5;

/// The state and inputs at one instant, from the flat outputs' time jet (Mellinger & Kumar
/// 2011, Sec. III; the angular acceleration by differentiating their body-rate relations
/// once more, which needs the snap).
pub struct Inputs<T> {
    /// Thrust axis `z_b` (world frame).
    pub z_b: Vector3<T>,
    /// Body axes `x_b, y_b`.
    pub x_b: Vector3<T>,
    /// Second body axis.
    pub y_b: Vector3<T>,
    /// Collective thrust, N.
    pub thrust: T,
    /// Body rates `[p, q, r]`, rad/s.
    pub omega: [T; 3],
    /// Body torques, N m.
    pub torque: [T; 3],
}

fn dot<T: Scalar>(a: &Vector3<T>, b: &Vector3<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross<T: Scalar>(a: &Vector3<T>, b: &Vector3<T>) -> Vector3<T> {
    Vector3::new(
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )
}

fn norm<T: Scalar>(a: &Vector3<T>) -> T {
    dot(a, a).sqrt()
}

impl Quadrotor {
    /// Inverse dynamics from the time jet `[y, y_t, ..., y_tttt]` of `(x, y, z, psi)`; an
    /// error at a singular point (free fall, or the thrust axis along the yaw direction).
    pub fn inputs<T: Scalar>(&self, y: &Jet<SVector<T, 4>, 5>) -> Result<Inputs<T>, CoreError> {
        let v3 = |k: usize| Vector3::new(y.d[k][0], y.d[k][1], y.d[k][2]);
        let (a, j, s) = (v3(2), v3(3), v3(4));
        let (psi, psi_t, psi_tt) = (y.d[0][3], y.d[1][3], y.d[2][3]);
        let g = Vector3::new(T::zero(), T::zero(), T::cst(G));
        let f = a + g;
        let c = norm(&f);
        if c.re() < 1e-9 {
            return Err(CoreError::Singular("zero thrust (free fall)".into()));
        }
        let z_b = f * c.recip();
        let x_c = Vector3::new(psi.cos(), psi.sin(), T::zero());
        let y_c = Vector3::new(-psi.sin(), psi.cos(), T::zero());
        let zx = cross(&z_b, &x_c);
        let n = norm(&zx);
        if n.re() < 1e-9 {
            return Err(CoreError::Singular(
                "thrust axis along the yaw direction".into(),
            ));
        }
        let y_b = zx * n.recip();
        let x_b = cross(&y_b, &z_b);
        // j = c_t z_b + c (q x_b - p y_b)
        let c_t = dot(&z_b, &j);
        let p = -dot(&y_b, &j) * c.recip();
        let q = dot(&x_b, &j) * c.recip();
        // y_b . x_c = 0 at all times gives r
        let (zc, yy, xc) = (dot(&z_b, &x_c), dot(&y_b, &y_c), dot(&x_b, &x_c));
        let r = (p * zc + psi_t * yy) * xc.recip();
        // s = c_tt z_b + 2 c_t (q x_b - p y_b) + c (q_t x_b - p_t y_b) + c (r (p x_b + q y_b)
        //     - (p^2 + q^2) z_b)
        let p_t = (-dot(&y_b, &s) - T::cst(2.0) * c_t * p + c * q * r) * c.recip();
        let q_t = (dot(&x_b, &s) - T::cst(2.0) * c_t * q - c * p * r) * c.recip();
        // r_t from the derivative of the same identity
        let x_c_t = y_c * psi_t;
        let y_c_t = -x_c * psi_t;
        let z_b_t = x_b * q - y_b * p;
        let x_b_t = y_b * r - z_b * q;
        let y_b_t = -x_b * r + z_b * p;
        let num = p * zc + psi_t * yy;
        let num_t = p_t * zc
            + p * (dot(&z_b_t, &x_c) + dot(&z_b, &x_c_t))
            + psi_tt * yy
            + psi_t * (dot(&y_b_t, &y_c) + dot(&y_b, &y_c_t));
        let xc_t = dot(&x_b_t, &x_c) + dot(&x_b, &x_c_t);
        let r_t = (num_t * xc - num * xc_t) * (xc * xc).recip();
        let jd = self.inertia.map(T::cst);
        let (w, wt) = ([p, q, r], [p_t, q_t, r_t]);
        let jw = [jd[0] * w[0], jd[1] * w[1], jd[2] * w[2]];
        let torque = [
            jd[0] * wt[0] + w[1] * jw[2] - w[2] * jw[1],
            jd[1] * wt[1] + w[2] * jw[0] - w[0] * jw[2],
            jd[2] * wt[2] + w[0] * jw[1] - w[1] * jw[0],
        ];
        Ok(Inputs {
            z_b,
            x_b,
            y_b,
            thrust: c * T::cst(self.mass),
            omega: w,
            torque,
        })
    }
}

/// The value and the first four derivatives of a polynomial curve at `tau` (Horner).
fn jet4<T: Scalar>(c: &PolynomialCurve<T, 4>, tau: T) -> Jet<SVector<T, 4>, 5> {
    let z = SVector::<T, 4>::from_element(T::zero());
    let mut d = [z; 5];
    for k in c.coefficients().iter().rev() {
        for o in (1..5).rev() {
            d[o] = d[o] * tau + d[o - 1] * T::cst(o as f64);
        }
        d[0] = d[0] * tau + *k;
    }
    Jet::new(d, 4)
}

/// The move as a flat problem. Boundary block: the snap of `(x, y, z, psi)` at the start,
/// then at the end (8 entries). Series: thrust `<= max`, `>= min`; the tilt; the three body
/// rates (both signs); the three torques (both signs).
impl FlatProblem for Move {
    type Curves<T: Scalar> = PolynomialCurve<T, 4>;
    type Point = ();

    fn boundary_len(&self) -> usize {
        8
    }

    fn curves<T: Scalar>(
        &self,
        b: &[T],
        law: &SpeedProfile<T>,
    ) -> Result<PolynomialCurve<T, 4>, CoreError> {
        let end = |y: [f64; 4], snap: &[T]| {
            let z = SVector::<T, 4>::from_element(T::zero());
            let mut d = vec![SVector::<T, 4>::from_fn(|i, _| T::cst(y[i])), z, z, z];
            d.push(SVector::<T, 4>::from_fn(|i, _| snap[i]));
            EndPoint { derivatives: d }
        };
        match_boundary(
            &end(self.start, &b[..4]),
            &end(self.end, &b[4..]),
            &law.taylor(T::zero(), MATCHED),
            &law.taylor(T::one(), MATCHED),
        )
    }

    fn point(&self, _tau: f64) {}

    fn n_series(&self) -> usize {
        15
    }

    fn n_control_series(&self) -> usize {
        // (the tilt and the rates grow with the speed too)
        15
    }

    fn slacks<T: Scalar>(
        &self,
        c: &PolynomialCurve<T, 4>,
        _p: &(),
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        let v = &self.vehicle;
        let u = v.inputs(&virtual_to_time(&jet4(c, T::cst(tau)), lam))?;
        let (lo, hi) = v.thrust;
        out[0] = (T::cst(hi) - u.thrust) * T::cst(1.0 / hi);
        out[1] = (u.thrust - T::cst(lo)) * T::cst(1.0 / hi);
        let cos_max = v.tilt_max.cos();
        out[2] = (u.z_b[2] - T::cst(cos_max)) * T::cst(1.0 / (1.0 - cos_max));
        for i in 0..3 {
            let w = u.omega[i] * T::cst(1.0 / v.rate_max);
            out[3 + 2 * i] = T::one() - w;
            out[4 + 2 * i] = T::one() + w;
            let m = u.torque[i] * T::cst(1.0 / v.torque_max[i]);
            out[9 + 2 * i] = T::one() - m;
            out[10 + 2 * i] = T::one() + m;
        }
        Ok(())
    }

    fn n_controls(&self) -> usize {
        4
    }

    fn controls<T: Scalar>(
        &self,
        c: &PolynomialCurve<T, 4>,
        _p: &(),
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        let u = self
            .vehicle
            .inputs(&virtual_to_time(&jet4(c, T::cst(tau)), lam))?;
        out[0] = u.thrust;
        out[1..].copy_from_slice(&u.torque);
        Ok(())
    }

    fn hints(&self) -> Hints {
        let d = (0..3)
            .map(|i| (self.end[i] - self.start[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        // a bang-bang move at the horizontal acceleration the tilt allows
        let a = G * self.vehicle.tilt_max.tan();
        let tf = 2.0 * (d.max(0.1) / a).sqrt();
        Hints {
            speed: 0.5 / tf,
            speed_scale: 1.0 / tf,
            boundary_scale: vec![a / (0.1 * tf).powi(2); 8],
            start_amplitude: vec![0.0; 8],
            symmetric_start: false,
            dense_intervals: 20 * ORDER,
        }
    }
}

/// Plan the move.
pub fn plan_move(m: &Move, points: usize) -> Result<Plan, idvd::solvers::idvd::PlanError> {
    plan_move_with_law(m, points, PlanSettings::default().speed_law)
}

/// Plan the move under a given speed law (a B-spline law's third derivative enters the
/// snap, hence the torques).
pub fn plan_move_with_law(
    m: &Move,
    points: usize,
    speed_law: idvd::core::SpeedLawKind,
) -> Result<Plan, idvd::solvers::idvd::PlanError> {
    plan(
        m,
        &PlanSettings {
            points,
            starts: 2,
            speed_law,
            ..PlanSettings::default()
        },
    )
}

/// The flat outputs' time jet of a plan at `tau`.
pub fn time_jet(m: &Move, p: &Plan, tau: f64) -> Jet<SVector<f64, 4>, 5> {
    let law = p.law();
    let c = m.curves(p.boundary(), &law).expect("the plan's curves");
    virtual_to_time(&jet4(&c, tau), law.jet(tau))
}

/// Fly the planned thrust and torques from the start state (Newton's and Euler's equations
/// with a quaternion attitude, integrated in `tau` with `dx/dtau = f(x, u) / lambda`);
/// returns the final `[position, velocity, quaternion (scalar last), body rates]`.
pub fn fly(m: &Move, p: &Plan) -> Result<Vec<f64>, CoreError> {
    let v = &m.vehicle;
    let law = p.law();
    let u_at = |tau: f64| v.inputs(&time_jet(m, p, tau)).expect("the plan's inputs");
    // the start state: hover with the start yaw
    let u0 = u_at(0.0);
    let q0 = rotation_to_quat([u0.x_b, u0.y_b, u0.z_b]);
    let mut x0 = vec![m.start[0], m.start[1], m.start[2], 0.0, 0.0, 0.0];
    x0.extend(q0);
    x0.extend(u0.omega);
    let jd = v.inertia;
    idvd::core::integrate::integrate(
        |tau, x, dx| {
            let tau = tau.clamp(0.0, 1.0);
            let u = u_at(tau);
            let lam = law.jet(tau)[0];
            let q = [x[6], x[7], x[8], x[9]];
            let w = [x[10], x[11], x[12]];
            // thrust along the simulated body z axis
            let zb = rotate(q, [0.0, 0.0, 1.0]);
            for i in 0..3 {
                dx[i] = x[3 + i];
                dx[3 + i] = u.thrust / v.mass * zb[i] - if i == 2 { G } else { 0.0 };
            }
            // q_t = q (0, w) / 2
            let qw = quat_mul(q, [w[0], w[1], w[2], 0.0]);
            for i in 0..4 {
                dx[6 + i] = 0.5 * qw[i];
            }
            let jw = [jd[0] * w[0], jd[1] * w[1], jd[2] * w[2]];
            let gyro = [
                w[1] * jw[2] - w[2] * jw[1],
                w[2] * jw[0] - w[0] * jw[2],
                w[0] * jw[1] - w[1] * jw[0],
            ];
            for i in 0..3 {
                dx[10 + i] = (u.torque[i] - gyro[i]) / jd[i];
            }
            for d in dx.iter_mut() {
                *d /= lam;
            }
        },
        0.0,
        &x0,
        1.0,
        idvd::core::integrate::Tolerances {
            rtol: 1e-12,
            atol: 1e-14,
            max_steps: 1_000_000,
        },
    )
}

/// Hamilton product, scalar last.
fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
        a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
        a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
        a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
    ]
}

/// `q v q*` for a unit quaternion.
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let r = quat_mul(
        quat_mul(q, [v[0], v[1], v[2], 0.0]),
        [-q[0], -q[1], -q[2], q[3]],
    );
    [r[0], r[1], r[2]]
}

/// The quaternion (scalar last) of the rotation with body axes `x_b, y_b, z_b` (columns).
pub fn rotation_to_quat(axes: [Vector3<f64>; 3]) -> [f64; 4] {
    let m = |i: usize, j: usize| axes[j][i];
    let tr = m(0, 0) + m(1, 1) + m(2, 2);
    // Shepperd's method: the largest of the four candidates
    let cands = [
        1.0 + tr,
        1.0 + m(0, 0) - m(1, 1) - m(2, 2),
        1.0 - m(0, 0) + m(1, 1) - m(2, 2),
        1.0 - m(0, 0) - m(1, 1) + m(2, 2),
    ];
    let k = (0..4).fold(0, |b, i| if cands[i] > cands[b] { i } else { b });
    let s = 0.5 / cands[k].sqrt();
    match k {
        0 => [
            (m(2, 1) - m(1, 2)) * s,
            (m(0, 2) - m(2, 0)) * s,
            (m(1, 0) - m(0, 1)) * s,
            0.25 / s,
        ],
        1 => [
            0.25 / s,
            (m(0, 1) + m(1, 0)) * s,
            (m(0, 2) + m(2, 0)) * s,
            (m(2, 1) - m(1, 2)) * s,
        ],
        2 => [
            (m(0, 1) + m(1, 0)) * s,
            0.25 / s,
            (m(1, 2) + m(2, 1)) * s,
            (m(0, 2) - m(2, 0)) * s,
        ],
        _ => [
            (m(0, 2) + m(2, 0)) * s,
            (m(1, 2) + m(2, 1)) * s,
            0.25 / s,
            (m(1, 0) - m(0, 1)) * s,
        ],
    }
}

/// The example's move: 10 m across and 2 m up with a quarter turn of yaw.
pub fn example_move() -> Move {
    Move {
        vehicle: Quadrotor {
            mass: 1.0,
            inertia: [0.01, 0.01, 0.02],
            thrust: (2.0, 20.0),
            tilt_max: 40f64.to_radians(),
            rate_max: 3.0,
            torque_max: [0.3, 0.3, 0.1],
        },
        start: [0.0, 0.0, 1.0, 0.0],
        end: [10.0, 0.0, 3.0, std::f64::consts::FRAC_PI_2],
    }
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let m = example_move();
    let t = std::time::Instant::now();
    let p = plan_move(&m, 50)?;
    let ms = 1e3 * t.elapsed().as_secs_f64();
    println!(
        "t_f = {:.4} s, status {:?}, {} SQP iterations in {ms:.1} ms",
        p.tf, p.status, p.iterations
    );
    println!(
        "largest thrust {:.3} N, torques {:.4?} N m (continuous, refined); dense violation {:.1e}",
        p.max_abs_controls_dense[0],
        &p.max_abs_controls_dense[1..],
        p.dense_violation
    );
    let x = fly(&m, &p)?;
    let pos_err = (0..3)
        .map(|i| (x[i] - m.end[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    println!(
        "flown forward: final position error {pos_err:.2e} m, speed {:.2e} m/s",
        (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]).sqrt()
    );
    Ok(())
}
