//! The images of `pt` and the thesis's presets `om`, `vb+ab`, `vc+ab` at fixed seeds, as
//! hashes of their bits: a restructuring of the pipeline must leave every one unchanged (or
//! change it only where a documented bug was fixed, with the snapshot updated in the same
//! commit). Tiny resolutions and photon counts; every component rendered to a fixed spp cap so
//! nothing depends on the clock.

use std::{path::Path, sync::Arc};

use glimpse::{
    model::{Method, PhotonSettings, Preset, PresetKind, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, render},
    scene::load::load_scene,
    systems::components::IncrementalSettings,
};

/// FNV-1a over 32-bit words.
fn fnv(words: impl IntoIterator<Item = u32>) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn run(scene: &str, method: Method) -> RenderOutcome {
    let scene = load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join(scene)).unwrap();
    let mut job = RenderJob::new(Arc::new(scene), 32, 24, RenderSettings::new(method, 16, 7));
    if let Method::Incremental(preset) = method {
        let mut photons = PhotonSettings::for_scene(&job.scene, 7);
        photons.photons = 4000;
        photons.k = 40;
        job.photons = Some(photons);
        let mut s = IncrementalSettings::for_preset(preset.kind);
        s.convergence.max_spp = 16;
        s.convergence.max_seconds = 1e9;
        job.incremental = Some(s);
    }
    render(job).unwrap()
}

/// One line per (scene, method): image hash, variance hash, component table hash.
#[test]
fn images_of_the_methods_at_fixed_seeds() {
    let methods = [
        ("pt", Method::Pt),
        (
            "om",
            Method::Incremental(Preset {
                kind: PresetKind::Om,
                adaptive: false,
            }),
        ),
        (
            "vb+ab",
            Method::Incremental(Preset {
                kind: PresetKind::Vb,
                adaptive: true,
            }),
        ),
        (
            "vc+ab",
            Method::Incremental(Preset {
                kind: PresetKind::Vc,
                adaptive: true,
            }),
        ),
    ];
    let mut report = String::new();
    for scene in [
        "scenes/glass-egg.gltf",
        "scenes/cornell-bunny.gltf",
        "scenes/metal-ring.gltf",
        "scenes/two-rooms.gltf",
    ] {
        for (name, method) in methods {
            let o = run(scene, method);
            assert!(o.image.iter().all(|c| c.is_finite()), "{scene} {name}");
            let image = fnv(o.image.iter().flat_map(|c| c.to_array()).map(f32::to_bits));
            let variance = fnv(o.variance.iter().map(|v| v.to_bits()));
            let components = fnv(o.components.iter().flat_map(|(id, t, n, r)| {
                let (step, spp) = r.map_or((0, 0), |r| (r.step, r.spp));
                [*id, *t as u32, *n as u32, step, spp]
            }));
            let seams = fnv(o
                .seams
                .iter()
                .flat_map(|s| [s.mean.to_bits(), s.offset.to_bits(), s.pairs as u32]));
            report.push_str(&format!(
                "{scene:28} {name:6} image {image:016x} variance {variance:016x} components {:3} {components:016x} seams {seams:016x}\n",
                o.components.len()
            ));
        }
    }
    insta::with_settings!({snapshot_path => "../snapshots", prepend_module_to_snapshot => false}, {
        insta::assert_snapshot!("pipeline_hashes", report);
    });
}
