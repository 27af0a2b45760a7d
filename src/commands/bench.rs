//! `glimpse bench`: ray and path-tracing throughput, photon shooting and estimate timings,
//! the estimate's accuracy against a reference, the point-light reference against its
//! sphere-light limit, and the synthetic segmentation images.

use std::{path::Path, sync::Arc, time::Instant};

use anyhow::{Context, Result, bail};

use super::common::{
    analysis_job, estimated_fraction, load_scene, resolution, thread_pool, write_file,
};
use crate::{
    analysis::adaptive::GridParams,
    analysis::lpt::LptSet,
    analysis::photon::PhotonParams,
    cli::{BenchCommand, EstimateKind, PhotonArgs, SceneArgs},
    evaluation::bench::{self, TypeAccuracy},
    image::{ChannelImage, write_exr},
    model::{EstimateMethod, Film, LptTypes, PhotonSettings},
    pipeline::{RenderJob, analyse},
    render::accel::Accel,
    render::camera::RasterCamera,
};

/// `glimpse bench …`.
pub fn run(what: BenchCommand) -> Result<()> {
    match what {
        BenchCommand::Synthetic { output, per_set } => synthetic(&output, per_set),
        BenchCommand::Rays { scene, repeats } => rays(&scene, repeats),
        BenchCommand::Estimate {
            scene,
            photons,
            reference,
            overlaps,
            csv,
        } => estimate(&scene, &photons, &reference, &overlaps, csv.as_deref()),
        BenchCommand::Photons {
            scene,
            photons,
            estimate,
            overlap,
            repeats,
        } => self::photons(&scene, &photons, estimate, overlap, repeats),
        BenchCommand::Pt {
            scene,
            spp,
            max_depth,
            repeats,
        } => pt(&scene, spp, max_depth, repeats),
        BenchCommand::Limit {
            scene,
            radii,
            spp,
            seeds,
            max_depth,
        } => limit(&scene, &radii, spp, seeds, max_depth),
    }
}

/// Per light path type, the image mean of luminance over `seeds` runs: (mean, variance of
/// the mean).
fn type_means(
    seeds: u32,
    run: impl Fn(u64) -> Result<crate::pipeline::RenderOutcome>,
) -> Result<Vec<(String, f64, f64)>> {
    let mut runs = Vec::new();
    for s in 1..=u64::from(seeds.max(2)) {
        let o = run(s)?;
        let n = o.image.len() as f64;
        runs.push(
            o.lpt_layers
                .iter()
                .map(|(name, l)| {
                    let sum: f64 = l
                        .iter()
                        .map(|c| f64::from(crate::image::luminance(*c)))
                        .sum();
                    (name.clone(), sum / n)
                })
                .collect::<Vec<_>>(),
        );
    }
    let k = runs.len() as f64;
    Ok((0..runs[0].len())
        .map(|t| {
            let mean = runs.iter().map(|r| r[t].1).sum::<f64>() / k;
            let var = runs.iter().map(|r| (r[t].1 - mean).powi(2)).sum::<f64>() / (k - 1.0);
            (runs[0][t].0.clone(), mean, var / k)
        })
        .collect())
}

