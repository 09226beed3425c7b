//! QP engines on an IDVD-sized dense QP (17 variables, 600 inequality rows, about 10
//! active), Goldfarb-Idnani against Clarabel in the same run. `cargo bench --bench qp`
// the allocator `idvd` runs with (the `mimalloc` feature; `--no-default-features` for the
// system allocator)
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{criterion_group, criterion_main, Criterion};
use idvd::solvers::{ClarabelQp, DenseQp, GoldfarbIdnani, QpSolver};
use nalgebra::{DMatrix, DVector};

fn qp(n: usize, m: usize) -> DenseQp {
    let mut s = 12345u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let l = DMatrix::from_fn(n, n, |_, _| rnd());
    let g = &l * l.transpose() + DMatrix::identity(n, n);
    let c = DVector::from_fn(n, |_, _| 5.0 * rnd());
    let a_in = DMatrix::from_fn(m, n, |_, _| rnd());
    let b_in = DVector::from_fn(m, |_, _| -1.0 - rnd().abs());
    DenseQp {
        g,
        c,
        a_eq: DMatrix::zeros(0, n),
        b_eq: DVector::zeros(0),
        a_in,
        b_in,
    }
}

fn bench(c: &mut Criterion) {
    let p = qp(17, 600);
    let active = GoldfarbIdnani::default()
        .solve(&p)
        .unwrap()
        .y_in
        .iter()
        .filter(|&&y| y > 0.0)
        .count();
    eprintln!("benchmark QP: 17 variables, 600 rows, {active} active at the solution");
    let mut g = c.benchmark_group("qp_17x600");
    g.bench_function("goldfarb_idnani", |b| {
        b.iter(|| GoldfarbIdnani::default().solve(&p).unwrap().objective)
    });
    g.bench_function("clarabel", |b| {
        b.iter(|| ClarabelQp::default().solve(&p).unwrap().objective)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
