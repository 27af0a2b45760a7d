//! Light tracing (issue 5) against known answers: the splat's camera importance on direct
//! light (restriction lifted), the mirror caustic from the mirror image of the light, path
//! tracing + light tracing counting every path once, and determinism across thread counts.

mod common;

use std::sync::Arc;

use glam::{Vec2, Vec3};
use glimpse::{
    analysis::lpt::LptSet,
    image::luminance,
    model::{Method, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, render},
    render::accel::Accel,
    render::bsdf::Bsdf,
    render::camera::RasterCamera,
    render::geometry::SurfacePoint,
    render::integrator::PathParams,
    render::lights::Lights,
    render::lighttrace::{LightImage, LightTracer, Paths, split_to_light},
    scene::{Camera, LoadReport, Material, Object, PointLight, Scene, SurfaceKind},
};

const SIZE: u32 = 16;
const LIGHT: Vec3 = Vec3::new(0.1, 0.5, -0.3);
const INTENSITY: f32 = 2.0;
const ALBEDO: f32 = 0.5;
const REFLECTANCE: f32 = 0.8;
/// The mirror: the rectangle x ∈ [−0.5, 0.5], y ∈ [0.05, 0.6] of the plane z = −1.
const MIRROR: (f32, f32, f32, f32) = (-0.5, 0.5, 0.05, 0.6);

/// A diffuse floor (y = 0, object 0) with a small mirror standing behind it (z = −1, object 1),
/// a point light between them, and a camera that looks down at the floor only.
fn mirror_scene() -> Scene {
    let quad = |a: Vec3, b: Vec3, c: Vec3, d: Vec3| [a, b, c, a, c, d];
    let floor = quad(
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, -1.0),
    );
    let (x0, x1, y0, y1) = MIRROR;
    let mirror = quad(
        Vec3::new(x0, y0, -1.0),
        Vec3::new(x1, y0, -1.0),
        Vec3::new(x1, y1, -1.0),
        Vec3::new(x0, y1, -1.0),
    );
    let mut positions = Vec::new();
    positions.extend(floor);
    positions.extend(mirror);
    let mut normals = vec![Vec3::Y; 6];
    normals.extend([Vec3::Z; 6]);
    let eye = Vec3::new(0.0, 2.2, 0.9);
    let target = Vec3::new(0.0, 0.0, -0.1);
    let view = common::look_at(eye, target);
    Scene {
        name: "mirror".into(),
        source: "<code>".into(),
        positions,
        normals,
        triangle_object: vec![0, 0, 1, 1],
        objects: (0..2)
            .map(|o| Object {
                name: ["floor", "mirror"][o].into(),
                material: o as u32,
                node: o,
                first_triangle: 2 * o as u32,
                triangle_count: 2,
                area: 1.0,
            })
            .collect(),
        materials: vec![
            Material {
                name: "grey".into(),
                bsdf: Bsdf::Diffuse {
                    albedo: Vec3::splat(ALBEDO),
                },
                emission: Vec3::ZERO,
            },
            Material {
                name: "mirror".into(),
                bsdf: Bsdf::Mirror {
                    reflectance: Vec3::splat(REFLECTANCE),
                },
                emission: Vec3::ZERO,
            },
        ],
        point_lights: vec![PointLight {
            name: "light".into(),
            position: LIGHT,
            intensity: Vec3::splat(INTENSITY),
        }],
        camera: Camera {
            name: "cam".into(),
            world_from_camera: view,
            yfov: 0.6,
            aspect_ratio: None,
        },
        default_resolution: Some((SIZE, SIZE)),
        bounds_min: Vec3::new(-1.0, 0.0, -1.0),
        bounds_max: Vec3::new(1.0, 0.6, 1.0),
        report: LoadReport::default(),
    }
}

/// Direct light on the floor at `x`: ρ/π · I cos θ / d².
fn direct(x: Vec3) -> f64 {
    let d = LIGHT - x;
    let cos = d.normalize().y;
    f64::from(ALBEDO / std::f32::consts::PI * INTENSITY * cos / d.length_squared())
}

