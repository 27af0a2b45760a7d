//! End to end: a tiny scene's default `vc+ab` incremental render — the real analysis, photon
//! components, priorities, threshold maps, composite, blur and component borders — agrees with
//! an independent path-traced reference, per component, within the error the convergence test
//! claims for it (cornell-bunny, 24×24, 4000 photons; the reference 4 × 512 spp with
//! `glimpse reference`'s light tracing of the `L S…` paths, different seeds, per light path
//! type).
//!
//! **Each component's values.** The run writes its intermediates; a component of type `t`
//! rendered at step `s` is exactly what step `s` added: before it, its cell showed the uniform
//! approximation (the cell's mean, unchanged by the masked blur), so its rendered value at a
//! pixel is `img_s − img_{s−1} + mean` and its variance `var_s − var_{s−1}`, and no pixel outside
//! it may change (checked: the composite and the blur keep to the component's cell). The
//! components' pixel sets come from the analysis, re-run with the same settings (checked
//! against the run's (type, pixel count) of every component), and the final image must be the
//! sum of the components' values.
//!
//! **What the code claims.** The component is judged against `τ(i) = T_{s−1}(i) / √m(i)`
//! (`render_next_component`): `T_{s−1}` the threshold map of the composite after step `s − 1`
//! (recomputed here from that EXR, bit-exact), `m(i)` the number of components of any type
//! covering pixel `i`. It is *converged* when in `stable_rounds` consecutive rounds at least
//! `fraction` (0.99) of its pixels have a judged variance of the mean `≤ τ²`; the judged variance
//! bounds the measured one from above (plus two standard deviations of the variance estimate,
//! and at least the pixel's share of the pooled variance), and the last round's sums are the
//! ones composed. So, deterministically: at least 99 % of a converged component's pixels have a
//! measured variance `σ²_c(i) ≤ τ(i)²` (98 % for a path + light traced one, each part held to
//! `τ²/2`). Checked per component. Statistically the test claims the error's standard deviation
//! is at most `τ`; it claims nothing about bias (every component is an unbiased estimate of its
//! type's paths over its pixels).
//!
//! **The bounds.** With `Y` luminance, `P_t` the reference's type-`t` layer (the variance of its
//! mean `σ²_P` from the spread of the 4 runs) and pixels independent, for every converged
//! component `c` of `n` pixels
//!
//! ```text
//! |mean_{i∈c}(Y_c(i) − Y_{P_t}(i))| ≤ K · √(Σ_{i∈c} max(τ(i)², σ²_c(i)) + σ²_P(i)) / n,   K = 4
//! ```
//!
//! (the claimed standard deviation, or the measured one where it is larger — the 1 % outside
//! `fraction`). At this size the threshold is loose (the visible light's contrast masks
//! everything: measured variances are ~10⁻³ of `τ²`), so the claim alone would let a 10 % error
//! through; the test therefore also holds the measured variances to account where they can be
//! trusted: per type, summed over its converged *path-traced* components (i.i.d. samples per
//! pixel), `|Σ (Y_c − Y_P)| ≤ K · √(Σ σ²_c + σ²_P)`, and over the whole image (every covered
//! (type, pixel) pair) likewise. Not per region: most components stop at 16 spp, and a small
//! region whose samples all missed a rare path has a measured variance near 0 (what the
//! test's pooled variance guards against), so single regions' measured z-scores reach 5–16
//! (printed, not asserted) while their claimed ratio stays below 0.7. Light-traced parts
//! (`L S…`, "+light-traced" components) are judged by the claim only (and in the whole
//! image): their variance comes from batch means of a heavy-tailed estimate, correlated across
//! pixels (one particle reaches several).
//!
//! **What the components leave out.** The estimate is one eye ray through each pixel centre,
//! so a (type, pixel) pair it finds empty gets no component and shows its approximation, 0,
//! for good: the light's edge pixels (`emitter`, seen partly), and types the 4000 photons
//! missed. Measured: 8.9–9.4 % of the reference's mean luminance at 24×24 (emitter 0.050 of
//! 0.36, all others ≤ 0.003); the comparisons above are over the covered pairs, and the share
//! is held below 12 %.
//!
//! Measured, seeds 1–5: worst region 0.34–0.70 claimed standard errors (2.6–15.7 measured),
//! worst type |z| 0.38–2.23, whole image |z| 0.04–1.22; 117–129 components, all converged;
//! ≈ 7 s per seed.
//! `GLIMPSE_E2E_SEEDS=1,2,3` checks several seeds (default: 1) and prints each one's ratios.
//!
//! The default threshold does not bind here: nearly every component converges at the first
//! test it can pass (16 spp), so a threshold bug (e.g. no √m split) goes unseen.
//! `GLIMPSE_E2E_NO_MASKING=1` renders and judges with `ThresholdParams::masking` off (τ about
//! 10× smaller, components to hundreds of spp, ≈ 25 s per seed): then the √m bug fails the
//! per-component claim check — and, measured, seed 2's light-traced caustic component 53
//! (19 px) is 5.4 claimed standard errors low (−0.059 on 0.094) though converged, a heavy
//! tail the judged variance missed (or the reference's; not settled). Not the default.

