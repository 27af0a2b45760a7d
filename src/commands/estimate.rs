//! `glimpse estimate`: the analysis alone (photons, the per-pixel light path type estimate,
//! the geometric and photon segmentations) and its pictures.

use crate::analysis::estimate::false_colour;
use glam::Vec3;
use std::{path::PathBuf, sync::Arc, time::Instant};

use anyhow::{Context, Result};

use super::common::{
    analysis_job, estimated_fraction, load_scene, resolution, thread_pool, write_json,
};
use super::progress::{Plan, RunProgress};
use crate::{
    cli::{EstimateArgs, EstimateKind},
    model::PhotonSettings,
    pipeline::Analysis,
    timing::Timings,
};

/// `glimpse estimate`.
pub fn run(args: EstimateArgs, quiet: bool, timings: &Timings) -> Result<()> {
    let wall = Instant::now();
    let lpt = args.lpt.to_set().context("invalid light path types")?;
    for line in lpt.report().lines() {
        tracing::info!("{line}");
    }
    let scene = load_scene(&args.scene)?;
    let (width, height) = resolution(&args.scene, &scene);
    let photons = args
        .photons
        .settings(&scene, args.seed)
        .map_err(anyhow::Error::msg)?;
    let dir = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    let method = args.method().map_err(anyhow::Error::msg)?;
    let mut job = analysis_job(
        &scene,
        (width, height),
        photons,
        Arc::new(lpt),
        method,
        args.seed,
    );
    job.segmenter = args.segment.segmenter().map_err(anyhow::Error::msg)?;
    let pool = thread_pool(args.scene.threads)?;
    let segmenter = job.segmenter.name();
    let progress = RunProgress::new(quiet, Plan::analysis());
    job.progress = progress.sink();
    let analysis = pool.install(|| crate::pipeline::analyse(job));
    progress.finish();
    let analysis = analysis?;
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let files = write_estimate_images(&dir, &analysis)?;
    if !quiet {
        eprintln!(
            "{}: {}; wrote {files} files to {}",
            scene.name,
            summary(&analysis, &photons, segmenter),
            dir.display()
        );
    }
    if args.stats {
        println!("{}", timings.table(&analysis.stages, wall.elapsed()));
    }
    if let Some(path) = &args.stats_json {
        let report = timings.report(
            ("estimate", &scene.name, &stats_method(&args)),
            (width, height),
            &analysis.stages,
            wall.elapsed(),
        );
        write_json(path, &report)?;
    }
    Ok(())
}

/// The estimate's name in `--stats-json`: `full`, or `adaptive D=<overlap>`.
pub fn stats_method(args: &EstimateArgs) -> String {
    match args.estimate {
        EstimateKind::Full => "full".to_string(),
        EstimateKind::Adaptive => format!("adaptive D={}", args.overlap),
    }
}

/// What the analysis found: size, estimated share, photons, segments (photon segments per
/// type, by `segmenter`), time.
pub fn summary(analysis: &Analysis, photons: &PhotonSettings, segmenter: &str) -> String {
    let (paths, stored, dg) = analysis.photon_counts;
    format!(
        "{}×{} estimate ({:.1}% of the pixels estimated) from {} photons ({} D/G, {} paths), k {}, radius {:.4}, {} segments, {} photon segments ({}: {}) in {:.2} s",
        analysis.width,
        analysis.height,
        100.0 * estimated_fraction(&analysis.estimate),
        stored,
        dg,
        paths,
        photons.k,
        photons.radius,
        analysis.segments.len(),
        analysis.lpt_segments.len(),
        segmenter,
        segments_per_type(analysis),
        analysis.elapsed.as_secs_f64(),
    )
}

