//! Virtual-domain speed laws `lambda(tau) = dtau/dt > 0` and the time they imply (Eq. 19).
use crate::special::atan_sqrt_ratio;
use crate::speed_profile::{
    bernstein_to_monomial, bspline_coefficients, quadratic_control_points, Piecewise, SpeedProfile,
};
use crate::{CoreError, Scalar};

/// A family of positive speed laws `lambda(tau; p)` with parameter vector `p`.
///
/// The methods are generic over the scalar so that the cost `t_f = t(1)` and every
/// constraint built on `lambda` can be differentiated with dual numbers. Methods other
/// than [`SpeedLaw::check`] assume `p.len() == n_params()` (slice indexing panics otherwise).
pub trait SpeedLaw {
    /// Short name (`"eq20"`, `"eq36"`, ...).
    fn name(&self) -> &'static str;
    /// Length of the parameter vector.
    fn n_params(&self) -> usize;
    /// `[lambda, lambda', lambda'', lambda''']` at `tau` (a prime is d/dtau): the jet the
    /// virtual-to-time map needs up to the fourth time derivative (a quadrotor's snap).
    fn lambda<T: Scalar>(&self, p: &[T], tau: T) -> [T; 4];
    /// The first `len` Taylor coefficients `lambda^(j)(tau) / j!` about `tau`.
    fn taylor<T: Scalar>(&self, p: &[T], tau: T, len: usize) -> Vec<T>;
    /// `t(tau) = int_0^tau ds / lambda(s)` (Eq. 19).
    fn time<T: Scalar>(&self, p: &[T], tau: T) -> T;
    /// `t_f = t(1)`, the cost of a minimum-time problem.
    fn final_time<T: Scalar>(&self, p: &[T]) -> T {
        self.time(p, T::one())
    }
    /// Smooth inequality constraints `g_i(p) >= 0` that define the law's admissible set
    /// (the conditions the paper imposes; see each implementation).
    fn positivity<T: Scalar>(&self, p: &[T]) -> Vec<T>;
    /// Smallest value of `lambda` on `[0, 1]` and where it is attained.
    fn min_on_unit(&self, p: &[f64]) -> (f64, f64);
    /// Typed check that `p` has the right length, is finite, `lambda > 0` on `[0, 1]`, and
    /// `t_f` is a finite positive number.
    fn check(&self, p: &[f64]) -> Result<(), CoreError> {
        if p.len() != self.n_params() {
            return Err(CoreError::ParameterCount {
                expected: self.n_params(),
                got: p.len(),
            });
        }
        if p.iter().any(|x| !x.is_finite()) {
            return Err(CoreError::NotFinite("speed-law parameter"));
        }
        let (min, at) = self.min_on_unit(p);
        if min.is_nan() || min <= 0.0 {
            return Err(CoreError::SpeedLawNotPositive { min, at });
        }
        let tf = self.final_time(p);
        if tf.is_finite() && tf > 0.0 {
            Ok(())
        } else {
            Err(CoreError::FinalTime(tf))
        }
    }
}

/// `lambda(tau) = c0 + c1 tau + c2 tau^2`: the polynomial both of the paper's laws reduce to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quadratic<T> {
    /// Constant coefficient.
    pub c0: T,
    /// Linear coefficient.
    pub c1: T,
    /// Quadratic coefficient.
    pub c2: T,
}

impl<T: Scalar> Quadratic<T> {
    /// `[lambda, lambda', lambda'']` at `tau`.
    pub fn eval(&self, tau: T) -> [T; 3] {
        let two = T::cst(2.0);
        [
            self.c0 + tau * (self.c1 + tau * self.c2),
            self.c1 + two * self.c2 * tau,
            two * self.c2,
        ]
    }

    /// `[lambda, lambda', lambda'', lambda''' = 0]` at `tau`.
    pub fn jet(&self, tau: T) -> [T; 4] {
        let [l, l1, l2] = self.eval(tau);
        [l, l1, l2, T::zero()]
    }

