//! Helpers shared by the integration tests: scenes built in code and renders without files.
#![allow(dead_code)]

use std::sync::Arc;

use glam::{Mat4, Vec3};
use glimpse::{
    pipeline::{RenderJob, RenderOutcome, render},
    render::bsdf::Bsdf,
    scene::{Camera, LoadReport, Material, Object, PointLight, Scene},
};

/// A closed UV sphere of radius `r` around the origin, triangles facing inward, one object.
pub fn furnace_scene(albedo: f32, emission: f32, point_intensity: Option<f32>, r: f32) -> Scene {
    let (nu, nv) = (48u32, 24u32);
    let vert = |i: u32, j: u32| {
        let phi = 2.0 * std::f32::consts::PI * i as f32 / nu as f32;
        let theta = std::f32::consts::PI * j as f32 / nv as f32;
        Vec3::new(
            theta.sin() * phi.cos(),
            theta.cos(),
            theta.sin() * phi.sin(),
        ) * r
    };
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            let (a, b, c, d) = (
                vert(i, j),
                vert(i + 1, j),
                vert(i + 1, j + 1),
                vert(i, j + 1),
            );
            for tri in [[a, b, c], [a, c, d]] {
                let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
                if n.length() < 1e-9 {
                    continue;
                }
                // Face the centre.
                let tri = if n.dot(tri[0]) > 0.0 {
                    [tri[0], tri[2], tri[1]]
                } else {
                    tri
                };
                positions.extend(tri);
                normals.extend(tri.map(|p| -p.normalize()));
            }
        }
    }
    let count = positions.len() / 3;
    Scene {
        name: "furnace".into(),
        source: "<code>".into(),
        positions,
        normals,
        triangle_object: vec![0; count],
        objects: vec![Object {
            name: "sphere".into(),
            material: 0,
            node: 0,
            first_triangle: 0,
            triangle_count: count as u32,
            area: 4.0 * std::f32::consts::PI * r * r,
        }],
        materials: vec![Material {
            name: "furnace".into(),
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(albedo),
            },
            emission: Vec3::splat(emission),
        }],
        point_lights: point_intensity
            .map(|i| {
                vec![PointLight {
                    name: "centre".into(),
                    position: Vec3::new(0.013, -0.021, 0.007),
                    intensity: Vec3::splat(i),
                }]
            })
            .unwrap_or_default(),
        camera: Camera {
            name: "cam".into(),
            world_from_camera: Mat4::IDENTITY,
            yfov: 1.2,
            aspect_ratio: None,
        },
        default_resolution: Some((16, 16)),
        bounds_min: Vec3::splat(-r),
        bounds_max: Vec3::splat(r),
        report: LoadReport::default(),
    }
}

/// Renders without writing files.
pub fn render_scene(
    scene: Scene,
    w: u32,
    h: u32,
    spp: u32,
    max_depth: i32,
    seed: u64,
) -> RenderOutcome {
    render(RenderJob::in_memory(
        Arc::new(scene),
        w,
        h,
        spp,
        max_depth,
        seed,
    ))
    .expect("render")
}

/// Image mean over pixels of the channel mean.
pub fn image_mean(o: &RenderOutcome) -> f64 {
    o.image
        .iter()
        .map(|c| (c.x + c.y + c.z) as f64 / 3.0)
        .sum::<f64>()
        / o.image.len() as f64
}

/// A 90° corner: a diffuse floor (y = 0, object 0) meeting a diffuse back wall (z = −1,
/// object 1), lit by a point light, seen from the front so the crease runs across the image.
pub fn corner_scene() -> Scene {
    let quad = |a: Vec3, b: Vec3, c: Vec3, d: Vec3| [a, b, c, a, c, d];
    // Counter-clockwise seen from the lit side.
    let floor = quad(
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, -1.0),
    );
    let wall = quad(
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(1.0, 0.0, -1.0),
        Vec3::new(1.0, 2.0, -1.0),
        Vec3::new(-1.0, 2.0, -1.0),
    );
    let mut positions = Vec::new();
    positions.extend(floor);
    positions.extend(wall);
    let mut normals = vec![Vec3::Y; 6];
    normals.extend([Vec3::Z; 6]);
    // Looking down at 45° so floor and wall pixels are about equally far apart.
    let eye = Vec3::new(0.0, 1.4, 0.6);
    let target = Vec3::new(0.0, 0.0, -1.0);
    let view = look_at(eye, target);
    let objects = (0..2)
        .map(|o| Object {
            name: ["floor", "wall"][o].into(),
            material: 0,
            node: o,
            first_triangle: 2 * o as u32,
            triangle_count: 2,
            area: 4.0,
        })
        .collect();
    Scene {
        name: "corner".into(),
        source: "<code>".into(),
        positions,
        normals,
        triangle_object: vec![0, 0, 1, 1],
        objects,
        materials: vec![Material {
            name: "grey".into(),
            bsdf: Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
            emission: Vec3::ZERO,
        }],
        point_lights: vec![PointLight {
            name: "light".into(),
            position: Vec3::new(0.2, 1.0, 0.0),
            intensity: Vec3::splat(1.0),
        }],
        camera: Camera {
            name: "cam".into(),
            world_from_camera: view,
            yfov: 0.9,
            aspect_ratio: None,
        },
        default_resolution: Some((64, 64)),
        bounds_min: Vec3::new(-1.0, 0.0, -1.0),
        bounds_max: Vec3::new(1.0, 2.0, 1.0),
        report: LoadReport::default(),
    }
}

/// The camera-to-world matrix of a camera at `eye` looking at `target`, +y up (the camera looks
/// down its −z axis).
pub fn look_at(eye: Vec3, target: Vec3) -> Mat4 {
    let forward = (target - eye).normalize();
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    Mat4::from_cols(
        right.extend(0.0),
        up.extend(0.0),
        (-forward).extend(0.0),
        eye.extend(1.0),
    )
}

/// A tiny incremental job on a bundled scene: cornell-bunny at 24×24, 4000 photons (k 40),
/// sample seed 3, every component rendered to a 16-spp cap with no time cap (nothing depends
/// on the clock).
pub fn tiny_incremental_job(kind: glimpse::model::PresetKind, adaptive: bool) -> RenderJob {
    use glimpse::model::{Method, PhotonSettings, Preset, RenderSettings};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-bunny.gltf");
    let scene = glimpse::scene::load::load_scene(&path).unwrap();
    let mut photons = PhotonSettings::for_scene(&scene, 0);
    photons.photons = 4000;
    photons.k = 40;
    let method = Method::Incremental(Preset { kind, adaptive });
    let mut job = RenderJob::new(Arc::new(scene), 24, 24, RenderSettings::new(method, 1, 3));
    job.photons = Some(photons);
    let mut s = glimpse::systems::components::IncrementalSettings::for_preset(kind);
    s.convergence.max_spp = 16;
    s.convergence.max_seconds = 1e9;
    job.incremental = Some(s);
    job
}

/// The RGB bytes of a PNG written by glimpse (8-bit RGB).
pub fn png_rgb(path: &std::path::Path) -> Vec<u8> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    buf
}
