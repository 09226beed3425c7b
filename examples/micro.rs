use idvd::attitude::slew::{Layout, Maneuver, SlewNlp};
use idvd::attitude::{RigidBody, TorqueBounds};
use idvd::core::trajectory::linspace;
use idvd::core::SpeedLawKind;
use idvd::solvers::Nlp;
use nalgebra::DMatrix;
use std::time::Instant;

fn main() {
    let m = Maneuver::new(
        RigidBody::principal([1.0, 1.0, 1.0]).unwrap(),
        TorqueBounds::symmetric([1.0; 3]).unwrap(),
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap();
    let layout = Layout::new(5, SpeedLawKind::Eq20, &[]).unwrap();
    let mut nlp = SlewNlp::new(&m, &layout, linspace(100));
    let x = vec![0.3, -0.2, 0.5, 0.1, 0.2, -0.4, 0.2, 0.01, 0.02, 0.03, 0.01];
    let d = nlp.dims();
    let mut ci = vec![0.0; d.m_in];
    let n = 2000;
    let t = Instant::now();
    for _ in 0..n {
        nlp.eval(&x, &mut [], &mut ci).unwrap();
    }
    println!(
        "eval (100 points): {:.2} us",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
    let rows: Vec<usize> = (0..30).map(|i| i * 19 % 600).collect();
    let mut je = DMatrix::zeros(0, 11);
    let mut ji = DMatrix::zeros(30, 11);
    let t = Instant::now();
    for _ in 0..n {
        nlp.jacobian(&x, &rows, &mut je, &mut ji).unwrap();
    }
    println!(
        "jacobian (30 rows, 30 points): {:.2} us",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
    let rows: Vec<usize> = vec![600, 601];
    let mut ji2 = DMatrix::zeros(2, 11);
    let t = Instant::now();
    for _ in 0..n {
        nlp.jacobian(&x, &rows, &mut je, &mut ji2).unwrap();
    }
    println!(
        "jacobian (law rows only: boundary matching): {:.2} us",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
    let mut g = vec![0.0; 11];
    let t = Instant::now();
    for _ in 0..n {
        nlp.gradient(&x, &mut g).unwrap();
    }
    println!(
        "gradient: {:.2} us",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
    let w = nlp.working_set(&x, &ci);
    println!("working set {}", w.len());
}
