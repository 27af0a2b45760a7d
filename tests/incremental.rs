//! A whole incremental run (SPEC §7): deterministic whatever the thread count, every component
//! rendered in priority order, and its component counts and order snapshotted.

use std::{path::Path, sync::Arc};

use glimpse::{
    components::{Method, PhotonSettings, Preset, PresetKind, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, render},
    scene::load::load_scene,
    systems::components::IncrementalSettings,
};

fn run(kind: PresetKind, threads: usize) -> RenderOutcome {
    let scene =
        load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-bunny.gltf"))
            .unwrap();
    let mut photons = PhotonSettings::for_scene(&scene, 0);
    photons.photons = 4000;
    photons.k = 40;
    let mut job = RenderJob::new(
        Arc::new(scene),
        24,
        24,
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
    job.incremental = Some(s);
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
