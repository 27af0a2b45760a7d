//! Surface points: what a ray hit, reconstructed from the scene's triangle data.

use glam::Vec3;

use crate::{render::accel::Hit, scene::Scene};

/// A point on a surface where a ray hit.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    /// Position, from barycentrics (more accurate than `o + t·d`).
    pub p: Vec3,
    /// Unit geometric normal of the triangle's front face (glTF winding).
    pub ng: Vec3,
    /// Unit interpolated shading normal, on the same side as `ng`.
    pub ns: Vec3,
    pub triangle: u32,
    pub object: u32,
    pub material: u32,
}

/// Barycentric coordinates `(b1, b2)` of the point of triangle `[a, b, c]` hit by the ray.
#[inline]
fn barycentrics(tri: [Vec3; 3], origin: Vec3, dir: Vec3) -> (f32, f32) {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let pv = dir.cross(e2);
    let det = e1.dot(pv);
    if det == 0.0 {
        return (1.0 / 3.0, 1.0 / 3.0);
    }
    let inv = 1.0 / det;
    let tv = origin - tri[0];
    let qv = tv.cross(e1);
    let b1 = (tv.dot(pv) * inv).clamp(0.0, 1.0);
    let b2 = (dir.dot(qv) * inv).clamp(0.0, 1.0 - b1);
    (b1, b2)
}

impl SurfacePoint {
    /// Reconstructs the surface point of `hit` on the ray `origin + t·dir`.
    #[inline]
    pub fn from_hit(scene: &Scene, hit: &Hit, origin: Vec3, dir: Vec3) -> Self {
        let i = hit.triangle as usize;
        let tri = scene.triangle(i);
        let (b1, b2) = barycentrics(tri, origin, dir);
        let b0 = 1.0 - b1 - b2;
        let p = tri[0] * b0 + tri[1] * b1 + tri[2] * b2;
        let ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
        let n = &scene.normals[3 * i..3 * i + 3];
        let mut ns = (n[0] * b0 + n[1] * b1 + n[2] * b2).normalize_or_zero();
        if ns == Vec3::ZERO || !ns.is_finite() {
            ns = ng;
        } else if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        let object = scene.triangle_object[i];
        let material = scene.objects[object as usize].material;
        Self {
            p,
            ng,
            ns,
            triangle: hit.triangle,
            object,
            material,
        }
    }
}
