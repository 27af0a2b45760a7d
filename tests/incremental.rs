//! A whole incremental run (docs/method.md, Render): deterministic whatever the thread count, every component
//! rendered in priority order, and its component counts and order snapshotted.

use std::{path::Path, sync::Arc};

mod common;

use glimpse::{
    model::{Method, PhotonSettings, Preset, PresetKind, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, render},
    scene::load::load_scene,
    systems::components::IncrementalSettings,
};

fn run(kind: PresetKind, threads: usize) -> RenderOutcome {
    run_with(kind, threads, |_| {})
}

fn run_with(
    kind: PresetKind,
    threads: usize,
    adjust: impl FnOnce(&mut RenderJob),
) -> RenderOutcome {
    let mut job = common::tiny_incremental_job(kind, false);
    adjust(&mut job);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| render(job)).unwrap()
}

#[test]
fn incremental_runs_are_deterministic_and_render_every_component() {
    let mut summary = String::new();
    for kind in [PresetKind::Om, PresetKind::Vb, PresetKind::Vc] {
        let (a, b) = (run(kind, 1), run(kind, 2));
        assert_eq!(
            a.image, b.image,
            "{kind:?}: image depends on the thread count"
        );
        assert!(a.image.iter().all(|c| c.is_finite()));
        assert!(!a.components.is_empty());
        let steps = |o: &RenderOutcome| -> Vec<(u32, u32)> {
            o.components
                .iter()
                .map(|c| (c.0, c.3.expect("every component rendered").step))
                .collect()
        };
        assert_eq!(
            steps(&a),
            steps(&b),
            "{kind:?}: order depends on the thread count"
        );
        // Steps are a permutation of 1..=n.
        let mut s: Vec<u32> = steps(&a).iter().map(|s| s.1).collect();
        s.sort();
        assert_eq!(s, (1..=a.components.len() as u32).collect::<Vec<_>>());
        let mut order: Vec<(u32, usize)> = a
            .components
            .iter()
            .map(|c| (c.3.unwrap().step, c.1))
            .collect();
        order.sort();
        let first: Vec<String> = order.iter().take(8).map(|(_, t)| t.to_string()).collect();
        summary += &format!(
            "{kind:?}: {} components; types of the first 8 steps: {}\n",
            a.components.len(),
            first.join(" ")
        );
    }
    insta::with_settings!({ snapshot_path => "../snapshots", prepend_module_to_snapshot => false }, {
        insta::assert_snapshot!("incremental_components", summary);
    });
}

/// With a point light and a glass egg, the caustic types are out of the path tracer's reach:
/// by default their components are light traced (and say so), with `--caustics photon` they
/// come from the photon map; either way the run is bit-identical with 1 and 2 threads.
#[test]
fn light_traced_caustic_components_are_deterministic() {
    use glimpse::systems::components::{CausticsKind, Renderer};
    let go = |caustics, threads| {
        let scene =
            load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glass-egg.gltf"))
                .unwrap();
        let mut photons = PhotonSettings::for_scene(&scene, 0);
        photons.photons = 4000;
        photons.k = 40;
        let kind = PresetKind::Vc;
        let mut job = RenderJob::new(
            Arc::new(scene),
            20,
            20,
            RenderSettings::new(
                Method::Incremental(Preset {
                    kind,
                    adaptive: false,
                }),
                1,
                3,
            ),
        );
        job.photons = Some(photons);
        let mut s = IncrementalSettings::for_preset(kind);
        s.convergence.max_spp = 16;
        s.convergence.max_seconds = 1e9;
        s.caustics = caustics;
        s.light_batch = 2048;
        job.incremental = Some(s);
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(job))
            .unwrap()
    };
    for (caustics, renderer) in [
        (CausticsKind::Light, Renderer::LightTracing),
        (CausticsKind::Photon, Renderer::PhotonMap),
    ] {
        let (a, b) = (go(caustics, 1), go(caustics, 2));
        assert_eq!(
            a.image, b.image,
            "{caustics:?}: depends on the thread count"
        );
        let by = |o: &RenderOutcome, r| {
            o.components
                .iter()
                .filter(|c| c.3.is_some_and(|x| x.renderer == r))
                .count()
        };
        assert!(
            by(&a, renderer) > 0,
            "{caustics:?}: no {renderer:?} component"
        );
        assert!(by(&a, Renderer::PathTracing) > 0);
        let other = match renderer {
            Renderer::LightTracing => Renderer::PhotonMap,
            _ => Renderer::LightTracing,
        };
        assert_eq!(by(&a, other), 0);
        // multi-diffuse and diffuse-caustic hold L S… paths too: path + light traced.
        let both = by(&a, Renderer::Both);
        match caustics {
            CausticsKind::Light => assert!(both > 0, "no path + light traced component"),
            CausticsKind::Photon => assert_eq!(both, 0),
        }
    }
}

/// Which thesis types a point light and a glass egg put (partly) out of the path tracer's
/// reach: all of `caustic` (and of the empty `emitter`: a point light is never seen), part
/// of `multi-diffuse` (L S D D E) and `diffuse-caustic` (L S D S D E); none of `direct` and
/// `indirect`, whose paths start L D.
#[test]
fn out_of_reach_types_of_the_glass_egg() {
    use glimpse::systems::components::{partly_out_of_reach_types, photon_only_types};
    let scene =
        load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glass-egg.gltf")).unwrap();
    assert_eq!(scene.point_lights.len(), 2);
    let data = glimpse::pipeline::prepare_scene(Arc::new(scene));
    let lpt = glimpse::analysis::lpt::LptSet::thesis_default();
    let names = |flags: Vec<bool>| -> Vec<String> {
        flags
            .iter()
            .zip(lpt.types())
            .filter(|(f, _)| **f)
            .map(|(_, t)| t.name.clone())
            .collect()
    };
    assert_eq!(
        names(photon_only_types(&data, &lpt)),
        ["emitter", "caustic"]
    );
    assert_eq!(
        names(partly_out_of_reach_types(&data, &lpt)),
        ["multi-diffuse", "diffuse-caustic"]
    );
}

