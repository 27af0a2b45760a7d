//! Furnace tests: a camera inside a closed sphere whose answer is known exactly.

mod common;
use common::*;

/// Albedo ½ and emission ½ everywhere: L = Le + ρL ⇒ L = 0.5 / (1 − 0.5) = 1 in every direction.
#[test]
fn emissive_furnace_is_one_everywhere() {
    let o = render_scene(furnace_scene(0.5, 0.5, None, 1.0), 16, 16, 256, -1, 1);
    let mean = image_mean(&o);
    assert!((mean - 1.0).abs() < 0.01, "image mean {mean}");
    assert_eq!(o.counters.invalid_samples, 0);
    // Every pixel is an unbiased estimate of 1: no pixel is far off.
    for (i, c) in o.image.iter().enumerate() {
        let se = o.variance[i].sqrt();
        assert!(
            (c.x - 1.0).abs() < 6.0 * se + 0.02,
            "pixel {i}: {c} (se {se})"
        );
    }
}

/// Albedo ½, point light of intensity π at the centre of a unit sphere: the direct radiance
/// ρ·I/(π R²) = ½ is doubled by interreflection (1/(1−ρ)), so L = 1.
#[test]
fn point_light_furnace_is_one_everywhere() {
    let o = render_scene(
        furnace_scene(0.5, 0.0, Some(std::f32::consts::PI), 1.0),
        16,
        16,
        256,
        -1,
        2,
    );
    let mean = image_mean(&o);
    // The light sits 0.026 off centre, which changes the mean by < 0.1%.
    assert!((mean - 1.0).abs() < 0.01, "image mean {mean}");
    assert_eq!(o.counters.invalid_samples, 0);
}

/// Depth semantics (Mitsuba's): max_depth 1 sees only emission (0.5), 2 adds one bounce
/// (0.5 + 0.25), n gives 1 − 0.5ⁿ.
#[test]
fn max_depth_truncates_the_neumann_series() {
    for (depth, expected) in [(1, 0.5), (2, 0.75), (3, 0.875)] {
        let o = render_scene(furnace_scene(0.5, 0.5, None, 1.0), 8, 8, 128, depth, 3);
        let mean = image_mean(&o);
        assert!(
            (mean - expected).abs() < 0.01,
            "depth {depth}: mean {mean}, expected {expected}"
        );
    }
}

/// The same two furnaces as authored glTF files (through the loader and the material contract).
#[test]
fn gltf_furnaces_are_one_everywhere() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes");
    for file in ["furnace-emissive.gltf", "furnace-point.gltf"] {
        let scene = glimpse::scene::load::load_scene(&dir.join(file)).unwrap();
        let o = render_scene(scene, 16, 16, 256, -1, 5);
        let mean = image_mean(&o);
        assert!((mean - 1.0).abs() < 0.01, "{file}: image mean {mean}");
        assert_eq!(o.counters.invalid_samples, 0, "{file}");
    }
}
