//! The thesis's masked partitioned blur (§6.4.2): approximated pixels blurred within their cell,
//! rendered pixels kept.

use glam::Vec3;

use crate::method::{blur::masked_partitioned_blur, incremental::BlurInput};

pub fn blur(b: &BlurInput) -> Vec<Vec3> {
    masked_partitioned_blur(b.raw, b.cells, b.mask, b.width, b.height, b.passes)
}
