//! The slew as a [`FlatProblem`]: the quaternion Bezier curve of order `n = 2k + 1` matched
//! to the boundary attitudes and rates, with the body-rate derivatives of orders `1..k-1` at
//! both ends as the boundary block (angular accelerations, jerks, ...), and the six torque
//! bounds (upper and lower per axis, normalised by the bound) as the constraint series.
use super::Maneuver;
use crate::bernstein::cumulative_into;
use crate::boundary::{match_boundary, BoundaryCondition};
use crate::prepared::PreparedCurve;
use crate::rigid_body::body_rates;
use crate::{AttitudeError, Quat, QuatBezier};
use flatness_core::problem::{FlatProblem, Hints};
use flatness_core::rng::SplitMix64;
use flatness_core::time_map::virtual_to_time;
use flatness_core::{CoreError, Jet, Scalar, SpeedProfile};

/// Rise time of the boundary jerk, as a fraction of the eigenaxis half-slew time.
const JERK_RISE: f64 = 0.1;
/// Scale of the speed-law parameters relative to the paper's guess.
const LAW_SCALE: f64 = 1.0;

/// The slew of a [`Maneuver`] with a Bezier curve of odd order `n >= 3`, as the generic
/// planner sees it (`solvers::idvd`). The boundary block is
/// `[start derivatives of orders 1..k-1, end derivatives of orders 1..k-1]`, three body-axis
/// components each; the series are `2 i` (`T_i <= T_max,i`) and `2 i + 1`
/// (`T_i >= T_min,i`), normalised by the bound.
#[derive(Debug, Clone, PartialEq)]
pub struct SlewProblem {
    maneuver: Maneuver,
    order: usize,
    /// Factors that are exactly the identity (`omega_1 = 0` when `w0 = 0`, `omega_n = 0`
    /// when `wf = 0`): skipped by the evaluators.
    identity: Vec<bool>,
}

/// The matched curve of one decision vector, prepared for evaluation.
pub struct SlewCurves<T> {
    curve: QuatBezier<T>,
    prepared: PreparedCurve<T>,
}

impl<T: Scalar> SlewCurves<T> {
    /// The quaternion Bezier curve.
    pub fn curve(&self) -> &QuatBezier<T> {
        &self.curve
    }
}

impl SlewProblem {
    /// The slew of `maneuver` with a curve of order `order` (odd, at least 3).
    pub fn new(maneuver: &Maneuver, order: usize) -> Result<Self, AttitudeError> {
        if order < 3 || order % 2 == 0 {
            return Err(AttitudeError::BadOrder(order));
        }
        let mut identity = vec![false; order];
        identity[0] = maneuver.w0 == [0.0; 3];
        identity[order - 1] = maneuver.wf == [0.0; 3];
        Ok(Self {
            maneuver: maneuver.clone(),
            order,
            identity,
        })
    }

    /// The maneuver.
    pub fn maneuver(&self) -> &Maneuver {
        &self.maneuver
    }

    /// The Bezier order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Body-rate derivative orders varied per end, `k - 1`.
    pub fn orders_per_end(&self) -> usize {
        (self.order - 1) / 2 - 1
    }

    /// The factors that are structurally the identity.
    pub(super) fn identity(&self) -> &[bool] {
        &self.identity
    }

    /// The index of a boundary derivative in the boundary block: `derivative` 1..=k-1 at
    /// the start or the end, axis 0..3.
    pub fn boundary_index(&self, at_end: bool, derivative: usize, axis: usize) -> usize {
        let per_end = self.orders_per_end();
        let base = if at_end { 3 * per_end } else { 0 };
        base + 3 * (derivative - 1) + axis
    }

    /// The curve of a boundary block and speed law (boundary matching, any scalar).
    pub fn curve<T: Scalar>(
        &self,
        boundary: &[T],
        law: &SpeedProfile<T>,
    ) -> Result<QuatBezier<T>, AttitudeError> {
        let per_end = self.orders_per_end();
        let k = per_end + 1;
        let m = &self.maneuver;
        let rates = |w: [f64; 3], off: usize| -> Vec<[T; 3]> {
            let mut r = vec![w.map(T::cst)];
            for j in 0..per_end {
                r.push([
                    boundary[off + 3 * j],
                    boundary[off + 3 * j + 1],
                    boundary[off + 3 * j + 2],
                ]);
            }
            r
        };
        let start = BoundaryCondition {
            q: Quat::from_f64(m.q0),
            rates: rates(m.w0, 0),
        };
        let end = BoundaryCondition {
            q: Quat::from_f64(m.qf),
            rates: rates(m.wf, 3 * per_end),
        };
        match_boundary(
            self.order,
            &start,
            &end,
            &law.taylor(T::zero(), k),
            &law.taylor(T::one(), k),
        )
    }

    /// The torque of curves at a point (Eqs. 21-23 corrected).
    pub(super) fn torque<T: Scalar>(
        &self,
        c: &SlewCurves<T>,
        basis: &[[f64; 4]],
        lam: [T; 4],
    ) -> [T; 3] {
        torque_of_jet(&self.maneuver, c.prepared.jet2(basis), lam)
    }
}

/// The cumulative Bernstein basis of order `n` at `tau`.
pub(super) fn basis(order: usize, tau: f64) -> Vec<[f64; 4]> {
    let mut b = vec![[0.0; 4]; order];
    cumulative_into(order, tau, &mut b);
    b
}

