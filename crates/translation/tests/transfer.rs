//! Planned transfers: bang-bang limits, forward integration to the end state, bounds and
//! the keep-out sphere on dense samples, and the effort objective.
use flatness_core::SpeedLawKind;
use solvers::idvd::{Feasibility, Objective, PlanSettings};
use translation::{solve, Dynamics, KeepOut, Transfer, TransferSettings};

fn line(order: usize, law: SpeedLawKind) -> f64 {
    let t = Transfer {
        mass: 100.0,
        force_max: [0.1; 3],
        force_norm_max: None,
        dynamics: Dynamics::DoubleIntegrator,
        r0: [0.0; 3],
        v0: [0.0; 3],
        rf: [10.0, 0.0, 0.0],
        vf: [0.0; 3],
        keep_out: None,
    };
    let s = TransferSettings {
        order,
        plan: PlanSettings {
            speed_law: law,
            ..PlanSettings::default()
        },
    };
    let r = solve(&t, &s).unwrap();
    assert!(
        r.status.is_converged(),
        "order {order} {law:?}: {:?}",
        r.status
    );
    let c = r.verify().unwrap();
    assert!(c.passed, "order {order} {law:?}: {c:?}");
    r.tf
}

/// Rest to rest along one axis, `d = 10 m`, `m = 100 kg`, `|F| <= 0.1 N`: the bang-bang
/// time `2 sqrt(d m / F) = 200 s` bounds every plan from below; the free positive quadratic
/// comes within 6 % of it at order 5 and within 3 % at order 7.
#[test]
fn a_double_integrator_approaches_the_bang_bang_time() {
    let bang = 2.0 * (10.0f64 * 100.0 / 0.1).sqrt();
    let mut tf = Vec::new();
    for order in [5, 7] {
        for law in [SpeedLawKind::Eq20, SpeedLawKind::Eq36] {
            let t = line(order, law);
            assert!(
                t >= bang,
                "order {order} {law:?}: {t} below the bang-bang {bang}"
            );
            tf.push(t);
        }
    }
    assert!(tf[1] <= 1.06 * bang, "order 5, free law: {}", tf[1]);
    assert!(tf[3] <= 1.03 * bang, "order 7, free law: {}", tf[3]);
    // a higher order is never slower
    assert!(tf[3] <= tf[1] * (1.0 + 1e-9));
}

/// The same line with the richer laws: within 0.5 % of the bang-bang time at order 5 (the
/// path is a straight line, so the whole gap of the quadratic law is its timing), and never
/// slower than the free quadratic, from whose plan the richer law starts.
#[test]
fn a_rich_speed_law_closes_the_double_integrators_gap() {
    let bang = 2.0 * (10.0f64 * 100.0 / 0.1).sqrt();
    let quadratic = line(5, SpeedLawKind::Eq36);
    for law in [
        SpeedLawKind::BSpline {
            degree: 3,
            pieces: 8,
        },
        SpeedLawKind::Bernstein { degree: 8 },
    ] {
        let t = line(5, law);
        eprintln!("{law:?}: {t} ({:+.3} %)", 100.0 * (t / bang - 1.0));
        assert!(t >= bang, "{law:?}: {t} below the bang-bang {bang}");
        assert!(t <= quadratic * (1.0 + 1e-9), "{law:?}: {t} > {quadratic}");
    }
    let t = line(
        5,
        SpeedLawKind::BSpline {
            degree: 3,
            pieces: 8,
        },
    );
    assert!(t <= 1.005 * bang, "order 5, cubic B-spline law: {t}");
}

fn rendezvous(keep_out: bool, norm: Option<f64>) -> Transfer {
    Transfer {
        mass: 100.0,
        force_max: [0.1; 3],
        force_norm_max: norm,
        dynamics: Dynamics::ClohessyWiltshire {
            mean_motion: 0.0010618,
        },
        r0: [0.0, -10.0, 0.0],
        v0: [0.0; 3],
        rf: [2.0, 10.0, 1.0],
        vf: [0.0, 0.01, 0.0],
        keep_out: keep_out.then_some(KeepOut {
            center: [0.0; 3],
            radius: 2.0,
        }),
    }
}

