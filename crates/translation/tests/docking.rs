//! Docking with a tumbling target: the case of the literature in both modes and with the
//! frame's rotation, flown forward by an independent integration; random geometries either
//! verify or fail with a status that says so; bad input is a typed error.
use attitude::Quat;
use flatness_core::rng::SplitMix64;
use solvers::idvd::PlanSettings;
use translation::docking::{
    default_plan, solve, Docking, DockingMode, DockingSettings, DockingSolution,
};
use translation::TransferError;

const Q_DOCK: [f64; 4] = [0.0, 0.0, 1.0, 0.0];

fn settings(order: usize, points: usize) -> DockingSettings {
    DockingSettings {
        order,
        plan: PlanSettings {
            points,
            ..default_plan()
        },
        ..DockingSettings::default()
    }
}

fn full() -> DockingMode {
    DockingMode::Full {
        q_dock: Quat::new(Q_DOCK[0], Q_DOCK[1], Q_DOCK[2], Q_DOCK[3]),
    }
}

/// Converged, and flown forward: the ports within 1 cm and 1 mm/s, (full mode) the attitude
/// within 0.1 deg and the relative rate within 0.01 deg/s, the continuous force and torque
/// within their bounds and the path outside the keep-out sphere.
fn assert_docks(d: &Docking, sol: &DockingSolution) {
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    let c = sol.verify().unwrap();
    assert!(c.passed, "{c:?}");
    assert!(c.port_position_error_m < 0.01, "{c:?}");
    assert!(c.port_velocity_error_mps < 1e-3, "{c:?}");
    if let DockingMode::Full { .. } = d.mode {
        assert!(c.attitude_error_deg.unwrap() < 0.1, "{c:?}");
        assert!(c.rate_error_degps.unwrap() < 0.01, "{c:?}");
    }
    for i in 0..3 {
        assert!(sol.max_abs_force_dense[i] <= d.force_max[i] * (1.0 + 1e-6));
        assert!(sol.max_abs_torque_dense[i] <= d.torque_bounds.max[i] * (1.0 + 1e-6));
    }
    assert!(c.min_keep_out_distance_m >= 2.0 * (1.0 - 1e-6), "{c:?}");
    assert!(sol.tf > 0.0 && sol.tf.is_finite());
}

#[test]
fn the_literature_case_docks_in_full_mode() {
    let d = Docking::literature(full());
    let sol = solve(&d, &settings(5, 25)).unwrap();
    assert_docks(&d, &sol);
    // the bang-bang bounds: a tenth of a newton over 100 kg covers the ~8 m in no less than
    // 2 sqrt(8 / 1e-3) s
    assert!(sol.tf > 2.0 * (8.0f64 / 1e-3).sqrt(), "t_f {}", sol.tf);
}

/// A cubic B-spline speed law in both modes: docks (flown forward) and never later than the
/// free quadratic it starts from.
#[test]
fn a_b_spline_speed_law_docks_no_later_than_the_quadratic() {
    use flatness_core::SpeedLawKind;
    for mode in [
        full(),
        DockingMode::Port {
            q_dock: full().q_dock(),
        },
    ] {
        let d = Docking::literature(mode);
        let with = |speed_law| {
            let mut s = settings(5, 25);
            s.plan.speed_law = speed_law;
            solve(&d, &s).unwrap()
        };
        let quadratic = with(SpeedLawKind::Eq36);
        let rich = with(SpeedLawKind::BSpline {
            degree: 3,
            pieces: 8,
        });
        assert_docks(&d, &rich);
        assert!(
            rich.tf <= quadratic.tf * (1.0 + 1e-9),
            "{} > {}",
            rich.tf,
            quadratic.tf
        );
    }
}

#[test]
fn the_port_mode_docks_no_later_than_the_full_mode() {
    let s = settings(5, 25);
    let full_sol = solve(&Docking::literature(full()), &s).unwrap();
    let d = Docking::literature(DockingMode::Port {
        q_dock: full().q_dock(),
    });
    let sol = solve(&d, &s).unwrap();
    assert_docks(&d, &sol);
    // the port mode relaxes the full mode's end conditions
    assert!(sol.tf < full_sol.tf, "port {} full {}", sol.tf, full_sol.tf);
}

/// The case in `mode` at orders 5 and 7 (50 points): order 7 docks, and earlier.
fn orders_5_and_7(mode: DockingMode) -> (DockingSolution, DockingSolution) {
    let d = Docking::literature(mode);
    let low = solve(&d, &settings(5, 50)).unwrap();
    let high = solve(&d, &settings(7, 50)).unwrap();
    assert_docks(&d, &high);
    assert!(high.tf < low.tf, "order 7 {} order 5 {}", high.tf, low.tf);
    (low, high)
}

