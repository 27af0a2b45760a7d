//! `glimpse render`: one render of a scene with the chosen method, its summary and timings.

use std::{
    collections::BTreeMap,
    path::PathBuf,
    sync::{Arc, atomic::Ordering},
    time::{Duration, Instant},
};

use anyhow::{Context, Result, bail};

use super::common::{load_scene, resolution, thread_pool, write_json};
use super::progress::{Plan, RunProgress};
use crate::{
    analysis::lpt::LptSet,
    cli::RenderArgs,
    method::incremental::{BlurMode, ComponentStatus},
    model::{EstimateMethod, Interrupt, Method, RenderSettings},
    pipeline::{RenderJob, RenderOutcome},
    render::integrator::PathParams,
    scene::Scene,
    systems::{
        components::{Rendered, Renderer},
        light_tracing::LightTraceSettings,
    },
    timing::Timings,
};

/// At most this many component ids per status in the run summary.
const SUMMARY_IDS: usize = 24;

/// `glimpse render`.
pub fn run(args: RenderArgs, quiet: bool, timings: &Timings) -> Result<()> {
    render(args, None, quiet, timings).map(|_| ())
}

/// Renders as `args` say, prints the summary and writes the stats; returns the outcome and
/// the final image's path. `reference_light`: a `glimpse reference` run, with its light
/// tracing (`None` inside: none).
pub(crate) fn render(
    args: RenderArgs,
    reference_light: Option<Option<LightTraceSettings>>,
    quiet: bool,
    timings: &Timings,
) -> Result<(RenderOutcome, PathBuf)> {
    let wall = Instant::now();
    let reference_run = reference_light.is_some();
    validate(&args)?;
    let lpt = lpt_set(&args)?;
    let scene = load_scene(&args.scene)?;
    let (width, height) = resolution(&args.scene, &scene);
    let output = output_path(&args, &scene.name, reference_run)?;
    // Checked before rendering: a missing or mismatched reference fails at once.
    let reference = match &args.reference {
        Some(path) => Some(crate::evaluation::measure::ReferenceImage::load(
            path, width, height,
        )?),
        None => None,
    };
    let mut job = RenderJob {
        reference,
        reference_run,
        light_trace: reference_light.flatten(),
        output: Some(output.clone()),
        ..base_job(&args, scene.clone(), (width, height), lpt)
    };
    configure_incremental(&args, &scene, &mut job)?;
    let progress = RunProgress::new(quiet, progress_plan(&args, &job));
    job.progress = progress.sink();
    let job_blur = job
        .incremental
        .as_ref()
        .map_or(BlurMode::Masked, |s| s.blur);
    let pool = thread_pool(args.scene.threads)?;
    let outcome = pool.install(|| crate::pipeline::render(job));
    progress.finish();
    let outcome = outcome?;
    if args.method.is_incremental() {
        if !quiet {
            for line in incremental_summary(&args, &scene.name, &outcome, &output, job_blur) {
                eprintln!("{line}");
            }
        }
        if args.stats {
            println!("{}", timings.table(&outcome.stages, wall.elapsed()));
        }
    } else {
        report_pt(&scene.name, &outcome, &output, quiet || reference_run);
        if args.stats {
            println!("{}", timings.table(&outcome.stages, wall.elapsed()));
            println!(
                "samples: {}   invalid samples (NaN/Inf, dropped): {}   samples/s: {:.0}",
                outcome.counters.samples,
                outcome.counters.invalid_samples,
                samples_per_second(&outcome)
            );
        }
    }
    write_render_stats_json(&args, &scene.name, &outcome, timings, wall)?;
    Ok((outcome, output))
}

