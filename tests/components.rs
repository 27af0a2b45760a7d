//! Components (docs/method.md, Components–§7): their samples add up to the path tracer's, rendering every
//! component reproduces the image within its noise, and the convergence test is bounded.

use std::path::Path;

use glam::Vec3;
use glimpse::{
    analysis::lpt::LptSet,
    method::component::ComponentDef,
    method::incremental::{ConvergenceParams, render_component},
    pipeline::prepare_scene,
    render::camera::RasterCamera,
    render::integrator::{Only, PathParams, RenderContext},
    scene::load::load_scene,
};

fn data(file: &str) -> glimpse::model::SceneData {
    let s = load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
    prepare_scene(std::sync::Arc::new(s))
}

/// The path tracer over `d` seen through `camera`, default depth.
fn context<'a>(d: &'a glimpse::model::SceneData, camera: &'a RasterCamera) -> RenderContext<'a> {
    RenderContext {
        scene: &d.scene,
        accel: &d.accel,
        lights: &d.lights,
        camera,
        params: PathParams::default(),
    }
}

/// Per sample: the contributions of every (type, object) component, each counting only paths
/// of its type whose primary hit is on its object, add up to the path tracer's sample with the
/// same random numbers (paths end early once their type is out of reach, which changes no
/// contribution of that type).
#[test]
fn component_samples_add_up_to_the_path_tracers_sample() {
    for file in ["scenes/cornell-bunny.gltf", "scenes/glass-egg.gltf"] {
        let d = data(file);
        let lpt = LptSet::thesis_default();
        let camera = RasterCamera::new(&d.scene.camera, 12, 12);
        let ctx = context(&d, &camera);
        let objects = d.scene.objects.len() as u32;
        let mut nonzero = 0;
        for y in 0..12 {
            for x in 0..12 {
                for k in 0..8 {
                    let full = ctx.sample_pixel(x, y, k, 5);
                    let mut sum = Vec3::ZERO;
                    for ty in 0..lpt.len() {
                        for o in 0..objects {
                            let only = Only {
                                lpt: &lpt,
                                ty,
                                object: Some(o),
                            };
                            sum += ctx.sample_component(x, y, k, 5, only);
                        }
                    }
                    let tol = 1e-4 * (1.0 + full.abs().max_element());
                    assert!(
                        (sum - full).abs().max_element() <= tol,
                        "{file} ({x}, {y}) sample {k}: components {sum} vs {full}"
                    );
                    nonzero += (full.max_element() > 0.0) as u32;
                }
            }
        }
        assert!(nonzero > 100, "{file}: the test must see light");
    }
}

/// Rendering every component (its own seed, 256 spp) and summing per pixel equals an
/// independent path-traced image within the noise: per-pixel z-scores are standard normal
/// (|z| > 4 at most in 0.5% of pixels, mean z near 0).
#[test]
fn rendering_every_component_reproduces_the_path_tracer() {
    let d = data("scenes/cornell-bunny.gltf");
    let lpt = LptSet::thesis_default();
    let (w, h) = (10u32, 10u32);
    let camera = RasterCamera::new(&d.scene.camera, w, h);
    let ctx = context(&d, &camera);
    let n = (w * h) as usize;
    let all: Vec<u32> = (0..n as u32).collect();
    let params = ConvergenceParams {
        max_spp: 256,
        min_spp: 1 << 20, // never test: a fixed sample count
        ..Default::default()
    };
    let zero = vec![0.0f32; n];
    let mut mean = vec![0.0f64; n];
    let mut var = vec![0.0f64; n];
    for ty in 0..lpt.len() {
        for o in 0..d.scene.objects.len() as u32 {
            let c = ComponentDef {
                lpt: ty,
                object: Some(o),
                pixels: all.clone(),
                mean: Vec3::ZERO,
                energy: 1.0,
                estimate: Vec::new(),
            };
            let r = render_component(&ctx, &lpt, &c, &zero, &params, 77, &|| false);
            assert!(r.caps.samples && !r.converged);
            for (i, s) in r.sums.iter().enumerate() {
                mean[i] += f64::from(glimpse::image::luminance(s.mean()));
                var[i] += s.variance_of_mean();
            }
        }
    }
    let spp = 1024;
    let mut z = Vec::new();
    for i in 0..n {
        let (x, y) = (i as u32 % w, i as u32 / w);
        let mut s = glimpse::render::integrator::SampleStats::default();
        for k in 0..spp {
            s.add(ctx.sample_pixel(x, y, k, 1234));
        }
        let pt = f64::from(glimpse::image::luminance(s.mean()));
        let v = var[i] + f64::from(s.variance_of_mean());
        if v > 0.0 {
            z.push((mean[i] - pt) / v.sqrt());
        }
    }
    assert!(z.len() > 50);
    let outliers = z.iter().filter(|z| z.abs() > 4.0).count();
    let mz = z.iter().sum::<f64>() / z.len() as f64;
    assert!(
        outliers as f64 <= 0.005 * z.len() as f64 + 1.0,
        "{outliers} of {}",
        z.len()
    );
    assert!(
        mz.abs() < 3.0 / (z.len() as f64).sqrt() + 0.1,
        "mean z {mz}"
    );
}

