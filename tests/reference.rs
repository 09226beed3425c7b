//! The Gauss pseudospectral reference: the true minimum-time slews, checked by forward
//! integration, the eigenaxis trap, typed errors, and a random robustness sample.
use idvd::attitude::slew::Maneuver;
use idvd::attitude::time_optimal::{self, Guess, ReferenceSettings, TimeOptimalSlew};
use idvd::attitude::{Quat, RigidBody, TorqueBounds};
use idvd::campaign::random_maneuver;
use idvd::solvers::argmin_sqp::SqpObservers;
use idvd::solvers::{Collocation, OptimalControlProblem, Pseudospectral};

fn case1_180() -> Maneuver {
    Maneuver::new(
        RigidBody::principal([1.0; 3]).unwrap(),
        TorqueBounds::symmetric([1.0; 3]).unwrap(),
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap()
}

fn idvd_guess(m: &Maneuver) -> Guess {
    Guess::idvd_default(m).unwrap()
}

fn settings(nodes: usize) -> ReferenceSettings {
    ReferenceSettings {
        nodes,
        ..ReferenceSettings::default()
    }
}

/// Share of node torque components within `tol` of a bound.
fn saturated_share(r: &time_optimal::ReferenceSolution, tol: f64) -> f64 {
    let u = &r.trajectory.node_controls;
    let sat = u
        .iter()
        .flatten()
        .filter(|v| (v.abs() - 1.0).abs() < tol)
        .count();
    sat as f64 / (3 * u.len()) as f64
}

#[test]
fn case1_180_is_bang_bang_non_eigenaxis_and_flies_to_the_target() {
    let m = case1_180();
    let r = time_optimal::solve(&m, &idvd_guess(&m), &settings(30), &SqpObservers::new()).unwrap();
    assert!(r.status.is_converged(), "{:?}", r.status);
    // Bilimoria-Wie: 3.2431; 30 nodes resolve it to about 1e-3
    assert!((r.tf - 3.2431).abs() < 5e-3, "t_f = {}", r.tf);
    assert!(r.tf < 3.5449 - 0.2, "must beat the eigenaxis slew");
    assert!(saturated_share(&r, 1e-5) > 0.8, "not bang-bang");
    // not an eigenaxis rotation: the rate leaves the z axis
    let off_axis = r
        .trajectory
        .node_states
        .iter()
        .map(|x| x[4].hypot(x[5]))
        .fold(0.0, f64::max);
    assert!(off_axis > 0.2, "max off-axis rate {off_axis}");
    let v = time_optimal::verify(&m, &r, 3000).unwrap();
    assert!(v.lagrange_attitude_error_deg < 1e-2, "{v:?}");
    assert!(v.lagrange_rate_error < 1e-3, "{v:?}");
    // the global polynomial overshoots, the clipped linear one does not (by construction)
    // but flies less accurately at this node count
    assert!(v.lagrange_overshoot > 0.0, "{v:?}");
    assert!(v.linear_attitude_error_deg < 3.0, "{v:?}");
    // states at the nodes are unit quaternions to the collocation accuracy
    for x in &r.trajectory.node_states {
        let n = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]).sqrt();
        assert!((n - 1.0).abs() < 1e-4, "|q| = {n}");
    }
}

#[test]
fn radau_variant_agrees_with_gauss() {
    let m = case1_180();
    let g = idvd_guess(&m);
    let gauss = time_optimal::solve(&m, &g, &settings(25), &SqpObservers::new()).unwrap();
    let radau = time_optimal::solve(
        &m,
        &g,
        &ReferenceSettings {
            collocation: Collocation::Radau,
            ..settings(25)
        },
        &SqpObservers::new(),
    )
    .unwrap();
    assert!(
        gauss.status.is_converged() && radau.status.is_converged(),
        "{:?} / {:?}",
        gauss.status,
        radau.status
    );
    assert!(
        (gauss.tf - radau.tf).abs() < 5e-3,
        "{} vs {}",
        gauss.tf,
        radau.tf
    );
    let v = time_optimal::verify(&m, &radau, 2000).unwrap();
    assert!(v.lagrange_attitude_error_deg < 0.05, "{v:?}");
}