/// The checks of the flags that need no scene; bad values are errors naming the flag.
pub fn validate(args: &RenderArgs) -> Result<()> {
    if args.time.is_some_and(|t| !(t > 0.0 && t.is_finite())) {
        bail!("--time must be a positive number of seconds");
    }
    if args.every.is_some_and(|t| !(t > 0.0 && t.is_finite())) {
        bail!("--every must be a positive number of seconds");
    }
    if args.max_depth == 0 || args.max_depth < -1 {
        bail!(
            "--max-depth must be -1 (unbounded) or at least 1 (got {})",
            args.max_depth
        );
    }
    if let Some(address) = &args.tev
        && !address.contains(':')
    {
        bail!(
            "--tev takes HOST:PORT (got `{address}`); put --tev after the scene or write --tev=HOST:PORT"
        );
    }
    Ok(())
}

/// The light path types the render classifies by, when it writes per-type layers.
fn lpt_set(args: &RenderArgs) -> Result<Option<Arc<LptSet>>> {
    if !args.lpt_layers() {
        return Ok(None);
    }
    let set = args.lpt.to_set().context("invalid light path types")?;
    for line in set.report().lines() {
        tracing::info!("{line}");
    }
    Ok(Some(Arc::new(set)))
}

/// The final image: `-o`, else `out/<scene>/<method>.exr` (`reference.exr` for a reference);
/// it must be an EXR path.
pub fn output_path(args: &RenderArgs, scene: &str, reference_run: bool) -> Result<PathBuf> {
    let output = args.output.clone().unwrap_or_else(|| {
        let stem = if reference_run {
            "reference".to_string()
        } else {
            args.method.name()
        };
        PathBuf::from("out").join(scene).join(format!("{stem}.exr"))
    });
    if output.extension().and_then(|e| e.to_str()) != Some("exr") {
        bail!(
            "{}: the output must be an .exr path (the PNG is written beside it)",
            output.display()
        );
    }
    Ok(output)
}

/// What the progress bar shows for `job` (of `args`): a bar in seconds with a time limit
/// (`--budget` wins over `--time`, as in the job), else in samples per pixel (`pt`) or in
/// components.
fn progress_plan(args: &RenderArgs, job: &RenderJob) -> Plan {
    let incremental = args.method.is_incremental();
    Plan {
        incremental,
        time_limit: job.settings.time_limit.map(|t| t.as_secs_f64()),
        limit_flag: if incremental && args.incremental.budget.is_some() {
            "--budget"
        } else {
            "--time"
        },
        // A reference by time traces until the limit: its sample count is no target.
        spp: (!incremental && args.spp < super::common::UNTIL_THE_TIME_LIMIT).then_some(args.spp),
        light_trace: job.light_trace.is_some(),
    }
}