/// The thesis's runaway component (§7.4.3): a threshold no noise can reach (zero) would keep
/// it rendering forever; the sample cap ends it, reports the cap, and the time cap bounds a
/// slow one too.
#[test]
fn a_component_that_cannot_converge_is_bounded_and_reported() {
    let d = data("scenes/cornell-bunny.gltf");
    let lpt = LptSet::thesis_default();
    let camera = RasterCamera::new(&d.scene.camera, 16, 16);
    let ctx = context(&d, &camera);
    let c = ComponentDef {
        lpt: lpt.index_of("multi-diffuse").unwrap(),
        object: None,
        pixels: (0..256).collect(),
        mean: Vec3::ZERO,
        energy: 1.0,
        estimate: Vec::new(),
    };
    let zero = vec![0.0f32; 256];
    let params = ConvergenceParams {
        max_spp: 64,
        max_seconds: 1e9,
        ..Default::default()
    };
    let r = render_component(&ctx, &lpt, &c, &zero, &params, 1, &|| false);
    assert!(!r.converged && r.caps.samples && !r.caps.time);
    assert_eq!(r.spp, 64);
    let params = ConvergenceParams {
        max_spp: u32::MAX,
        max_seconds: 0.0,
        ..Default::default()
    };
    let r = render_component(&ctx, &lpt, &c, &zero, &params, 1, &|| false);
    assert!(!r.converged && r.caps.time && r.rounds == 1);
    // A generous threshold converges after the minimum samples and two stable rounds.
    let loose = vec![1e3f32; 256];
    let r = render_component(
        &ctx,
        &lpt,
        &c,
        &loose,
        &ConvergenceParams::default(),
        1,
        &|| false,
    );
    assert!(r.converged && !r.caps.any(), "{r:?}");
    assert_eq!(
        r.spp, 16,
        "4 + 4 (first test at 8) + 8 (second stable round)"
    );
}

/// The sample cap coinciding with the round where the test passes: one passing round is not
/// the stable pass (two consecutive rounds), so the render is `capped-spp`, not converged,
/// although all its pixels are under threshold; with one more round allowed it converges
/// exactly at the cap and is `converged`, not capped.
#[test]
fn a_pass_at_the_sample_cap_is_capped_and_a_stable_pass_at_the_cap_is_converged() {
    use glimpse::method::incremental::ComponentStatus;
    let d = data("scenes/cornell-bunny.gltf");
    let lpt = LptSet::thesis_default();
    let camera = RasterCamera::new(&d.scene.camera, 16, 16);
    let ctx = context(&d, &camera);
    let c = ComponentDef {
        lpt: lpt.index_of("direct").unwrap(),
        object: None,
        pixels: (0..256).collect(),
        mean: Vec3::ZERO,
        energy: 1.0,
        estimate: Vec::new(),
    };
    let loose = vec![1e3f32; 256];
    // Rounds: 4, then 8 (first test: passes) — the cap.
    let params = ConvergenceParams {
        max_spp: 8,
        max_seconds: 1e9,
        ..Default::default()
    };
    let r = render_component(&ctx, &lpt, &c, &loose, &params, 1, &|| false);
    assert_eq!((r.spp, r.passing_rounds), (8, 1), "{r:?}");
    assert_eq!(r.fraction_converged, 1.0);
    assert!(!r.converged && r.caps.samples);
    assert_eq!(r.status(), ComponentStatus::CappedSpp);
    assert_eq!(r.status().name(), "capped-spp");
    // Rounds 4, 8 (pass), 16 (second pass) — converged at the cap: no cap reported.
    let params = ConvergenceParams {
        max_spp: 16,
        ..params
    };
    let r = render_component(&ctx, &lpt, &c, &loose, &params, 1, &|| false);
    assert_eq!((r.spp, r.passing_rounds), (16, 2), "{r:?}");
    assert!(r.converged && !r.caps.any());
    assert_eq!(r.status().name(), "converged");
    // One stable round suffices when asked for: the pass at the cap converges.
    let params = ConvergenceParams {
        max_spp: 8,
        stable_rounds: 1,
        ..params
    };
    let r = render_component(&ctx, &lpt, &c, &loose, &params, 1, &|| false);
    assert_eq!(r.spp, 8);
    assert_eq!(r.status(), ComponentStatus::Converged);
    // The time cap is its own status.
    let params = ConvergenceParams {
        max_spp: u32::MAX,
        max_seconds: 0.0,
        ..Default::default()
    };
    let zero = vec![0.0f32; 256];
    let r = render_component(&ctx, &lpt, &c, &zero, &params, 1, &|| false);
    assert_eq!(r.status().name(), "capped-time");
}

