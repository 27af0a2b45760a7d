//! End to end: a tiny scene's default `vc+ab` incremental render — the real analysis, photon
//! components, priorities, threshold maps, composite, blur and component borders — agrees with
//! an independent path-traced reference, per component region, within the error the
//! convergence test claims for it.
//!
//! **What the code claims.** A component `c` of type `t` rendered at step `s` is judged against
//! `τ_c(i) = T_{s−1}(i) / √m(i)` (`render_next_component`): `T_{s−1}` the threshold map of the
//! composite shown after step `s − 1` (the image the component was chosen from), `m(i)` the
//! number of components of any type covering pixel `i` (so that the independent errors of
//! the components summed at a pixel add up to at most `T²`). It is *converged* when, in
//! `stable_rounds` consecutive rounds, at least `fraction` of its pixels have a judged variance
//! of the mean at most `τ_c(i)²` — the judged variance being an upper bound of the measured one
//! (the sample variance plus two standard deviations of it, and at least the pixel's share of
//! the pooled variance). The last round's sums are the ones composed, so in the final image a
//! pixel whose covering components all passed has a measured variance of its mean luminance
//! `σ²_R(i) ≤ V(i) = Σ_{c ∋ i} τ_c(i)²` (a "both" component, path + light traced, gives each
//! part half of `τ²`). The test claims nothing about bias: every component is an unbiased
//! estimate of its type's paths over its pixels, and the types partition the paths.
//!
//! **The bound checked.** So the render's error at pixel `i` has mean 0 and standard deviation at
//! most `max(√V(i), σ_R(i))` (the claimed bound, or the measured one where no claim holds: the
//! few pixels of a component outside its `fraction`, or a capped component), independent from
//! pixel to pixel (path-traced samples depend on the pixel, the sample index and the
//! component's seed; see *Caveats* for light tracing). The reference `P` (path traced with a
//! different seed, plus the light-traced `L S…` paths as `glimpse reference` does, so that the
//! same paths are in both) has its own measured `σ²_P(i)`. For the mean over a component's `n`
//! pixels of `Y_R − Y_P` (luminance of the final image and of the reference):
//!
//! ```text
//! |mean_c(Y_R − Y_P)| ≤ K · √(Σ_{i∈c} max(V(i), σ²_R(i)) + σ²_P(i)) / n      K = 4
//! ```
//!
//! for every converged component, and over the whole image with the measured variances alone
//! (`|mean(Y_R − Y_P)| ≤ K · √(Σ σ²_R + σ²_P) / N`). The per-pixel claim itself is also
//! checked: at the pixels whose covering components all converged, `σ²_R(i) ≤ V(i)` for at
//! least 95 % of them (each component promises 99 % of its pixels, and the √m split of the
//! threshold must reach the test). `T_{s−1}` is recomputed exactly from the intermediate EXRs
//! the run writes (f32, bit-exact); the components' pixel sets from the analysis (re-run with
//! the same settings and seeds: deterministic), checked against the run's (id, type, pixel
//! count) of every component.
//!
//! **Caveats.** Light-traced parts are correlated across pixels (one particle reaches several
//! pixels of a batch); summing per-pixel variances ignores that, for both images. The photon
//! map decides which (cell, type) pairs exist: a type the photons missed in a cell is never
//! rendered there; with cornell-bunny's area light and these photon counts that bias stays
//! within the bound (it would show as a failing region). `L S+ D S+ E` paths stay path traced
//! in both images under an area light, so like is compared with like.
//!
//! `GLIMPSE_E2E_SEEDS=1,2,3` checks several seeds (default: 1) and prints each seed's worst
//! ratios.

use std::{collections::HashMap, path::Path, sync::Arc};

use glam::Vec3;
use glimpse::{
    component::{ComponentDef, cell_components},
    components::{Method, PhotonSettings, Preset, PresetKind, RenderSettings, luminance},
    image::read_exr,
    perception::{ThresholdParams, threshold_map},
    pipeline::{RenderJob, RenderOutcome, analyse, render},
    scene::{Scene, load::load_scene},
    systems::{components::IncrementalSettings, light_tracing::LightTraceSettings},
};

