//! Boundary matching for any odd order `n = 2k + 1` (Section IV.D for `n = 5`, IV.E for
//! `n = 7`, generalised): the control points such that the curve starts at `q0` with the
//! body rate and its time derivatives up to order `k - 1` (rate, acceleration, jerk, ...),
//! and ends at `qf` with those at `t_f`, for a given speed law.
//!
//! Derivation (replacing Eqs. 25-28 and 33-35, which carry factor and index errors):
//!
//! * **Start.** `beta_{m,n}(tau) = C(n,m) tau^m + O(tau^{m+1})`, so the `tau^m` Taylor
//!   coefficient of `q0^{-1} q(tau) = E_1 E_2 ... E_n` involves `omega_1..omega_m` only and is
//!   affine in `omega_m`: `[C(n,m) omega_m / 2, 0]` plus terms of `E_1..E_{m-1}`. The target
//!   coefficients follow from `r_t = 1/2 r [omega(t), 0]` (Eq. 3) expanded in `t`, composed
//!   with `t(tau)` from the speed law (Eq. 19). The vector part gives `omega_m`; the scalar
//!   part is satisfied identically. For `m = 1` this is `omega_1 = omega(0) / (n lambda(0))`
//!   (Eq. 25 prints `1/(10 lambda(0))` for `n = 5`: the full-angle reading, errata item 4).
//! * **End.** With `sigma = 1 - tau`, `exp(omega_i beta_i) = exp(omega_i) exp(-omega_i
//!   beta_{n-i+1}(sigma))`, and moving every `exp(omega_j)` to the left,
//!   `qf^{-1} q = G_1 ... G_n`, `G_i = exp(-nu_i beta_{n-i+1}(sigma))`,
//!   `nu_i = S_i^{-1} omega_i S_i` (rotated), `S_i = exp(omega_{i+1}) ... exp(omega_n)`.
//!   The same affine solve in `sigma` gives `nu_n, nu_{n-1}, ..., nu_{n-k+1}`, hence the
//!   `omega`s from the end. (For `n = 5` this is Eq. 28 with `Om~_5` in place of the
//!   printed `Om~_1`, errata item 5.)
//! * **Middle.** `omega_{k+1} = log(q~_k^{-1} q~_{k+1})` closes the rotation (Eq. 31), so
//!   `q(1) = qf` exactly.
use crate::bernstein::{binom, low_power_coefficients};
use crate::exp_log::{exp, log};
use crate::{AttitudeError, Quat, QuatBezier};
use flatness_core::{series, FlatValue, Scalar};

/// Attitude and body-rate derivatives at one end: `rates[j] = d^j omega / dt^j` in body axes
/// (`rates[0]` the rate, `rates[1]` the angular acceleration, `rates[2]` the jerk, ...).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryCondition<T> {
    /// Attitude.
    pub q: Quat<T>,
    /// Body rate and its time derivatives.
    pub rates: Vec<[T; 3]>,
}

/// Product of two quaternion series that both start at the identity, truncated to `len`
/// terms; `b` has no terms of orders `1..b_lead` (the factor `exp(v beta_m)` starts at
/// `tau^m`) and `a` none of orders `1..a_lead`. The identity terms and the known zeros are
/// not multiplied: for order 7 this is 4 quaternion products per end instead of 30, which
/// matters when the scalars are dual numbers (the Jacobian's boundary matching).
fn qmul_unit_series<T: Scalar>(
    a: &[Quat<T>],
    a_lead: usize,
    b: &[Quat<T>],
    b_lead: usize,
    len: usize,
) -> Vec<Quat<T>> {
    debug_assert!(a[0] == Quat::identity() && b[0] == Quat::identity());
    let mut out = vec![Quat::<T>::zero(); len];
    out[0] = Quat::identity();
    for m in 1..len {
        let mut acc = a[m] + b[m];
        for i in a_lead..m.saturating_sub(b_lead).saturating_add(1) {
            acc = acc + a[i] * b[m - i];
        }
        out[m] = acc;
    }
    out
}

/// Series of `exp(v beta(u))` for a fixed rotation vector `v` and a constant scalar series
/// `beta` with `beta[0] = 0`: `cos(|v| beta / 2) + [v/|v|, 0] sin(|v| beta / 2)` expanded as
/// `sum_p W^p beta^p / p!`, `W = [v/2, 0]`, `W^2 = -|v|^2/4`. The powers of `beta` are plain
/// `f64` and their known zeros are skipped: only `W^p / p!` carries `v`'s derivatives.
fn exp_series<T: Scalar>(v: [T; 3], beta: &[f64], len: usize) -> Vec<Quat<T>> {
    let rho = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) * T::cst(0.25);
    let half = T::cst(0.5);
    let w = Quat::pure([v[0] * half, v[1] * half, v[2] * half]);
    let mut out = vec![Quat::<T>::zero(); len];
    out[0] = Quat::identity();
    let mut power = vec![0.0; len];
    power[0] = 1.0;
    let mut coef = T::one(); // (-rho)^floor(p/2) / p!
    for p in 1..len {
        power = series::mul(&power, beta, len);
        coef *= T::cst(1.0 / p as f64);
        if p % 2 == 0 {
            coef = -coef * rho;
        }
        for (k, &b) in power.iter().enumerate().filter(|(_, &b)| b != 0.0) {
            let c = coef * T::cst(b);
            out[k] = out[k] + if p % 2 == 0 { Quat::real(c) } else { w * c };
        }
    }
    out
}

