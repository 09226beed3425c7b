//! A speed law made ready to evaluate: `lambda(tau)` as one quadratic (the paper's laws,
//! with the closed-form time of Eq. 19) or as a piecewise polynomial on uniform knots (the
//! Bernstein and B-spline families of [`SpeedLawKind`](crate::SpeedLawKind)), with its jet
//! to the third derivative, its Taylor coefficients at any point and the time
//! `t(tau) = int_0^tau ds / lambda(s)`.
//!
//! The piecewise time has no closed form: it is a sum of 15-point Kronrod rules on panels
//! chosen once per profile (on the values, not the derivatives, of a dual-number law) by
//! global adaptive bisection until the QUADPACK error estimate is below
//! [`TIME_REL_TOL`] of `t_f`. The estimate is kept ([`SpeedProfile::time_error_bound`]);
//! the derivatives of `t` are those of the chosen rule, exact for that rule.
use crate::quadrature::{WG, WGK, XGK};
use crate::{Quadratic, Scalar};

/// Relative tolerance of the piecewise time quadrature.
pub const TIME_REL_TOL: f64 = 1e-14;

/// Most quadrature panels of one piecewise profile (a law this hard to integrate is close to
/// zero somewhere: its error bound then says so).
const MAX_PANELS: usize = 512;

/// A speed law evaluated over the scalar `T`. See the [module docs](self).
#[derive(Debug, Clone, PartialEq)]
pub enum SpeedProfile<T> {
    /// One quadratic on `[0, 1]` (Eq. 20, Eq. 36 and Eq. 20's cone).
    Quadratic(Quadratic<T>),
    /// A piecewise polynomial on uniform knots.
    Piecewise(Piecewise<T>),
}

impl<T: Scalar> From<Quadratic<T>> for SpeedProfile<T> {
    fn from(q: Quadratic<T>) -> Self {
        Self::Quadratic(q)
    }
}

impl<T: Scalar> SpeedProfile<T> {
    /// `[lambda, lambda', lambda'', lambda''']` at `tau`.
    pub fn jet(&self, tau: T) -> [T; 4] {
        match self {
            Self::Quadratic(q) => {
                let [l, l1, l2] = q.eval(tau);
                [l, l1, l2, T::zero()]
            }
            Self::Piecewise(p) => p.jet(tau),
        }
    }

    /// The first `len` Taylor coefficients `lambda^(j)(tau) / j!` about `tau` (one-sided at
    /// a knot: those of the piece that starts there, of the last piece at `tau = 1`).
    pub fn taylor(&self, tau: T, len: usize) -> Vec<T> {
        match self {
            Self::Quadratic(q) => q.taylor(tau, len),
            Self::Piecewise(p) => p.taylor(tau, len),
        }
    }

    /// `t(tau) = int_0^tau ds / lambda(s)` (Eq. 19).
    pub fn time(&self, tau: T) -> T {
        match self {
            Self::Quadratic(q) => q.time(tau),
            Self::Piecewise(p) => p.time(tau),
        }
    }

    /// `t_f = t(1)`.
    pub fn final_time(&self) -> T {
        self.time(T::one())
    }

    /// The estimated absolute error of [`time`](Self::time) at `tau = 1` (zero for the
    /// closed form).
    pub fn time_error_bound(&self) -> f64 {
        match self {
            Self::Quadratic(_) => 0.0,
            Self::Piecewise(p) => p.error_bound,
        }
    }

    /// The quadratic, when the profile is one.
    pub fn as_quadratic(&self) -> Option<&Quadratic<T>> {
        match self {
            Self::Quadratic(q) => Some(q),
            Self::Piecewise(_) => None,
        }
    }
}

impl SpeedProfile<f64> {
    /// Smallest value of `lambda` on `[0, 1]` and where it is attained (exact for a
    /// quadratic; for a piecewise law, 64 samples per piece refined by golden section).
    pub fn min_on_unit(&self) -> (f64, f64) {
        match self {
            Self::Quadratic(q) => q.min_on_unit(),
            Self::Piecewise(p) => p.min_on_unit(),
        }
    }
}

/// One quadrature panel of a piecewise profile: `[lo, hi]` in `tau` and the time at `lo`.
#[derive(Debug, Clone, PartialEq)]
struct Panel<T> {
    lo: f64,
    hi: f64,
    t_lo: T,
}

/// `lambda` on `K` uniform pieces, each a polynomial in the local `u = K tau - k`.
#[derive(Debug, Clone, PartialEq)]
pub struct Piecewise<T> {
    /// Local monomial coefficients of each piece (the same length for every piece).
    coeffs: Vec<Vec<T>>,
    panels: Vec<Panel<T>>,
    t_f: T,
    error_bound: f64,
}

