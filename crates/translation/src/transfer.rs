//! Time-optimal (and minimum-effort) translation of a point mass, as a [`FlatProblem`] of
//! the generic planner: a polynomial position curve of odd order `n = 2k + 1` matched to
//! the position and velocity at both ends, whose higher time derivatives at the ends
//! (accelerations, jerks, ...; orders `2..=k`) are the boundary block; per-axis force
//! bounds, an optional bound on the force norm and an optional keep-out sphere are the
//! constraint series.
use crate::{match_boundary, EndPoint, PolynomialCurve};
use flatness_core::problem::{FlatProblem, Hints};
use flatness_core::time_map::virtual_to_time;
use flatness_core::{CoreError, Scalar, SpeedProfile};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The translational dynamics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Dynamics {
    /// `m r_tt = F` in an inertial frame.
    DoubleIntegrator,
    /// Clohessy-Wiltshire (Hill) relative motion about a circular orbit of mean motion `n`
    /// (x radial, y along-track, z orbit normal):
    /// `x_tt = 3 n^2 x + 2 n y_t + F_x / m`, `y_tt = -2 n x_t + F_y / m`,
    /// `z_tt = -n^2 z + F_z / m`.
    ClohessyWiltshire {
        /// Mean motion, rad/s.
        mean_motion: f64,
    },
}

impl Dynamics {
    /// The acceleration without force, `f(r, v)` in `r_tt = f(r, v) + F / m`.
    pub fn drift<T: Scalar>(&self, r: &Vector3<T>, v: &Vector3<T>) -> Vector3<T> {
        match *self {
            Dynamics::DoubleIntegrator => Vector3::from_element(T::zero()),
            Dynamics::ClohessyWiltshire { mean_motion } => {
                let n = T::cst(mean_motion);
                Vector3::new(
                    T::cst(3.0) * n * n * r[0] + T::cst(2.0) * n * v[1],
                    -T::cst(2.0) * n * v[0],
                    -n * n * r[2],
                )
            }
        }
    }
}

/// A sphere the whole path must stay out of.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KeepOut {
    /// Centre, m.
    pub center: [f64; 3],
    /// Radius, m.
    pub radius: f64,
}

/// Why a transfer is invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferError {
    /// An input is out of its domain; the message names it.
    #[error("{0}")]
    Invalid(String),
    /// The curves could not be built or evaluated.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The planner failed.
    #[error(transparent)]
    Plan(#[from] solvers::idvd::PlanError),
    /// A docking target would have to be propagated over more rotation than is supported
    /// ([`crate::docking::MAX_TARGET_SEGMENTS`]): its rate, or the plan's duration, is too large.
    #[error("the target would turn about {turns:.3e} revolutions over the {span:.3e} s it is propagated (10 times the first guess of t_f); at most about 1600 are supported")]
    TargetSpan {
        /// The propagated span, s.
        span: f64,
        /// Revolutions of the target over it (an upper bound).
        turns: f64,
    },
}

/// A point-mass transfer: vehicle, dynamics, end states and path constraint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transfer {
    /// Mass, kg.
    pub mass: f64,
    /// Per-axis force bounds `|F_i| <= force_max_i`, N.
    pub force_max: [f64; 3],
    /// Optional bound on `|F|`, N.
    pub force_norm_max: Option<f64>,
    /// The dynamics.
    pub dynamics: Dynamics,
    /// Start position, m.
    pub r0: [f64; 3],
    /// Start velocity, m/s.
    pub v0: [f64; 3],
    /// Final position, m.
    pub rf: [f64; 3],
    /// Final velocity, m/s.
    pub vf: [f64; 3],
    /// Optional keep-out sphere.
    pub keep_out: Option<KeepOut>,
}

