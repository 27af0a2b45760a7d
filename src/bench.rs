//! `glimpse bench`: throughput measurements. Timings are medians of repeated runs in one
//! process; nothing here runs in the test suite.

use std::time::Instant;

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::{
    accel::{Accel, offset_ray_origin},
    camera::RasterCamera,
    geometry::SurfacePoint,
    sampling::{Frame, SampleRng, square_to_cosine_hemisphere},
    scene::Scene,
};

/// Median of a non-empty list.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A batch of rays to trace.
pub struct RayBatch {
    pub origins: Vec<Vec3>,
    pub dirs: Vec<Vec3>,
}

/// One jittered camera ray per pixel.
pub fn primary_rays(camera: &RasterCamera) -> RayBatch {
    let n = (camera.width * camera.height) as usize;
    let mut dirs = Vec::with_capacity(n);
    for y in 0..camera.height {
        for x in 0..camera.width {
            let mut rng = SampleRng::new(y * camera.width + x, 0, 0x5EED);
            dirs.push(camera.ray_direction(x, y, rng.next_2d()));
        }
    }
    RayBatch {
        origins: vec![camera.origin; n],
        dirs,
    }
}

/// From every primary hit, one cosine-distributed bounce direction about the (two-sided)
/// shading normal: the incoherent rays of a diffuse bounce.
pub fn bounce_rays(scene: &Scene, accel: &Accel, primary: &RayBatch) -> RayBatch {
    let mut out = RayBatch {
        origins: Vec::new(),
        dirs: Vec::new(),
    };
    for (i, (o, d)) in primary.origins.iter().zip(&primary.dirs).enumerate() {
        if let Some(hit) = accel.intersect(*o, *d, f32::INFINITY) {
            let sp = SurfacePoint::from_hit(scene, &hit, *o, *d);
            let (ng, ns) = if sp.ng.dot(*d) > 0.0 {
                (-sp.ng, -sp.ns)
            } else {
                (sp.ng, sp.ns)
            };
            let mut rng = SampleRng::new(i as u32, 1, 0x5EED);
            let u: Vec2 = rng.next_2d();
            out.origins.push(offset_ray_origin(sp.p, ng));
            out.dirs
                .push(Frame::from_normal(ns).to_world(square_to_cosine_hemisphere(u)));
        }
    }
    out
}

/// Traces the batch (closest hit) in parallel; returns (seconds, hits).
pub fn trace_batch(accel: &Accel, batch: &RayBatch) -> (f64, usize) {
    let t0 = Instant::now();
    let hits: usize = batch
        .origins
        .par_chunks(1024)
        .zip(batch.dirs.par_chunks(1024))
        .map(|(o, d)| {
            o.iter()
                .zip(d)
                .filter(|(o, d)| accel.intersect(**o, **d, f32::INFINITY).is_some())
                .count()
        })
        .sum();
    (t0.elapsed().as_secs_f64(), hits)
}