impl<T: Scalar> Piecewise<T> {
    /// The profile of the local monomial coefficients `coeffs[k][j]` (of `u^j` on piece `k`),
    /// with its time panels.
    pub fn new(coeffs: Vec<Vec<T>>) -> Self {
        let mut p = Self {
            coeffs,
            panels: vec![],
            t_f: T::zero(),
            error_bound: 0.0,
        };
        p.build_panels();
        p
    }

    /// Number of pieces.
    pub fn pieces(&self) -> usize {
        self.coeffs.len()
    }

    fn piece_of(&self, tau: f64) -> usize {
        let k = self.coeffs.len();
        ((tau * k as f64).floor().max(0.0) as usize).min(k - 1)
    }

    /// `lambda` at `tau` (values only, for the panel choice).
    fn value_re(&self, tau: f64) -> f64 {
        let k = self.piece_of(tau);
        let u = tau * self.coeffs.len() as f64 - k as f64;
        self.coeffs[k].iter().rev().fold(0.0, |a, c| a * u + c.re())
    }

    fn value(&self, tau: T) -> T {
        let k = self.piece_of(tau.re());
        let u = tau * T::cst(self.coeffs.len() as f64) - T::cst(k as f64);
        self.coeffs[k]
            .iter()
            .rev()
            .fold(T::zero(), |a, &c| a * u + c)
    }

    /// The Kronrod rule for `1 / lambda` on `[lo, hi]` over `T` (`hi` may be a dual).
    fn kronrod(&self, lo: f64, hi: T) -> T {
        let c = (hi + T::cst(lo)) * T::cst(0.5);
        let h = (hi - T::cst(lo)) * T::cst(0.5);
        let mut k = self.value(c).recip() * T::cst(WGK[7]);
        for j in 0..7 {
            let x = h * T::cst(XGK[j]);
            k += (self.value(c - x).recip() + self.value(c + x).recip()) * T::cst(WGK[j]);
        }
        k * h
    }

    /// The 15-point Kronrod estimate of `int_lo^hi 1 / lambda` and an error bound, on the
    /// values.
    fn kronrod_re(&self, lo: f64, hi: f64) -> (f64, f64) {
        let c = 0.5 * (lo + hi);
        let h = 0.5 * (hi - lo);
        let f = |t: f64| 1.0 / self.value_re(t);
        let fc = f(c);
        let (mut k, mut g) = (WGK[7] * fc, WG[3] * fc);
        for j in 0..7 {
            let (f1, f2) = (f(c - h * XGK[j]), f(c + h * XGK[j]));
            k += WGK[j] * (f1 + f2);
            if j % 2 == 1 {
                g += WG[j / 2] * (f1 + f2);
            }
        }
        // |K - G| bounds the error of the Gauss rule and, by far, that of the Kronrod rule
        // (QUADPACK's rescaling of it is optimistic for the partial panels `[lo, tau]` that
        // `time` integrates with the same rule)
        (k * h, ((k - g) * h).abs())
    }

    /// Panels by global adaptive bisection, one piece at least each (a piece boundary is a
    /// possible kink of `lambda''`), then the times at their starts over `T`.
    fn build_panels(&mut self) {
        let n = self.coeffs.len();
        let mut panels: Vec<(f64, f64, f64, f64)> = (0..n)
            .map(|k| {
                let (lo, hi) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
                let (v, e) = self.kronrod_re(lo, hi);
                (lo, hi, v, e)
            })
            .collect();
        loop {
            let total: f64 = panels.iter().map(|p| p.2).sum();
            let err: f64 = panels.iter().map(|p| p.3).sum();
            if !total.is_finite() || err <= TIME_REL_TOL * total.abs() || panels.len() >= MAX_PANELS
            {
                self.error_bound = if total.is_finite() {
                    err
                } else {
                    f64::INFINITY
                };
                break;
            }
            let (i, _) =
                panels.iter().enumerate().fold(
                    (0, -1.0),
                    |b, (i, p)| {
                        if p.3 > b.1 {
                            (i, p.3)
                        } else {
                            b
                        }
                    },
                );
            let (lo, hi, _, _) = panels.swap_remove(i);
            let m = 0.5 * (lo + hi);
            let (v1, e1) = self.kronrod_re(lo, m);
            let (v2, e2) = self.kronrod_re(m, hi);
            panels.push((lo, m, v1, e1));
            panels.push((m, hi, v2, e2));
        }
        panels.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut t = T::zero();
        self.panels = panels
            .iter()
            .map(|&(lo, hi, _, _)| {
                let p = Panel { lo, hi, t_lo: t };
                t += self.kronrod(lo, T::cst(hi));
                p
            })
            .collect();
        self.t_f = t;
    }

