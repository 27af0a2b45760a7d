//! The stability suite (issue "Speed against accuracy", BENCHMARKS.md–§9): each case is where the
//! thesis's methods failed, and shows how glimpse bounds it. Cases 1–6 live beside the code
//! they test; this file holds case 7, the degenerate inputs.
//!
//! 1. Adaptive grid across a 90° edge — `adaptive::tests::normal_aware_grid_samples_a_crease_more_densely`.
//! 2. Edge-detection fill leaking through a gapped edge — `tests/segment_edges.rs`
//!    `a_gap_in_the_boundary_leaks_the_fill_but_not_mean_shift`.
//! 3. Variable-bandwidth mean shift worse than fixed (measured ARI) — `tests/segment_mean_shift.rs`.
//! 4. The runaway component of §7.4.3 — `tests/components.rs`
//!    `a_component_that_cannot_converge_is_bounded_and_reported`.
//! 5. Rounding's region-order dependence — `tests/segment_rounding.rs`.
//! 6. Photon approximation memory — `approx::tests::lean_radii_memory_does_not_grow_with_the_types`.
//! 7. Degenerate inputs — below: a scene with no lights, an image of one colour, components of
//!    one pixel (a light path type set with a gap: `tests/cli.rs`
//!    `render_writes_light_path_type_layers`, `tests/lpt.rs` `gaps_get_a_rest_type_that_is_exactly_the_complement`).

use std::{path::Path, process::Command};

use glimpse::segment::{
    EdgeParams, Image, MeanShiftParams, PyramidParams, edge_segment, pyramid_segment,
    segment_mean_shift,
};

fn glimpse(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_glimpse"))
        .env_remove("GLIMPSE_LOG")
        .args(args)
        .output()
        .expect("run glimpse")
}

/// A scene without lights renders black with a warning that names the file and says why —
/// with the path tracer and with the incremental method, whose analysis finds no photons.
#[test]
fn a_scene_without_lights_renders_black_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/lit-quad.gltf");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src).unwrap()).unwrap();
    for node in doc["nodes"].as_array_mut().unwrap() {
        node.as_object_mut().unwrap().remove("extensions");
    }
    doc["extensions"]["KHR_lights_punctual"]["lights"] = serde_json::json!([]);
    let scene = dir.path().join("dark.gltf");
    std::fs::write(&scene, doc.to_string()).unwrap();
    for method in ["pt", "vc+ab"] {
        let out = dir.path().join(format!("{method}.exr"));
        let o = glimpse(&[
            "render",
            scene.to_str().unwrap(),
            "--method",
            method,
            "--spp",
            "2",
            "--resolution",
            "16x16",
            "-o",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{method}: {err}");
        assert!(
            err.contains("dark.gltf") && err.contains("no lights"),
            "{method}: {err}"
        );
        let img = glimpse::image::read_exr(&out).unwrap();
        let r = img.channel("R").unwrap();
        assert!(r.iter().all(|&v| v == 0.0), "{method}: not black");
    }
}

/// An image of one colour is one region for every segmenter (no division by a zero range,
/// no empty labels).
#[test]
fn an_image_of_one_colour_is_one_region() {
    let img = Image::from_channel(40, 30, vec![0.25; 40 * 30]);
    let ms = segment_mean_shift(&img, None, &MeanShiftParams::default());
    assert_eq!(ms.labels.count, 1);
    assert!(ms.labels.labels.iter().all(|&l| l == 0));
    assert_eq!(
        pyramid_segment(&img, &PyramidParams::default())
            .labels
            .count,
        1
    );
    assert_eq!(edge_segment(&img, &EdgeParams::default()).labels.count, 1);
    let black = Image::from_channel(8, 8, vec![0.0; 64]);
    assert_eq!(
        segment_mean_shift(&black, None, &MeanShiftParams::default())
            .labels
            .count,
        1
    );
}

/// A 1×1 image: every component is one pixel; each is rendered (converged or stopped by a
/// cap, and reported), and the image is finite.
#[test]
fn components_of_one_pixel_render_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("one.exr");
    let o = glimpse(&[
        "render",
        "cornell-bunny",
        "--method",
        "vc+ab",
        "--resolution",
        "1x1",
        "--photons",
        "5000",
        "--max-spp",
        "64",
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("components: "))
        .unwrap_or_else(|| panic!("{err}"));
    let formed: usize = line["components: ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(formed >= 1, "{line}");
    assert!(line.contains(&format!("{formed} rendered")), "{line}");
    let img = glimpse::image::read_exr(&out).unwrap();
    for c in ["R", "G", "B"] {
        let v = img.channel(c).unwrap();
        assert_eq!(v.len(), 1);
        assert!(v[0].is_finite() && v[0] >= 0.0);
    }
    assert!(img.channel("R").unwrap()[0] > 0.0, "the bunny's box is lit");
}
