//! The pinhole camera: pixel coordinates to primary rays.

use glam::{Vec2, Vec3};

use crate::scene::Camera;

/// A camera prepared for one image resolution.
#[derive(Clone, Debug)]
pub struct RasterCamera {
    pub origin: Vec3,
    /// World-space vectors spanning the image plane at distance 1: a pixel at NDC (sx, sy) ∈
    /// [−1, 1]² looks along `forward + sx·right + sy·up` (right and up already scaled by the
    /// half-extent of the field of view).
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    pub width: u32,
    pub height: u32,
}

impl RasterCamera {
    /// Uses the glTF camera's yfov; the aspect ratio is the image's (width / height), so the
    /// vertical field of view is preserved whatever resolution is asked for.
    pub fn new(camera: &Camera, width: u32, height: u32) -> Self {
        let m = camera.world_from_camera;
        let origin = m.w_axis.truncate();
        let forward = (-m.z_axis.truncate()).normalize();
        let up_axis = m.y_axis.truncate();
        // Re-orthonormalise: node matrices may carry scale.
        let right_axis = forward.cross(up_axis).normalize();
        let up_axis = right_axis.cross(forward);
        let tan_half = (0.5 * camera.yfov).tan();
        let aspect = width as f32 / height as f32;
        Self {
            origin,
            forward,
            right: right_axis * (tan_half * aspect),
            up: up_axis * tan_half,
            width,
            height,
        }
    }

    /// Unit direction through the raster position `pixel + offset` (offset ∈ [0,1)², a box
    /// filter over the pixel); row 0 is the top of the image.
    #[inline]
    pub fn ray_direction(&self, x: u32, y: u32, offset: Vec2) -> Vec3 {
        let sx = 2.0 * (x as f32 + offset.x) / self.width as f32 - 1.0;
        let sy = 1.0 - 2.0 * (y as f32 + offset.y) / self.height as f32;
        (self.forward + self.right * sx + self.up * sy).normalize()
    }
}