    fn time(&self, tau: T) -> T {
        let x = tau.re();
        if x >= 1.0 {
            // (a dual `tau` keeps its derivative `1 / lambda(1)`)
            return self.t_f + (tau - T::one()) * self.value(T::one()).recip();
        }
        if x <= 0.0 {
            return tau * self.value(T::zero()).recip();
        }
        let i = self.panels.partition_point(|p| p.lo <= x).saturating_sub(1);
        let p = &self.panels[i];
        p.t_lo + self.kronrod(p.lo, tau)
    }

    /// Taylor coefficients in `tau` about `tau`.
    fn taylor(&self, tau: T, len: usize) -> Vec<T> {
        let n = self.coeffs.len();
        let k = self.piece_of(tau.re());
        let u = tau * T::cst(n as f64) - T::cst(k as f64);
        let a = &self.coeffs[k];
        let mut out = vec![T::zero(); len];
        // b_j = sum_{i >= j} C(i, j) a_i u^(i - j), times K^j for d/dtau = K d/du
        let mut scale = 1.0;
        for (j, o) in out.iter_mut().enumerate() {
            if j >= a.len() {
                break;
            }
            let mut s = T::zero();
            for i in (j..a.len()).rev() {
                s = s * u + a[i] * T::cst(binomial(i, j));
            }
            *o = s * T::cst(scale);
            scale *= n as f64;
        }
        out
    }

    fn jet(&self, tau: T) -> [T; 4] {
        let t = self.taylor(tau, 4);
        [t[0], t[1], t[2] * T::cst(2.0), t[3] * T::cst(6.0)]
    }
}

