//! Ray queries over the scene's triangles: one obvhs CWBVH (8-wide compressed BVH) over all of them.
//!
//! The BVH's leaves index `primitive_indices`; we store the triangles in that order
//! (`bvh_triangles`) so traversal touches them without an indirection, and keep the mapping
//! back to scene triangle ids for shading.

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    cwbvh::{CwBvh, builder::build_cwbvh_from_tris},
    ray::{Ray, RayHit},
    rt_triangle::RtTriangle,
    triangle::Triangle,
};

use crate::scene::Scene;

/// A closest hit.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Scene triangle id.
    pub triangle: u32,
}

/// The scene's acceleration structure.
pub struct Accel {
    bvh: CwBvh,
    bvh_triangles: Vec<RtTriangle>,
    /// `bvh_to_scene[i]` is the scene triangle id of `bvh_triangles[i]`.
    bvh_to_scene: Vec<u32>,
}

impl Accel {
    /// Builds the CWBVH over every triangle of `scene` (obvhs's medium-quality preset: PLOC with
    /// reinsertion, no spatial splits, so every leaf entry is a distinct triangle).
    pub fn build(scene: &Scene) -> Self {
        let tris: Vec<Triangle> = (0..scene.triangle_count())
            .map(|i| {
                let [a, b, c] = scene.triangle(i);
                Triangle {
                    v0: a.into(),
                    v1: b.into(),
                    v2: c.into(),
                }
            })
            .collect();
        let mut params = BvhBuildParams::medium_build();
        params.pre_split = false;
        let bvh = build_cwbvh_from_tris(&tris, params, &mut Duration::default());
        let bvh_to_scene = bvh.primitive_indices.clone();
        let bvh_triangles = bvh_to_scene
            .iter()
            .map(|&i| RtTriangle::from(&tris[i as usize]))
            .collect();
        Self {
            bvh,
            bvh_triangles,
            bvh_to_scene,
        }
    }

    /// Closest hit along `origin + t·dir`, `t ∈ (0, tmax)`.
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, tmax);
        let mut hit = RayHit::none();
        if self
            .bvh
            .ray_traverse(ray, &mut hit, |r, id| self.bvh_triangles[id].intersect(r))
        {
            Some(Hit {
                t: hit.t,
                triangle: self.bvh_to_scene[hit.primitive_id as usize],
            })
        } else {
            None
        }
    }

    /// True when anything lies on `origin + t·dir`, `t ∈ (0, tmax)` (shadow rays; stops at the
    /// first hit found).
    #[inline]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, tmax);
        !self
            .bvh
            .ray_traverse_miss(ray, |r, id| self.bvh_triangles[id].intersect(r))
    }

    /// Number of BVH nodes (for `info` and benchmarks).
    pub fn node_count(&self) -> usize {
        self.bvh.nodes.len()
    }
}

/// Offsets a ray origin off a surface so the new ray cannot hit the surface it starts on.
///
/// After Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection" (Ray
/// Tracing Gems, ch. 6): the point is moved along the geometric normal `n` (on the side the new
/// ray leaves to) by a number of float ULPs proportional to the magnitude of each coordinate,
/// with a small absolute offset near the origin where ULPs vanish. Unlike a fixed epsilon this
/// keeps working at large coordinates, where a fixed epsilon is swallowed by rounding.
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let of_i = [
        (INT_SCALE * n.x) as i32,
        (INT_SCALE * n.y) as i32,
        (INT_SCALE * n.z) as i32,
    ];
    let step = |pc: f32, o: i32| -> f32 {
        let bits = pc.to_bits() as i32;
        f32::from_bits((bits + if pc < 0.0 { -o } else { o }) as u32)
    };
    let p_i = Vec3::new(step(p.x, of_i[0]), step(p.y, of_i[1]), step(p.z, of_i[2]));
    Vec3::new(
        if p.x.abs() < ORIGIN {
            p.x + FLOAT_SCALE * n.x
        } else {
            p_i.x
        },
        if p.y.abs() < ORIGIN {
            p.y + FLOAT_SCALE * n.y
        } else {
            p_i.y
        },
        if p.z.abs() < ORIGIN {
            p.z + FLOAT_SCALE * n.z
        } else {
            p_i.z
        },
    )
}