/// The mirror caustic at floor point `x` (L S D E): the light's mirror image `P'` lights `x`
/// through the mirror rectangle, `R ρ/π · I cos θ' / |x − P'|²`; `None` when the line to `P'`
/// misses the mirror (0).
fn caustic(x: Vec3) -> Option<f64> {
    let image = Vec3::new(LIGHT.x, LIGHT.y, -2.0 - LIGHT.z);
    let t = (-1.0 - x.z) / (image.z - x.z);
    let q = x + (image - x) * t;
    let (x0, x1, y0, y1) = MIRROR;
    if !(q.x > x0 && q.x < x1 && q.y > y0 && q.y < y1) {
        return None;
    }
    let d = image - x;
    let cos = d.normalize().y;
    Some(f64::from(
        REFLECTANCE * ALBEDO / std::f32::consts::PI * INTENSITY * cos / d.length_squared(),
    ))
}

/// Per pixel, the analytic value over its footprint (8×8 points, the box filter), or `None`
/// when a point misses the floor or the value is discontinuous inside the pixel (a caustic
/// edge: the midpoint rule would not be its mean).
fn analytic(scene: &Scene, f: impl Fn(Vec3) -> Option<f64>) -> Vec<Option<f64>> {
    let accel = Accel::build(scene);
    let cam = RasterCamera::new(&scene.camera, SIZE, SIZE);
    let mut out = Vec::new();
    for y in 0..SIZE {
        for x in 0..SIZE {
            let mut values = Vec::new();
            for sy in 0..8 {
                for sx in 0..8 {
                    let u = Vec2::new((sx as f32 + 0.5) / 8.0, (sy as f32 + 0.5) / 8.0);
                    let d = cam.ray_direction(x, y, u);
                    let hit = accel.intersect(cam.origin, d, f32::INFINITY);
                    let sp = hit.map(|h| SurfacePoint::from_hit(scene, &h, cam.origin, d));
                    values.push(sp.filter(|sp| sp.object == 0).map(|sp| f(sp.p)));
                }
            }
            let all_some = values.iter().all(|v| matches!(v, Some(Some(_))));
            let all_none = values.iter().all(|v| matches!(v, Some(None)));
            out.push(if all_some {
                Some(values.iter().map(|v| v.unwrap().unwrap()).sum::<f64>() / 64.0)
            } else if all_none {
                Some(0.0)
            } else {
                None
            });
        }
    }
    out
}

fn light_image(scene: &Scene, max_depth: i32, paths: Paths, batches: u32, seed: u64) -> LightImage {
    let accel = Accel::build(scene);
    let lights = Lights::new(scene);
    let cam = RasterCamera::new(&scene.camera, SIZE, SIZE);
    let lpt = LptSet::thesis_default();
    let params = PathParams {
        max_depth,
        ..PathParams::default()
    };
    let tracer = LightTracer::new(scene, &accel, &lights, &cam, &lpt, params, paths);
    tracer.render_image(20_000, batches, seed, &|| false)
}

/// Per pixel z-scores of `image` against `expected` (pixels with a value and a positive
/// variance), asserting no |z| above 5.5, a mean z² near 1, and no bias over the whole image
/// (the summed difference within 4 standard errors of its sum). Returns the pixels checked.
fn z_test(what: &str, rgb: &[Vec3], variance: &[f32], expected: &[Option<f64>]) -> usize {
    let (mut n, mut z2, mut diff, mut var) = (0usize, 0.0f64, 0.0f64, 0.0f64);
    for (i, e) in expected.iter().enumerate() {
        let Some(e) = e else { continue };
        let v = f64::from(variance[i]);
        let y = f64::from(luminance(rgb[i]));
        if v <= 0.0 {
            assert!(
                (y - e).abs() <= 1e-6 * e.abs().max(1e-3),
                "{what} pixel {i}: {y} vs {e}"
            );
            continue;
        }
        let z = (y - e) / v.sqrt();
        assert!(z.abs() < 5.5, "{what} pixel {i}: {y} vs {e} (z = {z:.2})");
        z2 += z * z;
        diff += y - e;
        var += v;
        n += 1;
    }
    let mean_z2 = z2 / n as f64;
    assert!(
        (0.5..1.6).contains(&mean_z2),
        "{what}: mean z² {mean_z2:.3} over {n} pixels"
    );
    let bias = diff / var.sqrt();
    assert!(bias.abs() < 4.0, "{what}: summed difference {bias:.2} σ");
    n
}

