//! A vehicle model written outside the crates: a planar cart-pendulum-free "rover" whose
//! flat output is its 2-D position, driven by a force along x and y with linear drag.
//! It plugs into the same `FlatOutput` / `SpeedLaw` / `InverseDynamics` pipeline.
//!
//! Run with `cargo run --example custom_model`.
use idvd::core::speed_law::Eq36;
use idvd::core::trajectory::{linspace, sample};
use idvd::core::{CoreError, InverseDynamics, Jet, Scalar, SpeedLaw};
use idvd::translation::{match_boundary, EndPoint};
use nalgebra::{Vector2, Vector4};

/// `m r_tt + c r_t = F` in the plane.
struct DraggedRover {
    mass: f64,
    drag: f64,
}

impl<T: Scalar> InverseDynamics<T> for DraggedRover {
    type Flat = Vector2<T>;
    type State = Vector4<T>;
    type Control = Vector2<T>;
    fn required_order(&self) -> usize {
        2
    }
    fn state_names(&self) -> Vec<String> {
        ["x", "y", "vx", "vy"].map(String::from).to_vec()
    }
    fn control_names(&self) -> Vec<String> {
        ["Fx", "Fy"].map(String::from).to_vec()
    }
    fn inverse_dynamics(&self, y: &Jet<Vector2<T>>) -> Result<(Vector4<T>, Vector2<T>), CoreError> {
        let (r, v, a) = (y.d[0], y.d[1], y.d[2]);
        let f = a * T::cst(self.mass) + v * T::cst(self.drag);
        Ok((Vector4::new(r[0], r[1], v[0], v[1]), f))
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let p = [0.1, 0.05, 0.0]; // lambda(tau) = 0.1 + 0.05 tau
    let start = EndPoint {
        derivatives: vec![Vector2::new(0.0, 0.0), Vector2::new(0.0, 0.0)],
    };
    let end = EndPoint {
        derivatives: vec![Vector2::new(10.0, 5.0), Vector2::new(0.0, 0.0)],
    };
    let curve = match_boundary(
        &start,
        &end,
        &Eq36.taylor(&p, 0.0, 2),
        &Eq36.taylor(&p, 1.0, 2),
    )?;
    let rover = DraggedRover {
        mass: 2.0,
        drag: 0.3,
    };
    let tr = sample(&curve, &Eq36, &p, &rover, &linspace(11))?;
    println!(
        "t_f = {:.4} s, max |F| = {:?}",
        Eq36.final_time(&p),
        tr.max_abs_control()
    );
    print!("{}", tr.to_csv());
    Ok(())
}