/// `bench limit`: the point reference against sphere lights of shrinking radius, per light
/// path type, and the photon gather's convergence with its iterations.
fn limit(sargs: &SceneArgs, radii: &[f32], spp: u32, seeds: u32, max_depth: i32) -> Result<()> {
    use crate::{
        model::{Method, RenderSettings},
        render::{gather::CausticGather, integrator::PathParams},
        systems::light_tracing::LightTraceSettings,
    };
    let scene = load_scene(sargs)?;
    if scene.point_lights.is_empty() {
        bail!(
            "{}: no point light — bench limit replaces point lights by spheres; give a scene with one (glass-egg, metal-ring)",
            scene.source
        );
    }
    if radii.is_empty() || radii.iter().any(|r| !(*r > 0.0 && r.is_finite())) {
        bail!("--radii: give positive fractions of the scene's diagonal, e.g. 0.02,0.01");
    }
    let (w, h) = resolution(sargs, &scene);
    let pool = thread_pool(sargs.threads)?;
    let lpt = Arc::new(LptSet::thesis_default());
    let path = PathParams {
        max_depth,
        ..PathParams::default()
    };
    let job = |scene: Arc<crate::scene::Scene>, seed: u64| {
        let mut j = RenderJob::new(
            scene,
            w,
            h,
            RenderSettings {
                path,
                ..RenderSettings::new(Method::Pt, spp, seed)
            },
        );
        j.lpt = Some(lpt.clone());
        j
    };
    pool.install(|| -> Result<()> {
        eprintln!("point reference: {seeds} runs of {spp} spp + light tracing + photon gather");
        let point = type_means(seeds, |s| {
            let mut j = job(scene.clone(), s);
            j.light_trace = Some(LightTraceSettings::default());
            crate::pipeline::render(j)
        })?;
        let mut spheres = Vec::new();
        for &r in radii {
            let radius = r * scene.diagonal();
            eprintln!("spheres of radius {radius:.4} ({r} of the diagonal): {seeds} runs of {spp} spp");
            let lit = Arc::new(scene.with_sphere_lights(radius));
            spheres.push(type_means(seeds, |s| {
                crate::pipeline::render(job(lit.clone(), 1000 + s))
            })?);
        }
        println!(
            "scene {}  {w}x{h}  max depth {max_depth}  {seeds} runs each  {spp} spp (point: + spp × pixels particles, {} gather photons)",
            scene.name,
            crate::render::gather::GatherParams::default().photons
                * u64::from(crate::render::gather::GatherParams::default().iterations)
        );
        let mut header = "| type | point (mean ± se) |".to_string();
        for r in radii {
            header += &format!(" sphere {r} | z |");
        }
        println!("{header}");
        println!("|---|---|{}", "---|---|".repeat(radii.len()));
        for (t, (name, m, v)) in point.iter().enumerate() {
            let mut row = format!("| {name} | {m:.5} ± {:.5} |", v.sqrt());
            for s in &spheres {
                let (_, ms, vs) = &s[t];
                let var = v + vs;
                let z = if var > 0.0 {
                    format!("{:+.2}", (m - ms) / var.sqrt())
                } else {
                    "—".into()
                };
                row += &format!(" {ms:.5} ± {:.5} | {z} |", vs.sqrt());
            }
            println!("{row}");
        }
        // The gather alone: its RMS difference from a run of 4× the longest, over iterations.
        let data = crate::pipeline::prepare_scene(scene.clone());
        let cam = RasterCamera::new(&scene.camera, w, h);
        let gather = CausticGather::new(&scene, &data.accel, &data.lights, &cam, &lpt, path);
        if gather.can_contribute() {
            let image = |iterations: u32, seed: u64| {
                gather
                    .render_image(
                        &crate::render::gather::GatherParams {
                            iterations,
                            ..Default::default()
                        },
                        seed,
                        &|| false,
                    )
                    .image
                    .rgb
            };
            let steps = [4u32, 16, 64];
            let long = image(4 * steps[steps.len() - 1], 77);
            let norm = (long
                .iter()
                .map(|c| f64::from(crate::image::luminance(*c)).powi(2))
                .sum::<f64>()
                / long.len() as f64)
                .sqrt();
            println!(
                "photon gather, RMS difference from {} iterations (relative to its RMS {norm:.3e}):",
                4 * steps[steps.len() - 1]
            );
            for i in steps {
                let img = image(i, 5);
                let rms = (img
                    .iter()
                    .zip(&long)
                    .map(|(a, b)| f64::from(crate::image::luminance(*a - *b)).powi(2))
                    .sum::<f64>()
                    / img.len() as f64)
                    .sqrt();
                println!("  {i:4} iterations: {:.4}", rms / norm.max(f64::MIN_POSITIVE));
            }
        }
        Ok(())
    })
}