use std::{path::Path, sync::Arc};

use glam::Vec3;
use glimpse::{
    analysis::lpt::LptSet,
    image::luminance,
    image::read_exr,
    method::component::{ComponentDef, cell_components},
    method::perception::{ThresholdParams, threshold_map},
    model::{Method, PhotonSettings, Preset, PresetKind, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, analyse, render},
    scene::{Scene, load::load_scene},
    systems::{
        components::{IncrementalSettings, Renderer},
        light_tracing::LightTraceSettings,
    },
};

/// Image side in pixels.
const SIZE: u32 = 24;
/// How many standard deviations a region's mean error may reach.
const K: f64 = 4.0;
/// The reference's samples per pixel.
const REFERENCE_SPP: u32 = 512;
/// Independent reference runs (their spread gives each type's variance).
const REFERENCE_RUNS: u64 = 4;

fn scene() -> Arc<Scene> {
    Arc::new(
        load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-bunny.gltf"))
            .unwrap(),
    )
}

/// The default method, `vc+ab`, with few photons and caps high enough that components
/// converge.
fn incremental_job(scene: &Arc<Scene>, seed: u64) -> RenderJob {
    let mut photons = PhotonSettings::for_scene(scene, seed);
    photons.photons = 4000;
    photons.k = 40;
    let kind = PresetKind::Vc;
    let method = Method::Incremental(Preset {
        kind,
        adaptive: true,
    });
    let mut job = RenderJob::new(
        scene.clone(),
        SIZE,
        SIZE,
        RenderSettings::new(method, 1, seed),
    );
    job.photons = Some(photons);
    let mut s = IncrementalSettings::for_preset(kind);
    s.convergence.max_spp = 1 << 14;
    s.convergence.max_seconds = 1e9;
    if std::env::var("GLIMPSE_E2E_NO_MASKING").is_ok() {
        s.threshold.masking = false;
    }
    job.incremental = Some(s);
    job
}

/// The components the run forms, from its analysis: per type the photon segments as cells
/// (ordered by first pixel, the rest one cell), one component per cell with energy
/// (`form_components` for VC).
fn component_defs(job: RenderJob) -> Vec<ComponentDef> {
    let a = analyse(job).unwrap();
    let n = (a.width * a.height) as usize;
    let types = a.lpt.len();
    let labels: Vec<Vec<u32>> = (0..types)
        .map(|t| {
            let segs: Vec<_> = a.lpt_segments.iter().filter(|s| s.lpt == t).collect();
            let mut l = vec![segs.len() as u32; n];
            for (k, s) in segs.iter().enumerate() {
                for &i in &s.pixels {
                    l[i as usize] = k as u32;
                }
            }
            l
        })
        .collect();
    let layers: Vec<Vec<Vec3>> = (0..types)
        .map(|t| {
            a.estimate
                .iter()
                .map(|e| e.rgb.get(t).copied().unwrap_or_default())
                .collect()
        })
        .collect();
    cell_components(&labels, &layers)
}

/// The reference: `REFERENCE_RUNS` independent path-traced runs (seeds `seed`, `seed + 1`, …)
/// with `glimpse reference`'s light tracing of the `L S…` paths, per light path type.
fn references(scene: &Arc<Scene>, seed: u64) -> Vec<RenderOutcome> {
    (0..REFERENCE_RUNS)
        .map(|j| {
            let mut job = RenderJob::new(
                scene.clone(),
                SIZE,
                SIZE,
                RenderSettings::new(Method::Pt, REFERENCE_SPP, seed + j),
            );
            job.light_trace = Some(LightTraceSettings::default());
            job.lpt = Some(Arc::new(LptSet::thesis_default()));
            render(job).unwrap()
        })
        .collect()
}

/// Per type and pixel, the mean luminance over the reference runs and the variance of that
/// mean (from the runs' spread).
fn reference_layers(runs: &[RenderOutcome]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let j = runs.len() as f64;
    let types = runs[0].lpt_layers.len();
    let n = runs[0].image.len();
    let mut mean = vec![vec![0.0; n]; types];
    let mut var = vec![vec![0.0; n]; types];
    for t in 0..types {
        for i in 0..n {
            let ys: Vec<f64> = runs
                .iter()
                .map(|r| f64::from(luminance(r.lpt_layers[t].1[i])))
                .collect();
            let m = ys.iter().sum::<f64>() / j;
            mean[t][i] = m;
            var[t][i] = ys.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (j - 1.0) / j;
        }
    }
    (mean, var)
}

