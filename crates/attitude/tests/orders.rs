//! Higher orders up the ladder: orders 9 and 11 of the paper's Table 2 slew start from the
//! plan two orders lower (`attitude::slew::LADDER_FROM`), converge, fly to the target and are
//! never slower than the order below.
use attitude::slew::{solve, Maneuver, SlewSettings};
use attitude::{RigidBody, TorqueBounds};
use flatness_core::SpeedLawKind;

#[test]
fn each_order_is_at_or_below_the_order_two_lower() {
    let m = Maneuver::new(
        RigidBody::principal([1.0, 1.0, 1.0]).unwrap(),
        TorqueBounds::symmetric([1.0; 3]).unwrap(),
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap();
    let mut last = f64::INFINITY;
    for order in [5, 7, 9, 11] {
        let s = solve(
            &m,
            &SlewSettings {
                order,
                speed_law: SpeedLawKind::Eq36,
                ..SlewSettings::default()
            },
        )
        .unwrap();
        assert!(s.status.is_converged(), "order {order}: {:?}", s.status);
        let check = s.verify().unwrap();
        assert!(check.passed, "order {order}: {check:?}");
        assert!(
            s.tf <= last * (1.0 + 1e-9),
            "order {order}: {} above the order below ({last})",
            s.tf
        );
        last = s.tf;
    }
    // (the pseudospectral optimum is 3.2430: order 11 within 2 %)
    assert!(last < 3.2430 * 1.02, "{last}");
}
