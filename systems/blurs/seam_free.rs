//! The masked partitioned blur with the seam correction of §8.2.1.

use glam::Vec3;

use crate::method::{
    blur::{SeamFreeParams, seam_free_blur},
    incremental::BlurInput,
};

pub fn blur(b: &BlurInput) -> Vec<Vec3> {
    let params = SeamFreeParams {
        passes: b.passes,
        ..Default::default()
    };
    seam_free_blur(b.raw, b.cells, b.mask, b.width, b.height, &params)
}
