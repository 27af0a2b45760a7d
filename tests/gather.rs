//! The photon gather of the point-light paths seen through a specular surface
//! (`L S … [DG] S+ E`, `glimpse::render::gather`) against the limit a point light stands for:
//! the light replaced by spheres of shrinking radius, which the plain path tracer samples.

mod common;

use std::sync::Arc;

use glam::Vec3;
use glimpse::{
    analysis::lpt::LptSet,
    image::luminance,
    model::{Method, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, render},
    render::{
        accel::Accel,
        bsdf::Bsdf,
        camera::RasterCamera,
        gather::{CausticGather, GatherParams},
        integrator::PathParams,
        lights::Lights,
    },
    scene::{Camera, Material, PointLight, Scene},
    systems::light_tracing::LightTraceSettings,
};

const SIZE: u32 = 16;
const LIGHT: Vec3 = Vec3::new(0.2, 0.9, 0.6);
const INTENSITY: f32 = 1.5;
const MAX_DEPTH: i32 = 5;

/// A grey floor (y = 0) and wall (x = −1), a mirror standing on the floor (z = −0.6, facing
/// +z), a point light above, out of the camera's view and of the mirror's, and a camera that
/// sees the floor and, in the mirror, the floor again — the mirror's caustic on the floor
/// (`L S D E`, light traced) and its reflection (`L S D S E`, gathered).
fn mirror_room(light: Option<f32>) -> Scene {
    let mut scene = Scene::empty(
        "mirror-room",
        Camera {
            name: "cam".into(),
            world_from_camera: common::look_at(
                Vec3::new(0.0, 0.55, 1.3),
                Vec3::new(0.0, 0.2, -0.5),
            ),
            yfov: 0.9,
            aspect_ratio: None,
        },
    );
    scene.default_resolution = Some((SIZE, SIZE));
    let quad = |a: Vec3, b: Vec3, c: Vec3, d: Vec3| [a, b, c, a, c, d];
    let floor = quad(
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(-1.0, 0.0, 1.5),
        Vec3::new(1.0, 0.0, 1.5),
        Vec3::new(1.0, 0.0, -1.0),
    );
    let grey = |name: &str, albedo: f32| Material {
        name: name.into(),
        bsdf: Bsdf::Diffuse {
            albedo: Vec3::splat(albedo),
        },
        emission: Vec3::ZERO,
    };
    scene.push_object("floor", &floor, &[Vec3::Y; 6], grey("grey", 0.5));
    let wall = quad(
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(-1.0, 1.2, -1.0),
        Vec3::new(-1.0, 1.2, 1.5),
        Vec3::new(-1.0, 0.0, 1.5),
    );
    scene.push_object("wall", &wall, &[Vec3::X; 6], grey("wall", 0.6));
    let mirror = quad(
        Vec3::new(-0.7, 0.0, -0.6),
        Vec3::new(0.7, 0.0, -0.6),
        Vec3::new(0.7, 0.6, -0.6),
        Vec3::new(-0.7, 0.6, -0.6),
    );
    scene.push_object(
        "mirror",
        &mirror,
        &[Vec3::Z; 6],
        Material {
            name: "mirror".into(),
            bsdf: Bsdf::Mirror {
                reflectance: Vec3::splat(0.8),
            },
            emission: Vec3::ZERO,
        },
    );
    scene.point_lights.push(PointLight {
        name: "light".into(),
        position: LIGHT,
        intensity: Vec3::splat(INTENSITY),
    });
    match light {
        None => scene,
        Some(r) => scene.with_sphere_lights(r),
    }
}

/// Per light path type, the luminance summed over each of the image's four quadrants.
fn by_region(o: &RenderOutcome) -> Vec<(String, [f64; 4])> {
    o.lpt_layers
        .iter()
        .map(|(name, layer)| {
            let mut q = [0.0f64; 4];
            for (i, c) in layer.iter().enumerate() {
                let (x, y) = (i as u32 % SIZE, i as u32 / SIZE);
                q[((y >= SIZE / 2) as usize) * 2 + (x >= SIZE / 2) as usize] +=
                    f64::from(luminance(*c));
            }
            (name.clone(), q)
        })
        .collect()
}

/// Mean and variance of the mean of each (type, quadrant) over runs of seeds `1..=runs`.
fn stats(runs: u64, run: impl Fn(u64) -> RenderOutcome) -> Vec<(String, [(f64, f64); 4])> {
    let all: Vec<_> = (1..=runs).map(|s| by_region(&run(s))).collect();
    let n = runs as f64;
    (0..all[0].len())
        .map(|t| {
            let q = std::array::from_fn(|k| {
                let mean = all.iter().map(|r| r[t].1[k]).sum::<f64>() / n;
                let var = all.iter().map(|r| (r[t].1[k] - mean).powi(2)).sum::<f64>() / (n - 1.0);
                (mean, var / n)
            });
            (all[0][t].0.clone(), q)
        })
        .collect()
}

