//! The cost of running the SQP under argmin's `Executor` instead of calling it directly: the
//! order-5 and order-7 planner NLPs of Table 2 (50 points, the first start, every row
//! linearised, BFGS), each path solved 200 times, the two interleaved so that drifts of the
//! machine's speed hit both alike; the medians and their ratio.
//!
//! `cargo run --release --example argmin_overhead`
use argmin::core::Executor;
use idvd::attitude::slew::SlewProblem;
use idvd::core::trajectory::linspace;
use idvd::core::{FlatProblem, SpeedLawKind};
use idvd::paper::PAPER;
use idvd::solvers::argmin_sqp::{ArgminSqp, SqpIterState};
use idvd::solvers::idvd::{starts, HandWritten, IdvdNlp, Layout, Objective};
use idvd::solvers::{Sqp, SqpResult, SqpSettings};
use std::time::Instant;

const RUNS: usize = 200;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let m = PAPER[0].maneuver();
    println!("| order | direct (ms) | Executor (ms) | ratio |");
    println!("|---|---|---|---|");
    for order in [5usize, 7] {
        let problem = SlewProblem::new(&m, order)?;
        let layout = Layout::new(problem.boundary_len(), SpeedLawKind::Eq20, &[])?;
        let x0 = starts(&problem, &layout, 1, 1, false)?[0].clone();
        let hand = HandWritten(&problem);
        let nlp = || IdvdNlp::new(&hand, &layout, Objective::Time, linspace(50));
        let settings = SqpSettings::default();
        let direct = || Sqp::new(settings.clone()).solve(&mut nlp(), &x0);
        let executor = || -> Result<SqpResult, Box<dyn std::error::Error>> {
            let run = Executor::new(nlp(), ArgminSqp::new(Sqp::new(settings.clone())))
                .configure(|s: SqpIterState| s.param(x0.clone()))
                .run()?;
            run.solver.result().ok_or("no SQP result".into())
        };
        if direct().x != executor()?.x {
            return Err("the two paths made different iterates".into());
        }
        let (mut a, mut b) = (Vec::with_capacity(RUNS), Vec::with_capacity(RUNS));
        for k in 0..RUNS {
            // alternate which path runs first
            for first in [k % 2 == 0, k % 2 == 1] {
                let t = Instant::now();
                if first {
                    std::hint::black_box(direct());
                    a.push(t.elapsed().as_secs_f64());
                } else {
                    std::hint::black_box(executor()?);
                    b.push(t.elapsed().as_secs_f64());
                }
            }
        }
        let (a, b) = (median(a), median(b));
        println!(
            "| {order} | {:.3} | {:.3} | {:.3} |",
            1e3 * a,
            1e3 * b,
            b / a
        );
    }
    Ok(())
}
