//! `glimpse estimate`: the analysis alone (photons, the per-pixel light path type estimate,
//! the geometric and photon segmentations) and its pictures.

use std::{path::PathBuf, sync::Arc, time::Instant};

use anyhow::{Context, Result};

use super::common::{
    analysis_job, estimated_fraction, load_scene, resolution, thread_pool, write_json,
};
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
    let analysis = pool.install(|| crate::pipeline::analyse(job))?;
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let files = crate::analysis::estimate::write_estimate_images(&dir, &analysis)?;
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
