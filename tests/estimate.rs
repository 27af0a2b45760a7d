//! The per-pixel light path type estimate (docs/method.md, Estimate) against the analytic radiance of lit-quad.

use std::{path::Path, sync::Arc};

use glimpse::{
    analysis::adaptive::GridParams,
    model::{EstimateMethod, Method, PhotonSettings, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, render},
    scene::{Scene, load::load_scene},
};

mod common;

fn scene(file: &str) -> Scene {
    load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap()
}

/// A one-spp path-tracing job of `scene` with photons and the estimate `method`.
fn photon_job(
    scene: Scene,
    size: u32,
    photons: PhotonSettings,
    method: EstimateMethod,
) -> RenderJob {
    let mut job = RenderJob::new(
        Arc::new(scene),
        size,
        size,
        RenderSettings::new(Method::Pt, 1, 0),
    );
    job.photons = Some(photons);
    job.estimate = method;
    job
}

/// Runs the pipeline with photons: the estimate is computed at startup; one pass of path
/// tracing follows.
fn estimate(scene: Scene, size: u32, photons: PhotonSettings) -> RenderOutcome {
    render(photon_job(scene, size, photons, EstimateMethod::Full)).unwrap()
}

/// lit-quad: point light I = 1 at height 1 over a Lambertian quad of albedo ½, camera at
/// height 3 looking down. The radiance at distance ρ from the centre is ½·(1 + ρ²)^{-3/2}/π, all
/// of it `direct` (LDE). With k = 6400 photons the relative noise of a density estimate is
/// 1/√k ≈ 1.25%, so 5% is a 4σ bound; the curvature of the irradiance over the gather disk
/// (r ≈ 0.08) biases it by < 0.5%. Pixels whose disk could leave the quad are skipped.
#[test]
fn direct_estimate_matches_the_analytic_radiance() {
    let size = 16;
    let o = estimate(
        scene("tests/scenes/lit-quad.gltf"),
        size,
        PhotonSettings {
            photons: 640_000,
            k: 6400,
            radius: 0.2,
            seed: 4,
        },
    );
    let est = o.estimate.as_ref().unwrap();
    let (paths, _, dg) = o.photon_counts.unwrap();
    assert_eq!(dg, 640_000);
    assert!(paths > 640_000);
    let lpt = glimpse::analysis::lpt::LptSet::thesis_default();
    let direct = lpt.index_of("direct").unwrap();
    let mut checked = 0;
    for (i, e) in est.iter().enumerate() {
        let Some(hit) = e.hit else { continue };
        let rho = hit.position.truncate().length();
        if hit.position.x.abs().max(hit.position.y.abs()) > 0.75 {
            continue;
        }
        let analytic = 0.5 * (1.0 + rho * rho).powf(-1.5) / std::f32::consts::PI;
        let got = e.rgb[direct].y;
        assert!(
            (got / analytic - 1.0).abs() < 0.05,
            "pixel {i} at ρ = {rho}: {got} vs {analytic} (r = {}, {} photons)",
            hit.radius,
            hit.photons
        );
        for (t, c) in e.rgb.iter().enumerate() {
            if t != direct {
                assert_eq!(*c, glam::Vec3::ZERO, "pixel {i}: only direct light here");
            }
        }
        assert!(
            (e.luv[direct].x - glimpse::analysis::estimate::rgb_to_luv(e.rgb[direct]).x).abs()
                < 1e-6
        );
        checked += 1;
    }
    assert!(checked > 60, "only {checked} pixels checked");
}

/// The glass egg's estimate has caustic energy (photons through the glass seen on the
/// floor), and every pixel's types are finite and non-negative.
#[test]
fn egg_estimate_has_caustics_and_is_finite() {
    let s = scene("scenes/glass-egg.gltf");
    let settings = PhotonSettings {
        photons: 50_000,
        ..PhotonSettings::for_scene(&s, 0)
    };
    let o = estimate(s, 24, settings);
    let est = o.estimate.unwrap();
    let lpt = glimpse::analysis::lpt::LptSet::thesis_default();
    let mut per_type = vec![0.0f64; lpt.len()];
    for e in &est {
        for (t, c) in e.rgb.iter().enumerate() {
            assert!(c.is_finite() && c.min_element() >= 0.0, "{c}");
            per_type[t] += c.y as f64;
        }
    }
    assert!(per_type[lpt.index_of("direct").unwrap()] > 0.0);
    assert!(
        per_type[lpt.index_of("caustic").unwrap()] > 0.0,
        "{per_type:?}"
    );
}

