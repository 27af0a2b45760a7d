//! The feature masks of a reference (shadow, caustic) and the "visible" criterion built on them
//! (`glimpse::evaluation::features`): the shadow mask against an analytic shadow, and end to end on the
//! metal-ring scene, where the path tracer never shows the point-light caustic.

mod common;

use std::process::Command;

use glam::{Vec2, Vec3};
use glimpse::{
    evaluation::features::{self, CAUSTIC_CHANNEL, SHADOW_CHANNEL, VISIBLE_ERROR},
    image::read_exr,
    render::accel::Accel,
    render::bsdf::Bsdf,
    render::camera::RasterCamera,
    render::lights::Lights,
    scene::{Camera, LoadReport, Material, Object, PointLight, Scene},
};

const HALF: f32 = 0.2; // the occluder's half side, at height 0.5
const FLOOR: f32 = 2.0; // the floor's half side, at height 0

/// A floor (object 0) and a small square occluder above it (object 1) under a point light at
/// height 1 straight above the occluder's centre: the shadow is the occluder scaled by 2.
fn shadow_scene() -> Scene {
    let quad = |y: f32, h: f32| {
        let (a, b, c, d) = (
            Vec3::new(-h, y, -h),
            Vec3::new(-h, y, h),
            Vec3::new(h, y, h),
            Vec3::new(h, y, -h),
        );
        [a, b, c, a, c, d]
    };
    let mut positions = quad(0.0, FLOOR).to_vec();
    positions.extend(quad(0.5, HALF));
    let objects = (0..2)
        .map(|o| Object {
            name: ["floor", "occluder"][o].into(),
            material: 0,
            node: o,
            first_triangle: 2 * o as u32,
            triangle_count: 2,
            area: 1.0,
        })
        .collect();
    Scene {
        name: "shadow".into(),
        source: "<code>".into(),
        positions,
        normals: vec![Vec3::Y; 12],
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
            position: Vec3::new(0.0, 1.0, 0.0),
            intensity: Vec3::ONE,
        }],
        camera: Camera {
            name: "cam".into(),
            world_from_camera: common::look_at(Vec3::new(0.3, 3.0, 2.5), Vec3::ZERO),
            yfov: 0.8,
            aspect_ratio: None,
        },
        default_resolution: Some((48, 48)),
        bounds_min: Vec3::new(-FLOOR, 0.0, -FLOOR),
        bounds_max: Vec3::new(FLOOR, 0.5, FLOOR),
        report: LoadReport::default(),
    }
}

/// The analytic answer for one camera ray: in shadow when it passes beside the occluder and
/// meets the floor where the light's view is blocked (|x|, |z| < 2·HALF).
fn analytic_in_shadow(o: Vec3, d: Vec3) -> bool {
    let at = |y: f32| o + d * ((y - o.y) / d.y);
    let top = at(0.5);
    if top.x.abs() < HALF && top.z.abs() < HALF {
        return false; // the occluder's lit top
    }
    let p = at(0.0);
    p.x.abs() < FLOOR && p.z.abs() < FLOOR && p.x.abs() < 2.0 * HALF && p.z.abs() < 2.0 * HALF
}

#[test]
fn the_shadow_mask_is_the_analytic_shadow() {
    let scene = shadow_scene();
    let (w, h) = (48, 48);
    let camera = RasterCamera::new(&scene.camera, w, h);
    let mask = features::shadow_mask(&scene, &Accel::build(&scene), &Lights::new(&scene), &camera);
    let (mut differ, mut shadowed) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let expected = (0..4)
                .filter(|s| {
                    let offset =
                        Vec2::new(0.25 + 0.5 * (s % 2) as f32, 0.25 + 0.5 * (s / 2) as f32);
                    analytic_in_shadow(camera.origin, camera.ray_direction(x, y, offset))
                })
                .count() as f32
                / 4.0;
            let got = mask[(y * w + x) as usize];
            if got != expected {
                differ += 1;
            }
            if got > 0.0 {
                shadowed += 1;
            }
        }
    }
    // A shadow of a fair size, and the same sub-samples in it (a sub-sample exactly on an edge
    // may go either way).
    assert!(shadowed > 40, "{shadowed} shadow pixels");
    assert!(
        differ <= 3,
        "{differ} pixels differ from the analytic shadow"
    );
}