/// The photon approximations (thesis §6.3.3, with references and lean) start from an image
/// with the uniform approximation's energy (each region keeps its mean; the final blur moves
/// a little across cells), differ from it, and are deterministic whatever the thread count.
#[test]
fn photon_approximations_keep_the_energy_and_are_deterministic() {
    use glimpse::method::approx::ApproxKind;
    let first_step = |approximation, threads| {
        run_with(PresetKind::Vc, threads, |job| {
            job.incremental.as_mut().unwrap().approximation = approximation;
            // Large enough that photon disks span several pixels (below ~4 pixels every
            // radius exceeds r_max and the approximation is the uniform one).
            (job.width, job.height) = (64, 64);
            let p = job.photons.as_mut().unwrap();
            (p.photons, p.k) = (20_000, 80);
            // One component, then the time is up: the image is mostly approximation.
            job.settings.time_limit = Some(std::time::Duration::from_nanos(1));
        })
    };
    let mean = |o: &RenderOutcome| {
        o.image
            .iter()
            .map(|c| f64::from(c.x + c.y + c.z))
            .sum::<f64>()
            / o.image.len() as f64
    };
    let uniform = first_step(ApproxKind::Uniform, 1);
    for kind in [ApproxKind::Photon, ApproxKind::Lean] {
        let (a, b) = (first_step(kind, 1), first_step(kind, 2));
        assert_eq!(a.image, b.image, "{kind:?}: depends on the thread count");
        assert!(
            a.image
                .iter()
                .all(|c| c.is_finite() && c.min_element() >= 0.0)
        );
        let differ = a
            .image
            .iter()
            .zip(&uniform.image)
            .filter(|(x, y)| x != y)
            .count();
        assert!(
            differ > a.image.len() / 4,
            "{kind:?}: only {differ} pixels differ from uniform"
        );
        let (m, u) = (mean(&a), mean(&uniform));
        assert!(
            (m / u - 1.0).abs() < 0.03,
            "{kind:?}: mean {m} vs uniform {u}"
        );
    }
}

/// A partial VB run (stopped after `steps` components through the interrupt flag, so the
/// rendered set does not depend on timing) of cornell-bunny at 32×32 with `blur`.
fn partial(
    kind: PresetKind,
    blur: glimpse::method::incremental::BlurMode,
    steps: u32,
) -> RenderOutcome {
    run_with(kind, 2, |job| {
        (job.width, job.height) = (32, 32);
        let s = job.incremental.as_mut().unwrap();
        s.convergence.max_spp = 64;
        s.blur = blur;
        let flag = job.interrupt.0.clone();
        job.progress = Some(glimpse::model::progress::ProgressSink::new(move |e| {
            if let glimpse::model::progress::ProgressEvent::Pass(p) = e
                && p.pass >= steps
            {
                flag.store(true, std::sync::atomic::Ordering::Relaxed);
            }
        }));
    })
}

/// The seam of a partial composite (docs/method.md, Components), on the same rendered parts: the masked
/// partitioned blur cuts the luminance step across rendered/yet-to-render neighbours of a cell
/// to under 0.6× of no blur (the thesis: "halves the seam") and its systematic part (the
/// per-cell offset, noise averaged out) much more; the seam-free blur is no worse on either.
/// Measured (32×32, cornell-bunny, 5 of the components): |step| none / masked / seam-free
/// VB 0.106 / 0.0395 / 0.0391, OM 0.131 / 0.0339 / 0.0338; offset VB 0.077 / 0.0066 / 0.0060,
/// OM 0.076 / 0.0023 / 0.0022 — at the border pixel itself the masked blur already leaves
/// almost only the rendered pixels' noise, so the seam-free blur gains little there.
#[test]
fn seam_steps_of_a_partial_run() {
    use glimpse::method::incremental::BlurMode;
    let mut report = String::new();
    for kind in [PresetKind::Vb, PresetKind::Om] {
        let o = partial(kind, BlurMode::Masked, 4);
        let rendered = o.components.iter().filter(|c| c.3.is_some()).count();
        assert_eq!(rendered, 5, "{kind:?}: stopped after the 5th component");
        let by = |b: BlurMode| *o.seams.iter().find(|s| s.blur == b).expect("all three");
        let (none, masked, free) = (
            by(BlurMode::None),
            by(BlurMode::Masked),
            by(BlurMode::SeamFree),
        );
        assert_eq!(o.seams[0].blur, BlurMode::Masked, "the run's blur first");
        assert!(masked.pairs > 0 && masked.pairs == none.pairs && free.pairs == none.pairs);
        report += &format!(
            "{kind:?}: {} pairs; |step| none {:.6} masked {:.6} seam-free {:.6}; offset none {:.6} masked {:.6} seam-free {:.6}\n",
            masked.pairs,
            none.mean,
            masked.mean,
            free.mean,
            none.offset,
            masked.offset,
            free.offset
        );
        assert!(masked.mean < 0.6 * none.mean, "{report}");
        assert!(masked.offset < 0.6 * none.offset, "{report}");
        assert!(free.mean <= masked.mean, "{report}");
        assert!(free.offset <= masked.offset, "{report}");
    }
    eprintln!("{report}");
}