fn analyse(
    scene: Scene,
    size: u32,
    photons: PhotonSettings,
    method: EstimateMethod,
) -> glimpse::pipeline::Analysis {
    glimpse::pipeline::analyse(photon_job(scene, size, photons, method)).unwrap()
}

/// The adaptive grid estimates a fraction of the pixels, never more than the full estimate,
/// keeps every estimated pixel equal to the full estimate's, and its interpolated pixels stay
/// close to the full estimate on average. On the 90° corner the normal-aware distance samples
/// the crease at least as densely as the straight one (thesis §7.3.3).
#[test]
fn adaptive_grid_refines_the_crease_with_normals() {
    let photons = PhotonSettings {
        photons: 2_500,
        k: 250,
        radius: 0.8,
        seed: 1,
    };
    let size = 128;
    let full = analyse(common::corner_scene(), size, photons, EstimateMethod::Full);
    let grid = |normals| {
        analyse(
            common::corner_scene(),
            size,
            photons,
            EstimateMethod::Adaptive(GridParams {
                normals,
                threshold: 0.85,
                ..GridParams::default()
            }),
        )
    };
    let (euclid, aware) = (grid(false), grid(true));
    // Pixels within two pixels of the crease (where the primary object changes).
    let n = size as usize;
    let near_crease: Vec<usize> = (0..n * n)
        .filter(|&i| {
            let (x, y) = (i % n, i / n);
            (y.saturating_sub(2)..(y + 3).min(n))
                .any(|yy| full.objects[yy * n + x] != full.objects[i])
        })
        .collect();
    assert!(!near_crease.is_empty());
    let count = |a: &glimpse::pipeline::Analysis, pixels: &[usize]| {
        pixels.iter().filter(|&&i| a.estimate[i].estimated).count()
    };
    let all: Vec<usize> = (0..n * n).collect();
    let (ce, ca) = (count(&euclid, &near_crease), count(&aware, &near_crease));
    // The grid's power-of-two rectangles make the difference depend on where the crease
    // falls; the strict comparison is the synthetic test in `adaptive.rs`.
    assert!(
        ca >= ce,
        "crease pixels estimated: normal-aware {ca}, euclidean {ce}"
    );
    assert!(
        count(&aware, &all) < n * n,
        "the grid interpolates somewhere"
    );
    assert!(count(&euclid, &all) <= count(&aware, &all));
    let lpt = glimpse::analysis::lpt::LptSet::thesis_default();
    let direct = lpt.index_of("direct").unwrap();
    let mut err = 0.0f64;
    let mut mean = 0.0f64;
    for i in 0..n * n {
        let (g, f) = (&aware.estimate[i], &full.estimate[i]);
        if g.estimated {
            assert_eq!(
                g.rgb, f.rgb,
                "pixel {i}: an estimated pixel is the full estimate"
            );
        }
        err += (g.rgb[direct].y - f.rgb[direct].y).abs() as f64;
        mean += f.rgb[direct].y as f64;
    }
    assert!(
        err / mean < 0.1,
        "mean relative interpolation error {}",
        err / mean
    );
}

/// Full and adaptive estimates are bit-identical with one and with two worker threads (the
/// photon search's starting radius depends on which pixel a thread did last; the answer must
/// not).
#[test]
fn estimates_do_not_depend_on_the_thread_count() {
    let s = scene("scenes/cornell-bunny.gltf");
    let mut photons = PhotonSettings::for_scene(&s, 3);
    photons.photons = 20_000;
    photons.k = 40;
    for method in [
        EstimateMethod::Full,
        EstimateMethod::Adaptive(GridParams::default()),
    ] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| analyse(s.clone(), 48, photons, method))
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one.estimate.len(), 48 * 48);
        for (a, b) in one.estimate.iter().zip(&two.estimate) {
            assert_eq!(a, b, "{method:?}");
        }
    }
}