/// With the restriction lifted and paths of two segments (L D E), the light tracer's image is
/// the direct light ρ/π · I cos θ / d² per pixel: validates the camera importance and the splat.
#[test]
fn light_tracing_direct_light_matches_the_analytic_answer() {
    let scene = mirror_scene();
    let expected = analytic(&scene, |x| Some(direct(x)));
    let img = light_image(&scene, 2, Paths::All, 64, 5);
    let n = z_test("direct", &img.rgb, &img.variance, &expected);
    assert!(n > 200, "only {n} floor pixels checked");
    // Every contribution is L D E, the type `direct`.
    let lpt = LptSet::thesis_default();
    let d = lpt.index_of("direct").unwrap();
    for (t, layer) in img.per_type.iter().enumerate() {
        for (i, v) in layer.iter().enumerate() {
            if t == d {
                assert!((*v - img.rgb[i]).abs().max_element() <= 1e-5 * img.rgb[i].max_element());
            } else {
                assert_eq!(*v, Vec3::ZERO, "type {t} pixel {i}");
            }
        }
    }
}

/// Restricted to the out-of-reach paths and three segments, the light tracer's image is the
/// mirror caustic L S D E: the light's mirror image seen through the mirror rectangle; its
/// every contribution is of type `caustic`, and the path tracer's caustic layer is empty.
#[test]
fn out_of_reach_light_tracing_is_the_mirror_caustic() {
    let scene = mirror_scene();
    let expected = analytic(&scene, caustic);
    let lit = expected
        .iter()
        .filter(|e| e.is_some_and(|v| v > 0.0))
        .count();
    assert!(lit > 30, "the caustic covers {lit} pixels");
    let img = light_image(&scene, 3, Paths::Split, 64, 7);
    z_test("caustic", &img.rgb, &img.variance, &expected);
    let lpt = LptSet::thesis_default();
    let c = lpt.index_of("caustic").unwrap();
    for (t, layer) in img.per_type.iter().enumerate() {
        if t != c {
            assert!(layer.iter().all(|v| *v == Vec3::ZERO), "type {t}");
        }
    }
    // The path tracer never produces L S…: its caustic layer is exactly zero.
    let mut job = RenderJob::new(
        Arc::new(scene),
        SIZE,
        SIZE,
        RenderSettings {
            path: PathParams {
                max_depth: 3,
                ..PathParams::default()
            },
            ..RenderSettings::new(Method::Pt, 16, 3)
        },
    );
    job.lpt = Some(Arc::new(lpt));
    let pt = render(job).unwrap();
    let (_, layer) = pt.lpt_layers.iter().find(|(n, _)| n == "caustic").unwrap();
    assert!(layer.iter().all(|v| *v == Vec3::ZERO));
    let (_, layer) = pt.lpt_layers.iter().find(|(n, _)| n == "direct").unwrap();
    assert!(layer.iter().any(|v| v.max_element() > 0.0));
}

/// [`mirror_scene`] lit by a small emissive square (object 2, facing down, where the point
/// light was, of the same intensity straight down) instead of the point light: its mirror
/// caustic `L S D E` is within the path tracer's reach, by rare BSDF-sampled hits on the light.
fn mirror_scene_area() -> Scene {
    let mut scene = mirror_scene();
    scene.point_lights.clear();
    let h = 0.15;
    let (a, b, c, d) = (
        LIGHT + Vec3::new(-h, 0.0, -h),
        LIGHT + Vec3::new(h, 0.0, -h),
        LIGHT + Vec3::new(h, 0.0, h),
        LIGHT + Vec3::new(-h, 0.0, h),
    );
    // Winding (b − a) × (c − a) = −y: the emitting side faces the floor.
    scene.positions.extend([a, b, c, a, c, d]);
    scene.normals.extend([Vec3::NEG_Y; 6]);
    scene.triangle_object.extend([2, 2]);
    scene.objects.push(Object {
        name: "lamp".into(),
        material: 2,
        node: 2,
        first_triangle: 4,
        triangle_count: 2,
        area: 4.0 * h * h,
    });
    scene.materials.push(Material {
        name: "lamp".into(),
        bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
        emission: Vec3::splat(INTENSITY / (4.0 * h * h)),
    });
    scene
}