/// `(median, min, max)` of the rates.
pub fn rate_stats(rates: &[f64]) -> (f64, f64, f64) {
    (
        bench::median(rates.to_vec()),
        rates.iter().cloned().fold(f64::INFINITY, f64::min),
        rates.iter().cloned().fold(0.0, f64::max),
    )
}

/// `bench rays`: closest-hit rays per second, coherent primary and incoherent bounce rays.
fn rays(sargs: &SceneArgs, repeats: usize) -> Result<()> {
    let scene = load_scene(sargs)?;
    let (w, h) = resolution(sargs, &scene);
    let pool = thread_pool(sargs.threads)?;
    pool.install(|| {
        let t0 = Instant::now();
        let accel = Accel::build(&scene);
        let build = t0.elapsed().as_secs_f64();
        let cam = RasterCamera::new(&scene.camera, w, h);
        let primary = bench::primary_rays(&cam);
        let bounce = bench::bounce_rays(&scene, &accel, &primary);
        let mut p_rates = Vec::new();
        let mut b_rates = Vec::new();
        let (_, p_hits) = bench::trace_batch(&accel, &primary);
        for _ in 0..repeats.max(1) {
            let (t, _) = bench::trace_batch(&accel, &primary);
            p_rates.push(primary.dirs.len() as f64 / t);
            let (t, _) = bench::trace_batch(&accel, &bounce);
            b_rates.push(bounce.dirs.len() as f64 / t);
        }
        println!(
            "scene {}  {} triangles  {} BVH nodes  build {:.3} s  threads {}",
            scene.name,
            scene.triangle_count(),
            accel.node_count(),
            build,
            rayon::current_num_threads()
        );
        let (med, min, max) = rate_stats(&p_rates);
        println!(
            "primary rays   {:>9} rays ({} hit)  median {:>7.2} M rays/s  (min {:.2}, max {:.2})",
            primary.dirs.len(),
            p_hits,
            med * 1e-6,
            min * 1e-6,
            max * 1e-6
        );
        let (med, min, max) = rate_stats(&b_rates);
        println!(
            "diffuse bounce {:>9} rays            median {:>7.2} M rays/s  (min {:.2}, max {:.2})",
            bounce.dirs.len(),
            med * 1e-6,
            min * 1e-6,
            max * 1e-6
        );
    });
    Ok(())
}

/// Every overlap threshold must lie in (0, 1].
pub fn check_overlaps(overlaps: &[f32]) -> Result<()> {
    if let Some(d) = overlaps.iter().find(|d| !(**d > 0.0 && **d <= 1.0)) {
        bail!("--overlaps: every D must be in (0, 1] (got {d})");
    }
    Ok(())
}

/// The reference of `bench estimate`, which must be `w`×`h`.
fn read_reference(reference: &Path, (w, h): (u32, u32)) -> Result<ChannelImage> {
    let img = crate::image::read_exr(reference)
        .with_context(|| format!("cannot read the reference {}", reference.display()))?;
    if (img.width, img.height) != (w as usize, h as usize) {
        bail!(
            "{}: the reference is {}×{}, the estimate {w}×{h}: pass --resolution {}x{}",
            reference.display(),
            img.width,
            img.height,
            img.width,
            img.height
        );
    }
    Ok(img)
}

/// The per-type accuracy table (Markdown): share, means and the estimate's error.
pub fn type_table(acc: &[TypeAccuracy]) -> Vec<String> {
    let mut lines = vec![
        "| type | share of the image | reference mean | estimate mean | error |".to_string(),
        "|------|-------------------:|---------------:|--------------:|------:|".to_string(),
    ];
    for a in acc {
        let err = a
            .error()
            .map_or("—".into(), |e| format!("{:+.1}%", 100.0 * e));
        let mark = if a.share >= 0.05 { "" } else { " (< 5%)" };
        lines.push(format!(
            "| {} | {:.1}%{mark} | {:.5} | {:.5} | {err} |",
            a.name,
            100.0 * a.share,
            a.reference,
            a.estimate
        ));
    }
    lines
}

