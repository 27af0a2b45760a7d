//! The path tracer's per-light-path-type output (docs/method.md, light path types, issue 3): layers that add up to the
//! beauty image, and known per-type answers in the emissive furnace.

use std::{path::Path, sync::Arc};

use glimpse::{
    analysis::lpt::{Lpt, LptSet},
    model::{Method, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, render},
    render::integrator::PathParams,
    scene::{Scene, load::load_scene},
};

mod common;

fn render_lpt(scene: Scene, lpt: LptSet, size: u32, spp: u32, seed: u64) -> RenderOutcome {
    let mut job = RenderJob::new(
        Arc::new(scene),
        size,
        size,
        RenderSettings {
            path: PathParams {
                max_depth: -1,
                ..PathParams::default()
            },
            ..RenderSettings::new(Method::Pt, spp, seed)
        },
    );
    job.lpt = Some(Arc::new(lpt));
    render(job).unwrap()
}

fn scene(file: &str) -> Scene {
    load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap()
}

/// Per pixel, the layers of every type add up to the beauty image (to float rounding), for the
/// default set and for a user set with an automatic `rest`; and classifying does not change
/// the beauty image by a single bit.
#[test]
fn layers_sum_to_the_beauty_image() {
    let custom = LptSet::new(vec![
        Lpt::new("direct", "L[DG]E"),
        Lpt::new("caustic", "LS+DE"),
    ])
    .unwrap();
    for (file, lpt) in [
        ("scenes/glass-egg.gltf", LptSet::thesis_default()),
        ("scenes/metal-ring.gltf", LptSet::thesis_default()),
        ("scenes/glass-egg.gltf", custom),
    ] {
        let names: Vec<String> = lpt.types().iter().map(|t| t.name.clone()).collect();
        let o = render_lpt(scene(file), lpt, 16, 8, 3);
        assert_eq!(
            o.lpt_layers
                .iter()
                .map(|(n, _)| n.clone())
                .collect::<Vec<_>>(),
            names
        );
        for (i, beauty) in o.image.iter().enumerate() {
            let sum: glam::Vec3 = o.lpt_layers.iter().map(|(_, l)| l[i]).sum();
            for c in 0..3 {
                let (a, b) = (sum[c], beauty[c]);
                assert!(
                    (a - b).abs() <= 1e-5 * b.abs() + 1e-7,
                    "{file} pixel {i} channel {c}: layers {a} vs beauty {b}"
                );
            }
        }
        let plain = common::render_scene(scene(file), 16, 16, 8, -1, 3);
        assert_eq!(
            plain.image, o.image,
            "{file}: classification changed the image"
        );
        let total: f32 = o
            .lpt_layers
            .iter()
            .map(|(_, l)| l.iter().map(|c| c.y).sum::<f32>())
            .sum();
        assert!(total > 0.0, "{file}: the layers hold energy");
    }
}

/// Albedo ½ and emission ½: radiance L = Σ ½ⁿ⁺¹, the n-th term from paths with n diffuse
/// vertices. So `emitter` (LE) = ½, `direct` (LDE) = ¼, `indirect` (LDDE) = ⅛, and
/// `multi-diffuse` (three or more D) the remaining ⅛; no specular types.
#[test]
fn furnace_types_have_their_known_share() {
    let o = render_lpt(
        common::furnace_scene(0.5, 0.5, None, 1.0),
        LptSet::thesis_default(),
        8,
        256,
        9,
    );
    let mean = |name: &str| {
        let (_, l) = o.lpt_layers.iter().find(|(n, _)| n == name).unwrap();
        l.iter().map(|c| c.y as f64).sum::<f64>() / l.len() as f64
    };
    for (name, want, tol) in [
        ("emitter", 0.5, 1e-6),
        ("direct", 0.25, 0.005),
        ("indirect", 0.125, 0.005),
        ("multi-diffuse", 0.125, 0.006),
        ("caustic", 0.0, 0.0),
        ("diffuse-caustic", 0.0, 0.0),
    ] {
        let got = mean(name);
        assert!((got - want).abs() <= tol, "{name}: {got}, expected {want}");
    }
}