/// A component of type 0 over pixels 0..n, without an estimate (for tests that drive
/// `render_rounds` with synthetic samples).
fn pixel_block(n: u32) -> ComponentDef {
    ComponentDef {
        lpt: 0,
        object: None,
        pixels: (0..n).collect(),
        mean: Vec3::ZERO,
        energy: 1.0,
        estimate: Vec::new(),
    }
}

/// A component lit only by a rare bright path (a caustic found by a BSDF-sampled hit on a small
/// light): each sample is `F` with probability `p`, else 0, so after 8 or 16 samples most
/// pixels hold only zeros and a zero sample variance. Judged by its own variance alone, such a
/// pixel passes, and so does the component, at 16 spp (two stable rounds) while its true
/// standard error is √(p(1−p)F²/16), twice the threshold — the speckled walls of cornell-bunny's
/// glass bunny. With the pooled variance no round passes before the true standard error is
/// under the threshold.
#[test]
fn rare_bright_paths_do_not_pass_the_test_on_zero_sample_pixels() {
    use glimpse::method::incremental::{PixelSums, pooled_sample_variance, render_rounds};
    use glimpse::render::sampling::hash4;
    let (p, f, t) = (0.002f64, 200.0f32, 1.118f32);
    let n_pixels = 4096u32;
    let c = pixel_block(n_pixels);
    let threshold = vec![t; n_pixels as usize];
    let sample = |px: u32, k: u32| {
        let u = f64::from(hash4(px, k, 7, 0x5eed)) / 4_294_967_296.0;
        if u < p { Vec3::splat(f) } else { Vec3::ZERO }
    };
    let add = |first: u32, n: u32, sums: &mut [PixelSums]| {
        for (px, s) in sums.iter_mut().enumerate() {
            for k in first..first + n {
                s.add(sample(px as u32, k));
            }
        }
    };
    let true_variance = p * (1.0 - p) * f64::from(f) * f64::from(f);
    let needed_spp = true_variance / f64::from(t * t);
    assert!((60.0..70.0).contains(&needed_spp), "{needed_spp}");

    // The thesis's fraction, 95 % of the pixels (the default asks 99 %).
    let per_pixel = ConvergenceParams {
        pooled_variance: false,
        fraction: 0.95,
        max_seconds: 1e9,
        ..Default::default()
    };
    let r = render_rounds(&c, &threshold, &per_pixel, &|| false, add);
    assert!(r.converged, "{r:?}");
    assert_eq!(r.spp, 16, "the unstable test passes on zero-sample pixels");
    let zero = r.sums.iter().filter(|s| s.stats.sum_y == 0.0).count();
    assert!(zero as f64 > 0.95 * f64::from(n_pixels), "{zero}");

    let pooled = ConvergenceParams {
        fraction: 0.95,
        max_seconds: 1e9,
        ..Default::default()
    };
    let r = render_rounds(&c, &threshold, &pooled, &|| false, add);
    assert!(
        f64::from(r.spp) >= 2.0 * needed_spp,
        "stops at {} spp; its true standard error is under the threshold only from {needed_spp:.0} \
         spp (and the test needs two rounds)",
        r.spp
    );
    // The pooled variance is the true one within its sampling error.
    let v = pooled_sample_variance(&r.sums);
    assert!(
        (v / true_variance - 1.0).abs() < 0.1,
        "{v} vs {true_variance}"
    );
    assert!(r.converged || r.caps.samples, "{r:?}");
}

