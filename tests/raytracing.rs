//! Ray queries against brute force, self-intersection robustness, and thread-count determinism.

mod common;
use common::*;

use glam::{Mat4, Vec3};
use glimpse::{
    render::accel::{Accel, offset_ray_origin},
    render::bsdf::Bsdf,
    render::geometry::SurfacePoint,
    render::sampling::{SampleRng, square_to_uniform_sphere},
    scene::{Camera, LoadReport, Material, Object, Scene},
};

/// A soup of random triangles inside a box of size `scale` centred at `offset`.
fn soup(n: usize, scale: f32, offset: Vec3) -> Scene {
    let mut rng = SampleRng::new(7, 0, 42);
    let mut positions = Vec::new();
    for _ in 0..n {
        let c = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * scale + offset;
        for _ in 0..3 {
            positions.push(
                c + (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5)
                    * (0.1 * scale),
            );
        }
    }
    let normals = (0..n)
        .flat_map(|i| {
            let ng = (positions[3 * i + 1] - positions[3 * i])
                .cross(positions[3 * i + 2] - positions[3 * i])
                .normalize();
            [ng; 3]
        })
        .collect();
    Scene {
        name: "soup".into(),
        source: "<code>".into(),
        positions,
        normals,
        triangle_object: vec![0; n],
        objects: vec![Object {
            name: "soup".into(),
            material: 0,
            node: 0,
            first_triangle: 0,
            triangle_count: n as u32,
            area: 1.0,
        }],
        materials: vec![Material {
            name: "m".into(),
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
            emission: Vec3::ZERO,
        }],
        point_lights: vec![],
        camera: Camera {
            name: "c".into(),
            world_from_camera: Mat4::IDENTITY,
            yfov: 1.0,
            aspect_ratio: None,
        },
        default_resolution: None,
        bounds_min: offset - scale,
        bounds_max: offset + scale,
        report: LoadReport::default(),
    }
}

/// Möller–Trumbore, double precision: the oracle.
fn brute_force(scene: &Scene, o: Vec3, d: Vec3) -> Option<(f64, usize)> {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let mut best: Option<(f64, usize)> = None;
    for i in 0..scene.triangle_count() {
        let [a, b, c] = scene.triangle(i).map(|v| v.as_dvec3());
        let (e1, e2) = (b - a, c - a);
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-14 {
            continue;
        }
        let t0 = o - a;
        let u = t0.dot(p) / det;
        let q = t0.cross(e1);
        let v = d.dot(q) / det;
        let t = e2.dot(q) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, i));
        }
    }
    best
}

#[test]
fn closest_hit_and_any_hit_match_brute_force() {
    let scene = soup(3000, 10.0, Vec3::ZERO);
    let accel = Accel::build(&scene);
    let mut rng = SampleRng::new(1, 0, 9);
    let (mut agree, mut hits, mut total) = (0, 0, 0);
    for _ in 0..3000 {
        let o = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 14.0;
        let d = square_to_uniform_sphere(rng.next_2d());
        let bvh = accel.intersect(o, d, f32::INFINITY);
        let oracle = brute_force(&scene, o, d);
        total += 1;
        match (bvh, oracle) {
            (None, None) => agree += 1,
            (Some(h), Some((t, i))) => {
                hits += 1;
                // Same triangle, or a different one at (numerically) the same distance.
                if h.triangle as usize == i || ((h.t as f64) - t).abs() < 1e-4 * t.max(1.0) {
                    agree += 1;
                }
                assert!(
                    ((h.t as f64) - t).abs() < 1e-3 * t.max(1.0),
                    "t {} vs {}",
                    h.t,
                    t
                );
                assert!(accel.occluded(o, d, f32::INFINITY));
                assert!(
                    !accel.occluded(o, d, (t * 0.999) as f32)
                        || brute_force_before(&scene, o, d, t * 0.999)
                );
            }
            (a, b) => {
                // Disagreement allowed only for grazing edge hits: count it.
                let _ = (a, b);
            }
        }
    }
    assert!(hits > 500, "too few hits ({hits}) for a meaningful test");
    // Edge cases on shared edges may differ in f32; they must be rare.
    assert!(
        agree as f64 >= 0.998 * total as f64,
        "{agree}/{total} agree"
    );
}

fn brute_force_before(scene: &Scene, o: Vec3, d: Vec3, tmax: f64) -> bool {
    brute_force(scene, o, d).is_some_and(|(t, _)| t < tmax)
}

/// Rays leaving a hit point (either side, any direction) never hit the triangle they left,
/// near the origin and at large coordinates alike.
#[test]
fn spawned_rays_never_rehit_their_own_triangle() {
    for offset in [
        Vec3::ZERO,
        Vec3::new(1.0e4, -2.0e4, 3.0e4),
        Vec3::splat(2.5e5),
    ] {
        let scene = soup(2000, 10.0, offset);
        let accel = Accel::build(&scene);
        let mut rng = SampleRng::new(3, 0, 5);
        let mut tested = 0;
        let mut self_hits = 0;
        for _ in 0..20000 {
            let o =
                offset + (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 14.0;
            let d = square_to_uniform_sphere(rng.next_2d());
            let Some(hit) = accel.intersect(o, d, f32::INFINITY) else {
                continue;
            };
            let sp = SurfacePoint::from_hit(&scene, &hit, o, d);
            for k in 0..4 {
                let mut wi = square_to_uniform_sphere(rng.next_2d());
                // Alternate between reflection (back towards the ray's side) and transmission.
                let side = if k % 2 == 0 {
                    -d.dot(sp.ng).signum()
                } else {
                    d.dot(sp.ng).signum()
                };
                if wi.dot(sp.ng) * side < 0.0 {
                    wi = -wi;
                }
                let o2 = offset_ray_origin(sp.p, sp.ng * side);
                tested += 1;
                if let Some(h2) = accel.intersect(o2, wi, f32::INFINITY)
                    && h2.triangle == hit.triangle
                {
                    self_hits += 1;
                }
            }
        }
        assert!(tested > 10000, "only {tested} rays tested");
        assert_eq!(
            self_hits, 0,
            "offset {offset}: {self_hits} of {tested} spawned rays re-hit their triangle"
        );
    }
}

/// Same scene, parameters and seed → bit-identical images with 1 and 2 threads.
#[test]
fn images_are_bit_identical_across_thread_counts() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| render_scene(furnace_scene(0.5, 0.5, Some(1.0), 1.0), 24, 16, 8, -1, 77))
    };
    let (a, b) = (run(1), run(2));
    let bits = |o: &glimpse::pipeline::RenderOutcome| {
        o.image
            .iter()
            .flat_map(|c| c.to_array().map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    // A different seed gives a different image (the test would pass vacuously otherwise).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let c =
        pool.install(|| render_scene(furnace_scene(0.5, 0.5, Some(1.0), 1.0), 24, 16, 8, -1, 78));
    assert_ne!(bits(&a), bits(&c));
}