    /// Taylor coefficients about `tau`.
    pub fn taylor(&self, tau: T, len: usize) -> Vec<T> {
        let [l, l1, l2] = self.eval(tau);
        let mut out = vec![T::zero(); len];
        for (k, v) in [l, l1, l2 * T::cst(0.5)].into_iter().enumerate().take(len) {
            out[k] = v;
        }
        out
    }

    /// `int_0^tau ds / lambda(s)` in closed form, stable for every discriminant
    /// `D = c1^2 - 4 c0 c2` and as `D -> 0` and `c2 -> 0`.
    ///
    /// With `m = 2 c0 + c1 tau` and `z = -D tau^2 / m^2`:
    /// `t = (2 tau / m) G(z)`, `G(z) = atan(sqrt z)/sqrt z` (`D < 0`), `atanh(sqrt(-z))/sqrt(-z)`
    /// (`D > 0`), 1 (`D = 0`; for `c2 = 0` this is `ln(1 + c1 tau / c0) / c1`). It follows from
    /// `atan x - atan y = atan((x - y)/(1 + x y))` applied to the textbook antiderivative
    /// `2/sqrt(-D) atan((2 c2 s + c1)/sqrt(-D))`. For a law positive on `[0, tau]`, `m <= 0`
    /// can only happen with `D < 0`, where `t = (2/r)(pi/2 - atan(m/(tau r)))`, `r = sqrt(-D)`.
    pub fn time(&self, tau: T) -> T {
        if tau.re() == 0.0 {
            return tau * self.c0.recip();
        }
        let m = T::cst(2.0) * self.c0 + self.c1 * tau;
        let disc = self.c1 * self.c1 - T::cst(4.0) * self.c0 * self.c2;
        if m.re() > 0.0 {
            let z = -disc * tau * tau / (m * m);
            T::cst(2.0) * tau / m * atan_sqrt_ratio(z)
        } else {
            let r = (-disc).sqrt();
            T::cst(2.0) / r * (T::cst(std::f64::consts::FRAC_PI_2) - (m / (tau * r)).atan())
        }
    }
}

impl Quadratic<f64> {
    /// Minimum on `[0, 1]` and its location (exact: endpoints or the vertex).
    pub fn min_on_unit(&self) -> (f64, f64) {
        let mut best = (self.c0, 0.0);
        let l1 = self.c0 + self.c1 + self.c2;
        if l1 < best.0 {
            best = (l1, 1.0);
        }
        if self.c2 > 0.0 {
            let v = -self.c1 / (2.0 * self.c2);
            if v > 0.0 && v < 1.0 {
                let lv = self.eval(v)[0];
                if lv < best.0 {
                    best = (lv, v);
                }
            }
        }
        best
    }
}

/// The paper's Eq. 20: `lambda = a + b tau^2 + c (1-tau)^2 + d (1-(1-tau)^2) + e (1-tau^2)`,
/// `p = [a, b, c, d, e]`, constrained by `a..e >= 0` (Appendix, step 1).
///
/// The five parameters span only three polynomial coefficients:
/// `lambda = (a + c + e) + 2 (d - c) tau + (b + c - d - e) tau^2`, so two directions of `p`
/// leave the law unchanged. With `a..e >= 0` the reachable laws are exactly the cone of
/// quadratics with Bernstein coefficients `p0 = lambda(0) >= 0`, `p2 = lambda(1) >= 0` and
/// `0 <= p1 = lambda(0) + lambda'(0)/2 <= p0 + p2` (see [`Eq20Cone`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Eq20;

impl Eq20 {
    /// The polynomial coefficients of Eq. 20.
    pub fn quadratic<T: Scalar>(p: &[T]) -> Quadratic<T> {
        let (a, b, c, d, e) = (p[0], p[1], p[2], p[3], p[4]);
        Quadratic {
            c0: a + c + e,
            c1: T::cst(2.0) * (d - c),
            c2: b + c - d - e,
        }
    }
}