/// The type with the largest error `l1[t]` among those carrying ≥ 5% of the image.
pub fn worst_type<'a>(acc: &'a [TypeAccuracy], l1: &[f64]) -> Option<(f64, &'a str)> {
    acc.iter()
        .enumerate()
        .filter(|(_, t)| t.share >= 0.05)
        .map(|(t, ty)| (l1[t], ty.name.as_str()))
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// One adaptive-grid row of `bench estimate`.
struct AdaptiveRow<'a> {
    overlap: f32,
    fraction: f64,
    seconds: f64,
    /// Relative L1 against the full estimate, all types.
    l1: f64,
    worst: Option<(f64, &'a str)>,
    /// Relative L1 against the reference.
    ref_l1: f64,
}

impl AdaptiveRow<'_> {
    fn table_line(&self) -> String {
        format!(
            "| adaptive D = {:.2} | {:.1}% | {:.3} | {:.2}% | {} | {:.2}% |",
            self.overlap,
            100.0 * self.fraction,
            self.seconds,
            100.0 * self.l1,
            self.worst
                .map_or("—".into(), |(e, n)| format!("{n} {:.2}%", 100.0 * e)),
            100.0 * self.ref_l1
        )
    }

    fn csv_line(&self, scene: &str, settings: &PhotonSettings) -> String {
        format!(
            "{scene},{},{},adaptive,{},{:.6},{:.6},{:.6e},{:.6e}\n",
            settings.photons,
            settings.k,
            self.overlap,
            self.seconds,
            self.fraction,
            self.l1,
            self.ref_l1
        )
    }
}

/// `bench estimate`: per type the full estimate's mean against the reference's, then the
/// adaptive grid's error for each overlap threshold.
fn estimate(
    sargs: &SceneArgs,
    photons: &PhotonArgs,
    reference: &Path,
    overlaps: &[f32],
    csv: Option<&Path>,
) -> Result<()> {
    check_overlaps(overlaps)?;
    let scene = load_scene(sargs)?;
    let (w, h) = resolution(sargs, &scene);
    let settings = photons.settings(&scene, 0).map_err(anyhow::Error::msg)?;
    let reference_image = read_reference(reference, (w, h))?;
    let lpt = Arc::new(LptSet::thesis_default());
    let names: Vec<String> = lpt.types().iter().map(|t| t.name.clone()).collect();
    let pool = thread_pool(sargs.threads)?;
    let run = |method| {
        let job = analysis_job(&scene, (w, h), settings, lpt.clone(), method, 0);
        pool.install(|| analyse(job))
    };
    let full = run(EstimateMethod::Full)?;
    let acc = bench::type_accuracy(&names, &full.estimate, &reference_image)?;
    let spp = reference_image
        .attribute("samplesPerPixel")
        .map(|a| format!("{a:?}"))
        .unwrap_or_else(|| "?".into());
    println!(
        "scene {}  {w}x{h}  {} D/G photons  k {}  radius {:.4}  reference {} ({spp} spp)",
        scene.name,
        full.photon_counts.2,
        settings.k,
        settings.radius,
        reference.display()
    );
    println!();
    for line in type_table(&acc) {
        println!("{line}");
    }
    println!();
    let full_ref = bench::reference_l1(&names, &full.estimate, &reference_image)?;
    println!(
        "| estimate | pixels estimated | analysis time s | rel. L1 vs full (all types) | worst type | rel. L1 vs reference |"
    );
    println!(
        "|----------|-----------------:|----------------:|----------------------------:|-----------:|---------------------:|"
    );
    println!(
        "| full | 100.0% | {:.3} | — | — | {:.2}% |",
        full.elapsed.as_secs_f64(),
        100.0 * full_ref
    );
    let mut rows = format!(
        "scene,photons,k,estimate,overlap,seconds,fraction,rel_l1,ref_l1\n{},{},{},full,,{:.6},1,0,{full_ref:.6e}\n",
        scene.name,
        settings.photons,
        settings.k,
        full.elapsed.as_secs_f64()
    );
    for &d in overlaps {
        let a = run(EstimateMethod::Adaptive(GridParams {
            threshold: d,
            ..Default::default()
        }))?;
        let l1 = bench::relative_l1(&a.estimate, &full.estimate, names.len());
        let row = AdaptiveRow {
            overlap: d,
            fraction: estimated_fraction(&a.estimate),
            seconds: a.elapsed.as_secs_f64(),
            l1: l1[names.len()],
            worst: worst_type(&acc, &l1),
            ref_l1: bench::reference_l1(&names, &a.estimate, &reference_image)?,
        };
        println!("{}", row.table_line());
        rows += &row.csv_line(&scene.name, &settings);
    }
    if let Some(path) = csv {
        write_file(path, rows.as_bytes())?;
    }
    Ok(())
}