fn job(scene: Scene, spp: u32, seed: u64) -> RenderJob {
    let mut job = RenderJob::new(
        Arc::new(scene),
        SIZE,
        SIZE,
        RenderSettings {
            path: PathParams {
                max_depth: MAX_DEPTH,
                ..PathParams::default()
            },
            ..RenderSettings::new(Method::Pt, spp, seed)
        },
    );
    job.lpt = Some(Arc::new(LptSet::thesis_default()));
    job
}

/// The point-light reference: path tracing + light tracing + (unless `gather` is `None`) the
/// photon gather.
fn point_reference(seed: u64, gather: Option<GatherParams>) -> RenderOutcome {
    let gather = gather.map(|g| glimpse::systems::light_tracing::GatherSettings {
        photons: Some(g.photons),
        iterations: g.iterations,
    });
    let mut j = job(mirror_room(None), 64, seed);
    j.light_trace = Some(LightTraceSettings {
        particles: Some(1 << 18),
        batches: 16,
        gather,
    });
    render(j).unwrap()
}

fn gather_params(iterations: u32) -> GatherParams {
    GatherParams {
        photons: 1 << 15,
        iterations,
        ..GatherParams::default()
    }
}

/// z-scores of `a` against `b` of every (type, quadrant) that holds at least 0.2 % of `b`'s
/// light: `(type, quadrant, z, a, b)`. A smaller pair is a few paths per run, whose variance six
/// runs cannot estimate (one such pair once scored |z| 6.8 with the two means within a factor 2
/// of each other and of the other seeds').
fn z_scores(
    a: &[(String, [(f64, f64); 4])],
    b: &[(String, [(f64, f64); 4])],
) -> Vec<(String, usize, f64, f64, f64)> {
    let total: f64 = b.iter().flat_map(|t| t.1.iter().map(|q| q.0)).sum();
    let mut out = Vec::new();
    for ((name, qa), (nb, qb)) in a.iter().zip(b) {
        assert_eq!(name, nb);
        for k in 0..4 {
            let var = qa[k].1 + qb[k].1;
            if qb[k].0 < 2e-3 * total || var <= 0.0 {
                continue;
            }
            out.push((
                name.clone(),
                k,
                (qa[k].0 - qb[k].0) / var.sqrt(),
                qa[k].0,
                qb[k].0,
            ));
        }
    }
    out
}

/// The point-light reference — path + light + photon parts — is the limit of sphere lights
/// of shrinking radius (0.1, 0.05; plain path tracing, every path), per light path type and
/// image quadrant, within error bars (6 seeds each; over seeds 1–76 in steps of ten, mean z²
/// 0.3–1.9 and the worst |z| 3.0; the lamp is out of the camera's and the
/// mirror's view, so nothing but its size differs). A uniformly bright sphere lights an
/// unoccluded point exactly as a point light at its centre does, so the radii differ only at
/// shadow edges and by the icosphere's facets. Without the gathered part the reference is not
/// the limit: the caustic seen in the mirror (a fifth of the caustic type) is missing.
#[test]
fn point_light_reference_is_the_limit_of_shrinking_sphere_lights() {
    let reference = stats(6, |s| point_reference(s, Some(gather_params(32))));
    let no_gather = stats(6, |s| point_reference(s, None));
    for r in [0.1f32, 0.05] {
        let sphere = stats(6, |s| {
            render(job(mirror_room(Some(r)), 8192, 100 + s)).unwrap()
        });
        let z = z_scores(&reference, &sphere);
        for (t, k, z, a, b) in &z {
            eprintln!("{t:16} quadrant {k}: point {a:9.4} sphere {r} {b:9.4}  z {z:6.2}");
        }
        assert!(z.len() >= 10, "{} lit (type, quadrant) pairs", z.len());
        let mean_z2 = z.iter().map(|t| t.2 * t.2).sum::<f64>() / z.len() as f64;
        assert!(
            z.iter().all(|t| t.2.abs() < 4.5) && mean_z2 < 3.0,
            "the point reference is not the sphere lights' limit at r = {r} (mean z² {mean_z2:.2})"
        );
        if r == 0.05 {
            // The caustic type over the whole image, without the gathered part.
            let caustic = |s: &[(String, [(f64, f64); 4])]| -> (f64, f64) {
                let q = s.iter().find(|t| t.0 == "caustic").unwrap().1;
                (q.iter().map(|q| q.0).sum(), q.iter().map(|q| q.1).sum())
            };
            let ((a, va), (b, vb)) = (caustic(&no_gather), caustic(&sphere));
            let z = (a - b) / (va + vb).sqrt();
            eprintln!("caustic type without the gather: z {z:.2}");
            // Seeds 1–6 and 41–76: z −5.3 to −10.8, a shortfall of about a fifth.
            assert!(
                z < -4.0 && a < 0.9 * b,
                "without the gather the caustic type is {a:.4} against {b:.4} (z {z:.2})"
            );
        }
    }
    // The gathered share of the caustic type.
    let caustic = |s: &[(String, [(f64, f64); 4])]| -> f64 {
        s.iter()
            .find(|t| t.0 == "caustic")
            .unwrap()
            .1
            .iter()
            .map(|q| q.0)
            .sum()
    };
    let share = 1.0 - caustic(&no_gather) / caustic(&reference);
    assert!(
        share > 0.05,
        "gathered share of the caustic type {share:.3}"
    );
}

