//! The decision vector of the IDVD transcription: the model's boundary block, then the
//! speed-law parameters; pinned entries are held fixed and the rest are the NLP variables.
use super::PlanError;
use flatness_core::{Scalar, SpeedLaw, SpeedLawKind};

/// Where each decision lives in the full vector `[boundary block, speed-law parameters]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    boundary_len: usize,
    /// Speed law the optimiser works on: Eq. 20 is replaced by [`SpeedLawKind::Eq20Cone`],
    /// the same admissible set without Eq. 20's two redundant directions (which make a
    /// quasi-Newton Hessian singular).
    law: SpeedLawKind,
    /// Speed law of the user's decision vectors.
    user_law: SpeedLawKind,
    /// Full vector with pinned values filled in.
    template: Vec<f64>,
    /// Indices of the free entries of the full vector (the NLP variables).
    free: Vec<usize>,
}

impl Layout {
    /// The layout of a boundary block of `boundary_len` entries under the user's speed law,
    /// with the entries `pins` (index, value) of the block held fixed.
    pub fn new(
        boundary_len: usize,
        user_law: SpeedLawKind,
        pins: &[(usize, f64)],
    ) -> Result<Self, PlanError> {
        user_law.validate().map_err(PlanError::Settings)?;
        let law = if user_law == SpeedLawKind::Eq20 {
            SpeedLawKind::Eq20Cone
        } else {
            user_law
        };
        let mut template = vec![0.0; boundary_len + law.n_params()];
        let mut pinned = vec![false; template.len()];
        for &(i, v) in pins {
            if i >= boundary_len {
                return Err(PlanError::Settings(format!(
                    "pin index {i} outside the boundary block of {boundary_len}"
                )));
            }
            if !v.is_finite() {
                return Err(PlanError::Settings(format!(
                    "pinned value {v} is not finite"
                )));
            }
            if pinned[i] {
                return Err(PlanError::Settings(format!("entry {i} is pinned twice")));
            }
            template[i] = v;
            pinned[i] = true;
        }
        let free = (0..template.len()).filter(|&i| !pinned[i]).collect();
        Ok(Self {
            boundary_len,
            law,
            user_law,
            template,
            free,
        })
    }

    /// Length of the boundary block.
    pub fn boundary_len(&self) -> usize {
        self.boundary_len
    }

    /// The speed law the optimiser works on.
    pub fn law(&self) -> SpeedLawKind {
        self.law
    }

    /// The speed law of the user's decision vectors.
    pub fn user_law(&self) -> SpeedLawKind {
        self.user_law
    }

    /// Indices of the free entries of the full vector.
    pub fn free(&self) -> &[usize] {
        &self.free
    }

    /// The full vector with pinned values and zeros elsewhere.
    pub fn template(&self) -> &[f64] {
        &self.template
    }

    /// Full vector from the NLP variables.
    pub fn full<T: Scalar>(&self, x: &[T]) -> Vec<T> {
        let mut f: Vec<T> = self.template.iter().map(|&v| T::cst(v)).collect();
        for (k, &i) in self.free.iter().enumerate() {
            f[i] = x[k];
        }
        f
    }

    /// NLP variables from a full vector.
    pub fn reduce(&self, full: &[f64]) -> Vec<f64> {
        self.free.iter().map(|&i| full[i]).collect()
    }

    /// A full vector in the user's speed law from the optimiser's.
    pub fn to_user(&self, full: &[f64]) -> Vec<f64> {
        let nb = self.boundary_len;
        let mut out = full[..nb].to_vec();
        let p = self
            .law
            .quadratic(&full[nb..])
            .and_then(|q| self.user_law.from_quadratic(q))
            .unwrap_or_else(|| full[nb..].to_vec());
        out.extend(p);
        out
    }

    /// A full vector in the optimiser's speed law from the user's (`None` when the law is
    /// outside the admissible set or the length is wrong).
    pub fn from_user(&self, full: &[f64]) -> Option<Vec<f64>> {
        let nb = self.boundary_len;
        if full.len() != nb + self.user_law.n_params() {
            return None;
        }
        let mut out = full[..nb].to_vec();
        match self.user_law.quadratic(&full[nb..]) {
            Some(q) => out.extend(self.law.from_quadratic(q)?),
            None => out.extend_from_slice(&full[nb..]),
        }
        Some(out)
    }

    /// Boundary block within a full vector.
    pub fn boundary<'a, T>(&self, full: &'a [T]) -> &'a [T] {
        &full[..self.boundary_len]
    }

    /// Speed-law parameters within a full vector.
    pub fn law_params<'a, T>(&self, full: &'a [T]) -> &'a [T] {
        &full[self.boundary_len..]
    }

    /// Variable bounds of the NLP: Eq. 20's `a..e` (and the cone's parameters) are bounded
    /// below by 0 (the paper's sign conditions) in addition to the positivity rows; the
    /// Bernstein and B-spline coefficients are kept positive by their rows alone.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let nb = self.boundary_len;
        let mut lb = vec![f64::NEG_INFINITY; self.free.len()];
        let ub = vec![f64::INFINITY; self.free.len()];
        if matches!(self.law, SpeedLawKind::Eq20 | SpeedLawKind::Eq20Cone) {
            for (k, &i) in self.free.iter().enumerate() {
                if i >= nb {
                    lb[k] = 0.0;
                }
            }
        }
        (lb, ub)
    }
}