/// `bench photons`: photon shooting with the kd-tree build, then the estimate the pipeline's
/// systems run (full or the adaptive grid's), without storing it into pixels.
fn photons(
    sargs: &SceneArgs,
    photons: &PhotonArgs,
    estimate: EstimateKind,
    overlap: f32,
    repeats: usize,
) -> Result<()> {
    if !(overlap > 0.0 && overlap <= 1.0) {
        bail!("--overlap must be in (0, 1] (got {overlap})");
    }
    let scene = load_scene(sargs)?;
    let (w, h) = resolution(sargs, &scene);
    let settings = photons.settings(&scene, 0).map_err(anyhow::Error::msg)?;
    let pool = thread_pool(sargs.threads)?;
    let data = crate::pipeline::prepare_scene(scene.clone());
    let lpt = LptTypes(Arc::new(LptSet::thesis_default()));
    let film = Film {
        width: w,
        height: h,
        camera: RasterCamera::new(&scene.camera, w, h),
    };
    let (mut shoot, mut est) = (Vec::new(), Vec::new());
    let mut counts = (0, 0, 0);
    let mut fraction = 1.0;
    pool.install(|| {
        for _ in 0..repeats.max(1) {
            let t0 = Instant::now();
            let map = data
                .photon_context(&lpt.0)
                .shoot(&PhotonParams::new(settings.photons, settings.seed));
            shoot.push(t0.elapsed().as_secs_f64());
            counts = (map.paths, map.len(), map.searchable.len());
            let ctx = crate::systems::estimation::context(&data, &film, &lpt, &settings, &map);
            let t0 = Instant::now();
            match estimate {
                EstimateKind::Full => {
                    std::hint::black_box(ctx.estimate_image());
                }
                EstimateKind::Adaptive => {
                    let params = GridParams {
                        threshold: overlap,
                        ..Default::default()
                    };
                    let grid =
                        crate::analysis::adaptive::adaptive_estimate(w, h, &params, |x, y, s| {
                            ctx.estimate_pixel(x, y, s)
                        });
                    fraction = grid.estimated_fraction();
                    std::hint::black_box(grid);
                }
            }
            est.push(t0.elapsed().as_secs_f64());
        }
    });
    println!(
        "scene {}  {} photon paths  {} stored ({} D/G)  k {}  radius {:.4}  threads {}",
        scene.name,
        counts.0,
        counts.1,
        counts.2,
        settings.k,
        settings.radius,
        pool.current_num_threads()
    );
    println!(
        "photon shooting + kd-tree  median {:.3} s   {:?} estimate {}x{} ({:.1}% of the pixels)  median {:.3} s",
        bench::median(shoot),
        estimate,
        w,
        h,
        100.0 * fraction,
        bench::median(est)
    );
    Ok(())
}