/// The gathered part's error falls as its iterations grow (the radius, and with it the bias,
/// shrinks): its RMS difference from a long run (256 iterations, other seeds) over 4, 16 and 64
/// iterations decreases, and the image is bit-identical whatever the thread count.
#[test]
fn the_gather_converges_with_its_iterations_and_is_deterministic() {
    let scene = mirror_room(None);
    let accel = Accel::build(&scene);
    let lights = Lights::new(&scene);
    let cam = RasterCamera::new(&scene.camera, SIZE, SIZE);
    let lpt = LptSet::thesis_default();
    let params = PathParams {
        max_depth: MAX_DEPTH,
        ..PathParams::default()
    };
    let gather = CausticGather::new(&scene, &accel, &lights, &cam, &lpt, params);
    assert!(gather.can_contribute());
    let image = |iterations: u32, seed: u64| {
        gather
            .render_image(&gather_params(iterations), seed, &|| false)
            .image
            .rgb
    };
    let long = image(256, 99);
    let lit = long.iter().filter(|c| luminance(**c) > 0.0).count();
    assert!(lit > 20, "{lit} gathered pixels");
    let rms = |img: &[Vec3]| {
        (img.iter()
            .zip(&long)
            .map(|(a, b)| f64::from(luminance(*a - *b)).powi(2))
            .sum::<f64>()
            / img.len() as f64)
            .sqrt()
    };
    let errors: Vec<f64> = [4, 16, 64].iter().map(|&i| rms(&image(i, 7))).collect();
    eprintln!("gather RMS error at 4, 16, 64 iterations: {errors:?}");
    assert!(
        errors.windows(2).all(|w| w[1] < w[0]),
        "errors {errors:?} do not fall"
    );
    let threads = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| image(8, 5))
    };
    let (one, two) = (threads(1), threads(2));
    assert!(
        one.iter()
            .zip(&two)
            .all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits))
    );
}

/// The incremental methods book the gathered paths in their components too: a `vc` run of the
/// mirror room, every component rendered, holds the point-light caustic seen in the mirror —
/// its caustic type matches the reference's (path + light + gathered parts; the limit above)
/// within 5 %, and without the gather it falls short by about the gathered share, as the
/// reference without its gather does.
#[test]
fn components_book_the_gathered_paths() {
    use glimpse::model::{PhotonSettings, Preset, PresetKind};
    let run = |gather: bool| {
        let scene = mirror_room(None);
        let mut photons = PhotonSettings::for_scene(&scene, 0);
        photons.photons = 20_000;
        let method = Method::Incremental(Preset {
            kind: PresetKind::Vc,
            adaptive: false,
        });
        let mut j = job(scene, 1, 3);
        j.settings = RenderSettings {
            path: j.settings.path,
            ..RenderSettings::new(method, 1, 3)
        };
        j.photons = Some(photons);
        let mut s = glimpse::systems::components::IncrementalSettings::for_preset(PresetKind::Vc);
        s.convergence.max_spp = 256;
        s.convergence.max_seconds = 1e9;
        if !gather {
            s.gather = None;
        }
        j.incremental = Some(s);
        let o = render(j).unwrap();
        assert!(
            o.components.iter().all(|c| c.3.is_some()),
            "every component rendered"
        );
        o
    };
    let caustic = |o: &RenderOutcome| -> f64 {
        let (_, l) = o.lpt_layers.iter().find(|(n, _)| n == "caustic").unwrap();
        l.iter().map(|c| f64::from(luminance(*c))).sum()
    };
    let (with, without) = (caustic(&run(true)), caustic(&run(false)));
    let reference: f64 = (1..=4)
        .map(|s| caustic(&point_reference(s, Some(gather_params(32)))))
        .sum::<f64>()
        / 4.0;
    eprintln!(
        "caustic type: vc {with:.4}, vc without the gather {without:.4}, reference {reference:.4}"
    );
    assert!(
        (with / reference - 1.0).abs() < 0.05,
        "vc {with} against the reference {reference}"
    );
    assert!(
        without < 0.9 * reference,
        "without the gather vc has {without}"
    );
}