fn glimpse() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_glimpse"));
    c.env_remove("GLIMPSE_LOG");
    c
}

fn run_ok(args: &[&str]) -> String {
    let o = glimpse().args(args).output().expect("run glimpse");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{args:?}: {err}");
    err
}

/// A metal-ring reference marks both the ring's shadow and its caustic; the path tracer, which
/// cannot sample a point-light caustic, never shows the caustic, while its shadow error falls
/// with samples; the incremental run logs both and states when they became visible.
#[test]
fn metal_ring_reference_marks_shadow_and_caustic_and_pt_never_shows_the_caustic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let reference = d.join("ref.exr");
    let res = ["--resolution", "48x48"];
    let r = reference.to_str().unwrap();
    let mut args = vec!["reference", "metal-ring", "--spp", "64", "-o", r, "--quiet"];
    args.extend(res);
    run_ok(&args);
    assert!(d.join("ref.features.png").is_file());
    let img = read_exr(&reference).unwrap();
    let count = |ch: &str| {
        img.channel(ch)
            .unwrap_or_else(|| panic!("the reference lacks {ch}"))
            .iter()
            .filter(|&&v| v > 0.0)
            .count()
    };
    let (shadow, caustic) = (count(SHADOW_CHANNEL), count(CAUSTIC_CHANNEL));
    assert!(
        shadow > 20 && caustic > 5,
        "shadow {shadow} px, caustic {caustic} px"
    );
    // No pixel is in both.
    let (s, c) = (
        img.channel(SHADOW_CHANNEL).unwrap(),
        img.channel(CAUSTIC_CHANNEL).unwrap(),
    );
    assert!(s.iter().zip(c).all(|(s, c)| s * c == 0.0));

    let pt = d.join("pt.exr");
    let mut args = vec![
        "render",
        "metal-ring",
        "--method",
        "pt",
        "--spp",
        "64",
        "--reference",
        r,
        "-o",
    ];
    args.push(pt.to_str().unwrap());
    args.extend(res);
    let err = run_ok(&args);
    assert!(err.contains("caustic never"), "{err}");
    let csv = glimpse::evaluation::chart::Csv::read(&d.join("pt.csv")).unwrap();
    let col = |name: &str| csv.header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<&Vec<String>> = csv.rows.iter().map(|r| &r.1).collect();
    let value = |r: &Vec<String>, name: &str| r[col(name)].parse::<f64>().unwrap();
    for r in &rows {
        assert!(value(r, "caustic_error") > VISIBLE_ERROR, "{r:?}");
    }
    let (first, last) = (rows[0], rows[rows.len() - 1]);
    assert!(
        value(last, "shadow_error") < value(first, "shadow_error"),
        "{rows:?}"
    );

    let vc = d.join("vc.exr");
    let mut args = vec![
        "render",
        "metal-ring",
        "--method",
        "vc+ab",
        "--photons",
        "20000",
        "--reference",
        r,
        "--max-spp",
        "64",
        "-o",
    ];
    args.push(vc.to_str().unwrap());
    args.extend(res);
    let err = run_ok(&args);
    assert!(err.contains("visible (feature error"), "{err}");
    let csv = glimpse::evaluation::chart::Csv::read(&d.join("vc.csv")).unwrap();
    for (line, f) in &csv.rows {
        let caustic: f64 = f[9].parse().unwrap();
        assert!(
            caustic.is_finite() && caustic >= 0.0,
            "vc.csv:{line}: {f:?}"
        );
    }
}