/// `bench pt`: path-tracing samples per second.
fn pt(sargs: &SceneArgs, spp: u32, max_depth: i32, repeats: usize) -> Result<()> {
    let scene = load_scene(sargs)?;
    let (w, h) = resolution(sargs, &scene);
    let pool = thread_pool(sargs.threads)?;
    let mut rates = Vec::new();
    for _ in 0..repeats.max(1) {
        let job = RenderJob::in_memory(scene.clone(), w, h, spp, max_depth, 0);
        let out = pool.install(|| crate::pipeline::render(job))?;
        rates.push(out.counters.samples as f64 / out.elapsed.as_secs_f64());
    }
    println!(
        "scene {}  {}x{}  {} spp  max depth {}  threads {}  median {:.3} M samples/s  (runs: {})",
        scene.name,
        w,
        h,
        spp,
        max_depth,
        pool.current_num_threads(),
        bench::median(rates.clone()) * 1e-6,
        rates
            .iter()
            .map(|r| format!("{:.3}", r * 1e-6))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// One label image as an EXR (`UINT` channel `label`) and a `<u4` NumPy array.
fn write_labels(
    dir: &Path,
    name: &str,
    labels: &crate::segment::Labels,
) -> Result<(String, Vec<u8>)> {
    let (w, h) = (labels.width, labels.height);
    let mut exr = ChannelImage::new(w, h);
    exr.push_uint_channel("label", labels.labels.clone());
    write_exr(&dir.join(format!("{name}.exr")), &exr)?;
    let bytes: Vec<u8> = labels.labels.iter().flat_map(|v| v.to_le_bytes()).collect();
    Ok((
        format!("{name}.npy"),
        bench::npy_bytes("<u4", (h, w), &bytes),
    ))
}

/// `bench synthetic`: the segmentation test images with their ground truth.
fn synthetic(dir: &Path, per_set: u64) -> Result<()> {
    if per_set == 0 {
        bail!("--per-set must be at least 1");
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut index = Vec::new();
    for set in bench::synthetic_sets(per_set) {
        for (k, s) in set.images.iter().enumerate() {
            let name = format!("{}-{}", set.name, k + 1);
            let (w, h) = (s.image.width, s.image.height);
            let mut img = ChannelImage::new(w, h);
            img.push_channel("Y", s.image.channel(0));
            write_exr(&dir.join(format!("{name}.exr")), &img)?;
            let values: Vec<u8> = s
                .image
                .channel(0)
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect();
            let mut files = vec![(
                format!("{name}.npy"),
                bench::npy_bytes("<f4", (h, w), &values),
            )];
            for (kind, labels) in [("truth", &s.truth), ("resolvable", &s.resolvable)] {
                files.push(write_labels(dir, &format!("{name}.{kind}"), labels)?);
            }
            for (file, bytes) in files {
                write_file(&dir.join(file), &bytes)?;
            }
            index.push(serde_json::json!({
                "name": name, "set": set.name, "width": w, "height": h,
                "hr": set.hr, "regions": s.truth.count,
                "resolvable_regions": s.resolvable.count,
            }));
        }
    }
    let text = serde_json::to_string_pretty(&index)?;
    write_file(&dir.join("index.json"), text.as_bytes())?;
    println!(
        "wrote {} synthetic images to {}",
        index.len(),
        dir.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn acc(name: &str, estimate: f64, reference: f64, share: f64) -> TypeAccuracy {
        TypeAccuracy {
            name: name.into(),
            estimate,
            reference,
            share,
        }
    }

    #[test]
    fn rate_stats_are_median_min_max() {
        assert_eq!(rate_stats(&[3.0, 1.0, 2.0]), (2.0, 1.0, 3.0));
        assert_eq!(rate_stats(&[5.0]), (5.0, 5.0, 5.0));
    }

    #[test]
    fn overlaps_outside_0_1_are_refused_with_the_value() {
        assert!(check_overlaps(&[0.85, 1.0, 0.01]).is_ok());
        for bad in [0.0, 1.5, -0.2, f32::NAN] {
            let e = check_overlaps(&[0.5, bad]).unwrap_err().to_string();
            assert_eq!(
                e,
                format!("--overlaps: every D must be in (0, 1] (got {bad})")
            );
        }
    }

    #[test]
    fn the_type_table_marks_small_shares_and_undefined_errors() {
        let lines = type_table(&[
            acc("direct", 0.55, 0.5, 0.8),
            acc("caustic", 0.01, 0.02, 0.01),
            acc("rest", 0.0, 0.0, 0.0),
        ]);
        assert_eq!(lines.len(), 5);
        assert_eq!(lines[2], "| direct | 80.0% | 0.50000 | 0.55000 | +10.0% |");
        assert_eq!(
            lines[3],
            "| caustic | 1.0% (< 5%) | 0.02000 | 0.01000 | -50.0% |"
        );
        assert_eq!(lines[4], "| rest | 0.0% (< 5%) | 0.00000 | 0.00000 | — |");
    }

    #[test]
    fn the_worst_type_ignores_types_below_five_percent() {
        let a = [
            acc("direct", 0.0, 1.0, 0.6),
            acc("caustic", 0.0, 1.0, 0.01),
            acc("indirect", 0.0, 1.0, 0.39),
        ];
        // The caustic's error is the largest but it carries 1% of the image.
        assert_eq!(
            worst_type(&a, &[0.02, 0.9, 0.05, 0.03]),
            Some((0.05, "indirect"))
        );
        assert_eq!(worst_type(&a[1..2], &[0.9]), None);
    }

    #[test]
    fn an_adaptive_row_prints_as_table_and_csv() {
        let row = AdaptiveRow {
            overlap: 0.75,
            fraction: 0.25,
            seconds: 1.5,
            l1: 0.0123,
            worst: Some((0.05, "indirect")),
            ref_l1: 0.1,
        };
        assert_eq!(
            row.table_line(),
            "| adaptive D = 0.75 | 25.0% | 1.500 | 1.23% | indirect 5.00% | 10.00% |"
        );
        let settings = PhotonSettings {
            photons: 1000,
            k: 50,
            radius: 0.1,
            seed: 0,
        };
        assert_eq!(
            row.csv_line("egg", &settings),
            "egg,1000,50,adaptive,0.75,1.500000,0.250000,1.230000e-2,1.000000e-1\n"
        );
    }

    /// `bench synthetic` writes every image with both truths and an index naming them.
    #[test]
    fn synthetic_writes_images_truths_and_index() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(
            synthetic(dir.path(), 0).unwrap_err().to_string(),
            "--per-set must be at least 1"
        );
        synthetic(dir.path(), 1).unwrap();
        let index: Vec<serde_json::Value> =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("index.json")).unwrap())
                .unwrap();
        assert_eq!(index.len(), bench::synthetic_sets(1).len());
        for entry in &index {
            let name = entry["name"].as_str().unwrap();
            for suffix in [
                "exr",
                "npy",
                "truth.exr",
                "truth.npy",
                "resolvable.exr",
                "resolvable.npy",
            ] {
                assert!(
                    dir.path().join(format!("{name}.{suffix}")).exists(),
                    "{name}.{suffix}"
                );
            }
            let truth =
                crate::image::read_exr(&dir.path().join(format!("{name}.truth.exr"))).unwrap();
            // UINT labels, 0 … regions − 1.
            let max = truth.uint_channel("label").unwrap().iter().max().copied();
            assert_eq!(
                max.map(|m| u64::from(m) + 1),
                entry["regions"].as_u64(),
                "{name}"
            );
        }
    }
}