/// The paper's Eq. 36: `lambda = a + b tau + c tau^2`, `p = [a, b, c]`, admissible when
/// `lambda > 0` on `[0, 1]`.
///
/// Eq. 37 as printed (`4ac - 2b(1+b) > 0`) is wrong; the correct conditions are `a > 0`,
/// `a + b + c > 0` and, when the vertex `-b/(2c)` lies in `(0, 1)` with `c > 0`,
/// `a - b^2/(4c) > 0`, i.e. `4ac - b^2 > 0`. [`SpeedLaw::positivity`] returns them in a
/// C^1 form: `[lambda(0), lambda(1), lambda(clamp(-b/(2c), 0, 1))]` (the third equals
/// `lambda(0)` when `c <= 0`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Eq36;

impl Eq36 {
    /// The polynomial coefficients of Eq. 36.
    pub fn quadratic<T: Scalar>(p: &[T]) -> Quadratic<T> {
        Quadratic {
            c0: p[0],
            c1: p[1],
            c2: p[2],
        }
    }
}

/// Eq. 20's cone without its redundancy: `lambda` in Bernstein form
/// `p0 (1-tau)^2 + 2 p1 tau (1-tau) + p2 tau^2`, `p = [p0, p1, p2]`, constrained by
/// `p0, p1, p2 >= 0` and `p1 <= p0 + p2` -- the same set of laws as Eq. 20 with
/// `a..e >= 0` (each generator of Eq. 20 is an extreme ray), in three parameters.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Eq20Cone;

impl Eq20Cone {
    /// The polynomial coefficients.
    pub fn quadratic<T: Scalar>(p: &[T]) -> Quadratic<T> {
        let two = T::cst(2.0);
        Quadratic {
            c0: p[0],
            c1: two * (p[1] - p[0]),
            c2: p[0] - two * p[1] + p[2],
        }
    }
    /// Eq. 20 parameters `[a, b, c, d, e]` that give the same law (a preimage).
    pub fn to_eq20(p: &[f64]) -> [f64; 5] {
        // p = c*(1,0,0) + b*(0,0,1) + d*(0,1,1) + e*(1,1,0): split p1 between d and e.
        let (p0, p1, p2) = (p[0], p[1], p[2]);
        let d = (p1 * p2 / (p0 + p2).max(f64::MIN_POSITIVE))
            .min(p2)
            .max(0.0);
        let e = (p1 - d).max(0.0);
        [0.0, p2 - d, p0 - e, d, e]
    }
}

macro_rules! quadratic_law {
    ($ty:ty, $name:expr, $n:expr) => {
        impl SpeedLaw for $ty {
            fn name(&self) -> &'static str {
                $name
            }
            fn n_params(&self) -> usize {
                $n
            }
            fn lambda<T: Scalar>(&self, p: &[T], tau: T) -> [T; 4] {
                Self::quadratic(p).jet(tau)
            }
            fn taylor<T: Scalar>(&self, p: &[T], tau: T, len: usize) -> Vec<T> {
                Self::quadratic(p).taylor(tau, len)
            }
            fn time<T: Scalar>(&self, p: &[T], tau: T) -> T {
                Self::quadratic(p).time(tau)
            }
            fn positivity<T: Scalar>(&self, p: &[T]) -> Vec<T> {
                self.constraints(p)
            }
            fn min_on_unit(&self, p: &[f64]) -> (f64, f64) {
                Self::quadratic(p).min_on_unit()
            }
        }
    };
}

quadratic_law!(Eq20, "eq20", 5);
quadratic_law!(Eq36, "eq36", 3);
quadratic_law!(Eq20Cone, "eq20-cone", 3);

impl Eq20 {
    fn constraints<T: Scalar>(&self, p: &[T]) -> Vec<T> {
        p.to_vec()
    }
}

impl Eq20Cone {
    fn constraints<T: Scalar>(&self, p: &[T]) -> Vec<T> {
        vec![p[0], p[1], p[2], p[0] + p[2] - p[1]]
    }
}

