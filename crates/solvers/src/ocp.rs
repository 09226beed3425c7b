//! Minimum-time optimal control problems, the input of the direct transcriptions.
use flatness_core::Scalar;

/// `min t_f` subject to `x' = f(x, u)`, `x(0) = x_0`, `psi(x(t_f)) = 0`, box bounds on the
/// states and controls and on `t_f`, and path constraints `g(x, u) >= 0`.
///
/// The dynamics are generic over [`Scalar`], so the transcription differentiates them with
/// num-dual (first and second order, per node) and nobody writes a Jacobian by hand. They
/// are autonomous (no explicit time).
pub trait OptimalControlProblem {
    /// State dimension.
    fn state_dim(&self) -> usize;
    /// Control dimension.
    fn control_dim(&self) -> usize;
    /// `dx = f(x, u)`.
    fn dynamics<T: Scalar>(&self, x: &[T], u: &[T], dx: &mut [T]);
    /// Control bounds `(lower, upper)`.
    fn control_bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// State bounds `(lower, upper)`; none by default.
    fn state_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.state_dim();
        (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n])
    }
    /// `x(0)`.
    fn initial_state(&self) -> Vec<f64>;
    /// The target final state: the default final condition `x(t_f) = final_state()` and a
    /// reference for guesses.
    fn final_state(&self) -> Vec<f64>;
    /// Number of final conditions `psi(x(t_f)) = 0` (default: the state dimension).
    fn final_dim(&self) -> usize {
        self.state_dim()
    }
    /// The final conditions `psi(x(t_f))`, `final_dim()` values (default
    /// `x - final_state()`). Problems whose dynamics conserve a function of the state (the
    /// quaternion norm) impose fewer, independent conditions here, or the linearised
    /// constraints become rank deficient.
    fn final_residual<T: Scalar>(&self, x: &[T], r: &mut [T]) {
        let xf = self.final_state();
        for (ri, (xi, fi)) in r.iter_mut().zip(x.iter().zip(&xf)) {
            *ri = *xi - T::cst(*fi);
        }
    }
    /// Number of path constraints `g(x, u) >= 0`, imposed at every node (none by default).
    fn path_dim(&self) -> usize {
        0
    }
    /// The path constraints at one instant, [`path_dim`](Self::path_dim) values,
    /// nonnegative where they hold (normalised, as the bounds they stand for).
    fn path<T: Scalar>(&self, _x: &[T], _u: &[T], _g: &mut [T]) {}
    /// Bounds on the final time, `0 < lower < upper`.
    fn final_time_bounds(&self) -> (f64, f64);
    /// Names of the state components (for CSV headers).
    fn state_names(&self) -> Vec<String> {
        (0..self.state_dim()).map(|i| format!("x{i}")).collect()
    }
    /// Names of the control components.
    fn control_names(&self) -> Vec<String> {
        (0..self.control_dim()).map(|i| format!("u{i}")).collect()
    }
}
