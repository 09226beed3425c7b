//! The virtual-to-time map of derivatives, `d/dt = lambda d/dtau` (Eq. 19).
//!
//! With `'` = d/dtau and a dot = d/dt (derived here, checked against num-dual in the tests):
//!
//! * `y_t   = lambda y'` (Eq. 21, first line);
//! * `y_tt  = lambda^2 y'' + lambda lambda' y'` (Eq. 21 prints `y' lambda'`: a missing
//!   factor `lambda`, since `d lambda / dt = lambda lambda'`);
//! * `y_ttt = lambda^3 y''' + 3 lambda^2 lambda' y'' + (lambda lambda'^2 + lambda^2 lambda'') y'`
//!   (Eq. 32 prints `2 lambda lambda' y'' + lambda' lambda^2 y''`, which is not the
//!   coefficient `3 lambda^2 lambda'`).
use crate::{FlatValue, Jet, Scalar};

/// Map a `tau`-jet to a `t`-jet given `lam = [lambda, lambda', lambda'']` at the same point.
pub fn virtual_to_time<T: Scalar, V: FlatValue<T>>(y: &Jet<V>, lam: [T; 3]) -> Jet<V> {
    let [l, l1, l2] = lam;
    let mut d = [V::zero(); 4];
    d[0] = y.d[0];
    if y.order >= 1 {
        d[1] = y.d[1] * l;
    }
    if y.order >= 2 {
        d[2] = y.d[2] * (l * l) + y.d[1] * (l * l1);
    }
    if y.order >= 3 {
        d[3] = y.d[3] * (l * l * l)
            + y.d[2] * (T::cst(3.0) * l * l * l1)
            + y.d[1] * (l * l1 * l1 + l * l * l2);
    }
    Jet::new(d, y.order)
}

/// The inverse map: a `t`-jet to a `tau`-jet (used to turn boundary rates into
/// virtual-domain boundary derivatives, Eqs. 25-28).
pub fn time_to_virtual<T: Scalar, V: FlatValue<T>>(y: &Jet<V>, lam: [T; 3]) -> Jet<V> {
    let [l, l1, l2] = lam;
    let mut d = [V::zero(); 4];
    d[0] = y.d[0];
    if y.order >= 1 {
        d[1] = y.d[1] * l.recip();
    }
    if y.order >= 2 {
        d[2] = (y.d[2] - d[1] * (l * l1)) * (l * l).recip();
    }
    if y.order >= 3 {
        d[3] = (y.d[3] - d[2] * (T::cst(3.0) * l * l * l1) - d[1] * (l * l1 * l1 + l * l * l2))
            * (l * l * l).recip();
    }
    Jet::new(d, y.order)
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::{third_derivative, Dual3_64};

    // y(tau) = sin(2 tau) + tau^3 ; tau(t) defined implicitly by dtau/dt = lambda(tau).
    fn y<D: Scalar>(tau: D) -> D {
        (tau * 2.0).sin() + tau.powi(3)
    }
    fn lambda<D: Scalar>(tau: D) -> D {
        (tau * 0.7).exp() + tau * tau * 0.3 + 0.5
    }

    #[test]
    fn composed_function_matches_num_dual() {
        // tau(t) near t0 from its Taylor series: tau' = lambda, tau'' = lambda lambda', ...
        for &tau0 in &[0.0f64, 0.3, 0.9, 1.0] {
            let (l, l1, l2, _) = third_derivative(lambda, tau0);
            let (y0, y1, y2, y3) = third_derivative(y, tau0);
            // tau(t) Taylor: tau_t = l, tau_tt = l l1, tau_ttt = l (l1^2 + l l2)
            let tau_t = Dual3_64::new(tau0, l, l * l1, l * (l1 * l1 + l * l2));
            let comp = y(tau_t);
            let jet = Jet::new([y0, y1, y2, y3], 3);
            let tj = virtual_to_time(&jet, [l, l1, l2]);
            for (k, (a, b)) in
                tj.d.iter()
                    .zip([comp.re, comp.v1, comp.v2, comp.v3])
                    .enumerate()
            {
                assert!(
                    (a - b).abs() < 1e-12 * (1.0 + b.abs()),
                    "order {k}: {a} vs {b}"
                );
            }
            let back = time_to_virtual(&tj, [l, l1, l2]);
            for k in 0..4 {
                assert!((back.d[k] - jet.d[k]).abs() < 1e-12 * (1.0 + jet.d[k].abs()));
            }
        }
    }

    #[test]
    fn printed_eq21_is_wrong() {
        // the paper's y_tt = y'' l^2 + y' l' differs from the composition when l != 1
        let tau0 = 0.4f64;
        let (l, l1, l2, _) = third_derivative(lambda, tau0);
        let (y0, y1, y2, y3) = third_derivative(y, tau0);
        let tj = virtual_to_time(&Jet::new([y0, y1, y2, y3], 3), [l, l1, l2]);
        let printed = y2 * l * l + y1 * l1;
        assert!((printed - tj.d[2]).abs() > 1e-3);
    }
}
