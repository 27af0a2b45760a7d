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

/// A coarse glass ball (an icosphere, smooth normals) inside a furnace of black emitters of
/// radiance 1: glass absorbs nothing, so every pixel is 1, its silhouette included. There the
/// smooth normal bends refractions back out of the facet (or reflections into it); those
/// samples are drawn in the geometric frame instead of being killed. Killing them darkened the
/// 80-facet ball's silhouette pixels to 0.66 (over 5 σ) and the 320-facet ball's image mean by
/// 0.18 %. What the test still allows (0.35 % / 0.06 % of the mean) is light the coarse mesh's
/// smooth normals trap in total-internal-reflection orbits of hundreds to thousands of bounces,
/// which Russian roulette ends (unbiased, but out of reach of 64 samples). Seeds 1–3.
#[test]
fn smooth_glass_silhouettes_keep_their_energy() {
    use glam::Vec3;
    use glimpse::{render::bsdf::Bsdf, scene::Material};
    for (level, tolerance) in [(1u32, 6e-3), (2, 1e-3)] {
        let mut scene = furnace_scene(0.0, 1.0, None, 5.0);
        let (p, n) = glimpse::scene::icosphere(level, 1.0, Vec3::new(0.0, 0.0, -3.0));
        let glass = Material {
            name: "glass".into(),
            bsdf: Bsdf::Dielectric { ior: 1.5 },
            emission: Vec3::ZERO,
        };
        scene.push_object("ball", &p, &n, glass);
        for seed in 1..=3 {
            let o = render_scene(scene.clone(), 32, 32, 64, -1, seed);
            assert_eq!(o.counters.invalid_samples, 0);
            for (i, c) in o.image.iter().enumerate() {
                let se = o.variance[i].sqrt();
                assert!(
                    (c.x - 1.0).abs() <= 5.5 * se + 1e-4,
                    "level {level}, seed {seed}, pixel {i}: {c} (se {se})"
                );
            }
            let mean = image_mean(&o);
            assert!(
                (mean - 1.0).abs() < tolerance,
                "level {level}, seed {seed}: image mean {mean}"
            );
        }
    }
}