/// Order 7 starts from the order-5 plan (raised) among its starts, and its larger family
/// docks earlier.
#[test]
fn order_7_docks_earlier_than_order_5_in_full_mode() {
    let (low, high) = orders_5_and_7(full());
    assert_eq!(
        high.starts, 5,
        "the generated starts and the raised order-5 plan"
    );
    assert!(
        high.iterations > low.iterations,
        "the order-5 iterations are counted"
    );
}

/// The port mode at order 7: the exchange round that adds its better branch's moving rows
/// starts with the fine solve's quasi-Newton model, whose steps the line search keeps
/// cutting until the model restarts (`SqpSettings::restart_after_cuts`; kept, it crept
/// about 730 cut steps, 1511 iterations in all).
#[test]
fn the_port_mode_at_order_7_docks_earlier_than_order_5_without_a_creep() {
    let (_, high) = orders_5_and_7(DockingMode::Port {
        q_dock: full().q_dock(),
    });
    assert!(high.iterations < 1100, "{} iterations", high.iterations);
}

#[test]
fn the_exact_model_with_the_frame_rotation_docks() {
    let mut d = Docking::literature(full());
    d.frame_rotation = true;
    let sol = solve(&d, &settings(5, 25)).unwrap();
    assert_docks(&d, &sol);
}

/// Uniform random directions and attitudes.
trait Geometry {
    fn unit_vector(&mut self) -> [f64; 3];
    fn quaternion(&mut self) -> Quat<f64>;
}

impl Geometry for SplitMix64 {
    fn unit_vector(&mut self) -> [f64; 3] {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let s = (1.0 - z * z).sqrt();
        [s * phi.cos(), s * phi.sin(), z]
    }

    fn quaternion(&mut self) -> Quat<f64> {
        let a = self.unit_vector();
        let h = self.range(0.0, std::f64::consts::PI);
        Quat::new(a[0] * h.sin(), a[1] * h.sin(), a[2] * h.sin(), h.cos())
    }
}

/// Random starts 5-15 m from the target, random attitudes of both bodies, target rates up to
/// 3 deg/s, both modes: a plan reported as converged flies to the port; the others say why.
#[test]
fn random_geometries_dock_or_say_why() {
    let mut g = SplitMix64::new(7);
    let mut verified = 0;
    let cases = 8;
    for case in 0..cases {
        let dist = 5.0 + 10.0 * g.uniform();
        let dir = g.unit_vector();
        let rate = 3f64.to_radians() * g.uniform();
        let axis = g.unit_vector();
        let mode = if case % 2 == 0 {
            full()
        } else {
            DockingMode::Port {
                q_dock: full().q_dock(),
            }
        };
        let d = Docking {
            r0: dir.map(|x| dist * x),
            q0: g.quaternion(),
            target_q0: g.quaternion(),
            target_w0: axis.map(|x| rate * x),
            ..Docking::literature(mode)
        };
        match solve(&d, &settings(5, 25)) {
            Ok(sol) if sol.status.is_converged() => {
                let c = sol.verify().unwrap();
                assert!(c.passed, "case {case}: converged but {c:?}");
                assert_docks(&d, &sol);
                verified += 1;
            }
            Ok(sol) => eprintln!("case {case}: {:?} (t_f {})", sol.status, sol.tf),
            Err(e) => eprintln!("case {case}: {e}"),
        }
    }
    // (the port mode's free final attitude leaves some of these at the iteration limit with
    // a feasible, verified trajectory whose optimality is not proven: reported as such)
    assert!(verified >= 6, "{verified} of {cases} verified");
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut d = Docking::literature(full());
    d.mass = -1.0;
    assert!(
        matches!(solve(&d, &settings(5, 25)), Err(TransferError::Invalid(m)) if m.contains("mass"))
    );
    let mut d = Docking::literature(full());
    d.r0 = [0.0, -1.5, 0.0];
    assert!(
        matches!(solve(&d, &settings(5, 25)), Err(TransferError::Invalid(m)) if m.contains("r0"))
    );
    let d = Docking::literature(full());
    assert!(
        matches!(solve(&d, &settings(6, 25)), Err(TransferError::Invalid(m)) if m.contains("order"))
    );
    let mut s = settings(5, 25);
    s.span_factor = 0.5;
    assert!(matches!(solve(&d, &s), Err(TransferError::Invalid(m)) if m.contains("span_factor")));
}