/// The composite (RGB, variance) written after `step`.
fn step_image(stem: &Path, step: u32) -> (Vec<Vec3>, Vec<f32>) {
    let img = read_exr(&stem.with_extension(format!("{step:04}.exr"))).unwrap();
    let var = img.channel("variance").unwrap().to_vec();
    (img.rgb("").unwrap(), var)
}

fn check(seed: u64) {
    let t0 = std::time::Instant::now();
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("vc+ab.exr");
    let mut job = incremental_job(&scene, seed);
    job.output = Some(stem.clone());
    job.intermediates = true;
    let run = render(job).unwrap();
    let defs = component_defs(incremental_job(&scene, seed));
    let refs = references(&scene, 1_000_003 + 16 * seed);
    let (ref_y, ref_var) = reference_layers(&refs);
    let lpt = LptSet::thesis_default();
    let n = (SIZE * SIZE) as usize;
    assert_eq!(run.image.len(), n);
    assert!(run.image.iter().all(|c| c.is_finite()));

    // The reconstructed components are the run's.
    assert_eq!(
        defs.len(),
        run.components.len(),
        "seed {seed}: component count"
    );
    for (d, &(id, lpt, pixels, _)) in defs.iter().zip(&run.components) {
        assert_eq!(
            (d.lpt, d.pixels.len()),
            (lpt, pixels),
            "seed {seed}: component {id}'s (type, pixels)"
        );
    }
    let mut m = vec![0u32; n];
    let mut covered = vec![vec![false; n]; lpt.len()];
    for d in &defs {
        for &i in &d.pixels {
            m[i as usize] += 1;
            covered[d.lpt][i as usize] = true;
        }
    }

    // Replay the steps: each component's rendered values and variances are what its step
    // added to the composite (its cell showed the uniform approximation `mean` before, and no
    // other pixel may change); its threshold is the previous image's map over √m.
    let mut order: Vec<(u32, usize)> = run
        .components
        .iter()
        .enumerate()
        .map(|(k, c)| (c.3.expect("every component rendered").step, k))
        .collect();
    order.sort();
    let mut threshold = ThresholdParams::default();
    if std::env::var("GLIMPSE_E2E_NO_MASKING").is_ok() {
        threshold.masking = false;
    }
    let (mut img, mut var) = step_image(&stem, 0);
    let mut sum_rendered = vec![0.0f64; n];
    let mut failures = Vec::new();
    let (mut worst_claimed, mut worst_measured, mut converged) = (0.0f64, 0.0f64, 0);
    let mut worst_measured_pt = 0.0f64;
    let (mut covered_diff, mut covered_var) = (0.0f64, 0.0f64);
    // Per type, over its converged components: Σ (render − reference) and Σ measured variance.
    let mut per_type = vec![(0.0f64, 0.0f64); lpt.len()];
    for &(step, k) in &order {
        let (d, r) = (&defs[k], run.components[k].3.unwrap());
        let lum: Vec<f32> = img.iter().map(|&c| luminance(c)).collect();
        let map = threshold_map(&lum, SIZE as usize, SIZE as usize, &threshold);
        let (next, next_var) = step_image(&stem, step);
        let mut inside = vec![false; n];
        for &i in &d.pixels {
            inside[i as usize] = true;
        }
        for i in (0..n).filter(|&i| !inside[i]) {
            let (a, b) = (luminance(img[i]), luminance(next[i]));
            assert!(
                (a - b).abs() <= 1e-5 * (1.0 + a.abs()),
                "seed {seed}: step {step} (component {k}) changed pixel {i} outside it: {a} → {b}"
            );
        }
        let t = d.lpt;
        let (mut sum, mut v_claim, mut v_meas, mut under) = (0.0, 0.0, 0.0, 0usize);
        for &i in &d.pixels {
            let i = i as usize;
            let y = f64::from(luminance(next[i] - img[i] + d.mean));
            let v = f64::from(next_var[i] - var[i]).max(0.0);
            let tau = f64::from(map[i]) / f64::from(m[i]).sqrt();
            sum_rendered[i] += y;
            sum += y - ref_y[t][i];
            covered_diff += y - ref_y[t][i];
            covered_var += v + ref_var[t][i];
            under += usize::from(v <= tau * tau * (1.0 + 1e-3) + 1e-12);
            v_claim += v.max(tau * tau) + ref_var[t][i];
            v_meas += v + ref_var[t][i];
        }
        (img, var) = (next, next_var);
        if !r.converged {
            eprintln!(
                "seed {seed}: component {k} ({}, {} px) {}",
                lpt.types()[t].name,
                d.pixels.len(),
                r.status
            );
            continue;
        }
        converged += 1;
        if r.renderer == Renderer::PathTracing {
            per_type[t].0 += sum;
            per_type[t].1 += v_meas;
        }
        // The test's promise: `fraction` of the pixels under threshold (each part of a path +
        // light traced component under half of it).
        let px = d.pixels.len() as f64;
        let promised = if r.renderer == Renderer::Both {
            0.98
        } else {
            0.99
        };
        if (under as f64) < (promised * px).floor() {
            failures.push(format!(
                "component {k} ({}, {} px): only {under} pixels within the threshold it converged to",
                lpt.types()[t].name,
                d.pixels.len()
            ));
        }
        let mean = sum / px;
        let ratio = |v: f64| {
            let se = v.sqrt() / px;
            if se > 0.0 {
                mean.abs() / se
            } else if mean.abs() < 1e-6 {
                0.0
            } else {
                f64::INFINITY
            }
        };
        let (rc, rm) = (ratio(v_claim), ratio(v_meas));
        worst_claimed = worst_claimed.max(rc);
        worst_measured = worst_measured.max(rm);
        if r.renderer == Renderer::PathTracing {
            worst_measured_pt = worst_measured_pt.max(rm);
        }
        if rc > K {
            let ref_mean = d.pixels.iter().map(|&i| ref_y[t][i as usize]).sum::<f64>() / px;
            failures.push(format!(
                "component {k} ({}, {} px): mean error {mean:+.5} on {ref_mean:.5}, {rc:.2} claimed / {rm:.2} measured standard errors",
                lpt.types()[t].name,
                d.pixels.len()
            ));
        }
    }
    // The final image is the rendered components (the uncovered pairs' approximation is 0).
    for (i, (c, &b)) in run.image.iter().zip(&sum_rendered).enumerate() {
        let a = f64::from(luminance(*c));
        assert!(
            (a - b).abs() <= 1e-4 * (1.0 + a.abs()),
            "seed {seed}: pixel {i}: final {a} vs its components' sum {b}"
        );
    }

    // The whole image over the covered pairs; and what the components leave out.
    let total = n as f64;
    let whole_z = covered_diff / covered_var.sqrt();
    let reference_mean: f64 = ref_y.iter().flatten().sum::<f64>() / total;
    let mut uncovered = Vec::new();
    for (t, layer) in ref_y.iter().enumerate() {
        let missing: f64 = (0..n).filter(|&i| !covered[t][i]).map(|i| layer[i]).sum();
        uncovered.push(missing / total);
    }
    let uncovered_share = uncovered.iter().sum::<f64>() / reference_mean;
    let mut worst_type = 0.0f64;
    for (t, &(d, v)) in per_type.iter().enumerate() {
        if v == 0.0 {
            continue;
        }
        let z = d / v.sqrt();
        worst_type = worst_type.max(z.abs());
        if z.abs() > K {
            failures.push(format!(
                "{}: its converged components' summed error is {z:+.2} measured standard errors",
                lpt.types()[t].name
            ));
        }
    }
    eprintln!(
        "seed {seed}: {converged} of {} components converged; worst region {worst_claimed:.2} \
         claimed standard errors ({worst_measured_pt:.2} measured, path-traced regions; \
         {worst_measured:.2} all); worst type {worst_type:.2}; whole image {whole_z:+.2}; \
         uncovered {:.1}% of the reference ({}); {:.1} s",
        defs.len(),
        100.0 * uncovered_share,
        lpt.types()
            .iter()
            .zip(&uncovered)
            .map(|(ty, u)| format!("{} {u:.4}", ty.name))
            .collect::<Vec<_>>()
            .join(", "),
        t0.elapsed().as_secs_f64()
    );
    assert!(failures.is_empty(), "seed {seed}:\n{}", failures.join("\n"));
    assert!(
        whole_z.abs() <= K,
        "seed {seed}: the whole image's mean error over the covered pairs is {whole_z:.2} standard errors"
    );
    assert!(
        converged as f64 >= 0.9 * defs.len() as f64,
        "seed {seed}: only {converged} of {} components converged",
        defs.len()
    );
    assert!(
        uncovered_share <= 0.12,
        "seed {seed}: the (type, pixel) pairs no component covers hold {:.1}% of the reference",
        100.0 * uncovered_share
    );
}

#[test]
fn incremental_render_matches_the_reference_per_component_within_the_claimed_error() {
    let seeds: Vec<u64> = std::env::var("GLIMPSE_E2E_SEEDS")
        .ok()
        .map(|s| s.split(',').map(|x| x.trim().parse().unwrap()).collect())
        .unwrap_or_else(|| vec![1]);
    for seed in seeds {
        check(seed);
    }
}