impl Eq36 {
    fn constraints<T: Scalar>(&self, p: &[T]) -> Vec<T> {
        let q = Self::quadratic(p);
        let at = if q.c2.re() > 0.0 {
            let v = -q.c1 / (T::cst(2.0) * q.c2);
            if v.re() <= 0.0 {
                T::zero()
            } else if v.re() >= 1.0 {
                T::one()
            } else {
                v
            }
        } else {
            T::zero()
        };
        vec![q.eval(T::zero())[0], q.eval(T::one())[0], q.eval(at)[0]]
    }
}

/// Highest degree of a [`SpeedLawKind::Bernstein`] law.
pub const MAX_BERNSTEIN_DEGREE: usize = 12;
/// Degrees of a [`SpeedLawKind::BSpline`] law (C^1 at least, so that controls made of
/// `lambda'` stay continuous).
pub const BSPLINE_DEGREES: std::ops::RangeInclusive<usize> = 2..=3;
/// Most pieces of a [`SpeedLawKind::BSpline`] law.
pub const MAX_BSPLINE_PIECES: usize = 32;

/// The speed-law families by name, for configuration files and planners: the paper's
/// quadratics and two richer families that contain them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedLawKind {
    /// [`Eq20`], the paper's five-parameter law with `a..e >= 0`.
    Eq20,
    /// [`Eq36`], `a + b tau + c tau^2` constrained only by `lambda > 0` on `[0, 1]`.
    Eq36,
    /// [`Eq20Cone`], Eq. 20's admissible set in three Bernstein parameters.
    Eq20Cone,
    /// A polynomial of degree `degree` in Bernstein form,
    /// `lambda = sum_i p_i C(m, i) tau^i (1 - tau)^(m - i)`, `m + 1` parameters kept
    /// `p_i > 0` (sufficient for `lambda > 0` by the convex-hull property; the quadratics
    /// are the case `m = 2`, and every quadratic is one of degree `m >= 2`).
    Bernstein {
        /// Polynomial degree `m`, 2 to [`MAX_BERNSTEIN_DEGREE`].
        degree: usize,
    },
    /// A B-spline of degree `degree` (2 or 3: C^1 or C^2) on `pieces` uniform pieces with a
    /// clamped knot vector, `pieces + degree` control points kept `p_i > 0` (the first and
    /// last are `lambda(0)` and `lambda(1)`).
    #[serde(rename = "bspline")]
    BSpline {
        /// Polynomial degree of each piece.
        degree: usize,
        /// Number of uniform pieces, 1 to [`MAX_BSPLINE_PIECES`].
        pieces: usize,
    },
}

