//! insta snapshots of what diffs well: `--help`, `info` output, rounded statistics of tiny
//! renders. Snapshots live in `snapshots/`; CI never writes them.

use std::{path::Path, process::Command};

mod common;

fn glimpse(args: &[&str]) -> String {
    // Run from the repository root with relative paths, so outputs do not name the checkout.
    let o = Command::new(env!("CARGO_BIN_EXE_glimpse"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("COLUMNS", "100")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

macro_rules! snap {
    ($name:expr, $value:expr) => {
        insta::with_settings!({ snapshot_path => "../snapshots", prepend_module_to_snapshot => false }, {
            insta::assert_snapshot!($name, $value);
        })
    };
}

#[test]
fn help_texts() {
    snap!("help", glimpse(&["--help"]));
    snap!("help_render", glimpse(&["render", "--help"]));
    snap!("help_bench", glimpse(&["bench", "--help"]));
    snap!("help_reference", glimpse(&["reference", "--help"]));
    snap!("help_chart", glimpse(&["chart", "--help"]));
}

#[test]
fn info_of_bundled_and_test_scenes() {
    for name in ["glass-egg", "cornell-bunny", "metal-ring", "two-rooms"] {
        let out = glimpse(&["info", &format!("scenes/{name}.gltf")]);
        snap!(format!("info_{name}"), out);
    }
    let out = glimpse(&["info", "tests/scenes/lit-quad.gltf"]);
    snap!("info_lit-quad", out);
}

/// Per-channel mean, min, max and the mean variance of tiny fixed-seed renders, rounded so
/// the snapshot reads well (renders are deterministic, so any change is a real change).
#[test]
fn tiny_render_statistics() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut report = String::new();
    for (file, spp) in [
        ("scenes/glass-egg.gltf", 16),
        ("scenes/cornell-bunny.gltf", 16),
        ("scenes/metal-ring.gltf", 16),
        ("scenes/two-rooms.gltf", 16),
        ("tests/scenes/lit-quad.gltf", 16),
        ("tests/scenes/quad-area.gltf", 16),
    ] {
        let scene = glimpse::scene::load::load_scene(&root.join(file)).unwrap();
        let o = common::render_scene(scene, 24, 24, spp, 64, 0);
        assert_eq!(o.counters.invalid_samples, 0, "{file}: invalid samples");
        let mut line = format!("{file:<28} {spp:>3} spp");
        for c in 0..3 {
            let v: Vec<f32> = o.image.iter().map(|p| p[c]).collect();
            let mean = v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
            let max = v.iter().cloned().fold(0.0f32, f32::max);
            line += &format!("  {}: mean {:.4} max {:.3}", ["R", "G", "B"][c], mean, max);
        }
        let var = o.variance.iter().map(|&x| x as f64).sum::<f64>() / o.variance.len() as f64;
        line += &format!("  var {var:.2e}\n");
        report += &line;
    }
    snap!("tiny_renders", report);
}

/// `x` to two significant digits.
fn two_digits(x: usize) -> usize {
    if x < 100 {
        return x;
    }
    let scale = 10usize.pow((x as f64).log10().floor() as u32 - 1);
    (x + scale / 2) / scale * scale
}

/// Region counts and the five largest sizes (two significant digits) of each type's photon
/// segmentation of the four scenes, at 48×48 with 4,000 photons (the default mean shift,
/// `glimpse()` preset). Deterministic: any change is a change of the segmenter or its input.
#[test]
fn photon_segment_sizes() {
    use glimpse::{
        model::{Method, PhotonSettings, RenderSettings},
        pipeline::{RenderJob, analyse},
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut report = String::new();
    for name in ["cornell-bunny", "metal-ring", "two-rooms", "glass-egg"] {
        let scene =
            glimpse::scene::load::load_scene(&root.join(format!("scenes/{name}.gltf"))).unwrap();
        let mut photons = PhotonSettings::for_scene(&scene, 0);
        photons.photons = 4_000;
        photons.k = 40;
        let mut job = RenderJob::new(
            std::sync::Arc::new(scene),
            48,
            48,
            RenderSettings::new(Method::Pt, 1, 0),
        );
        job.photons = Some(photons);
        let a = analyse(job).unwrap();
        report += &format!("{name}\n");
        for (t, ty) in a.lpt.types().iter().enumerate() {
            let mut sizes: Vec<usize> = a
                .lpt_segments
                .iter()
                .filter(|s| s.lpt == t)
                .map(|s| s.area)
                .collect();
            let total: usize = sizes.iter().sum();
            assert!(
                total == 0 || total == 48 * 48,
                "{name}/{}: a partition",
                ty.name
            );
            sizes.sort_unstable_by(|a, b| b.cmp(a));
            let top: Vec<String> = sizes
                .iter()
                .take(5)
                .map(|&s| two_digits(s).to_string())
                .collect();
            report += &format!(
                "  {:<16} {:>3} regions  largest {}\n",
                ty.name,
                sizes.len(),
                top.join(" ")
            );
        }
    }
    snap!("photon_segments", report);
}