/// The split's check on `scene`'s floor pixels: the path-traced image `pt` + the split's
/// light-traced image match the light tracer with the restriction lifted (which books every
/// path ending … D E) within noise, over more than `min_pixels` pixels, and the light-traced
/// part is a visible share of the image (else the check proves little). Returns the split's
/// light image.
fn split_matches_all(
    what: &str,
    scene: &Scene,
    pt: &RenderOutcome,
    min_pixels: usize,
) -> LightImage {
    let floor_only = analytic(scene, |_| Some(0.0));
    let lt = light_image(scene, 4, Paths::Split, 64, 13);
    let all = light_image(scene, 4, Paths::All, 64, 17);
    let sum: Vec<Vec3> = pt.image.iter().zip(&lt.rgb).map(|(a, b)| *a + *b).collect();
    let var: Vec<f32> = (0..sum.len())
        .map(|i| pt.variance[i] + lt.variance[i] + all.variance[i])
        .collect();
    let expected: Vec<Option<f64>> = floor_only
        .iter()
        .enumerate()
        .map(|(i, e)| e.map(|_| f64::from(luminance(all.rgb[i]))))
        .collect();
    let n = z_test(what, &sum, &var, &expected);
    assert!(n > min_pixels, "{what}: only {n} floor pixels checked");
    let total = |rgb: &[Vec3]| rgb.iter().map(|c| f64::from(luminance(*c))).sum::<f64>();
    let share = total(&lt.rgb) / total(&all.rgb);
    assert!(share > 0.02, "{what}: light-traced share {share}");
    lt
}

/// Path tracing + out-of-reach light tracing = every path, once: on pixels that see only the
/// floor (every path ends … D E), PT + LT(split) matches LT with the restriction lifted within
/// noise, at four segments (L S D E, L D D E, L S D D E, … all present). Counting a path twice
/// would add the whole direct light again.
#[test]
fn path_tracing_and_light_tracing_count_every_path_once() {
    let scene = mirror_scene();
    let pt = common::render_scene(scene.clone(), SIZE, SIZE, 512, 4, 11);
    split_matches_all("pt + lt vs all", &scene, &pt, 200);
}

/// With an area light the split holds too: the path tracer with `caustics_by_light` (which
/// drops the light hits after a specular vertex on paths whose primary hit is D/G) + the
/// light tracer's split (every path whose first hit after the light is specular, emitted from
/// points on the light into the mirror's cone) match the light tracer with the restriction
/// lifted, within noise, on the floor pixels — and the light-traced share (the mirror caustic
/// and what follows it) is a visible part of the image, so counting it twice or not at all
/// would fail (without `caustics_by_light` the summed difference is 9 σ).
#[test]
fn with_an_area_light_path_and_light_tracing_split_every_path_once() {
    let scene = mirror_scene_area();
    let mut job = RenderJob::in_memory(Arc::new(scene.clone()), SIZE, SIZE, 512, 4, 11);
    job.settings.path.caustics_by_light = true;
    let pt = render(job).unwrap();
    let lt = split_matches_all("area light: pt + lt vs all", &scene, &pt, 150);
    // Every light-traced contribution starts `L S`: none is of type `direct` or `indirect`.
    let lpt = LptSet::thesis_default();
    for name in ["direct", "indirect"] {
        let t = lpt.index_of(name).unwrap();
        assert!(lt.per_type[t].iter().all(|v| *v == Vec3::ZERO), "{name}");
    }
}

