//! Whole-solve benchmarks of the docking planner on the case of `examples/docking.toml`
//! (Boyarko, Yakimenko & Romano 2011: a chaser 10 m from a target tumbling at 2.2 deg/s),
//! both modes, orders 5 and 7, 50 points, the bounds met on the continuous controls, and each
//! mode's pseudospectral reference (40 nodes after 20, from the order-5 plan). Order 5 is the
//! baseline of order 7 and of the reference in the same run.
//!
//! `cargo bench --bench docking`
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use idvd::cli::spec::Spec;
use idvd::translation::docking::reference::{solve_reference, ReferenceSettings};
use idvd::translation::docking::{solve, DockingMode};

fn bench(c: &mut Criterion) {
    let text = std::fs::read_to_string("examples/docking.toml").expect("examples/docking.toml");
    let Spec::Docking(spec) = Spec::parse(&text).expect("a docking spec") else {
        panic!("examples/docking.toml is not a docking spec");
    };
    let DockingMode::Full { q_dock } = spec.docking.mode else {
        panic!("examples/docking.toml is in full mode");
    };
    let mut g = c.benchmark_group("docking");
    g.sample_size(10);
    for (name, mode) in [
        ("full", DockingMode::Full { q_dock }),
        ("port", DockingMode::Port { q_dock }),
    ] {
        for order in [5usize, 7] {
            let mut d = spec.docking.clone();
            d.mode = mode;
            let mut s = spec.settings.clone();
            s.order = order;
            s.plan.points = 50;
            let sol = solve(&d, &s).expect("docking solve");
            assert!(
                sol.status.is_converged(),
                "{name} order {order}: {:?}",
                sol.status
            );
            g.bench_function(BenchmarkId::new(format!("{name}_order{order}"), 50), |b| {
                b.iter(|| solve(&d, &s).unwrap().tf)
            });
            if order == 5 {
                let rs = ReferenceSettings::default();
                let r = solve_reference(&sol, &rs).expect("reference solve");
                assert!(r.status.is_converged(), "{name} reference: {:?}", r.status);
                let id = BenchmarkId::new(format!("{name}_pseudospectral"), rs.nodes);
                g.bench_function(id, |b| b.iter(|| solve_reference(&sol, &rs).unwrap().tf));
            }
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