/// The torque rows of one point, normalised by the bounds: `(T_max - T_i) / T_max` at
/// `2 i` and `(T_i - T_min) / (-T_min)` at `2 i + 1`.
pub(super) fn slack_rows<T: Scalar>(man: &Maneuver, t: [T; 3], out: &mut [T]) {
    for i in 0..3 {
        out[2 * i] = (T::cst(man.bounds.max[i]) - t[i]) * T::cst(1.0 / man.bounds.max[i]);
        out[2 * i + 1] = (t[i] - T::cst(man.bounds.min[i])) * T::cst(-1.0 / man.bounds.min[i]);
    }
}

/// Torque from `[q, q', q'']` and `[lambda, lambda', lambda'']` (Eqs. 21-23 corrected).
pub(super) fn torque_of_jet<T: Scalar>(m: &Maneuver, jet: [Quat<T>; 3], lam: [T; 4]) -> [T; 3] {
    let zero = Quat::new(T::zero(), T::zero(), T::zero(), T::zero());
    let y = virtual_to_time(&Jet::new([jet[0], jet[1], jet[2], zero], 2), lam);
    let r = body_rates(&y);
    m.body.torque(r.omega, r.alpha)
}

fn core(e: AttitudeError) -> CoreError {
    match e {
        AttitudeError::Core(c) => c,
        other => CoreError::Singular(other.to_string()),
    }
}

impl FlatProblem for SlewProblem {
    type Curves<T: Scalar> = SlewCurves<T>;
    type Point = Vec<[f64; 4]>;

    fn boundary_len(&self) -> usize {
        6 * self.orders_per_end()
    }

    fn curves<T: Scalar>(
        &self,
        boundary: &[T],
        law: &SpeedProfile<T>,
    ) -> Result<SlewCurves<T>, CoreError> {
        let curve = self.curve(boundary, law).map_err(core)?;
        let prepared = PreparedCurve::new(&curve, &self.identity);
        Ok(SlewCurves { curve, prepared })
    }

    fn point(&self, tau: f64) -> Vec<[f64; 4]> {
        basis(self.order, tau)
    }

    fn n_series(&self) -> usize {
        6
    }

    fn n_control_series(&self) -> usize {
        6
    }

    fn slacks<T: Scalar>(
        &self,
        c: &SlewCurves<T>,
        basis: &Vec<[f64; 4]>,
        _tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        slack_rows(&self.maneuver, self.torque(c, basis, lam), out);
        Ok(())
    }

    fn n_controls(&self) -> usize {
        3
    }

    fn controls<T: Scalar>(
        &self,
        c: &SlewCurves<T>,
        basis: &Vec<[f64; 4]>,
        _tau: f64,
        lam: [T; 4],
        out: &mut [T],
    ) -> Result<(), CoreError> {
        out.copy_from_slice(&self.torque(c, basis, lam));
        Ok(())
    }

    fn slacks_and_controls<T: Scalar>(
        &self,
        c: &SlewCurves<T>,
        basis: &Vec<[f64; 4]>,
        _tau: f64,
        lam: [T; 4],
        slacks: &mut [T],
        controls: &mut [T],
    ) -> Result<(), CoreError> {
        let t = self.torque(c, basis, lam);
        slack_rows(&self.maneuver, t, slacks);
        controls.copy_from_slice(&t);
        Ok(())
    }

    /// The paper's guess `lambda = 1 / (2 phi)`; accelerations scaled by the bound over the
    /// inertia, higher derivatives by a rise time of a tenth of the eigenaxis half-slew.
    fn hints(&self) -> Hints {
        let m = &self.maneuver;
        let per_end = self.orders_per_end();
        let inertia = m.body.inertia();
        let acc: Vec<f64> = (0..3)
            .map(|i| m.bounds.max[i].min(-m.bounds.min[i]) / inertia[i][i])
            .collect();
        let amin = acc.iter().copied().fold(f64::INFINITY, f64::min);
        let phi = m.angle().max(1e-2);
        let t_rise = JERK_RISE * (phi / amin).sqrt();
        let boundary_scale = (0..6 * per_end)
            .map(|i| {
                let d = (i % (3 * per_end)) / 3 + 1;
                acc[i % 3] / t_rise.powi(d as i32 - 1)
            })
            .collect();
        let start_amplitude = (0..6 * per_end)
            .map(|i| {
                let j = (i % (3 * per_end)) / 3;
                let amp = if j == 0 { 0.5 } else { 0.5 / (1.0 + j as f64) };
                amp * m.bounds.max[i % 3] / inertia[i % 3][i % 3]
            })
            .collect();
        Hints {
            speed: 1.0 / (2.0 * m.angle().max(1e-3)),
            speed_scale: LAW_SCALE / (2.0 * phi),
            boundary_scale,
            start_amplitude,
            symmetric_start: m.rest_to_rest(),
            dense_intervals: 20 * self.order,
        }
    }

    /// Accelerations of up to half the bound over the inertia, jerks smaller (the
    /// amplitudes of [`Hints::start_amplitude`], in the order of the seeded starts of the
    /// paper-setting runs: `amp * r * T_max / I`).
    fn random_boundary(&self, rng: &mut SplitMix64, free: &[bool], out: &mut [f64]) {
        let m = &self.maneuver;
        let per_end = self.orders_per_end();
        let inertia = m.body.inertia();
        for end in 0..2 {
            for j in 0..per_end {
                let amp = if j == 0 { 0.5 } else { 0.5 / (1.0 + j as f64) };
                for i in 0..3 {
                    let idx = 3 * per_end * end + 3 * j + i;
                    if free[idx] {
                        out[idx] = amp * rng.symmetric() * m.bounds.max[i] / inertia[i][i];
                    }
                }
            }
        }
    }
}
