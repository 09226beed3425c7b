//! Adaptive Gauss-Kronrod (7-15) quadrature, for speed laws without a closed-form
//! integral and for checking those that have one.
use crate::CoreError;

/// Kronrod 15-point nodes on `[-1, 1]` (the positive half, then 0).
pub(crate) const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
/// Kronrod 15-point weights of [`XGK`].
pub(crate) const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_8,
];
/// Gauss 7-point weights of the odd-indexed nodes of [`XGK`] (and of 0, last).
pub(crate) const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

fn gk15<F: Fn(f64) -> f64>(f: &F, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut k = WGK[7] * fc;
    let mut g = WG[3] * fc;
    let mut fv = [(0.0, 0.0); 7];
    for j in 0..7 {
        let x = h * XGK[j];
        let (f1, f2) = (f(c - x), f(c + x));
        fv[j] = (f1, f2);
        k += WGK[j] * (f1 + f2);
        if j % 2 == 1 {
            g += WG[j / 2] * (f1 + f2);
        }
    }
    // QUADPACK's (QK15) error estimate: |K - G| rescaled by the integrand's variation.
    let mean = 0.5 * k;
    let mut asc = WGK[7] * (fc - mean).abs();
    let mut abs = WGK[7] * fc.abs();
    for j in 0..7 {
        asc += WGK[j] * ((fv[j].0 - mean).abs() + (fv[j].1 - mean).abs());
        abs += WGK[j] * (fv[j].0.abs() + fv[j].1.abs());
    }
    let h = h.abs();
    let (asc, abs) = (asc * h, abs * h);
    let mut err = ((k - g) * h).abs();
    if asc != 0.0 && err != 0.0 {
        err = asc * (200.0 * err / asc).powf(1.5).min(1.0);
    }
    err = err.max(50.0 * f64::EPSILON * abs);
    (k * (0.5 * (b - a)), err)
}

/// `int_a^b f` to absolute tolerance `tol` by globally adaptive bisection of 15-point
/// Gauss-Kronrod panels (the panel with the largest error is split first, as in
/// QUADPACK's QAG). Fails (never panics) if 5000 panels do not reach `tol`.
pub fn integrate<F: Fn(f64) -> f64>(f: F, a: f64, b: f64, tol: f64) -> Result<f64, CoreError> {
    let (v, e) = gk15(&f, a, b);
    let mut panels = vec![(a, b, v, e)];
    loop {
        let total: f64 = panels.iter().map(|p| p.2).sum();
        let err: f64 = panels.iter().map(|p| p.3).sum();
        if !total.is_finite() {
            return Err(CoreError::NotFinite("quadrature integrand"));
        }
        if err <= tol.max(100.0 * f64::EPSILON * total.abs()) {
            return Ok(total);
        }
        if panels.len() >= 5000 {
            return Err(CoreError::NoConvergence {
                what: "Gauss-Kronrod quadrature",
                detail: format!("error {err:.3e} > {tol:.3e} after 5000 panels on [{a}, {b}]"),
            });
        }
        let (i, _) =
            panels.iter().enumerate().fold(
                (0, -1.0),
                |best, (i, p)| if p.3 > best.1 { (i, p.3) } else { best },
            );
        let (lo, hi, _, _) = panels.swap_remove(i);
        let m = 0.5 * (lo + hi);
        let (v1, e1) = gk15(&f, lo, m);
        let (v2, e2) = gk15(&f, m, hi);
        panels.push((lo, m, v1, e1));
        panels.push((m, hi, v2, e2));
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn known_integrals() {
        let v = super::integrate(|x: f64| x.exp(), 0.0, 1.0, 1e-14).unwrap();
        assert!((v - (1f64.exp() - 1.0)).abs() < 1e-14);
        let v = super::integrate(|x: f64| 1.0 / (1e-3 + x * x), 0.0, 1.0, 1e-12).unwrap();
        let exact = (1.0 / 1e-3f64.sqrt()) * (1.0 / 1e-3f64.sqrt()).atan();
        assert!((v - exact).abs() < 1e-10);
    }
}