impl Transfer {
    /// Validate: a positive mass and bounds, finite states, both ends outside the keep-out
    /// sphere, and a transfer that moves (distinct end states).
    pub fn validate(&self) -> Result<(), TransferError> {
        let bad = |m: String| Err(TransferError::Invalid(m));
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return bad(format!(
                "mass must be finite and positive, got {}",
                self.mass
            ));
        }
        if self.force_max.iter().any(|f| !(f.is_finite() && *f > 0.0)) {
            return bad(format!(
                "force_max must be finite and positive, got {:?}",
                self.force_max
            ));
        }
        if let Some(n) = self.force_norm_max {
            if !(n.is_finite() && n > 0.0) {
                return bad(format!(
                    "force_norm_max must be finite and positive, got {n}"
                ));
            }
        }
        if let Dynamics::ClohessyWiltshire { mean_motion } = self.dynamics {
            if !(mean_motion.is_finite() && mean_motion >= 0.0) {
                return bad(format!(
                    "mean_motion must be finite and nonnegative, got {mean_motion}"
                ));
            }
        }
        for (name, v) in [
            ("r0", self.r0),
            ("v0", self.v0),
            ("rf", self.rf),
            ("vf", self.vf),
        ] {
            if v.iter().any(|x| !x.is_finite()) {
                return bad(format!("{name} must be finite, got {v:?}"));
            }
        }
        if let Some(k) = &self.keep_out {
            if !(k.radius.is_finite() && k.radius > 0.0) || k.center.iter().any(|c| !c.is_finite())
            {
                return bad(format!(
                    "keep-out sphere: a finite centre and positive radius, got {k:?}"
                ));
            }
            for (name, r) in [("r0", self.r0), ("rf", self.rf)] {
                let d = dist(r, k.center);
                if d <= k.radius {
                    return bad(format!(
                        "{name} lies inside the keep-out sphere ({d} m from its centre, radius {})",
                        k.radius
                    ));
                }
            }
        }
        if self.r0 == self.rf && self.v0 == self.vf && self.v0 == [0.0; 3] {
            return bad("r0 = rf at rest: there is nothing to plan (t_f = 0)".into());
        }
        Ok(())
    }

    /// The smallest bound-limited acceleration, m/s^2.
    pub fn accel_scale(&self) -> f64 {
        let mut f = self.force_max.iter().copied().fold(f64::INFINITY, f64::min);
        if let Some(n) = self.force_norm_max {
            f = f.min(n);
        }
        f / self.mass
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The transfer with a position curve of odd order `n >= 3`, as the generic planner sees
/// it. Boundary block: `[start derivatives of orders 2..=k, end derivatives of orders
/// 2..=k]`, three components each (accelerations first). Series: `2 i` and `2 i + 1` the
/// upper and lower force bound on axis `i` (normalised by the bound), then the force-norm
/// bound `(F_n^2 - |F|^2) / F_n^2` if any, then the keep-out sphere
/// `(|r - c|^2 - R^2) / R^2` if any (the only series that is not a control bound).
#[derive(Debug, Clone, PartialEq)]
pub struct TransferProblem {
    transfer: Transfer,
    order: usize,
}

impl TransferProblem {
    /// The transfer with a curve of order `order` (odd, at least 3).
    pub fn new(transfer: &Transfer, order: usize) -> Result<Self, TransferError> {
        transfer.validate()?;
        if order < 3 || order % 2 == 0 {
            return Err(TransferError::Invalid(format!(
                "the curve's order must be odd and at least 3, got {order}"
            )));
        }
        Ok(Self {
            transfer: transfer.clone(),
            order,
        })
    }

    /// The transfer.
    pub fn transfer(&self) -> &Transfer {
        &self.transfer
    }

    /// The curve's order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Time-derivative orders varied per end (`2..=k`): `k - 1`.
    pub fn orders_per_end(&self) -> usize {
        (self.order - 1) / 2 - 1
    }

    /// The index in the boundary block of the time derivative `derivative` (2 = the
    /// acceleration) of axis `axis` at the start or the end.
    pub fn boundary_index(&self, at_end: bool, derivative: usize, axis: usize) -> usize {
        let base = if at_end { 3 * self.orders_per_end() } else { 0 };
        base + 3 * (derivative - 2) + axis
    }

    /// The position curve of a boundary block and speed law.
    pub fn curve<T: Scalar>(
        &self,
        boundary: &[T],
        law: &SpeedProfile<T>,
    ) -> Result<PolynomialCurve<T, 3>, CoreError> {
        let per_end = self.orders_per_end();
        let k = per_end + 1;
        let t = &self.transfer;
        let v3 = |a: [f64; 3]| Vector3::new(T::cst(a[0]), T::cst(a[1]), T::cst(a[2]));
        let end = |r: [f64; 3], v: [f64; 3], off: usize| {
            let mut d = vec![v3(r), v3(v)];
            for j in 0..per_end {
                let b = &boundary[off + 3 * j..off + 3 * j + 3];
                d.push(Vector3::new(b[0], b[1], b[2]));
            }
            EndPoint { derivatives: d }
        };
        match_boundary(
            &end(t.r0, t.v0, 0),
            &end(t.rf, t.vf, 3 * per_end),
            &law.taylor(T::zero(), k),
            &law.taylor(T::one(), k),
        )
    }

    /// Position, velocity, acceleration and force at `tau`.
    pub fn state<T: Scalar>(
        &self,
        curve: &PolynomialCurve<T, 3>,
        tau: f64,
        lam: [T; 4],
    ) -> [Vector3<T>; 4] {
        let y = virtual_to_time(&curve.jet(T::cst(tau), 2), lam);
        let (r, v, a) = (y.d[0], y.d[1], y.d[2]);
        let f = (a - self.transfer.dynamics.drift(&r, &v)) * T::cst(self.transfer.mass);
        [r, v, a, f]
    }

    fn fill<T: Scalar>(&self, r: &Vector3<T>, f: &Vector3<T>, out: &mut [T]) {
        let t = &self.transfer;
        for i in 0..3 {
            let b = t.force_max[i];
            out[2 * i] = (T::cst(b) - f[i]) * T::cst(1.0 / b);
            out[2 * i + 1] = (f[i] + T::cst(b)) * T::cst(1.0 / b);
        }
        let mut s = 6;
        if let Some(n) = t.force_norm_max {
            let ff = f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
            out[s] = T::one() - ff * T::cst(1.0 / (n * n));
            s += 1;
        }
        if let Some(k) = &t.keep_out {
            let d: [T; 3] = std::array::from_fn(|i| r[i] - T::cst(k.center[i]));
            let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            out[s] = dd * T::cst(1.0 / (k.radius * k.radius)) - T::one();
        }
    }
}

impl FlatProblem for TransferProblem {
    type Curves<T: Scalar> = PolynomialCurve<T, 3>;
    type Point = ();

    fn boundary_len(&self) -> usize {
        6 * self.orders_per_end()
    }

    fn curves<T: Scalar>(
        &self,
        boundary: &[T],
        law: &SpeedProfile<T>,
    ) -> Result<PolynomialCurve<T, 3>, CoreError> {
        self.curve(boundary, law)
    }

    fn point(&self, _tau: f64) {}

    fn n_series(&self) -> usize {
        self.n_control_series() + usize::from(self.transfer.keep_out.is_some())
    }

    fn n_control_series(&self) -> usize {
        6 + usize::from(self.transfer.force_norm_max.is_some())
    }

    fn slacks<T: Scalar>(
        &self,
        c: &PolynomialCurve<T, 3>,
        _p: &(),
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        let [r, _, _, f] = self.state(c, tau, lam);
        self.fill(&r, &f, out);
        Ok(())
    }

    fn n_controls(&self) -> usize {
        3
    }

    fn controls<T: Scalar>(
        &self,
        c: &PolynomialCurve<T, 3>,
        _p: &(),
        tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        let f = self.state(c, tau, lam)[3];
        out.copy_from_slice(f.as_slice());
        Ok(())
    }

    fn slacks_and_controls<T: Scalar>(
        &self,
        c: &PolynomialCurve<T, 3>,
        _p: &(),
        tau: f64,
        lam: [T; 4],
        slacks: &mut [T],
        controls: &mut [T],
    ) -> Result<(), CoreError> {
        let [r, _, _, f] = self.state(c, tau, lam);
        self.fill(&r, &f, slacks);
        controls.copy_from_slice(f.as_slice());
        Ok(())
    }

    /// `t_f` of a bang-bang rest-to-rest transfer over the distance at the smallest
    /// bound-limited acceleration, plus the time to cancel the end velocities; accelerations
    /// scaled by that acceleration, higher derivatives by a tenth of the half transfer.
    fn hints(&self) -> Hints {
        let t = &self.transfer;
        let a = t.accel_scale();
        let d = dist(t.r0, t.rf);
        let speed = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let tf = (2.0 * (d.max(1e-9) / a).sqrt() + (speed(t.v0) + speed(t.vf)) / a).max(1e-9);
        let per_end = self.orders_per_end();
        let t_rise = 0.05 * tf;
        let boundary_scale: Vec<f64> = (0..6 * per_end)
            .map(|i| {
                let j = (i % (3 * per_end)) / 3;
                a / t_rise.powi(j as i32)
            })
            .collect();
        let start_amplitude = boundary_scale
            .iter()
            .enumerate()
            .map(|(i, s)| 0.5 / (1.0 + ((i % (3 * per_end)) / 3) as f64) * s)
            .collect();
        Hints {
            speed: 1.0 / tf,
            speed_scale: 1.0 / tf,
            boundary_scale,
            start_amplitude,
            symmetric_start: false,
            dense_intervals: 20 * self.order,
        }
    }
}