/// The split's predicate: a specular first hit, whatever the light.
#[test]
fn the_split_books_a_specular_first_hit() {
    for kind in [
        SurfaceKind::Diffuse,
        SurfaceKind::Glossy,
        SurfaceKind::Specular,
    ] {
        assert_eq!(split_to_light(kind), kind == SurfaceKind::Specular);
    }
}

/// The image does not depend on the number of threads, to the bit.
#[test]
fn light_tracing_is_deterministic_across_thread_counts() {
    let scene = mirror_scene();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| light_image(&scene, -1, Paths::Split, 4, 3))
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.rgb, b.rgb);
    assert_eq!(a.variance, b.variance);
    assert_eq!(a.per_type, b.per_type);
    assert!(a.rgb.iter().any(|c| c.max_element() > 0.0));
}

/// The mirror scene's out-of-reach light tracer at `SIZE`² (max depth 3), owning what the
/// tracer borrows.
struct MirrorTracer {
    scene: Scene,
    accel: Accel,
    lights: Lights,
    cam: RasterCamera,
    lpt: LptSet,
}

impl MirrorTracer {
    fn new() -> Self {
        let scene = mirror_scene();
        Self {
            accel: Accel::build(&scene),
            lights: Lights::new(&scene),
            cam: RasterCamera::new(&scene.camera, SIZE, SIZE),
            lpt: LptSet::thesis_default(),
            scene,
        }
    }

    fn tracer(&self) -> LightTracer<'_> {
        let params = PathParams {
            max_depth: 3,
            ..PathParams::default()
        };
        LightTracer::new(
            &self.scene,
            &self.accel,
            &self.lights,
            &self.cam,
            &self.lpt,
            params,
            Paths::Split,
        )
    }
}

/// A light-traced component (the caustic type over a block of pixels, batches as samples)
/// has the mean of the reference's light-traced caustic layer within noise, and stops by the
/// convergence test: a generous threshold converges after the minimum rounds, a zero one runs
/// to the batch cap.
#[test]
fn light_traced_component_matches_the_reference_layer() {
    use glimpse::{method::component::ComponentDef, method::incremental::ConvergenceParams};
    let f = MirrorTracer::new();
    let (tracer, lpt) = (f.tracer(), &f.lpt);
    let caustic_type = lpt.index_of("caustic").unwrap();
    // The lower half of the image.
    let pixels: Vec<u32> = (SIZE * SIZE / 2..SIZE * SIZE).collect();
    let def = ComponentDef {
        lpt: caustic_type,
        object: None,
        pixels: pixels.clone(),
        mean: Vec3::ZERO,
        energy: 0.0,
        estimate: Vec::new(),
    };
    let conv = ConvergenceParams {
        min_spp: 8,
        max_spp: 64,
        max_seconds: 1e9,
        ..ConvergenceParams::default()
    };
    let zero = vec![0.0f32; (SIZE * SIZE) as usize];
    let r = tracer.render_component(&def, &zero, &conv, 21, 20_000, &|| false);
    assert_eq!(r.spp, 64, "a zero threshold runs to the cap");
    assert!(r.caps.samples && !r.converged);
    let reference = light_image(&f.scene, 3, Paths::Split, 64, 23);
    let layer = &reference.per_type[caustic_type];
    let mut rgb = vec![Vec3::ZERO; (SIZE * SIZE) as usize];
    let mut var = vec![0.0f32; rgb.len()];
    let mut expected = vec![None; rgb.len()];
    for (s, &i) in r.sums.iter().zip(&pixels) {
        let i = i as usize;
        rgb[i] = s.mean();
        var[i] = s.variance_of_mean() as f32 + reference.variance[i];
        expected[i] = Some(f64::from(luminance(layer[i])));
    }
    let n = z_test("component vs reference layer", &rgb, &var, &expected);
    assert!(n > 30, "{n} lit pixels");
    // Outside the component nothing was booked (rgb stays zero there by construction); a
    // generous threshold converges in the two stable rounds from min_spp: 4 + 4 + 8 batches.
    let huge = vec![1e9f32; (SIZE * SIZE) as usize];
    let r = tracer.render_component(&def, &huge, &conv, 21, 2_000, &|| false);
    assert!(r.converged);
    assert_eq!(r.spp, 16);
}

