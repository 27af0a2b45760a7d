//! No blur: approximated pixels show the approximation as it is.

use glam::Vec3;

use crate::method::incremental::BlurInput;

pub fn blur(input: &BlurInput) -> Vec<Vec3> {
    input.raw.to_vec()
}
