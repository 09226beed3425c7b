//! Nodes, quadrature weights and differentiation matrices of Legendre-Gauss (LG) and
//! Legendre-Gauss-Radau (LGR) collocation on `[-1, 1]`: the building blocks of the Gauss
//! pseudospectral method (LG nodes, final state by Gauss quadrature) and its Radau variant.
//!
//! Nodes are found by Newton's method on the Legendre three-term recurrence from
//! Chebyshev-type initial guesses, weights from the closed forms, and differentiation
//! matrices from barycentric Lagrange weights computed in a scaled form that neither
//! overflows nor underflows for N in the hundreds.
use crate::SolverError;

/// `(P_n(x), P_n'(x), P_{n-1}(x))` by the three-term recurrence.
pub fn legendre(n: usize, x: f64) -> (f64, f64, f64) {
    if n == 0 {
        return (1.0, 0.0, 0.0);
    }
    let (mut p0, mut p1) = (1.0, x);
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    let nf = n as f64;
    let dp = if (1.0 - x * x).abs() > 1e-300 {
        nf * (p0 - x * p1) / (1.0 - x * x)
    } else {
        // P_n'(+-1) = (+-1)^(n-1) n (n+1) / 2
        let s = if x > 0.0 || n % 2 == 1 { 1.0 } else { -1.0 };
        s * nf * (nf + 1.0) / 2.0
    };
    (p1, dp, p0)
}

/// Nodes and weights of a quadrature rule on `[-1, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrature {
    /// Nodes, increasing.
    pub nodes: Vec<f64>,
    /// Weights.
    pub weights: Vec<f64>,
}

fn newton<F: Fn(f64) -> (f64, f64)>(f: F, mut x: f64) -> Result<f64, SolverError> {
    for _ in 0..100 {
        let (v, d) = f(x);
        let step = v / d;
        x -= step;
        if step.abs() <= 4.0 * f64::EPSILON * (1.0 + x.abs()) {
            return Ok(x);
        }
    }
    Err(SolverError::Invalid(format!(
        "Newton iteration for a Legendre root did not converge near {x}"
    )))
}

/// The `n` Legendre-Gauss nodes (roots of `P_n`) and weights `2 / ((1 - x^2) P_n'(x)^2)`;
/// exact for polynomials of degree `2n - 1`.
pub fn legendre_gauss(n: usize) -> Result<Quadrature, SolverError> {
    if n == 0 {
        return Err(SolverError::Invalid(
            "Legendre-Gauss needs at least one node".into(),
        ));
    }
    let mut nodes = Vec::with_capacity(n);
    let mut weights = Vec::with_capacity(n);
    for i in 0..n {
        // roots in increasing order; initial guess -cos(pi (4i + 3) / (4n + 2))
        let guess = -(std::f64::consts::PI * (4 * i + 3) as f64 / (4 * n + 2) as f64).cos();
        let x = newton(
            |x| {
                let (p, dp, _) = legendre(n, x);
                (p, dp)
            },
            guess,
        )?;
        let (_, dp, _) = legendre(n, x);
        nodes.push(x);
        weights.push(2.0 / ((1.0 - x * x) * dp * dp));
    }
    Ok(Quadrature { nodes, weights })
}

/// The `n` Legendre-Gauss-Radau nodes including `-1` (roots of `P_{n-1} + P_n`) and weights
/// (`2 / n^2` at `-1`, `(1 - x) / (n^2 P_{n-1}(x)^2)` elsewhere); exact for degree `2n - 2`.
pub fn legendre_gauss_radau(n: usize) -> Result<Quadrature, SolverError> {
    if n == 0 {
        return Err(SolverError::Invalid(
            "Legendre-Gauss-Radau needs at least one node".into(),
        ));
    }
    let nf = n as f64;
    let mut nodes = vec![-1.0];
    let mut weights = vec![2.0 / (nf * nf)];
    for i in 1..n {
        let guess = -(2.0 * std::f64::consts::PI * i as f64 / (2 * n - 1) as f64).cos();
        let f = |x: f64| {
            let (pn, dpn, pm) = legendre(n, x);
            let (_, dpm, _) = legendre(n - 1, x);
            (pn + pm, dpn + dpm)
        };
        let x = newton(f, guess)?;
        let (_, _, pm) = legendre(n, x);
        nodes.push(x);
        weights.push((1.0 - x) / (nf * nf * pm * pm));
    }
    Ok(Quadrature { nodes, weights })
}

/// Barycentric weights `1 / prod_{k != j} (x_j - x_k)`, rescaled by a common factor (which
/// cancels in every use) so that they stay in floating-point range.
pub fn barycentric_weights(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    let span = x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - x.iter().copied().fold(f64::INFINITY, f64::min);
    let c = if span > 0.0 { 4.0 / span } else { 1.0 };
    (0..n)
        .map(|j| {
            let mut p = 1.0;
            for k in 0..n {
                if k != j {
                    p *= c * (x[j] - x[k]);
                }
            }
            1.0 / p
        })
        .collect()
}

