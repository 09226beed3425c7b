use idvd::solvers::{ClarabelQp, DenseQp, GoldfarbIdnani, QpSolver};
use nalgebra::{DMatrix, DVector};
fn parse(l: &str) -> Vec<f64> {
    l.trim()
        .trim_start_matches('[')
        .trim_end_matches(']')
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse().unwrap())
        .collect()
}
fn main() {
    let t = std::fs::read_to_string("/tmp/qp_dump.txt").unwrap();
    let l: Vec<&str> = t.lines().collect();
    let g = parse(l[1]);
    let c = parse(l[2]);
    let a = parse(l[3]);
    let b = parse(l[4]);
    let n = c.len();
    let m = b.len();
    let qp = DenseQp {
        g: DMatrix::from_column_slice(n, n, &g),
        c: DVector::from_vec(c),
        a_eq: DMatrix::zeros(0, n),
        b_eq: DVector::zeros(0),
        a_in: DMatrix::from_row_slice(m, n, &a),
        b_in: DVector::from_vec(b),
    };
    println!("n {n} m {m} cond(G) {:.2e}", {
        let e = qp.g.clone().symmetric_eigenvalues();
        e.max() / e.min()
    });
    for (name, sol) in [
        ("gi", GoldfarbIdnani::default().solve(&qp)),
        ("clarabel", ClarabelQp::default().solve(&qp)),
    ] {
        let sol = sol.unwrap();
        let r = &qp.g * &sol.x + &qp.c - qp.a_in.transpose() * &sol.y_in;
        let sl = &qp.a_in * &sol.x - &qp.b_in;
        println!(
            "{name}: obj {:.12e} stat {:.2e} minslack {:.2e} active {:?}",
            sol.objective,
            r.amax(),
            sl.min(),
            sol.y_in
                .iter()
                .enumerate()
                .filter(|(_, &y)| y > 1e-12)
                .map(|(i, y)| (i, (y * 1e4).round() / 1e4))
                .collect::<Vec<_>>()
        );
    }
}