#[test]
fn the_eigenaxis_guess_is_a_trap_and_a_perturbation_escapes_it() {
    let m = case1_180();
    let plain = time_optimal::solve(
        &m,
        &Guess::eigenaxis(&m, 0.0).unwrap(),
        &settings(20),
        &SqpObservers::new(),
    )
    .unwrap();
    // converges, but to the symmetric (eigenaxis-like) KKT point
    assert!(plain.status.is_converged(), "{:?}", plain.status);
    assert!(plain.tf > 3.5, "t_f = {}", plain.tf);
    let kicked = time_optimal::solve(
        &m,
        &Guess::eigenaxis(&m, 0.2).unwrap(),
        &settings(20),
        &SqpObservers::new(),
    )
    .unwrap();
    assert!(kicked.tf < 3.3, "t_f = {}", kicked.tf);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let m = case1_180();
    // a final quaternion that is not +-qf
    assert!(TimeOptimalSlew::new(&m, Quat::identity(), 10.0).is_err());
    assert!(TimeOptimalSlew::new(&m, m.qf, f64::NAN).is_err());
    let p = TimeOptimalSlew::new(&m, m.qf, 10.0).unwrap();
    assert_eq!((p.state_dim(), p.control_dim()), (7, 3));
    let one = Pseudospectral::gauss(1).solve(
        &p,
        3.0,
        &|_| vec![0.0; 7],
        &|_| vec![0.0; 3],
        &SqpObservers::new(),
    );
    assert!(one.is_err());
    let nan = Pseudospectral::gauss(10).solve(
        &p,
        3.0,
        &|_| vec![f64::NAN; 7],
        &|_| vec![0.0; 3],
        &SqpObservers::new(),
    );
    assert!(nan.is_err());
}

/// Success rate over `n` random maneuvers (axes, angles 30-180 deg, inertias), each
/// started from its IDVD solution; a success converges (or stops at the acceptable level),
/// beats the IDVD time and flies its Lagrange controls to within 0.01 deg of q_f.
fn campaign(n: u64, nodes: usize) -> (usize, Vec<String>) {
    let mut ok = 0;
    let mut failures = Vec::new();
    for seed in 0..n {
        let m = random_maneuver(seed, 0.0).unwrap();
        let g = idvd_guess(&m);
        let r = time_optimal::solve(&m, &g, &settings(nodes), &SqpObservers::new());
        let good = match &r {
            Ok(r) => {
                let v = time_optimal::verify(&m, r, 1000);
                r.status.is_success()
                    && r.tf <= g.tf() * (1.0 + 1e-6)
                    && v.is_ok_and(|v| v.lagrange_attitude_error_deg < 1e-2)
            }
            Err(_) => false,
        };
        if good {
            ok += 1;
        } else {
            failures.push(format!(
                "seed {seed}: {:?}",
                r.map(|r| (r.status, r.tf, g.tf()))
            ));
        }
    }
    (ok, failures)
}

#[test]
fn random_maneuvers_converge_from_the_idvd_warm_start() {
    let (ok, failures) = campaign(4, 20);
    assert_eq!(ok, 4, "{failures:?}");
}

/// The full robustness campaign: `cargo test --release --test reference -- --ignored`.
#[test]
#[ignore]
fn random_campaign_95_percent() {
    let n = 40;
    let (ok, failures) = campaign(n, 25);
    println!("{ok}/{n} random maneuvers converged; failures: {failures:?}");
    assert!(ok as f64 >= 0.95 * n as f64, "{failures:?}");
}

/// The paper's headline GPOPS row at 100 nodes (about 15 s in release).
#[test]
#[ignore]
fn case1_180_at_100_nodes_is_bilimoria_wie() {
    let m = case1_180();
    let r = time_optimal::solve(
        &m,
        &idvd_guess(&m),
        &ReferenceSettings {
            coarse_nodes: Some(25),
            ..settings(100)
        },
        &SqpObservers::new(),
    )
    .unwrap();
    assert!(r.status.is_converged(), "{:?}", r.status);
    assert!((r.tf - 3.2431).abs() <= 5e-4, "t_f = {}", r.tf);
}
