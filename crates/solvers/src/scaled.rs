//! Diagonal variable scaling of an [`Nlp`]: the solver works on `z` with `x = s * z`. Each
//! capability of the problem is one of the scaled problem.
use crate::nlp::{Gradient, Jacobian, LagrangianHessian, Nlp, NlpDims, Screening};
use crate::SolverError;
use nalgebra::DMatrix;

/// `prob` seen through `x = scale .* z` (each `scale_i > 0`), so that the quasi-Newton
/// model starts from variables of comparable size.
pub struct Scaled<'a, P: Nlp> {
    /// The original problem.
    pub inner: &'a mut P,
    /// Positive scale per variable.
    pub scale: Vec<f64>,
}

impl<P: Nlp> Scaled<'_, P> {
    /// `x = s .* z`.
    pub fn unscale(&self, z: &[f64]) -> Vec<f64> {
        z.iter().zip(&self.scale).map(|(a, b)| a * b).collect()
    }
    /// `z = x ./ s`.
    pub fn rescale(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.scale).map(|(a, b)| a / b).collect()
    }
}

impl<P: Nlp> Nlp for Scaled<'_, P> {
    fn dims(&self) -> NlpDims {
        self.inner.dims()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (lb, ub) = self.inner.bounds();
        (self.rescale(&lb), self.rescale(&ub))
    }
    fn eval(&mut self, z: &[f64], c_eq: &mut [f64], c_in: &mut [f64]) -> Result<f64, SolverError> {
        let x = self.unscale(z);
        self.inner.eval(&x, c_eq, c_in)
    }
}

impl<P: Gradient> Gradient for Scaled<'_, P> {
    fn gradient(&mut self, z: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
        let x = self.unscale(z);
        self.inner.gradient(&x, g)?;
        g.iter_mut().zip(&self.scale).for_each(|(gi, s)| *gi *= s);
        Ok(())
    }
}

impl<P: Jacobian> Jacobian for Scaled<'_, P> {
    fn jacobian(
        &mut self,
        z: &[f64],
        rows: &[usize],
        j_eq: &mut DMatrix<f64>,
        j_in: &mut DMatrix<f64>,
    ) -> Result<(), SolverError> {
        let x = self.unscale(z);
        self.inner.jacobian(&x, rows, j_eq, j_in)?;
        for (c, s) in self.scale.iter().enumerate() {
            j_eq.column_mut(c).scale_mut(*s);
            j_in.column_mut(c).scale_mut(*s);
        }
        Ok(())
    }
}

impl<P: LagrangianHessian> LagrangianHessian for Scaled<'_, P> {
    fn lagrangian_hessian(
        &mut self,
        z: &[f64],
        sigma: f64,
        y_eq: &[f64],
        y_in: &[f64],
        h: &mut DMatrix<f64>,
    ) -> Result<bool, SolverError> {
        let x = self.unscale(z);
        if !self.inner.lagrangian_hessian(&x, sigma, y_eq, y_in, h)? {
            return Ok(false);
        }
        for i in 0..self.scale.len() {
            for j in 0..self.scale.len() {
                h[(i, j)] *= self.scale[i] * self.scale[j];
            }
        }
        Ok(true)
    }
}

impl<P: Screening> Screening for Scaled<'_, P> {
    fn working_set(&self, z: &[f64], c_in: &[f64]) -> Vec<usize> {
        self.inner.working_set(&self.unscale(z), c_in)
    }
}
