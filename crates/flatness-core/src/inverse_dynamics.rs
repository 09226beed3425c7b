//! Inverse dynamics: from the time derivatives of a flat output to states and controls.
use crate::{CoreError, FlatValue, Jet, Scalar};

/// A differentially flat model: states and controls as functions of the flat output
/// and its time derivatives (Eq. 6 for attitude: `omega = f1(q, q_t)`, `T = f2(q, q_t, q_tt)`).
pub trait InverseDynamics<T: Scalar> {
    /// The flat output's value space.
    type Flat: FlatValue<T>;
    /// The state at one instant.
    type State: Components;
    /// The control at one instant.
    type Control: Components;
    /// Time derivatives of the output the inversion needs (2 for a second-order system).
    fn required_order(&self) -> usize;
    /// Names of the state components, in the order [`Components::write`] emits them.
    fn state_names(&self) -> Vec<String>;
    /// Names of the control components.
    fn control_names(&self) -> Vec<String>;
    /// States and controls from the time-domain jet `y, y_t, y_tt, ...`, or
    /// [`CoreError::Singular`] where the inversion does not exist (a quadrotor at zero
    /// thrust, say).
    fn inverse_dynamics(
        &self,
        y: &Jet<Self::Flat>,
    ) -> Result<(Self::State, Self::Control), CoreError>;
}

/// Something that flattens to real components (for sampled trajectories and CSV output).
pub trait Components {
    /// Append the real parts of the components to `out`.
    fn write(&self, out: &mut Vec<f64>);
}

impl<T: Scalar, const D: usize> Components for nalgebra::SVector<T, D> {
    fn write(&self, out: &mut Vec<f64>) {
        out.extend(self.iter().map(|x| x.re()));
    }
}

impl<A: Components, B: Components> Components for (A, B) {
    fn write(&self, out: &mut Vec<f64>) {
        self.0.write(out);
        self.1.write(out);
    }
}

impl<A: Components, B: Components, C: Components> Components for (A, B, C) {
    fn write(&self, out: &mut Vec<f64>) {
        self.0.write(out);
        self.1.write(out);
        self.2.write(out);
    }
}

#[doc(hidden)]
pub fn _assert_flat_value<T: Scalar, V: FlatValue<T>>() {}
