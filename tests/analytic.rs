//! Renders of tiny scenes against closed-form answers, pixel by pixel.
//!
//! * `lit-quad`: a Lambertian quad under a point light: L = ρ/π · I cos θ / d².
//! * `quad-area`: a Lambertian floor under a square area light: L = ρ/π · E with E from
//!   Lambert's contour integral over the emitter's triangles (exact for polygons above the horizon).

mod common;

use std::path::Path;

use glam::{DVec3, Vec2};
use glimpse::{
    render::accel::Accel,
    render::bsdf::Bsdf,
    render::camera::RasterCamera,
    render::geometry::SurfacePoint,
    scene::{Scene, load::load_scene},
};

fn scene(name: &str) -> Scene {
    load_scene(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/scenes")
            .join(name),
    )
    .unwrap()
}

/// Irradiance at `p` (normal `n`) from a polygon of radiance `le` (Lambert's formula:
/// E = le/2 Σ θ_k n·ĝ_k over the edges; the sign convention makes it positive when the polygon
/// faces `p`).
fn polygon_irradiance(p: DVec3, n: DVec3, verts: &[DVec3], le: f64) -> f64 {
    let mut sum = 0.0;
    for k in 0..verts.len() {
        let a = (verts[k] - p).normalize();
        let b = (verts[(k + 1) % verts.len()] - p).normalize();
        let theta = a.dot(b).clamp(-1.0, 1.0).acos();
        let g = a.cross(b).normalize();
        sum += theta * n.dot(g);
    }
    0.5 * le * sum.abs()
}

/// Compares every pixel whose centre sees a diffuse surface with `expected(point, normal, albedo)`.
fn check_pixels(scene: Scene, spp: u32, expected: impl Fn(&Scene, &SurfacePoint, f64) -> f64) {
    let (w, h) = (24, 24);
    let accel = Accel::build(&scene);
    let cam = RasterCamera::new(&scene.camera, w, h);
    let out = common::render_scene(scene.clone(), w, h, spp, -1, 11);
    assert_eq!(out.counters.invalid_samples, 0);
    let mut checked = 0;
    let mut worst = 0.0f64;
    for y in 0..h {
        for x in 0..w {
            // Analytic value averaged over the pixel's footprint (the renderer's box filter).
            let mut sum = 0.0;
            let mut n = 0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let d = cam.ray_direction(
                        x,
                        y,
                        Vec2::new((sx as f32 + 0.5) / 4.0, (sy as f32 + 0.5) / 4.0),
                    );
                    let Some(hit) = accel.intersect(cam.origin, d, f32::INFINITY) else {
                        continue;
                    };
                    let sp = SurfacePoint::from_hit(&scene, &hit, cam.origin, d);
                    let m = &scene.materials[sp.material as usize];
                    if m.is_emitter() {
                        continue;
                    }
                    let Bsdf::Diffuse { albedo } = m.bsdf else {
                        continue;
                    };
                    sum += expected(&scene, &sp, albedo.x as f64);
                    n += 1;
                }
            }
            if n < 16 {
                continue; // pixel straddles an edge or sees the light
            }
            let want = sum / n as f64;
            let i = (y * w + x) as usize;
            let got = out.image[i].x as f64;
            let se = (out.variance[i] as f64).sqrt();
            let err = (got - want).abs();
            assert!(
                err < 5.0 * se + 0.01 * want + 1e-4,
                "pixel ({x},{y}): rendered {got:.5} ± {se:.5}, analytic {want:.5}"
            );
            worst = worst.max(err / want.max(1e-6));
            checked += 1;
        }
    }
    assert!(checked > 100, "only {checked} pixels checked");
    eprintln!("{checked} pixels within tolerance; worst relative error {worst:.4}");
}

#[test]
fn point_light_on_a_lambertian_quad() {
    let s = scene("lit-quad.gltf");
    assert_eq!(s.point_lights.len(), 1);
    check_pixels(s, 64, |scene, sp, albedo| {
        let l = &scene.point_lights[0];
        let d = (l.position - sp.p).as_dvec3();
        let cos = (d.normalize().dot(sp.ng.as_dvec3())).abs();
        albedo / std::f64::consts::PI * l.intensity.x as f64 * cos / d.length_squared()
    });
}

#[test]
fn area_light_over_a_lambertian_floor() {
    let s = scene("quad-area.gltf");
    check_pixels(s, 256, |scene, sp, albedo| {
        let mut e = 0.0;
        for t in 0..scene.triangle_count() {
            let m = scene.triangle_material(t);
            if m.is_emitter() {
                let verts = scene.triangle(t).map(|v| v.as_dvec3());
                // Only the front face emits: it must face the shaded point.
                let n_l = (verts[1] - verts[0]).cross(verts[2] - verts[0]);
                if n_l.dot(sp.p.as_dvec3() - verts[0]) > 0.0 {
                    e += polygon_irradiance(
                        sp.p.as_dvec3(),
                        sp.ng.as_dvec3(),
                        &verts,
                        m.emission.x as f64,
                    );
                }
            }
        }
        albedo / std::f64::consts::PI * e
    });
}