/// Target series of `q_b^{-1} q` in the virtual argument measured from one end:
/// `r_s = 1/2 r W(s)` with the body-rate series `w` (pure quaternions, direction of `s`),
/// composed with `s(u)`, `ds/du = 1/lambda(u)`.
fn target_series<T: Scalar>(w: &[Quat<T>], lambda: &[T], len: usize) -> Vec<Quat<T>> {
    let mut r = vec![Quat::<T>::zero(); len];
    r[0] = Quat::identity();
    for m in 0..len.saturating_sub(1) {
        let mut acc = Quat::<T>::zero();
        for (i, ri) in r.iter().enumerate().take(m + 1) {
            if let Some(wl) = w.get(m - i) {
                acc = acc + *ri * *wl;
            }
        }
        r[m + 1] = acc * T::cst(0.5 / (m + 1) as f64);
    }
    let s = series::time_of_virtual(lambda, len);
    series::compose(&r, &s, len)
}

/// Control points of the order-`n` curve that meets `start` at `tau = 0` and `end` at
/// `tau = 1` for the speed law with Taylor coefficients `lambda0` (about `tau = 0`) and
/// `lambda1` (about `tau = 1`, in powers of `tau - 1`); each needs `k = (n-1)/2` entries
/// and each end `k` rate derivatives. Generic over the scalar: differentiable in every input.
pub fn match_boundary<T: Scalar>(
    n: usize,
    start: &BoundaryCondition<T>,
    end: &BoundaryCondition<T>,
    lambda0: &[T],
    lambda1: &[T],
) -> Result<QuatBezier<T>, AttitudeError> {
    if n < 3 || n % 2 == 0 {
        return Err(AttitudeError::BadOrder(n));
    }
    let k = (n - 1) / 2;
    for bc in [start, end] {
        if bc.rates.len() < k {
            return Err(AttitudeError::MissingBoundaryRates {
                order: n,
                need: k,
                got: bc.rates.len(),
            });
        }
        if bc
            .rates
            .iter()
            .take(k)
            .flatten()
            .any(|x| !x.re().is_finite())
        {
            return Err(AttitudeError::NotFinite("boundary rate"));
        }
    }
    for (name, bc) in [("q0", start), ("qf", end)] {
        let nn = bc.q.norm_sq().re().sqrt();
        if !nn.is_finite() {
            return Err(AttitudeError::NotFinite(name));
        }
        if (nn - 1.0).abs() > 1e-9 {
            return Err(AttitudeError::NotUnit { name, norm: nn });
        }
    }
    if lambda0.len() < k || lambda1.len() < k {
        return Err(AttitudeError::Unmatchable(format!(
            "need {k} Taylor coefficients of the speed law at each end"
        )));
    }
    let positive = |x: f64| x > 0.0;
    if !positive(lambda0[0].re()) || !positive(lambda1[0].re()) {
        return Err(AttitudeError::Unmatchable(format!(
            "speed law must be positive at both ends (lambda(0) = {}, lambda(1) = {})",
            lambda0[0].re(),
            lambda1[0].re()
        )));
    }
    let q0 = start.q;
    let start = start_factors(n, start, lambda0);
    let end = end_factors(n, end, lambda1);
    close_rotation(n, q0, start, end)
}

/// The factors one end of the curve fixes, and the attitude they lead to: at the start
/// `omega_1..omega_k` and `q~_k = q0 exp(omega_1) ... exp(omega_k)`, at the end
/// `omega_{n-k+1}..omega_n` and `q~_{k+1} = qf (exp(omega_{k+2}) ... exp(omega_n))^{-1}`.
///
/// The two ends do not depend on each other's inputs, so their derivatives can be carried in
/// separate dual numbers over each end's own variables (the Jacobian's matching does that).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct EndFactors<T> {
    /// The end's rotation vectors, in curve order.
    pub(crate) omega: Vec<[T; 3]>,
    /// `q~_k` at the start, `q~_{k+1}` at the end.
    pub(crate) attitude: Quat<T>,
}

