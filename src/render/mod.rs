//! Ray tracing and light transport (docs/scenes.md–§2): the BVH and its queries, hit reconstruction,
//! the camera, BSDFs with their sampling, light sampling, the reference path tracer, the
//! light tracer and the photon gather of the paths neither reaches.

pub mod accel;
pub mod bsdf;
pub mod camera;
pub mod gather;
pub mod geometry;
pub mod integrator;
pub mod lights;
pub mod lighttrace;
pub mod sampling;