/// The shared light-tracing bank: components rendered one after another from one sequence of
/// batches hold, per pixel, exactly the light image those batches make (every pixel of the
/// type in one component, each booked once); a component that arrives after the bank has
/// traced enough converges without tracing (its banked state and the earlier checkpoint pass
/// the two-round test); the result does not depend on the thread count.
#[test]
fn banked_components_hold_the_light_image_of_the_shared_batches() {
    use glimpse::{
        method::component::ComponentDef, method::incremental::ConvergenceParams,
        render::lighttrace::LightBank,
    };
    let f = MirrorTracer::new();
    let (tracer, lpt) = (f.tracer(), &f.lpt);
    let ty = lpt.index_of("caustic").unwrap();
    let n = SIZE * SIZE;
    // Three components of the caustic type: the image's rows in thirds.
    let defs: Vec<ComponentDef> = [(0, n / 3), (n / 3, 2 * n / 3), (2 * n / 3, n)]
        .iter()
        .map(|&(a, b)| ComponentDef {
            lpt: ty,
            object: None,
            pixels: (a..b).collect(),
            mean: Vec3::ZERO,
            energy: 0.0,
            estimate: Vec::new(),
        })
        .collect();
    let registered: Vec<(u32, &ComponentDef)> = defs
        .iter()
        .enumerate()
        .map(|(i, d)| (i as u32, d))
        .collect();
    let per_batch = 5_000;
    // No test (min_spp out of reach): every component ends at the 16-batch cap.
    let capped = ConvergenceParams {
        min_spp: u32::MAX,
        max_spp: 16,
        max_seconds: 1e9,
        ..ConvergenceParams::default()
    };
    let zero = vec![0.0f32; n as usize];
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut bank = LightBank::new(7, per_batch, n as usize, &registered);
            let renders: Vec<_> = defs
                .iter()
                .enumerate()
                .map(|(i, d)| {
                    bank.render_component(&tracer, i as u32, d, &zero, &capped, 7, &|| false)
                })
                .collect();
            (renders, bank.batches())
        })
    };
    let (renders, batches) = run(2);
    assert_eq!(
        batches, 16,
        "the first component traced the 16 batches, the others none"
    );
    assert!(renders.iter().all(|r| r.spp == 16 && r.caps.samples));
    let image = tracer.render_image(per_batch, 16, LightBank::particle_seed(7), &|| false);
    let layer = &image.per_type[ty];
    let mut lit = 0;
    for (d, r) in defs.iter().zip(&renders) {
        for (s, &i) in r.sums.iter().zip(&d.pixels) {
            let (got, want) = (s.mean(), layer[i as usize]);
            assert!(
                (got - want).abs().max_element() <= 1e-5 * want.max_element().max(1e-6),
                "pixel {i}: {got} vs {want}"
            );
            lit += usize::from(want.max_element() > 0.0);
        }
    }
    assert!(lit > 30, "{lit} lit pixels");
    let (one, _) = run(1);
    for (a, b) in renders.iter().zip(&one) {
        assert!(
            a.sums
                .iter()
                .zip(&b.sums)
                .all(|(x, y)| x.mean() == y.mean())
        );
    }
    // A generous threshold: the first component converges at 16 batches (tests at 8 and 16);
    // the next arrives with those 16 and the checkpoint at 8, passes both, traces nothing.
    let conv = ConvergenceParams {
        min_spp: 8,
        max_spp: 64,
        max_seconds: 1e9,
        ..ConvergenceParams::default()
    };
    let huge = vec![1e9f32; n as usize];
    let mut bank = LightBank::new(7, per_batch, n as usize, &registered);
    let first = bank.render_component(&tracer, 0, &defs[0], &huge, &conv, 7, &|| false);
    assert!(first.converged && first.spp == 16);
    let second = bank.render_component(&tracer, 1, &defs[1], &huge, &conv, 7, &|| false);
    assert!(
        second.converged && second.spp == 16,
        "{:?}",
        (second.spp, second.rounds)
    );
    assert_eq!(bank.batches(), 16);
    // A zero threshold after that: the banked rounds fail, it traces on to the cap.
    let third = bank.render_component(&tracer, 2, &defs[2], &zero, &conv, 7, &|| false);
    assert!(!third.converged && third.spp == 64 && bank.batches() == 64);
}