impl<T: Scalar> EndFactors<T> {
    /// The same factors in another scalar type (every number mapped by `f`).
    pub(crate) fn map<U: Scalar>(&self, f: impl Fn(T) -> U) -> EndFactors<U> {
        let q = self.attitude;
        EndFactors {
            omega: self.omega.iter().map(|w| w.map(&f)).collect(),
            attitude: Quat::new(f(q.x), f(q.y), f(q.z), f(q.w)),
        }
    }
}

/// `omega_1..omega_k` of the order-`n` curve from the start's attitude and rate derivatives
/// and the speed law's Taylor coefficients about `tau = 0` (Section IV.D-E, Eqs. 25-27
/// corrected as derived above; unchecked: the inputs as [`match_boundary`] checks them).
pub(crate) fn start_factors<T: Scalar>(
    n: usize,
    start: &BoundaryCondition<T>,
    lambda0: &[T],
) -> EndFactors<T> {
    let k = (n - 1) / 2;
    let len = k + 1;
    // start: q0^{-1} q(tau)
    let w0: Vec<Quat<T>> = (0..k)
        .map(|l| Quat::pure(start.rates[l]) * T::cst(1.0 / factorial(l)))
        .collect();
    let d0 = target_series(&w0, &lambda0[..k], len);
    let mut known = vec![Quat::<T>::zero(); len];
    known[0] = Quat::identity();
    let mut omega = Vec::with_capacity(k);
    let mut qk = start.q;
    for m in 1..=k {
        let diff = d0[m] - known[m];
        let c = T::cst(2.0 / binom(n, m));
        let v = [diff.x * c, diff.y * c, diff.z * c];
        omega.push(v);
        qk = qk * exp(v);
        if m < k {
            let beta = low_power_coefficients(n, m, len);
            known = qmul_unit_series(&known, 1, &exp_series(v, &beta, len), m, len);
        }
    }
    EndFactors {
        omega,
        attitude: qk,
    }
}

/// `omega_{n-k+1}..omega_n` of the order-`n` curve from the end's attitude and rate
/// derivatives and the speed law's Taylor coefficients about `tau = 1` (in powers of
/// `tau - 1`; Eq. 28 corrected, errata item 5; unchecked like [`start_factors`]).
pub(crate) fn end_factors<T: Scalar>(
    n: usize,
    end: &BoundaryCondition<T>,
    lambda1: &[T],
) -> EndFactors<T> {
    let k = (n - 1) / 2;
    let len = k + 1;
    // end: qf^{-1} q(1 - sigma), rates and speed law seen backwards
    let wf: Vec<Quat<T>> = (0..k)
        .map(|l| {
            let sign = if l % 2 == 0 { -1.0 } else { 1.0 };
            Quat::pure(end.rates[l]) * T::cst(sign / factorial(l))
        })
        .collect();
    let lam_sigma: Vec<T> = lambda1[..k]
        .iter()
        .enumerate()
        .map(|(j, &l)| if j % 2 == 0 { l } else { -l })
        .collect();
    let d1 = target_series(&wf, &lam_sigma, len);
    let mut known = vec![Quat::<T>::zero(); len];
    known[0] = Quat::identity();
    let mut omega = Vec::with_capacity(k);
    let mut suffix = Quat::<T>::identity(); // S_i = exp(omega_{i+1}) ... exp(omega_n)
    for m in 1..=k {
        let diff = d1[m] - known[m];
        let c = T::cst(-2.0 / binom(n, m));
        let nu = [diff.x * c, diff.y * c, diff.z * c];
        if m < k {
            let beta = low_power_coefficients(n, m, len);
            let e = exp_series([-nu[0], -nu[1], -nu[2]], &beta, len);
            known = qmul_unit_series(&e, m, &known, 1, len);
        }
        let w = suffix.rotate(nu);
        omega.push(w);
        suffix = exp(w) * suffix;
    }
    omega.reverse();
    EndFactors {
        omega,
        attitude: end.q * suffix.conj(),
    }
}

/// The whole curve from its start attitude `q0` and its two ends' factors: the middle one
/// closes the rotation (Eq. 31), `omega_{k+1} = log(q~_k^{-1} q~_{k+1})`, so `q(1) = qf`.
pub(crate) fn close_rotation<T: Scalar>(
    n: usize,
    q0: Quat<T>,
    start: EndFactors<T>,
    end: EndFactors<T>,
) -> Result<QuatBezier<T>, AttitudeError> {
    let k = (n - 1) / 2;
    if start.omega.len() != k || end.omega.len() != k {
        return Err(AttitudeError::Unmatchable(format!(
            "order {n} needs {k} factors from each end"
        )));
    }
    let middle = log(start.attitude.conj() * end.attitude)?;
    let mut omega = start.omega;
    omega.push(middle);
    omega.extend(end.omega);
    QuatBezier::new(q0, omega)
}

fn factorial(l: usize) -> f64 {
    (1..=l).map(|x| x as f64).product()
}