impl Piecewise<f64> {
    fn min_on_unit(&self) -> (f64, f64) {
        let n = self.coeffs.len();
        const SAMPLES: usize = 64;
        let mut best = (f64::INFINITY, 0.0);
        let total = n * SAMPLES;
        for i in 0..=total {
            let t = i as f64 / total as f64;
            let v = self.value_re(t);
            if v < best.0 || v.is_nan() {
                best = (v, t);
                if v.is_nan() {
                    return best;
                }
            }
        }
        // golden section on the sample's neighbourhood
        let h = 1.0 / total as f64;
        let (mut a, mut b) = ((best.1 - h).max(0.0), (best.1 + h).min(1.0));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..60 {
            let (c, d) = (b - g * (b - a), a + g * (b - a));
            if self.value_re(c) < self.value_re(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let m = 0.5 * (a + b);
        let v = self.value_re(m);
        if v < best.0 {
            (v, m)
        } else {
            best
        }
    }
}

/// `C(n, k)` as a float.
pub(crate) fn binomial(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    (0..k).fold(1.0, |a, i| a * (n - i) as f64 / (i + 1) as f64)
}

/// The monomial coefficients `a_j` of the Bernstein polynomial `sum_i b_i C(m,i) x^i
/// (1-x)^(m-i)`: `a_j = C(m, j) sum_{i <= j} (-1)^(j-i) C(j, i) b_i`.
pub(crate) fn bernstein_to_monomial<T: Scalar>(b: &[T]) -> Vec<T> {
    let m = b.len() - 1;
    (0..=m)
        .map(|j| {
            let mut s = T::zero();
            for (i, &bi) in b.iter().enumerate().take(j + 1) {
                let sign = if (j - i) % 2 == 0 { 1.0 } else { -1.0 };
                s += bi * T::cst(sign * binomial(j, i));
            }
            s * T::cst(binomial(m, j))
        })
        .collect()
}

/// The clamped uniform knot vector of a B-spline of degree `d` on `k` pieces.
fn knots(d: usize, k: usize) -> Vec<f64> {
    let mut t = vec![0.0; d + 1];
    t.extend((1..k).map(|i| i as f64 / k as f64));
    t.extend(std::iter::repeat_n(1.0, d + 1));
    t
}

/// `m[i][j]`: the coefficient of `u^j` in the basis function `N_(piece + i, d)` on the
/// piece `piece` (local `u = K tau - piece`), by the Cox-de Boor recursion on polynomials.
pub(crate) fn bspline_piece_basis(d: usize, k: usize, piece: usize) -> Vec<Vec<f64>> {
    let t = knots(d, k);
    let span = piece + d; // t[span] <= tau < t[span + 1]
                          // tau = (piece + u) / K as a polynomial in u
    let tau = [piece as f64 / k as f64, 1.0 / k as f64];
    // n[i] = N_(span - p + i, p) for i = 0..=p, as polynomials (coefficients in u)
    let mut n: Vec<Vec<f64>> = vec![vec![1.0]];
    for p in 1..=d {
        let mut next = vec![vec![0.0; p + 1]; p + 1];
        for (i, out) in next.iter_mut().enumerate() {
            let idx = span - p + i; // the basis function N_(idx, p)
                                    // (tau - t_idx) / (t_(idx+p) - t_idx) N_(idx, p-1)
            if i >= 1 {
                let den = t[idx + p] - t[idx];
                if den > 0.0 {
                    let lin = [(tau[0] - t[idx]) / den, tau[1] / den];
                    add_product(out, &n[i - 1], &lin);
                }
            }
            // (t_(idx+p+1) - tau) / (t_(idx+p+1) - t_(idx+1)) N_(idx+1, p-1)
            if i < p {
                let den = t[idx + p + 1] - t[idx + 1];
                if den > 0.0 {
                    let lin = [(t[idx + p + 1] - tau[0]) / den, -tau[1] / den];
                    add_product(out, &n[i], &lin);
                }
            }
        }
        n = next;
    }
    n.into_iter()
        .map(|mut c| {
            c.resize(d + 1, 0.0);
            c
        })
        .collect()
}

fn add_product(out: &mut [f64], a: &[f64], lin: &[f64; 2]) {
    for (j, &c) in a.iter().enumerate() {
        out[j] += c * lin[0];
        out[j + 1] += c * lin[1];
    }
}

/// The control points of a B-spline of degree `d >= 2` on `k` uniform pieces (a Bernstein
/// polynomial is `k = 1`) that reproduce the quadratic `q` exactly: by Marsden's identity
/// `P_i = f[t_(i+1), ..., t_(i+d)]`, the blossom of `f = c0 + c1 x + c2 x^2`, which is
/// `c0 + c1 mean(x) + c2 sum_(a<b) x_a x_b / C(d, 2)`.
pub(crate) fn quadratic_control_points(q: &Quadratic<f64>, d: usize, k: usize) -> Vec<f64> {
    let t = knots(d, k);
    (0..k + d)
        .map(|i| {
            let x = &t[i + 1..i + 1 + d];
            let mean = x.iter().sum::<f64>() / d as f64;
            let mut pairs = 0.0;
            for a in 0..d {
                for b in a + 1..d {
                    pairs += x[a] * x[b];
                }
            }
            q.c0 + q.c1 * mean + q.c2 * pairs / binomial(d, 2)
        })
        .collect()
}

/// The local monomial coefficients of every piece of the B-spline with control points `p`.
pub(crate) fn bspline_coefficients<T: Scalar>(p: &[T], d: usize, k: usize) -> Vec<Vec<T>> {
    (0..k)
        .map(|piece| {
            let m = bspline_piece_basis(d, k, piece);
            let mut c = vec![T::zero(); d + 1];
            for (i, row) in m.iter().enumerate() {
                for (j, &v) in row.iter().enumerate() {
                    if v != 0.0 {
                        c[j] += p[piece + i] * T::cst(v);
                    }
                }
            }
            c
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature;
    use num_dual::{first_derivative, third_derivative, Dual3_64, Dual64};

    fn spline(p: &[f64], d: usize, k: usize) -> SpeedProfile<f64> {
        SpeedProfile::Piecewise(Piecewise::new(bspline_coefficients(p, d, k)))
    }

    #[test]
    fn bspline_basis_is_a_partition_of_unity_and_c_d_minus_1() {
        for (d, k) in [(2, 1), (2, 5), (3, 1), (3, 4), (3, 9)] {
            let ones = vec![1.0; k + d];
            let s = spline(&ones, d, k);
            for i in 0..=50 {
                let tau = i as f64 / 50.0;
                assert!((s.jet(tau)[0] - 1.0).abs() < 1e-14, "{d} {k} {tau}");
            }
            // continuity of lambda .. lambda^(d-1) across every knot
            let p: Vec<f64> = (0..k + d).map(|i| 1.0 + ((i * 7) % 5) as f64).collect();
            let s = spline(&p, d, k);
            for knot in 1..k {
                let x = knot as f64 / k as f64;
                let (l, r) = (s.jet(x - 1e-12), s.jet(x + 1e-12));
                for o in 0..d {
                    assert!(
                        (l[o] - r[o]).abs() < 1e-8 * (1.0 + l[o].abs()),
                        "{d} {k} {o}"
                    );
                }
            }
        }
    }

    #[test]
    fn quadratic_embeds_exactly() {
        let q = Quadratic {
            c0: 0.7,
            c1: -1.1,
            c2: 1.6,
        };
        for (d, k) in [(2, 1), (3, 1), (6, 1), (2, 4), (3, 7)] {
            let p = quadratic_control_points(&q, d, k);
            let coeffs = if k == 1 {
                vec![bernstein_to_monomial(&p)]
            } else {
                bspline_coefficients(&p, d, k)
            };
            let s = SpeedProfile::Piecewise(Piecewise::new(coeffs));
            let qs = SpeedProfile::Quadratic(q);
            for i in 0..=40 {
                let tau = i as f64 / 40.0;
                let (a, b) = (s.jet(tau), qs.jet(tau));
                for o in 0..4 {
                    assert!((a[o] - b[o]).abs() < 1e-12, "{d} {k} {tau} {o}");
                }
                assert!((s.time(tau) - qs.time(tau)).abs() < 1e-12, "{d} {k} {tau}");
            }
        }
    }

    #[test]
    fn panels_stay_few_for_a_smooth_law() {
        let p = [2.0, 0.1, 3.0, 0.2, 1.5, 0.15];
        let s = Piecewise::new(bspline_coefficients(&p, 3, 3));
        assert!(s.panels.len() <= 24, "{}", s.panels.len());
        let s = Piecewise::new(bspline_coefficients(&[1.0; 11], 3, 8));
        assert_eq!(s.panels.len(), 8);
    }

    #[test]
    fn time_matches_adaptive_quadrature() {
        // a law that varies by a factor 20: the panels must adapt
        let p = [2.0, 0.1, 3.0, 0.2, 1.5, 0.15];
        for s in [
            spline(&p, 3, 3),
            spline(&p, 2, 4),
            SpeedProfile::Piecewise(Piecewise::new(vec![bernstein_to_monomial(&p)])),
        ] {
            for &tau in &[0.0, 0.05, 0.31, 0.5, 0.77, 0.999, 1.0] {
                // (the reference integrates between the knots, where `1 / lambda` is smooth)
                let knots = [0.0, 0.25, 1.0 / 3.0, 0.5, 2.0 / 3.0, 0.75, 1.0];
                let mut want = 0.0;
                for w in knots.windows(2).filter(|w| w[0] < tau) {
                    want +=
                        quadrature::integrate(|x| 1.0 / s.jet(x)[0], w[0], w[1].min(tau), 1e-15)
                            .unwrap();
                }
                assert!(
                    (s.time(tau) - want).abs() < 1e-10 * want.max(1.0),
                    "{tau}: {} vs {want}",
                    s.time(tau)
                );
            }
            assert!(s.time_error_bound() < 1e-12);
        }
    }

    #[test]
    fn jet_and_time_derivative_against_num_dual() {
        let p = [1.0, 0.4, 2.0, 0.7, 1.2];
        let make = |p: &[Dual3_64]| Piecewise::new(bspline_coefficients(p, 3, 2));
        let make1 = |p: &[Dual64]| Piecewise::new(bspline_coefficients(p, 3, 2));
        for &tau in &[0.1, 0.45, 0.62, 0.93] {
            let pd: Vec<Dual3_64> = p.iter().map(|&v| Dual3_64::from(v)).collect();
            let s = make(&pd);
            let (v, d1, d2, d3) = third_derivative(|x| s.value(x), tau);
            let j = spline(&p, 3, 2).jet(tau);
            for (a, b) in j.iter().zip([v, d1, d2, d3]) {
                assert!((a - b).abs() < 1e-11 * (1.0 + b.abs()), "{tau}: {a} vs {b}");
            }
            let pd: Vec<Dual64> = p.iter().map(|&v| Dual64::from(v)).collect();
            let s1 = make1(&pd);
            let (_, dt) = first_derivative(|x| s1.time(x), tau);
            assert!((dt - 1.0 / v).abs() < 1e-12, "{tau}");
        }
    }

    #[test]
    fn min_on_unit_finds_an_interior_dip() {
        let s = spline(&[1.0, 1.0, -2.0, 1.0, 1.0], 3, 2);
        let (m, at) = s.min_on_unit();
        assert!(m < 0.0 && (at - 0.5).abs() < 0.1, "{m} at {at}");
    }
}