/// A coarse smooth-shaded glass ball (an icosphere of `level` subdivisions, normals of the
/// sphere) over the grey floor of [`mirror_scene`] under a square area light above and to one
/// side, seen from above.
fn glass_ball_scene(level: u32) -> Scene {
    let base = mirror_scene();
    let mut scene = Scene::empty("glass-ball", base.camera.clone());
    scene.default_resolution = base.default_resolution;
    scene.push_object(
        "floor",
        &base.positions[..6],
        &base.normals[..6],
        base.materials[0].clone(),
    );
    let (c, h) = (Vec3::new(0.25, 1.0, -0.3), 0.3);
    let (a, b, cc, d) = (
        c + Vec3::new(-h, 0.0, -h),
        c + Vec3::new(h, 0.0, -h),
        c + Vec3::new(h, 0.0, h),
        c + Vec3::new(-h, 0.0, h),
    );
    // Winding (b − a) × (c − a) = −y: the emitting side faces the floor.
    scene.push_object(
        "lamp",
        &[a, b, cc, a, cc, d],
        &[Vec3::NEG_Y; 6],
        Material {
            name: "lamp".into(),
            bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
            emission: Vec3::splat(INTENSITY / (4.0 * h * h)),
        },
    );
    let (p, n) = glimpse::scene::icosphere(level, 0.2, Vec3::new(0.0, 0.3, -0.15));
    scene.push_object(
        "ball",
        &p,
        &n,
        Material {
            name: "glass".into(),
            bsdf: Bsdf::Dielectric { ior: 1.5 },
            emission: Vec3::ZERO,
        },
    );
    scene
}

const TILE: u32 = 4;

/// Per tile of TILE² pixels, the caustic type's luminance (summed over the tile's pixels), of
/// each of `estimates` independent estimates.
fn tiles_of(image: &[Vec3]) -> Vec<f64> {
    let t = SIZE / TILE;
    let mut out = vec![0.0f64; (t * t) as usize];
    for (i, c) in image.iter().enumerate() {
        let (x, y) = (i as u32 % SIZE, i as u32 / SIZE);
        out[((y / TILE) * t + x / TILE) as usize] += f64::from(luminance(*c));
    }
    out
}

/// Per tile, (mean, variance of the mean).
type TileStats = Vec<(f64, f64)>;

/// Mean and variance of the mean per tile over independent estimates.
fn tile_stats(estimates: &[Vec<f64>]) -> TileStats {
    let n = estimates.len() as f64;
    (0..estimates[0].len())
        .map(|k| {
            let mean = estimates.iter().map(|e| e[k]).sum::<f64>() / n;
            let var = estimates.iter().map(|e| (e[k] - mean).powi(2)).sum::<f64>() / (n - 1.0);
            (mean, var / n)
        })
        .collect()
}