/// `<type> <photon segments>` for every light path type, comma-separated.
fn segments_per_type(analysis: &Analysis) -> String {
    analysis
        .lpt
        .types()
        .iter()
        .enumerate()
        .map(|(t, ty)| {
            let n = analysis.lpt_segments.iter().filter(|s| s.lpt == t).count();
            format!("{} {n}", ty.name)
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Writes what `glimpse estimate` shows into `dir`: `estimate.exr` (layers
/// `estimate.<type>.R/G/B` and an `object` channel, −1 for background), per type a false-colour
/// picture of its luminance (`estimate.<type>.png`: log scale over four decades below the
/// brightest pixel of any type, black where zero) and of its share of the pixel's luminance
/// (`relative.<type>.png`, Y_type / ΣY, 0 blue … 1 red), `segments.png` (one colour per
/// object of the primary hit), per type its photon segmentation (`segments.<type>.png`, one
/// colour per region, black when the type has no energy) and `grid.png` (white: pixels
/// estimated from the photon map).
/// Returns the number of files written.
pub fn write_estimate_images(
    dir: &std::path::Path,
    a: &crate::pipeline::Analysis,
) -> anyhow::Result<usize> {
    use crate::{
        image::luminance,
        image::{ChannelImage, write_exr, write_png_rgb8},
    };
    let (w, h) = (a.width as usize, a.height as usize);
    let mut img = ChannelImage::new(w, h);
    for (t, ty) in a.lpt.types().iter().enumerate() {
        let layer: Vec<Vec3> = a
            .estimate
            .iter()
            .map(|e| e.rgb.get(t).copied().unwrap_or_default())
            .collect();
        img.push_rgb(&format!("estimate.{}.", ty.name), &layer);
    }
    img.push_channel(
        "object",
        a.objects
            .iter()
            .map(|o| o.map_or(-1.0, |o| o as f32))
            .collect(),
    );
    write_exr(&dir.join("estimate.exr"), &img)?;
    let mut files = 1;
    let lum = |e: &crate::analysis::estimate::LptEstimate, t: usize| {
        e.rgb.get(t).map_or(0.0, |&c| luminance(c))
    };
    let max = a
        .estimate
        .iter()
        .flat_map(|e| (0..a.lpt.len()).map(move |t| lum(e, t)))
        .fold(0.0f32, f32::max);
    for (t, ty) in a.lpt.types().iter().enumerate() {
        let mut abs = Vec::with_capacity(w * h * 3);
        let mut rel = Vec::with_capacity(w * h * 3);
        for e in &a.estimate {
            let y = lum(e, t);
            let total: f32 = (0..a.lpt.len()).map(|u| lum(e, u)).sum();
            abs.extend(if y > 0.0 && max > 0.0 {
                false_colour(1.0 + (y / max).log10() / 4.0)
            } else {
                [0, 0, 0]
            });
            rel.extend(if total > 0.0 {
                false_colour(y / total)
            } else {
                [0, 0, 0]
            });
        }
        write_png_rgb8(&dir.join(format!("estimate.{}.png", ty.name)), w, h, &abs)?;
        write_png_rgb8(&dir.join(format!("relative.{}.png", ty.name)), w, h, &rel)?;
        files += 2;
    }
    let mut seg = Vec::with_capacity(w * h * 3);
    for o in &a.objects {
        seg.extend(o.map_or([0, 0, 0], crate::segment::region_colour));
    }
    write_png_rgb8(&dir.join("segments.png"), w, h, &seg)?;
    // The photon segmentation of each type: one colour per region, black where the type has
    // no segments (no energy anywhere).
    for (t, ty) in a.lpt.types().iter().enumerate() {
        let mut bytes = vec![0u8; w * h * 3];
        for (k, s) in a.lpt_segments.iter().filter(|s| s.lpt == t).enumerate() {
            let colour = crate::segment::region_colour(k as u32);
            for &p in &s.pixels {
                bytes[p as usize * 3..p as usize * 3 + 3].copy_from_slice(&colour);
            }
        }
        write_png_rgb8(&dir.join(format!("segments.{}.png", ty.name)), w, h, &bytes)?;
        files += 1;
    }
    // The pixels estimated from the photon map (white; the adaptive grid's samples).
    let grid: Vec<u8> = a
        .estimate
        .iter()
        .flat_map(|e| if e.estimated { [255u8; 3] } else { [0u8; 3] })
        .collect();
    write_png_rgb8(&dir.join("grid.png"), w, h, &grid)?;
    Ok(files + 2)
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;
    use crate::cli::{Cli, Command};

    fn args(flags: &[&str]) -> EstimateArgs {
        let mut argv = vec!["glimpse", "estimate"];
        argv.extend(flags);
        match Cli::try_parse_from(argv).unwrap().command {
            Command::Estimate(a) => a,
            _ => unreachable!(),
        }
    }

    #[test]
    fn the_stats_name_the_estimate() {
        assert_eq!(stats_method(&args(&[])), "full");
        assert_eq!(
            stats_method(&args(&["--estimate", "adaptive", "--overlap", "0.5"])),
            "adaptive D=0.5"
        );
    }

    /// A full estimate estimates every pixel; the per-type photon segment counts add up to
    /// the total the summary gives.
    #[test]
    fn the_summary_of_a_tiny_full_analysis_adds_up() {
        let scene = Arc::new(
            crate::scene::load::load_scene(std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/tests/scenes/lit-quad.gltf"
            )))
            .unwrap(),
        );
        let photons = PhotonSettings {
            photons: 2000,
            ..PhotonSettings::for_scene(&scene, 0)
        };
        let lpt = Arc::new(crate::analysis::lpt::LptSet::thesis_default());
        let job = analysis_job(
            &scene,
            (8, 6),
            photons,
            lpt,
            crate::model::EstimateMethod::Full,
            0,
        );
        let analysis = crate::pipeline::analyse(job).unwrap();
        let text = summary(&analysis, &photons, "meanshift");
        assert!(
            text.starts_with("8×6 estimate (100.0% of the pixels estimated) from "),
            "{text}"
        );
        let per_type = segments_per_type(&analysis);
        let sum: usize = per_type
            .split(", ")
            .map(|p| p.rsplit(' ').next().unwrap().parse::<usize>().unwrap())
            .sum();
        assert_eq!(sum, analysis.lpt_segments.len(), "{per_type}");
        assert!(
            text.contains(&format!(
                "{} photon segments (meanshift: {per_type})",
                analysis.lpt_segments.len()
            )),
            "{text}"
        );
    }
}
