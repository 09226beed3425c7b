//! One-dimensional extrema of the torque profile: Brent's method (golden section with
//! parabolic steps, Brent 1973, ch. 5) for the continuous maxima between grid points.

/// Minimum of `f` on `[a, b]` to an absolute `tol` in the argument: `(x, f(x))`. For a
/// unimodal `f` this is the minimiser; otherwise a local minimum inside the interval (or
/// an end point when the minimum is there).
pub fn brent_min(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, tol: f64) -> (f64, f64) {
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    let (mut a, mut b) = if a <= b { (a, b) } else { (b, a) };
    let mut x = a + CGOLD * (b - a);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let xm = 0.5 * (a + b);
        let tol1 = tol + 1e-12 * x.abs();
        let tol2 = 2.0 * tol1;
        if (x - xm).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            // parabola through x, w, v
            let r = (x - w) * (fx - fv);
            let q0 = (x - v) * (fx - fw);
            let mut p = (x - v) * q0 - (x - w) * r;
            let mut q = 2.0 * (q0 - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let etemp = e;
            e = d;
            if p.abs() < (0.5 * q * etemp).abs() && p > q * (a - x) && p < q * (b - x) {
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = tol1.copysign(xm - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= xm { a - x } else { b - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = f(u);
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    // the end points, where a monotone f has its minimum
    let (fa, fb) = (f(a), f(b));
    if fa < fx && fa <= fb {
        (a, fa)
    } else if fb < fx {
        (b, fb)
    } else {
        (x, fx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_interior_and_end_minima() {
        let (x, fx) = brent_min(|t| (t - 0.3).powi(2) + 1.0, 0.0, 1.0, 1e-12);
        assert!((x - 0.3).abs() < 1e-8 && (fx - 1.0).abs() < 1e-15);
        let (x, _) = brent_min(|t| (3.0 * t).cos(), 0.0, 2.0, 1e-12);
        assert!((x - std::f64::consts::PI / 3.0).abs() < 1e-8);
        // monotone: the minimum is at an end point
        let (x, fx) = brent_min(|t| t, 0.2, 0.5, 1e-12);
        assert!(x == 0.2 && fx == 0.2);
        let (x, _) = brent_min(|t| -t, 0.2, 0.5, 1e-12);
        assert!(x == 0.5);
    }
}