/// The caustic paths `L S+ D E` of [`glass_ball_scene`] estimated by the path tracer alone
/// (BSDF-sampled rays from the floor through the glass that hit the lamp) and by the light
/// tracer alone (particles into the ball, connected to the camera at the floor), per tile:
/// `(pt, lt)`, each (mean, variance of the mean) over 16 independent estimates.
fn caustic_by_both(level: u32, adjoint: bool) -> (TileStats, TileStats) {
    use glimpse::render::integrator::{Only, RenderContext};
    let scene = glass_ball_scene(level);
    let accel = Accel::build(&scene);
    let lights = Lights::new(&scene);
    let cam = RasterCamera::new(&scene.camera, SIZE, SIZE);
    let lpt = LptSet::thesis_default();
    let ty = lpt.index_of("caustic").unwrap();
    let params = PathParams {
        max_depth: 6,
        adjoint,
        ..PathParams::default()
    };
    let ctx = RenderContext {
        scene: &scene,
        accel: &accel,
        lights: &lights,
        camera: &cam,
        params,
    };
    let (estimates, spp) = (16u32, 1024u32);
    let pt: Vec<Vec<f64>> = (0..estimates)
        .map(|b| {
            let image: Vec<Vec3> = (0..SIZE * SIZE)
                .map(|i| {
                    // Primary hit on the floor: `L S+ D E`, what the light tracer books
                    // (the caustic type also holds `L S+ D S+ E`, seen through the ball).
                    let only = Only {
                        lpt: &lpt,
                        ty,
                        object: Some(0),
                    };
                    let sum: Vec3 = (0..spp)
                        .map(|s| ctx.sample_component(i % SIZE, i / SIZE, b * spp + s, 31, only))
                        .sum();
                    sum / spp as f32
                })
                .collect();
            tiles_of(&image)
        })
        .collect();
    let tracer = LightTracer::new(&scene, &accel, &lights, &cam, &lpt, params, Paths::Split);
    let lt: Vec<Vec<f64>> = (0..estimates)
        .map(|b| {
            tiles_of(
                &tracer
                    .render_image(100_000, 1, 1000 + u64::from(b), &|| false)
                    .per_type[ty],
            )
        })
        .collect();
    (tile_stats(&pt), tile_stats(&lt))
}

/// z-scores of the tiles where either estimate is lit: `(max |z|, mean z², summed z / √n, n)`.
fn tile_z(pt: &[(f64, f64)], lt: &[(f64, f64)]) -> (f64, f64, f64, usize) {
    let (mut max, mut z2, mut sum, mut n) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    for (a, b) in pt.iter().zip(lt) {
        let var = a.1 + b.1;
        if var <= 0.0 {
            assert_eq!(a.0, b.0);
            continue;
        }
        let z = (a.0 - b.0) / var.sqrt();
        max = max.max(z.abs());
        z2 += z * z;
        sum += z;
        n += 1;
    }
    (max, z2 / n as f64, sum / (n as f64).sqrt(), n)
}

/// Veach's adjoint correction for shading normals: on a coarse smooth-shaded glass ball (an
/// icosahedron with the sphere's normals) under an area light, the path tracer and the light
/// tracer estimate the same caustic `L S+ D E`, and agree per tile within their error bars —
/// and without the correction on the light paths they do not: the light tracer then integrates
/// the eye paths' BSDF, which shading normals make non-reciprocal (its caustic comes out 1.7 %
/// bright). Over 16 tiles (variances from 16 estimates each, so z is t-distributed), seeds
/// 0–6: mean z² 0.8–2.2 with the correction, 5.3–8.5 without; the thresholds are 3 (χ²₁₆ of
/// 48, p ≈ 5·10⁻⁵) and 4.5.
#[test]
fn adjoint_makes_light_and_path_tracing_agree_on_smooth_glass() {
    let (pt, lt) = caustic_by_both(0, true);
    let total = |s: &[(f64, f64)]| s.iter().map(|t| t.0).sum::<f64>();
    let (max, mean_z2, summed, n) = tile_z(&pt, &lt);
    eprintln!(
        "adjoint: caustic pt {:.4} lt {:.4}, {n} tiles, max |z| {max:.2}, mean z² {mean_z2:.2}, summed {summed:.2}",
        total(&pt),
        total(&lt)
    );
    assert_eq!(n, 16, "every tile lit");
    assert!(max < 4.5 && mean_z2 < 3.0 && summed.abs() < 4.0);
    let (_, lt_plain) = caustic_by_both(0, false);
    let (max, mean_z2, summed, _) = tile_z(&pt, &lt_plain);
    eprintln!(
        "uncorrected: caustic lt {:.4}, max |z| {max:.2}, mean z² {mean_z2:.2}, summed {summed:.2}",
        total(&lt_plain)
    );
    assert!(
        mean_z2 > 4.5,
        "without the adjoint the two agree (mean z² {mean_z2:.2}): it corrects nothing here"
    );
}
