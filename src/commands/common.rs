//! What several commands share: the worker pool, scene loading, the image size, atomic file
//! writes and the analysis job (the progress bar is [`super::progress`]).

use std::{path::Path, sync::Arc, time::Instant};

use anyhow::{Context, Result, bail};

use crate::{
    analysis::lpt::LptSet,
    cli::SceneArgs,
    model::{EstimateMethod, Method, PhotonSettings, RenderSettings},
    pipeline::RenderJob,
    scene::Scene,
    scene::bundled,
};

/// The image size when neither `--resolution` nor the scene names one.
pub const DEFAULT_RESOLUTION: (u32, u32) = (512, 512);

/// The sample count of a reference made by `--time` alone: more than any run reaches, so the
/// time decides (the progress bar shows no target then).
pub const UNTIL_THE_TIME_LIMIT: u32 = 1 << 30;

/// A worker pool of `threads` threads (`--threads`; all cores without).
pub fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        b = b.num_threads(n);
    }
    b.build().context("cannot start the worker threads")
}

/// Loads the scene named on the command line and reports what loading skipped or changed.
pub fn load_scene(args: &SceneArgs) -> Result<Arc<Scene>> {
    let t0 = Instant::now();
    let scene = {
        let _s = tracing::info_span!("load_scene", stage = "Prepare").entered();
        bundled::load(args.scene.as_deref())?
    };
    tracing::info!(
        "loaded {} in {:.3} s",
        scene.source,
        t0.elapsed().as_secs_f64()
    );
    for w in &scene.report.warnings {
        tracing::warn!("{w}");
    }
    if scene.report.degenerate_triangles > 0 {
        tracing::warn!(
            "{}: skipped {} degenerate triangles",
            scene.source,
            scene.report.degenerate_triangles
        );
    }
    Ok(Arc::new(scene))
}

/// The image size: `--resolution`, else the scene's `extras.width/height`, else 512×512.
pub fn resolution(args: &SceneArgs, scene: &Scene) -> (u32, u32) {
    args.resolution
        .or(scene.default_resolution)
        .unwrap_or(DEFAULT_RESOLUTION)
}

/// Writes `bytes` to `path` atomically (a temporary name, then a rename).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::image::write_atomically(path, |tmp| {
        std::fs::write(tmp, bytes).with_context(|| format!("cannot write {}", path.display()))
    })
}

/// Writes `report` as pretty JSON to `path` (atomically).
pub fn write_json(path: &Path, report: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(report)?;
    write_file(path, text.as_bytes())
}

/// Whether `a` and `b` name the same file (the same canonical path; a path that does not exist
/// yet is the same only when spelled the same).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// A job that runs the analysis (photons, estimate, segmentation) of `scene`.
pub fn analysis_job(
    scene: &Arc<Scene>,
    (width, height): (u32, u32),
    photons: PhotonSettings,
    lpt: Arc<LptSet>,
    method: EstimateMethod,
    seed: u64,
) -> RenderJob {
    let mut job = RenderJob::new(
        scene.clone(),
        width,
        height,
        RenderSettings::new(Method::Pt, 1, seed),
    );
    job.lpt = Some(lpt);
    job.photons = Some(photons);
    job.estimate = method;
    job
}

/// The fraction of `estimate`'s pixels estimated from the photon map (the rest interpolated
/// by the adaptive grid); 0 for an empty image.
pub fn estimated_fraction(estimate: &[crate::analysis::estimate::LptEstimate]) -> f64 {
    estimate.iter().filter(|e| e.estimated).count() as f64 / estimate.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene_args(resolution: Option<(u32, u32)>) -> SceneArgs {
        SceneArgs {
            scene: None,
            resolution,
            threads: None,
        }
    }

    fn scene_with(default_resolution: Option<(u32, u32)>) -> Scene {
        let mut s = bundled::load(None).expect("the embedded scene loads");
        s.default_resolution = default_resolution;
        s
    }

    /// `--resolution` wins over the scene's size, which wins over 512×512.
    #[test]
    fn resolution_prefers_the_flag_then_the_scene_then_512() {
        let sized = scene_with(Some((320, 200)));
        let unsized_ = scene_with(None);
        assert_eq!(resolution(&scene_args(Some((64, 48))), &sized), (64, 48));
        assert_eq!(resolution(&scene_args(None), &sized), (320, 200));
        assert_eq!(resolution(&scene_args(None), &unsized_), (512, 512));
        assert_eq!(resolution(&scene_args(Some((7, 9))), &unsized_), (7, 9));
    }

    #[test]
    fn zero_threads_is_an_error_naming_the_flag() {
        let e = thread_pool(Some(0)).unwrap_err().to_string();
        assert_eq!(e, "--threads must be at least 1");
        assert_eq!(thread_pool(Some(3)).unwrap().current_num_threads(), 3);
    }

    #[test]
    fn same_file_sees_through_spellings() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.exr");
        std::fs::write(&a, b"x").unwrap();
        let dotted = dir.path().join(".").join("a.exr");
        assert!(same_file(&a, &dotted));
        assert!(!same_file(&a, &dir.path().join("b.exr")));
        // Neither exists: equal only when spelled the same (`..` is not resolved).
        let missing = dir.path().join("c.exr");
        assert!(same_file(&missing, &missing));
        assert!(!same_file(&missing, &dir.path().join("d/../c.exr")));
        std::fs::create_dir(dir.path().join("d")).unwrap();
        assert!(same_file(&a, &dir.path().join("d/../a.exr")));
    }

    #[test]
    fn write_json_writes_pretty_json_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.json");
        write_json(&path, &serde_json::json!({"a": [1, 2]})).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "{\n  \"a\": [\n    1,\n    2\n  ]\n}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn estimated_fraction_counts_estimated_pixels() {
        let e = |estimated| crate::analysis::estimate::LptEstimate {
            estimated,
            ..Default::default()
        };
        assert_eq!(estimated_fraction(&[]), 0.0);
        assert_eq!(
            estimated_fraction(&[e(true), e(false), e(false), e(true)]),
            0.5
        );
    }
}