/// Image side in pixels.
const SIZE: u32 = 24;
/// How many standard deviations a region's mean error may reach.
const K: f64 = 4.0;
/// The reference's samples per pixel.
const REFERENCE_SPP: u32 = 2048;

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

/// Path traced with `glimpse reference`'s light tracing of the `L S…` paths.
fn reference(scene: &Arc<Scene>, seed: u64) -> RenderOutcome {
    let mut job = RenderJob::new(
        scene.clone(),
        SIZE,
        SIZE,
        RenderSettings::new(Method::Pt, REFERENCE_SPP, seed),
    );
    job.light_trace = Some(LightTraceSettings::default());
    job.lpt = Some(Arc::new(glimpse::lpt::LptSet::thesis_default()));
    render(job).unwrap()
}

/// One seed's worst ratios.
struct Report {
    seed: u64,
    components: usize,
    converged: usize,
    /// Largest |mean error| / claimed standard error over the converged components.
    worst_claimed: f64,
    /// Largest |mean error| / measured standard error over the converged components.
    worst_measured: f64,
    /// The whole image's mean error / its measured standard error.
    whole_z: f64,
    /// Fraction of all-converged pixels whose measured variance is within the claim.
    claim_holds: f64,
    seconds: f64,
}

fn check(seed: u64) -> Report {
    let t0 = std::time::Instant::now();
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("vc+ab.exr");
    let mut job = incremental_job(&scene, seed);
    job.output = Some(stem.clone());
    job.intermediates = true;
    let run = render(job).unwrap();
    let defs = component_defs(incremental_job(&scene, seed));
    let reference = reference(&scene, 1_000_003 + seed);
    let n = (SIZE * SIZE) as usize;
    assert_eq!(run.image.len(), n);
    assert!(run.image.iter().all(|c| c.is_finite()));

    // The reconstructed components are the run's.
    assert_eq!(defs.len(), run.components.len(), "seed {seed}: component count");
    for (d, &(id, lpt, pixels, _)) in defs.iter().zip(&run.components) {
        assert_eq!(
            (d.lpt, d.pixels.len()),
            (lpt, pixels),
            "seed {seed}: component {id}'s (type, pixels)"
        );
    }
    let mut m = vec![0u32; n];
    for d in &defs {
        for &i in &d.pixels {
            m[i as usize] += 1;
        }
    }

    // Each component's threshold: the map of the image it was chosen from, over √m.
    let threshold = ThresholdParams::default();
    let mut maps: HashMap<u32, Vec<f32>> = HashMap::new();
    let mut claim = vec![0.0f64; n];
    let mut all_converged = vec![true; n];
    let mut converged = 0;
    for (d, &(id, _, _, rendered)) in defs.iter().zip(&run.components) {
        let r = rendered.unwrap_or_else(|| panic!("seed {seed}: component {id} not rendered"));
        if !r.converged {
            eprintln!(
                "seed {seed}: component {id} ({} px) {}",
                d.pixels.len(),
                r.status
            );
            for &i in &d.pixels {
                all_converged[i as usize] = false;
            }
            continue;
        }
        converged += 1;
        let map = maps.entry(r.step - 1).or_insert_with(|| {
            let path = stem.with_extension(format!("{:04}.exr", r.step - 1));
            let img = read_exr(&path).unwrap().rgb("").unwrap();
            let lum: Vec<f32> = img.iter().map(|&c| luminance(c)).collect();
            threshold_map(&lum, SIZE as usize, SIZE as usize, &threshold)
        });
        for &i in &d.pixels {
            let i = i as usize;
            let tau = f64::from(map[i] / (m[i] as f32).sqrt());
            claim[i] += tau * tau;
        }
    }
    let frac_converged = converged as f64 / defs.len() as f64;
    assert!(
        frac_converged >= 0.9,
        "seed {seed}: only {converged} of {} components converged",
        defs.len()
    );

    let y = |c: &Vec3| f64::from(luminance(*c));
    let var_r: Vec<f64> = run.variance.iter().map(|&v| f64::from(v)).collect();
    let var_p: Vec<f64> = reference.variance.iter().map(|&v| f64::from(v)).collect();
    let diff: Vec<f64> = run
        .image
        .iter()
        .zip(&reference.image)
        .map(|(r, p)| y(r) - y(p))
        .collect();

    // The per-pixel claim.
    let judged: Vec<usize> = (0..n).filter(|&i| all_converged[i] && m[i] > 0).collect();
    let holds = judged
        .iter()
        .filter(|&&i| var_r[i] <= claim[i] * (1.0 + 1e-4))
        .count() as f64
        / judged.len().max(1) as f64;

    // Per converged component region.
    let (mut worst_claimed, mut worst_measured) = (0.0f64, 0.0f64);
    let mut failures = Vec::new();
    for (d, &(id, lpt, _, rendered)) in defs.iter().zip(&run.components) {
        if !rendered.is_some_and(|r| r.converged) {
            continue;
        }
        let k = d.pixels.len() as f64;
        let (mut sum, mut v_claim, mut v_meas) = (0.0, 0.0, 0.0);
        for &i in &d.pixels {
            let i = i as usize;
            sum += diff[i];
            v_claim += claim[i].max(var_r[i]) + var_p[i];
            v_meas += var_r[i] + var_p[i];
        }
        let mean = sum / k;
        let ratio = |v: f64| {
            let se = v.sqrt() / k;
            if se > 0.0 {
                mean.abs() / se
            } else if mean == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        };
        let (rc, rm) = (ratio(v_claim), ratio(v_meas));
        worst_claimed = worst_claimed.max(rc);
        worst_measured = worst_measured.max(rm);
        if rc > K {
            let ref_mean = d
                .pixels
                .iter()
                .map(|&i| y(&reference.image[i as usize]))
                .sum::<f64>()
                / k;
            failures.push(format!(
                "component {id} (type {lpt}, {} px): mean error {mean:+.5} on {ref_mean:.5}, {rc:.2} claimed / {rm:.2} measured standard errors",
                d.pixels.len()
            ));
        }
    }

    // DIAG
    {
        let types = reference.lpt_layers.len();
        let mut covered = vec![vec![false; n]; types];
        for d in &defs { for &i in &d.pixels { covered[d.lpt][i as usize] = true; } }
        for (t, (name, layer)) in reference.lpt_layers.iter().enumerate() {
            let all: f64 = layer.iter().map(y).sum::<f64>() / n as f64;
            let missing: f64 = layer.iter().enumerate().filter(|(i, _)| !covered[t][*i]).map(|(_, c)| y(c)).sum::<f64>() / n as f64;
            let cov = covered[t].iter().filter(|&&c| c).count();
            eprintln!("type {t} {name}: ref mean {all:.5}, uncovered part {missing:.5}, covered px {cov}");
        }
        let rm: f64 = run.image.iter().map(y).sum::<f64>() / n as f64;
        let pm: f64 = reference.image.iter().map(y).sum::<f64>() / n as f64;
        eprintln!("render mean {rm:.5} reference mean {pm:.5}");
    }
    // The whole image.
    let total = n as f64;
    let whole_mean = diff.iter().sum::<f64>() / total;
    let whole_se = (var_r.iter().zip(&var_p).map(|(a, b)| a + b).sum::<f64>()).sqrt() / total;
    let whole_z = whole_mean / whole_se;

    let report = Report {
        seed,
        components: defs.len(),
        converged,
        worst_claimed,
        worst_measured,
        whole_z,
        claim_holds: holds,
        seconds: t0.elapsed().as_secs_f64(),
    };
    eprintln!(
        "seed {}: {} of {} components converged; worst region {:.2} claimed / {:.2} measured standard errors; whole image z {:+.2}; claim holds at {:.1}% of pixels; {:.1} s",
        report.seed,
        report.converged,
        report.components,
        report.worst_claimed,
        report.worst_measured,
        report.whole_z,
        100.0 * report.claim_holds,
        report.seconds
    );
    assert!(
        failures.is_empty(),
        "seed {seed}: regions beyond {K} claimed standard errors:\n{}",
        failures.join("\n")
    );
    assert!(
        whole_z.abs() <= K,
        "seed {seed}: whole-image mean error {whole_mean:+.6} is {whole_z:.2} standard errors"
    );
    assert!(
        holds >= 0.95,
        "seed {seed}: the measured variance is within the claimed threshold at only {:.1}% of {} pixels",
        100.0 * holds,
        judged.len()
    );
    report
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
