//! The scalar the numerics are generic over: `f64` or a `num-dual` dual number.
use num_dual::DualNum;

/// A real scalar that can also carry derivatives: `f64`, `Dual64`, `Dual3_64`,
/// `DualSVec64<N>`, ... Everything in the IDVD pipeline is written once against it.
pub trait Scalar: DualNum<Primitive = f64> + Copy {
    /// The constant `x` as this scalar.
    #[inline]
    fn cst(x: f64) -> Self {
        Self::from(x)
    }
    /// The real (value) part.
    #[inline]
    fn value(&self) -> f64 {
        self.re()
    }
}

impl<T: DualNum<Primitive = f64> + Copy> Scalar for T {}