/// The job of `args` before any incremental settings: path tracing, Ctrl-C stopping after the
/// current pass. Writes nothing and reports no progress yet (`output`, `progress`: `None`).
fn base_job(
    args: &RenderArgs,
    scene: Arc<Scene>,
    (width, height): (u32, u32),
    lpt: Option<Arc<LptSet>>,
) -> RenderJob {
    let interrupt = Interrupt::default();
    {
        let flag = interrupt.0.clone();
        // Ignore failure: a second handler (e.g. in tests) is not fatal.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    }
    let settings = RenderSettings {
        method: args.method,
        spp: args.spp,
        time_limit: args.time.map(Duration::from_secs_f64),
        every: args.every.map(Duration::from_secs_f64),
        seed: args.seed,
        path: PathParams {
            max_depth: args.max_depth,
            ..PathParams::default()
        },
    };
    RenderJob {
        intermediates: !args.no_intermediates,
        tev: args.tev.clone(),
        display: args.display.display(),
        interrupt,
        lpt,
        ..RenderJob::new(scene, width, height, settings)
    }
}

/// An incremental method's photons, settings, segmenter, estimate and budget; the segmenter
/// flags are checked for every method.
fn configure_incremental(args: &RenderArgs, scene: &Scene, job: &mut RenderJob) -> Result<()> {
    let segmenter = args.segment.segmenter().map_err(anyhow::Error::msg)?;
    let Method::Incremental(preset) = args.method else {
        return Ok(());
    };
    job.photons = Some(
        args.photons
            .settings(scene, args.seed)
            .map_err(anyhow::Error::msg)?,
    );
    job.incremental = Some(
        args.incremental
            .settings(preset.kind)
            .map_err(anyhow::Error::msg)?,
    );
    job.segmenter = segmenter;
    if preset.adaptive {
        job.estimate = EstimateMethod::Adaptive(crate::analysis::adaptive::GridParams {
            threshold: args.incremental.overlap,
            ..Default::default()
        });
    }
    if let Some(b) = args.incremental.budget {
        job.settings.time_limit = Some(Duration::from_secs_f64(b));
    }
    Ok(())
}

/// The summary of an incremental run: what it wrote, the components, the seam step and when
/// the reference's features became visible.
fn incremental_summary(
    args: &RenderArgs,
    scene: &str,
    outcome: &RenderOutcome,
    output: &std::path::Path,
    blur: BlurMode,
) -> Vec<String> {
    let mut lines = vec![format!(
        "{}: {}×{} {} in {:.2} s: {}; wrote {} and {} intermediates",
        scene,
        outcome.width,
        outcome.height,
        args.method,
        outcome.elapsed.as_secs_f64(),
        outcome.stop.describe(),
        output.display(),
        outcome.intermediates,
    )];
    lines.extend(component_summary(
        &outcome.components,
        args.incremental.budget.is_some(),
    ));
    lines.push(seam_line(&outcome.seams, blur));
    lines.extend(writer_line(outcome));
    lines.extend(visible_line(outcome));
    lines
}

/// What writing the intermediates cost: the writer thread's work, and how long the render
/// waited for it (a full queue, the end of the run).
fn writer_line(outcome: &RenderOutcome) -> Option<String> {
    let w = outcome.writer?;
    Some(format!(
        "intermediates: {} files encoded and written in {:.2} s on the writer thread; the render waited {:.2} s for it",
        w.files,
        w.busy.as_secs_f64(),
        w.waited.as_secs_f64()
    ))
}

/// The seam step between rendered and approximated parts (`blur` the run's, for the line
/// without any such border).
fn seam_line(seams: &[crate::method::incremental::SeamStep], blur: BlurMode) -> String {
    match seams {
        [] => format!(
            "seam step: none ({}; no rendered/approximated neighbours inside one approximation cell)",
            blur.name()
        ),
        [run, rest @ ..] => {
            let other = rest
                .iter()
                .map(|s| format!("; {} {:.4} / {:.4}", s.blur.name(), s.mean, s.offset))
                .collect::<String>();
            format!(
                "seam step: {:.4} ({}), offset {:.4}; on the same rendered parts{other} (mean |luminance step| / per-cell offset over {} rendered/approximated neighbour pairs)",
                run.mean,
                run.blur.name(),
                run.offset,
                run.pairs
            )
        }
    }
}

fn samples_per_second(outcome: &RenderOutcome) -> f64 {
    outcome.counters.samples as f64 / outcome.elapsed.as_secs_f64().max(1e-9)
}

/// The summary of a path-traced run (unless `quiet`) and the warning about invalid samples.
fn report_pt(scene: &str, outcome: &RenderOutcome, output: &std::path::Path, quiet: bool) {
    if !quiet {
        eprintln!(
            "{}: {}×{} {} spp in {:.2} s ({:.2} M samples/s, {} passes, {}); wrote {} and {} intermediates",
            scene,
            outcome.width,
            outcome.height,
            outcome.spp,
            outcome.elapsed.as_secs_f64(),
            samples_per_second(outcome) * 1e-6,
            outcome.passes,
            outcome.stop.describe(),
            output.display(),
            outcome.intermediates,
        );
        for line in writer_line(outcome)
            .into_iter()
            .chain(visible_line(outcome))
        {
            eprintln!("{line}");
        }
    }
    if outcome.counters.invalid_samples > 0 {
        tracing::warn!(
            "{} invalid (NaN/Inf) samples were dropped",
            outcome.counters.invalid_samples
        );
    }
}

/// The summary line of when the reference's shadow and caustic became visible for good.
fn visible_line(outcome: &RenderOutcome) -> Option<String> {
    let [shadow, caustic, both] = outcome.visible?;
    Some(format!(
        "visible (feature error ≤ {} from then on): shadow {}, caustic {}, both {}",
        crate::evaluation::features::VISIBLE_ERROR,
        shadow.text(),
        caustic.text(),
        both.text()
    ))
}

/// `--stats-json`: the timing report of a render.
fn write_render_stats_json(
    args: &RenderArgs,
    scene: &str,
    outcome: &RenderOutcome,
    timings: &Timings,
    wall: Instant,
) -> Result<()> {
    let Some(path) = &args.stats_json else {
        return Ok(());
    };
    let report = timings.report(
        ("render", scene, &args.method.name()),
        (outcome.width, outcome.height),
        &outcome.stages,
        wall.elapsed(),
    );
    write_json(path, &report)
}

/// The ids as a space-separated list, at most [`SUMMARY_IDS`] of them and then how many more.
fn id_list(ids: &[u32]) -> String {
    let mut s: Vec<String> = ids.iter().take(SUMMARY_IDS).map(u32::to_string).collect();
    if ids.len() > SUMMARY_IDS {
        s.push(format!("… (+{})", ids.len() - SUMMARY_IDS));
    }
    s.join(" ")
}

/// The run summary's component lines: counts per status, then per status the component ids
/// (those not rendered last), so a reader sees which components finished.
pub fn component_summary(
    components: &[(u32, usize, usize, Option<Rendered>)],
    budget: bool,
) -> Vec<String> {
    let limit = if budget {
        "out of its budget share"
    } else {
        "cut by --time"
    };
    let mut by: BTreeMap<(ComponentStatus, Renderer, bool), Vec<u32>> = Default::default();
    let mut missing = Vec::new();
    for (id, _, _, r) in components {
        match r {
            Some(r) => by
                .entry((r.status, r.renderer, r.blended))
                .or_default()
                .push(*id),
            None => missing.push(*id),
        }
    }
    let rendered: usize = by.values().map(Vec::len).sum();
    let finished: usize = by
        .iter()
        .filter(|((s, _, _), _)| s.is_finished())
        .map(|(_, v)| v.len())
        .sum();
    let counts: Vec<String> = by
        .iter()
        .map(|((s, r, b), v)| {
            let blended = if *b { " blended" } else { "" };
            format!("{} {s}{blended}{}", v.len(), r.tag())
        })
        .chain((!missing.is_empty()).then(|| format!("{} not rendered", missing.len())))
        .collect();
    let mut out = vec![format!(
        "components: {} formed, {rendered} rendered, {finished} finished ({})",
        components.len(),
        if counts.is_empty() {
            "none".to_string()
        } else {
            counts.join(", ")
        }
    )];
    if finished == components.len() {
        return out;
    }
    for ((s, r, blended), ids) in &by {
        let note = if *blended {
            format!(" ({limit}: blended with its approximation)")
        } else {
            String::new()
        };
        out.push(format!("  {s}{}{note}: {}", r.tag(), id_list(ids)));
    }
    if !missing.is_empty() {
        out.push(format!(
            "  not rendered (shown as the approximation): {}",
            id_list(&missing)
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;
    use crate::{cli::Cli, cli::Command, method::incremental::CapHits};

    fn args(flags: &[&str]) -> RenderArgs {
        let mut argv = vec!["glimpse", "render"];
        argv.extend(flags);
        match Cli::try_parse_from(argv).unwrap().command {
            Command::Render(a) => a,
            _ => unreachable!(),
        }
    }

    fn validation_error(flags: &[&str]) -> String {
        validate(&args(flags)).unwrap_err().to_string()
    }

    #[test]
    fn tev_takes_an_optional_address() {
        assert_eq!(args(&[]).tev, None);
        let bare = args(&["--tev"]);
        assert_eq!(bare.tev.as_deref(), Some("127.0.0.1:14158"));
        assert!(validate(&bare).is_ok());
        let given = args(&["--tev=localhost:1234"]);
        assert_eq!(given.tev.as_deref(), Some("localhost:1234"));
        assert!(validate(&given).is_ok());
        // A scene after a bare --tev would be taken for the address: said so.
        let e = validation_error(&["--tev", "cornell-box"]);
        assert!(e.contains("--tev takes HOST:PORT"), "{e}");
    }

    #[test]
    fn bad_time_every_and_depth_are_errors_naming_the_flag() {
        assert!(validate(&args(&[])).is_ok());
        assert!(
            validate(&args(&[
                "--time",
                "2.5",
                "--every",
                "0.5",
                "--max-depth",
                "-1"
            ]))
            .is_ok()
        );
        for t in ["0", "-1", "inf", "NaN"] {
            assert_eq!(
                validation_error(&["--time", t]),
                "--time must be a positive number of seconds",
                "{t}"
            );
        }
        assert_eq!(
            validation_error(&["--every", "0"]),
            "--every must be a positive number of seconds"
        );
        for d in ["0", "-2"] {
            assert_eq!(
                validation_error(&["--max-depth", d]),
                format!("--max-depth must be -1 (unbounded) or at least 1 (got {d})")
            );
        }
    }

    #[test]
    fn the_output_defaults_to_out_scene_method_and_must_be_exr() {
        let p = output_path(&args(&["--method", "pt"]), "egg", false).unwrap();
        assert_eq!(p, PathBuf::from("out/egg/pt.exr"));
        let p = output_path(&args(&["--method", "pt"]), "egg", true).unwrap();
        assert_eq!(p, PathBuf::from("out/egg/reference.exr"));
        let p = output_path(&args(&["-o", "a/b.exr"]), "egg", true).unwrap();
        assert_eq!(p, PathBuf::from("a/b.exr"));
        let e = output_path(&args(&["-o", "a/b.png"]), "egg", false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "a/b.png: the output must be an .exr path (the PNG is written beside it)"
        );
    }

    /// The segmenter flags reach the job of an incremental run (and are checked for any).
    #[test]
    fn the_segmenter_flags_reach_the_incremental_job() {
        let scene = Arc::new(crate::scene::bundled::load(None).unwrap());
        let job = |flags: &[&str]| {
            let a = args(flags);
            let mut job = RenderJob::new(scene.clone(), 4, 4, RenderSettings::new(a.method, 1, 0));
            configure_incremental(&a, &scene, &mut job).map(|()| job)
        };
        let default = job(&["--method", "vc"]).unwrap();
        assert_eq!(default.segmenter, crate::segment::Segmenter::default());
        assert!(default.photons.is_some() && default.incremental.is_some());
        let pyramid = job(&["--method", "vc", "--segment", "pyramid"]).unwrap();
        assert!(matches!(
            pyramid.segmenter,
            crate::segment::Segmenter::Pyramid(_)
        ));
        let pt = job(&["--method", "pt", "--segment", "pyramid"]).unwrap();
        assert!(pt.photons.is_none() && pt.incremental.is_none());
        let e = job(&["--method", "pt", "--hr", "0"]).err().unwrap();
        assert!(e.to_string().contains("--hr"), "{e}");
        let adaptive = job(&["--method", "vc+ab", "--overlap", "0.5"]).unwrap();
        assert!(matches!(
            adaptive.estimate,
            EstimateMethod::Adaptive(g) if g.threshold == 0.5
        ));
    }

    /// An incremental run gets its photons, settings and estimate; a `pt` run none.
    #[test]
    fn an_incremental_job_gets_photons_settings_and_its_estimate() {
        let scene = Arc::new(crate::scene::bundled::load(None).unwrap());
        let job = |flags: &[&str]| {
            let a = args(flags);
            let mut job = RenderJob::new(scene.clone(), 4, 4, RenderSettings::new(a.method, 1, 0));
            configure_incremental(&a, &scene, &mut job).map(|()| job)
        };
        let vc = job(&["--method", "vc", "--budget", "2"]).unwrap();
        assert!(vc.photons.is_some() && vc.incremental.is_some());
        assert_eq!(vc.estimate, EstimateMethod::Full);
        assert_eq!(vc.settings.time_limit, Some(Duration::from_secs(2)));
        let pt = job(&["--method", "pt"]).unwrap();
        assert!(pt.photons.is_none() && pt.incremental.is_none());
        let e = job(&["--method", "vc", "--photons", "0"]).err().unwrap();
        assert_eq!(e.to_string(), "--photons must be at least 1");
        let adaptive = job(&["--method", "vc+ab", "--overlap", "0.5"]).unwrap();
        assert!(matches!(
            adaptive.estimate,
            EstimateMethod::Adaptive(g) if g.threshold == 0.5
        ));
    }

    fn rendered(status: ComponentStatus, renderer: Renderer, blended: bool) -> Option<Rendered> {
        Some(Rendered {
            step: 1,
            spp: 8,
            seconds: 0.1,
            converged: status == ComponentStatus::Converged,
            fraction_converged: 1.0,
            caps: CapHits::default(),
            status,
            renderer,
            blended,
        })
    }

    #[test]
    fn all_finished_components_give_one_line() {
        let c = [
            (
                0,
                0,
                10,
                rendered(ComponentStatus::Converged, Renderer::PathTracing, false),
            ),
            (
                1,
                0,
                5,
                rendered(ComponentStatus::PhotonMap, Renderer::PhotonMap, false),
            ),
            (
                2,
                1,
                5,
                rendered(ComponentStatus::Converged, Renderer::PathTracing, false),
            ),
        ];
        assert_eq!(
            component_summary(&c, false),
            ["components: 3 formed, 3 rendered, 3 finished (2 converged, 1 photon-map)"]
        );
        assert_eq!(
            component_summary(&[], false),
            ["components: 0 formed, 0 rendered, 0 finished (none)"]
        );
    }

    #[test]
    fn unfinished_components_are_listed_by_status() {
        let c = [
            (
                0,
                0,
                10,
                rendered(ComponentStatus::Converged, Renderer::PathTracing, false),
            ),
            (
                3,
                0,
                5,
                rendered(ComponentStatus::CappedTime, Renderer::Both, true),
            ),
            (
                4,
                0,
                5,
                rendered(ComponentStatus::CappedSpp, Renderer::LightTracing, false),
            ),
            (5, 1, 5, None),
            (7, 1, 5, None),
        ];
        let lines = component_summary(&c, true);
        assert_eq!(
            lines,
            [
                "components: 5 formed, 3 rendered, 1 finished (1 converged, 1 capped-spp light-traced, 1 capped-time blended +light-traced, 2 not rendered)",
                "  converged: 0",
                "  capped-spp light-traced: 4",
                "  capped-time +light-traced (out of its budget share: blended with its approximation): 3",
                "  not rendered (shown as the approximation): 5 7",
            ]
        );
        let lines = component_summary(&c, false);
        assert!(lines[3].contains("(cut by --time: blended"), "{}", lines[3]);
    }

    #[test]
    fn long_id_lists_are_cut_after_24() {
        let ids: Vec<u32> = (0..30).collect();
        let list = id_list(&ids);
        assert!(list.starts_with("0 1 2 "), "{list}");
        assert!(list.ends_with(" 22 23 … (+6)"), "{list}");
        assert_eq!(id_list(&ids[..24]).split(' ').count(), 24);
    }

    #[test]
    fn a_run_without_seams_says_so_with_its_blur() {
        assert_eq!(
            seam_line(&[], BlurMode::Masked),
            format!(
                "seam step: none ({}; no rendered/approximated neighbours inside one approximation cell)",
                BlurMode::Masked.name()
            )
        );
    }
}