impl SpeedLawKind {
    /// Parse `"eq20"`, `"eq36"` or `"eq20-cone"` (the families with a size are built
    /// with their fields).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "eq20" => Some(Self::Eq20),
            "eq36" => Some(Self::Eq36),
            "eq20-cone" => Some(Self::Eq20Cone),
            _ => None,
        }
    }

    /// Whether the law is one quadratic (the paper's families).
    pub fn is_quadratic(&self) -> bool {
        matches!(self, Self::Eq20 | Self::Eq36 | Self::Eq20Cone)
    }

    /// A typed check of the family's size: the degree and piece count within their
    /// ranges (the message names the field at fault).
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            Self::Bernstein { degree } if !(2..=MAX_BERNSTEIN_DEGREE).contains(&degree) => Err(
                format!("degree {degree}: a Bernstein law has degree 2 to {MAX_BERNSTEIN_DEGREE}"),
            ),
            Self::BSpline { degree, .. } if !BSPLINE_DEGREES.contains(&degree) => Err(format!(
                "degree {degree}: a B-spline law has degree {} to {}",
                BSPLINE_DEGREES.start(),
                BSPLINE_DEGREES.end()
            )),
            Self::BSpline { pieces, .. } if !(1..=MAX_BSPLINE_PIECES).contains(&pieces) => Err(
                format!("pieces {pieces}: a B-spline law has 1 to {MAX_BSPLINE_PIECES} pieces"),
            ),
            _ => Ok(()),
        }
    }

    /// Parameters of the constant law `lambda = c`.
    pub fn constant(&self, c: f64) -> Vec<f64> {
        match self {
            Self::Eq20 => vec![c, 0.0, 0.0, 0.0, 0.0],
            Self::Eq36 => vec![c, 0.0, 0.0],
            Self::Eq20Cone => vec![c, c, c],
            // (the basis is a partition of unity)
            _ => vec![c; self.n_params()],
        }
    }

    /// Parameters that multiply the law by `s > 0` (every law here is linear in `p`).
    pub fn scaled(&self, p: &[f64], s: f64) -> Vec<f64> {
        p.iter().map(|v| v * s).collect()
    }

    /// Parameters of this kind that give the quadratic `q`, when it is in the kind's
    /// admissible set (Eq. 20 and its cone need `q` in the cone of [`Eq20`]; the Bernstein
    /// and B-spline laws need the control points that reproduce `q` to be positive, which
    /// holds whenever `q`'s own Bernstein coefficients are).
    pub fn from_quadratic(&self, q: Quadratic<f64>) -> Option<Vec<f64>> {
        let cone = [q.c0, q.c0 + 0.5 * q.c1, q.c0 + q.c1 + q.c2];
        let in_cone = cone.iter().all(|&v| v >= 0.0) && cone[1] <= cone[0] + cone[2];
        match *self {
            Self::Eq36 => Some(vec![q.c0, q.c1, q.c2]),
            Self::Eq20Cone => in_cone.then(|| cone.to_vec()),
            Self::Eq20 => in_cone.then(|| Eq20Cone::to_eq20(&cone).to_vec()),
            Self::Bernstein { degree } => {
                let p = quadratic_control_points(&q, degree, 1);
                p.iter().all(|&v| v > 0.0).then_some(p)
            }
            Self::BSpline { degree, pieces } => {
                let p = quadratic_control_points(&q, degree, pieces);
                p.iter().all(|&v| v > 0.0).then_some(p)
            }
        }
    }

    /// The parameters as functions of the polynomial coefficients, for the kinds where that
    /// map is one-to-one (Eq. 36, the cone); `None` for Eq. 20 (redundant) and the richer
    /// families.
    pub fn params_of_quadratic<T: Scalar>(&self, q: &Quadratic<T>) -> Option<Vec<T>> {
        match self {
            Self::Eq36 => Some(vec![q.c0, q.c1, q.c2]),
            Self::Eq20Cone => Some(vec![q.c0, q.c0 + q.c1 * T::cst(0.5), q.c0 + q.c1 + q.c2]),
            _ => None,
        }
    }

    /// The polynomial coefficients of a quadratic law (`None` for the richer families).
    pub fn quadratic<T: Scalar>(&self, p: &[T]) -> Option<Quadratic<T>> {
        match self {
            Self::Eq20 => Some(Eq20::quadratic(p)),
            Self::Eq36 => Some(Eq36::quadratic(p)),
            Self::Eq20Cone => Some(Eq20Cone::quadratic(p)),
            _ => None,
        }
    }

    /// The law of the parameters `p`, ready to evaluate.
    pub fn profile<T: Scalar>(&self, p: &[T]) -> SpeedProfile<T> {
        match *self {
            Self::Eq20 => Eq20::quadratic(p).into(),
            Self::Eq36 => Eq36::quadratic(p).into(),
            Self::Eq20Cone => Eq20Cone::quadratic(p).into(),
            Self::Bernstein { .. } => {
                SpeedProfile::Piecewise(Piecewise::new(vec![bernstein_to_monomial(p)]))
            }
            Self::BSpline { degree, pieces } => {
                SpeedProfile::Piecewise(Piecewise::new(bspline_coefficients(p, degree, pieces)))
            }
        }
    }
}