/// Differentiation matrix `D[i][j] = l_j'(t_i)` of the Lagrange basis on the support points
/// `support`, evaluated at `targets` (rows). When a target coincides with a support point
/// the row is the exact barycentric formula with the negative-sum diagonal.
pub fn differentiation_matrix(support: &[f64], targets: &[f64]) -> Vec<Vec<f64>> {
    let w = barycentric_weights(support);
    let n = support.len();
    targets
        .iter()
        .map(|&t| {
            let mut row = vec![0.0; n];
            if let Some(i) = support.iter().position(|&s| s == t) {
                let mut diag = 0.0;
                for j in 0..n {
                    if j != i {
                        row[j] = (w[j] / w[i]) / (support[i] - support[j]);
                        diag -= row[j];
                    }
                }
                row[i] = diag;
            } else {
                // l_j(t) = (w_j / (t - x_j)) / sum_k w_k / (t - x_k); differentiate the quotient
                let s: f64 = (0..n).map(|k| w[k] / (t - support[k])).sum();
                let s1: f64 = (0..n).map(|k| -w[k] / (t - support[k]).powi(2)).sum();
                for j in 0..n {
                    let a = w[j] / (t - support[j]);
                    let a1 = -w[j] / (t - support[j]).powi(2);
                    row[j] = (a1 * s - a * s1) / (s * s);
                }
            }
            row
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact_moment(k: usize) -> f64 {
        if k % 2 == 1 {
            0.0
        } else {
            2.0 / (k as f64 + 1.0)
        }
    }

    #[test]
    fn small_rules_are_the_textbook_ones() {
        let q = legendre_gauss(2).unwrap();
        assert!(
            (q.nodes[1] - 1.0 / 3f64.sqrt()).abs() < 1e-15 && (q.weights[0] - 1.0).abs() < 1e-15
        );
        let r = legendre_gauss_radau(2).unwrap();
        // roots of P1 + P2: x = -1, 1/3; weights 1/2, 3/2
        assert!(
            (r.nodes[1] - 1.0 / 3.0).abs() < 1e-15
                && (r.weights[0] - 0.5).abs() < 1e-15
                && (r.weights[1] - 1.5).abs() < 1e-14
        );
    }

    #[test]
    fn quadrature_is_exact_to_its_degree_up_to_200_nodes() {
        for n in [1usize, 5, 25, 100, 200] {
            let g = legendre_gauss(n).unwrap();
            let r = legendre_gauss_radau(n).unwrap();
            assert!(
                g.nodes.windows(2).all(|w| w[1] > w[0]) && r.nodes.windows(2).all(|w| w[1] > w[0])
            );
            // monomials are badly conditioned at high degree: use Legendre polynomials instead
            for k in 0..(2 * n).min(60) {
                let ig: f64 = g
                    .nodes
                    .iter()
                    .zip(&g.weights)
                    .map(|(&x, &w)| w * legendre(k, x).0)
                    .sum();
                let want = if k == 0 { 2.0 } else { 0.0 };
                assert!((ig - want).abs() < 1e-12, "LG n={n} k={k}: {ig}");
                if k <= 2 * n - 2 {
                    let ir: f64 = r
                        .nodes
                        .iter()
                        .zip(&r.weights)
                        .map(|(&x, &w)| w * legendre(k, x).0)
                        .sum();
                    assert!((ir - want).abs() < 1e-12, "LGR n={n} k={k}: {ir}");
                }
            }
            let sum: f64 = g.weights.iter().sum();
            assert!((sum - 2.0).abs() < 1e-12);
            if n >= 3 {
                let m4: f64 = g
                    .nodes
                    .iter()
                    .zip(&g.weights)
                    .map(|(&x, &w)| w * x.powi(4))
                    .sum();
                assert!((m4 - exact_moment(4)).abs() < 1e-13);
            }
        }
    }

    #[test]
    fn gauss_pseudospectral_differentiation_is_exact_for_polynomials() {
        // support: -1 and the LG nodes (N + 1 points), targets: the LG nodes
        for n in [4usize, 20, 100, 200] {
            let g = legendre_gauss(n).unwrap();
            let mut support = vec![-1.0];
            support.extend(&g.nodes);
            let d = differentiation_matrix(&support, &g.nodes);
            // a polynomial of degree n is interpolated exactly: P_n itself
            for (i, row) in d.iter().enumerate() {
                let v: f64 = row
                    .iter()
                    .zip(&support)
                    .map(|(a, &x)| a * legendre(n, x).0)
                    .sum();
                let want = legendre(n, g.nodes[i]).1;
                assert!(
                    (v - want).abs() < 1e-9 * (1.0 + want.abs()),
                    "n={n} i={i}: {v} vs {want}"
                );
            }
            // a smooth function converges spectrally
            let v: Vec<f64> = d
                .iter()
                .map(|row| {
                    row.iter()
                        .zip(&support)
                        .map(|(a, &x)| a * (2.0 * x).sin())
                        .sum()
                })
                .collect();
            let err = v
                .iter()
                .zip(&g.nodes)
                .map(|(a, &x)| (a - 2.0 * (2.0 * x).cos()).abs())
                .fold(0.0, f64::max);
            if n >= 20 {
                assert!(err < 1e-10, "n={n}: {err}");
            }
        }
    }

    #[test]
    fn off_grid_targets_and_radau() {
        let r = legendre_gauss_radau(12).unwrap();
        let d = differentiation_matrix(&r.nodes, &[0.123, 1.0]);
        for row in &d {
            let s: f64 = row.iter().sum();
            assert!(s.abs() < 1e-10, "derivative of a constant: {s}");
        }
        let v: f64 = d[0].iter().zip(&r.nodes).map(|(a, &x)| a * x.powi(5)).sum();
        assert!((v - 5.0 * 0.123f64.powi(4)).abs() < 1e-10);
    }
}