/// The pseudospectral docking from the IDVD plan, in both modes: it converges (KKT to 1e-8
/// in scaled units), its Lagrange controls fly to the port, and it docks earlier than the
/// IDVD plan, whose curves are smooth where the optimum is bang-bang. The full mode on 24
/// nodes, to stay quick; the port mode with the default 20 then 40 nodes, where it converges
/// only with the curvature of the final conditions (the chaser's free final attitude lies in
/// their null space); on one 24- or 40-node mesh it stops `Acceptable`.
#[test]
fn the_pseudospectral_docking_flies_and_bounds_the_plan_from_below() {
    use translation::docking::reference::{solve_reference, verify_reference, ReferenceSettings};
    let port = DockingMode::Port {
        q_dock: Quat::new(Q_DOCK[0], Q_DOCK[1], Q_DOCK[2], Q_DOCK[3]),
    };
    let quick = ReferenceSettings {
        nodes: 24,
        coarse_nodes: None,
        sqp: solvers::SparseSqpSettings::default().max_iter(150),
        ..ReferenceSettings::default()
    };
    for (mode, rs) in [(full(), quick), (port, ReferenceSettings::default())] {
        let d = Docking::literature(mode);
        let sol = solve(&d, &settings(5, 25)).unwrap();
        let r = solve_reference(&sol, &rs).unwrap();
        assert!(r.status.is_converged(), "{mode:?}: {:?}", r.status);
        let v = verify_reference(&d, &r).unwrap();
        assert!(v.passed, "{mode:?}: {v:?}");
        assert!(
            r.tf < sol.tf && r.tf > 0.8 * sol.tf,
            "{mode:?}: pseudospectral {} IDVD {}",
            r.tf,
            sol.tf
        );
    }
}

/// The planner's dual-number Jacobian of the coupled model equals central differences of its
/// constraints, at order 7 in port mode (33 effective variables: the widest problem the
/// docking plans, with duals of width 36).
#[test]
fn the_port_mode_jacobian_at_order_7_matches_differences() {
    use flatness_core::problem::FlatProblem;
    use flatness_core::trajectory::linspace;
    use flatness_core::SpeedLawKind;
    use nalgebra::DMatrix;
    use solvers::idvd::{starts, Duals, IdvdNlp, Layout, Objective};
    use solvers::{Jacobian, Nlp};
    use translation::docking::DockingProblem;

    let d = Docking::literature(DockingMode::Port {
        q_dock: Quat::new(Q_DOCK[0], Q_DOCK[1], Q_DOCK[2], Q_DOCK[3]),
    });
    let p = DockingProblem::new(&d, 7, 2000.0).unwrap();
    let layout = Layout::new(p.boundary_len(), SpeedLawKind::Eq20, &[]).unwrap();
    assert_eq!(layout.free().len(), 33);
    let x = starts(&p, &layout, 1, 1, false).unwrap().remove(0);
    let hints = p.hints();
    let duals = Duals(&p);
    let mut nlp = IdvdNlp::new(&duals, &layout, Objective::Time, linspace(9));
    let dims = nlp.dims();
    let mut c = vec![0.0; dims.m_in];
    let mut c_eq = vec![0.0; dims.m_eq];
    nlp.eval(&x, &mut c_eq, &mut c).unwrap();
    let rows: Vec<usize> = (0..dims.m_in).collect();
    let mut je = DMatrix::zeros(dims.m_eq, x.len());
    let mut j = DMatrix::zeros(rows.len(), x.len());
    nlp.jacobian(&x, &rows, &mut je, &mut j).unwrap();
    // (steps of 1e-4 of each variable's scale: truncation below 3e-5 relative, while smaller
    // steps meet rounding in the rows of the end point)
    let mut worst = 0.0f64;
    for col in 0..x.len() {
        let i = layout.free()[col];
        let scale = if i < layout.boundary_len() {
            hints.boundary_scale[i]
        } else {
            hints.speed_scale
        };
        let h = 1e-4 * x[col].abs().max(scale);
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[col] += h;
        xm[col] -= h;
        let (mut cp, mut cm) = (c.clone(), c.clone());
        nlp.eval(&xp, &mut c_eq.clone(), &mut cp).unwrap();
        nlp.eval(&xm, &mut c_eq.clone(), &mut cm).unwrap();
        for r in 0..rows.len() {
            let fd = (cp[r] - cm[r]) / (2.0 * h);
            worst = worst.max((j[(r, col)] - fd).abs() / (1.0 + fd.abs()));
        }
    }
    assert!(worst < 2e-4, "largest relative difference {worst:e}");
}