impl SpeedLaw for SpeedLawKind {
    fn name(&self) -> &'static str {
        match self {
            Self::Eq20 => Eq20.name(),
            Self::Eq36 => Eq36.name(),
            Self::Eq20Cone => Eq20Cone.name(),
            Self::Bernstein { .. } => "bernstein",
            Self::BSpline { .. } => "bspline",
        }
    }
    fn n_params(&self) -> usize {
        match *self {
            Self::Eq20 => 5,
            Self::Eq36 | Self::Eq20Cone => 3,
            Self::Bernstein { degree } => degree + 1,
            Self::BSpline { degree, pieces } => degree + pieces,
        }
    }
    fn lambda<T: Scalar>(&self, p: &[T], tau: T) -> [T; 4] {
        self.profile(p).jet(tau)
    }
    fn taylor<T: Scalar>(&self, p: &[T], tau: T, len: usize) -> Vec<T> {
        self.profile(p).taylor(tau, len)
    }
    fn time<T: Scalar>(&self, p: &[T], tau: T) -> T {
        self.profile(p).time(tau)
    }
    fn positivity<T: Scalar>(&self, p: &[T]) -> Vec<T> {
        match self {
            Self::Eq20 => Eq20.positivity(p),
            Self::Eq36 => Eq36.positivity(p),
            Self::Eq20Cone => Eq20Cone.positivity(p),
            _ => p.to_vec(),
        }
    }
    fn min_on_unit(&self, p: &[f64]) -> (f64, f64) {
        self.profile(p).min_on_unit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature;
    use num_dual::first_derivative;
    use proptest::prelude::*;

    fn check_time(q: Quadratic<f64>) {
        let scale = 1.0 / q.min_on_unit().0;
        for &tau in &[0.0, 0.1, 0.5, 0.77, 1.0] {
            let want = quadrature::integrate(|s| 1.0 / q.eval(s)[0], 0.0, tau, 1e-14 * scale)
                .unwrap_or_else(|e| panic!("{q:?} {tau} {e}"));
            let got = q.time(tau);
            assert!(
                (got - want).abs() < 1e-10 * (1.0 + want.abs()),
                "{q:?} tau={tau}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn time_all_discriminant_signs() {
        check_time(Quadratic {
            c0: 1.0,
            c1: -1.0,
            c2: 1.0,
        }); // D < 0
        check_time(Quadratic {
            c0: 1.0,
            c1: -2.0,
            c2: 1.0 + 1e-6,
        }); // D ~ 0-, min 1e-6
        check_time(Quadratic {
            c0: 1.0,
            c1: 2.0,
            c2: 1.0,
        }); // D = 0 exactly, root at -1
        check_time(Quadratic {
            c0: 1.0,
            c1: 1.0,
            c2: 0.0,
        }); // c2 = 0, D > 0
        check_time(Quadratic {
            c0: 1.0,
            c1: 1.0,
            c2: 1e-12,
        }); // c2 -> 0
        check_time(Quadratic {
            c0: 1.0,
            c1: 3.0,
            c2: -1.5,
        }); // D > 0 concave
        check_time(Quadratic {
            c0: 1.0,
            c1: -10.0,
            c2: 30.0,
        }); // m < 0 branch
        check_time(Quadratic {
            c0: 0.3,
            c1: 0.0,
            c2: 0.0,
        }); // constant
    }

    #[test]
    fn time_derivative_is_reciprocal_lambda() {
        let q = Quadratic {
            c0: 0.8,
            c1: -1.3,
            c2: 1.9,
        };
        for &tau in &[0.01f64, 0.4, 0.9] {
            let (_, dt) = first_derivative(
                |s: num_dual::Dual64| {
                    Quadratic {
                        c0: s * 0.0 + 0.8,
                        c1: s * 0.0 - 1.3,
                        c2: s * 0.0 + 1.9,
                    }
                    .time(s)
                },
                tau,
            );
            assert!((dt - 1.0 / q.eval(tau)[0]).abs() < 1e-12);
        }
    }

    #[test]
    fn eq20_expansion_and_cone() {
        let p = [0.3f64, 0.2, 0.5, 0.7, 0.1];
        let q = Eq20::quadratic(&p);
        for &tau in &[0.0f64, 0.3, 1.0] {
            let direct = p[0]
                + p[1] * tau * tau
                + p[2] * (1.0 - tau).powi(2)
                + p[3] * (1.0 - (1.0 - tau).powi(2))
                + p[4] * (1.0 - tau * tau);
            assert!((q.eval(tau)[0] - direct).abs() < 1e-15);
        }
        let cone = [q.c0, q.c0 + 0.5 * q.c1, q.c0 + q.c1 + q.c2];
        let qc = Eq20Cone::quadratic(&cone);
        assert!((qc.c1 - q.c1).abs() < 1e-15 && (qc.c2 - q.c2).abs() < 1e-15);
        let back = Eq20Cone::to_eq20(&cone);
        assert!(back.iter().all(|&x| x >= 0.0));
        let qb = Eq20::quadratic(&back);
        assert!(
            (qb.c0 - q.c0).abs() < 1e-14
                && (qb.c1 - q.c1).abs() < 1e-14
                && (qb.c2 - q.c2).abs() < 1e-14
        );
    }

    #[test]
    fn serde_names_are_the_law_names() {
        for k in [
            SpeedLawKind::Eq20,
            SpeedLawKind::Eq36,
            SpeedLawKind::Eq20Cone,
            SpeedLawKind::Bernstein { degree: 6 },
            SpeedLawKind::BSpline {
                degree: 3,
                pieces: 8,
            },
        ] {
            let v = serde_json::to_value(k).unwrap();
            let tag = match &v {
                serde_json::Value::String(s) => s.clone(),
                serde_json::Value::Object(m) => m.keys().next().unwrap().clone(),
                other => panic!("{other}"),
            };
            assert_eq!(tag, k.name());
            let back: SpeedLawKind = serde_json::from_value(v).unwrap();
            assert_eq!(back, k);
        }
    }

    #[test]
    fn check_rejects_bad_parameters() {
        assert!(matches!(
            Eq36.check(&[1.0, -2.0]),
            Err(CoreError::ParameterCount { .. })
        ));
        assert!(matches!(
            Eq36.check(&[1.0, f64::NAN, 0.0]),
            Err(CoreError::NotFinite(_))
        ));
        // a = 1, b = -3, c = 2.2: positive at both ends, negative at the vertex
        assert!(matches!(
            Eq36.check(&[1.0, -3.0, 2.2]),
            Err(CoreError::SpeedLawNotPositive { .. })
        ));
        assert!(Eq36.check(&[1.0, -3.0, 2.3]).is_ok());
    }

    proptest! {
        #[test]
        fn eq36_time_matches_quadrature(a in 0.05f64..3.0, b in -3.0f64..3.0, c in -3.0f64..3.0) {
            let q = Quadratic { c0: a, c1: b, c2: c };
            prop_assume!(q.min_on_unit().0 > 1e-2);
            let want = quadrature::integrate(|s| 1.0 / q.eval(s)[0], 0.0, 1.0, 1e-14).unwrap();
            prop_assert!((Eq36.final_time(&[a, b, c]) - want).abs() < 1e-10 * (1.0 + want));
        }

        #[test]
        fn eq36_positivity_matches_grid(a in -1.0f64..3.0, b in -4.0f64..4.0, c in -3.0f64..4.0) {
            let g = Eq36.positivity(&[a, b, c]);
            let ok = g.iter().all(|&x| x > 0.0);
            let grid_min = (0..=2000).map(|i| { let t = i as f64 / 2000.0; a + b * t + c * t * t })
                .fold(f64::INFINITY, f64::min);
            if grid_min.abs() > 1e-6 {
                prop_assert_eq!(ok, grid_min > 0.0);
            }
        }
    }
}