/// Clohessy-Wiltshire with a keep-out sphere on the straight line, and with a force-norm
/// bound: the planned force flown forward reaches the end state to 1e-6 relative, the
/// bounds hold on 4001 samples, and the path stays out of the sphere.
#[test]
fn a_cw_rendezvous_flies_to_its_end_state_within_its_bounds() {
    for (order, keep, norm) in [(5, true, None), (7, true, None), (5, false, Some(0.12))] {
        let t = rendezvous(keep, norm);
        let r = solve(
            &t,
            &TransferSettings {
                order,
                plan: PlanSettings {
                    speed_law: SpeedLawKind::Eq36,
                    ..PlanSettings::default()
                },
            },
        )
        .unwrap();
        assert!(r.status.is_converged(), "order {order}: {:?}", r.status);
        let c = r.verify().unwrap();
        assert!(c.passed, "order {order}: {c:?}");
        assert!(c.position_error <= 1e-6 * c.length_scale);
        if keep {
            assert!(
                c.min_keep_out_distance.unwrap() >= 2.0 * (1.0 - 1e-6),
                "{c:?}"
            );
        }
        if let Some(n) = norm {
            assert!(c.max_force_norm <= n * (1.0 + 1e-6), "{c:?}");
        }
        // the summary's dense maxima are those of the returned trajectory
        let tr = r.trajectory(Some(2001));
        let m = tr.max_abs_control();
        for i in 0..3 {
            assert!(
                m[i] <= r.max_abs_force_dense[i] + 1e-9,
                "{m:?} vs {:?}",
                r.max_abs_force_dense
            );
            assert!(m[i] <= 0.1 * (1.0 + 1e-6));
        }
    }
}

/// Minimum effort at a fixed `t_f`: the final time is the one asked for, and the effort is
/// below that of the minimum-time plan (which saturates the bounds).
#[test]
fn minimum_effort_at_a_fixed_final_time() {
    let t = rendezvous(false, None);
    let base = TransferSettings {
        order: 5,
        plan: PlanSettings {
            speed_law: SpeedLawKind::Eq36,
            feasibility: Feasibility::Continuous,
            ..PlanSettings::default()
        },
    };
    let fast = solve(&t, &base).unwrap();
    let tf = 1.5 * fast.tf;
    let mut s = base.clone();
    s.plan.objective = Objective::Effort { tf };
    let r = solve(&t, &s).unwrap();
    assert!(r.status.is_converged(), "{:?}", r.status);
    assert!((r.tf - tf).abs() < 1e-6 * tf, "{} vs {tf}", r.tf);
    assert!(r.verify().unwrap().passed);
    // the effort of the minimum-time plan, by the same quadrature (trapezoids in time)
    let effort = |sol: &translation::TransferSolution| {
        let tr = sol.trajectory(Some(4001));
        (1..tr.len())
            .map(|i| {
                let e = |k: usize| tr.controls[k].iter().map(|f| f * f).sum::<f64>();
                0.5 * (e(i) + e(i - 1)) * (tr.t[i] - tr.t[i - 1])
            })
            .sum::<f64>()
    };
    let (e_fast, e_slow) = (effort(&fast), effort(&r));
    assert!(
        (e_slow - r.objective).abs() < 1e-3 * r.objective,
        "{e_slow} vs {}",
        r.objective
    );
    assert!(e_slow < e_fast, "{e_slow} vs {e_fast}");
    // and the weighted sum lies between the two in final time
    s.plan.objective = Objective::TimeAndEffort { effort_weight: 1e3 };
    let w = solve(&t, &s).unwrap();
    assert!(w.status.is_converged(), "{:?}", w.status);
    assert!(w.tf >= fast.tf * (1.0 - 1e-9), "{} vs {}", w.tf, fast.tf);
}

/// The pseudospectral optimum of the same transfer (keep-out sphere as a path constraint):
/// below every IDVD plan, and IDVD at order 7 within 3 % of it; the Lagrange forces flown
/// forward reach the end state.
#[test]
fn idvd_is_within_a_few_percent_of_the_pseudospectral_optimum() {
    use translation::reference::{solve_reference, verify_reference, ReferenceSettings};
    let mut t = rendezvous(true, None);
    t.rf = [0.0, 10.0, 0.0];
    t.vf = [0.0; 3];
    let idvd = |order: usize| {
        solve(
            &t,
            &TransferSettings {
                order,
                plan: PlanSettings {
                    speed_law: SpeedLawKind::Eq36,
                    ..PlanSettings::default()
                },
            },
        )
        .unwrap()
    };
    let (five, seven) = (idvd(5), idvd(7));
    let r = solve_reference(
        &seven,
        &ReferenceSettings {
            nodes: 40,
            coarse_nodes: Some(20),
            ..ReferenceSettings::default()
        },
    )
    .unwrap();
    assert!(r.status.is_success(), "{:?}", r.status);
    let c = verify_reference(&t, &r).unwrap();
    assert!(c.passed, "{c:?}");
    assert!(
        r.tf <= seven.tf && seven.tf <= five.tf,
        "{} {} {}",
        r.tf,
        seven.tf,
        five.tf
    );
    assert!(seven.tf <= 1.03 * r.tf, "gap {}", seven.tf / r.tf - 1.0);
    for x in &r.trajectory.node_states {
        let d = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        assert!(d >= 2.0 * (1.0 - 1e-6), "{d}");
    }
}