/// The pooled variance is spread over the pixels by the estimate: a component half bright
/// (value 10, per-sample σ 1) and half dim (value 1, σ 0.1) under a Weber-like threshold
/// (2 % of the value). Pooled evenly, the dim half is judged by the bright half's noise and
/// needs ≈ 1,260 spp (capped at 1024); spread by the estimate (e² / mean e², floored at 1/16)
/// the dim pixels expect 1/16 of the pooled variance, and the component converges at 256 spp.
#[test]
fn the_pooled_variance_is_spread_by_the_estimate() {
    use glimpse::method::incremental::{PixelSums, pooled_spread, render_rounds};
    use glimpse::render::sampling::hash4;
    let n_pixels = 1024u32;
    let value = |px: u32| if px.is_multiple_of(2) { 10.0f32 } else { 1.0 };
    let estimate: Vec<f32> = (0..n_pixels).map(value).collect();
    let threshold: Vec<f32> = estimate.iter().map(|v| 0.02 * v).collect();
    let add = |first: u32, n: u32, sums: &mut [PixelSums]| {
        for (px, s) in sums.iter_mut().enumerate() {
            let v = value(px as u32);
            for k in first..first + n {
                // Uniform noise of standard deviation v / 10.
                let u = f64::from(hash4(px as u32, k, 3, 0xbead)) / 4_294_967_296.0;
                let x = v * (1.0 + 0.1 * 3f32.sqrt() * (2.0 * u as f32 - 1.0));
                s.add(Vec3::splat(x));
            }
        }
    };
    let spread = pooled_spread(&estimate).unwrap();
    assert!((spread[0] - 200.0 / 101.0).abs() < 1e-9 && spread[1] == 1.0 / 16.0);
    assert_eq!(pooled_spread(&[0.0, 0.0]), None);
    assert_eq!(pooled_spread(&[2.0, 2.0]), Some(vec![1.0, 1.0]));
    let params = ConvergenceParams {
        max_seconds: 1e9,
        ..Default::default()
    };
    let mut c = pixel_block(n_pixels);
    let even = render_rounds(&c, &threshold, &params, &|| false, add);
    assert!(!even.converged && even.caps.samples, "{even:?}");
    c.estimate = estimate;
    let spread = render_rounds(&c, &threshold, &params, &|| false, add);
    assert!(spread.converged, "{spread:?}");
    assert_eq!(spread.spp, 256);
}

/// The time cap cuts a component within a round, not only between rounds: with rounds of 4,
/// 4, 8, 16, 32 … samples at 10 ms each, a 0.5 s cap would otherwise end the render after the
/// 64th sample (0.64 s; a doubling round is as long as all before it). The round that would
/// outlast the cap is shortened to the samples that fit at the rate seen so far.
#[test]
fn the_time_cap_shortens_the_round_that_would_outlast_it() {
    use glimpse::method::incremental::{PixelSums, render_rounds, samples_that_fit};
    assert_eq!(samples_that_fit(0.0, 0, 1.0), u32::MAX);
    assert_eq!(samples_that_fit(0.32, 32, 0.5), 18);
    assert_eq!(samples_that_fit(0.6, 32, 0.5), 1, "at least one sample");
    assert_eq!(samples_that_fit(0.1, 10, f64::INFINITY), u32::MAX);
    let c = pixel_block(16);
    // A zero threshold: never converged, so only a cap ends it.
    let threshold = vec![0.0f32; 16];
    let add = |first: u32, n: u32, sums: &mut [PixelSums]| {
        std::thread::sleep(std::time::Duration::from_millis(10 * u64::from(n)));
        for (px, s) in sums.iter_mut().enumerate() {
            for k in first..first + n {
                s.add(Vec3::splat(((px as u32 + k) % 3) as f32));
            }
        }
    };
    let params = ConvergenceParams {
        max_seconds: 0.5,
        ..Default::default()
    };
    let r = render_rounds(&c, &threshold, &params, &|| false, add);
    assert!(r.caps.time && !r.converged, "{r:?}");
    assert!(
        (32..64).contains(&r.spp),
        "{} samples in {:.3} s: the last round was not fitted to the cap",
        r.spp,
        r.seconds
    );
}
