//! The incremental method (docs/method.md, Components–§7): components and their priorities' kernels, the
//! approximations, the perceptual threshold, the masked and seam-free blurs, and rendering a
//! component to its convergence test into the composite image.

pub mod approx;
pub mod blur;
pub mod component;
pub mod incremental;
pub mod perception;
