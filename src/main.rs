//! The `glimpse` command.

use std::{
    io::IsTerminal,
    path::PathBuf,
    process::ExitCode,
    sync::{Arc, atomic::Ordering},
    time::{Duration, Instant},
};

use anyhow::{Context, Result, bail};
use clap::Parser;
use glimpse::{
    accel::Accel,
    bench,
    camera::RasterCamera,
    cli::{
        BenchCommand, Cli, Command, EstimateArgs, ReferenceArgs, RenderArgs, SceneArgs,
        SegmentCommandArgs,
    },
    components::{Interrupt, RenderSettings},
    integrator::PathParams,
    pipeline::{RenderJob, render},
    scene::{Scene, info},
    scenes,
    timing::{TimingLayer, Timings},
};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use tracing_subscriber::{EnvFilter, Layer, layer::SubscriberExt, util::SubscriberInitExt};

fn main() -> ExitCode {
    restore_sigpipe();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A closed stdout (`glimpse compare … | head -1`) ends the process quietly, as it does any
/// Unix filter, instead of panicking in `println!`: Rust ignores SIGPIPE, so restore its
/// default action. Outputs are written to a temporary name and renamed, so nothing is left
/// half-written.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any thread exists; SIG_DFL is a valid action
    // for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Installs logging (stderr), the timing layer and, if asked, the Chrome trace writer.
fn init_tracing(
    verbose: u8,
    quiet: bool,
    chrome: Option<&PathBuf>,
    timings: &Timings,
) -> Result<Option<tracing_chrome::FlushGuard>> {
    let level = match (quiet, verbose) {
        (true, _) => "warn",
        (false, 0) => "warn",
        (false, 1) => "info",
        (false, 2) => "debug",
        _ => "trace",
    };
    let filter = EnvFilter::try_from_env("GLIMPSE_LOG")
        .unwrap_or_else(|_| EnvFilter::new(format!("glimpse={level},warn")));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .with_filter(filter);
    let (chrome_layer, guard) = match chrome {
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            let (layer, guard) = tracing_chrome::ChromeLayerBuilder::new()
                .file(path)
                .include_args(true)
                .build();
            (Some(layer), Some(guard))
        }
        None => (None, None),
    };
    tracing_subscriber::registry()
        .with(fmt)
        .with(TimingLayer::new(timings.clone()))
        .with(chrome_layer)
        .try_init()
        .ok();
    Ok(guard)
}

fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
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
fn load_scene(args: &SceneArgs) -> Result<Arc<Scene>> {
    let t0 = Instant::now();
    let scene = {
        let _s = tracing::info_span!("load_scene", stage = "Prepare").entered();
        scenes::load(args.scene.as_deref())?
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

fn resolution(args: &SceneArgs, scene: &Scene) -> (u32, u32) {
    args.resolution
        .or(scene.default_resolution)
        .unwrap_or((512, 512))
}

fn run(cli: Cli) -> Result<()> {
    let timings = Timings::default();
    let chrome = match &cli.command {
        Command::Render(r) => r.trace_chrome.clone(),
        _ => None,
    };
    let guard = init_tracing(cli.verbose, cli.quiet, chrome.as_ref(), &timings)?;
    let result = match cli.command {
        Command::Render(args) => run_render(args, None, cli.quiet, &timings).map(|_| ()),
        Command::Reference(args) => run_reference(args, cli.quiet, &timings),
        Command::Chart { what } => glimpse::chart::run(&what, cli.quiet),
        Command::Report(args) => run_report(args, cli.quiet),
        Command::Info { scene } => {
            let scene = load_scene(&SceneArgs {
                scene: Some(scene),
                resolution: None,
                threads: None,
            })?;
            print!("{}", info::describe(&scene));
            Ok(())
        }
        Command::Estimate(args) => run_estimate(args, cli.quiet, &timings),
        Command::Segment(args) => run_segment(args, cli.quiet),
        Command::Bench { what } => run_bench(what),
        Command::Compare {
            test,
            reference,
            map,
        } => run_compare(&test, &reference, map.as_deref()),
    };
    drop(guard);
    result
}

/// `glimpse report`.
fn run_report(args: glimpse::cli::ReportArgs, quiet: bool) -> Result<()> {
    if let Some(t) = args.flip.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
        bail!("--flip: every target must be a positive number (got {t})");
    }
    let html = args
        .output
        .clone()
        .unwrap_or_else(|| args.dirs[0].join("report.html"));
    let md_images = match (&args.md_images, &args.markdown) {
        (Some(d), _) => d.clone(),
        (None, Some(md)) => PathBuf::from(format!(
            "{}_files",
            md.file_stem().unwrap_or_default().to_string_lossy()
        )),
        (None, None) => PathBuf::new(),
    };
    if md_images.is_absolute() {
        bail!(
            "--md-images must be relative to the Markdown file (got {})",
            md_images.display()
        );
    }
    glimpse::report::run(
        &glimpse::report::ReportOptions {
            dirs: args.dirs,
            html,
            markdown: args.markdown,
            md_images,
            title: args.title,
            flip_targets: args.flip,
        },
        quiet,
    )
}

/// Writes `report` as pretty JSON to `path` (atomically).
fn write_json(path: &std::path::Path, report: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(report)?;
    glimpse::image::write_atomically(path, |tmp| {
        std::fs::write(tmp, &text).with_context(|| format!("cannot write {}", path.display()))
    })
}

/// `glimpse reference`: a `pt` render without intermediates whose final EXR carries the
/// reference attributes; prints them.
fn run_reference(args: ReferenceArgs, quiet: bool, timings: &Timings) -> Result<()> {
    if let Some(path) = &args.masks_of {
        return remask_reference(&args.scene, path, quiet);
    }
    if !args.combine.is_empty() {
        let output = args
            .output
            .as_deref()
            .expect("clap requires -o with --combine");
        return combine_references(&args.scene, &args.combine, output, quiet);
    }
    // Every render flag at its default, then the reference's own.
    let Command::Render(mut r) = Cli::parse_from(["glimpse", "render"]).command else {
        unreachable!("`glimpse render` parses as a render")
    };
    if args.spp == Some(0) {
        bail!("--spp must be at least 1");
    }
    r.spp = match (args.spp, args.time) {
        (Some(n), _) => n,
        (None, None) => 1024,
        (None, Some(_)) => 1 << 30,
    };
    r.method = glimpse::components::Method::Pt;
    r.time = args.time;
    r.max_depth = args.max_depth;
    r.seed = args.seed;
    r.no_intermediates = true;
    // Always per light path type: the caustic mask (`glimpse::features`) reads the layers.
    r.aov = args.aov;
    if !r.aov.contains(&glimpse::cli::Aov::Lpt) {
        r.aov.push(glimpse::cli::Aov::Lpt);
    }
    r.lpt = args.lpt;
    r.scene = args.scene;
    r.output = args.output;
    if args.light_batches == 0 {
        bail!("--light-batches must be at least 1");
    }
    let light =
        (!args.no_light_trace).then_some(glimpse::systems::light_tracing::LightTraceSettings {
            particles: args.light_particles,
            batches: args.light_batches,
        });
    let (outcome, output) = run_render(r, Some(light), quiet, timings)?;
    let std_error = glimpse::measure::relative_std_error(&outcome.image, &outcome.variance);
    let std_error_text = std_error.map_or("undefined (fewer than 2 spp)".to_string(), |e| {
        format!("{e:.5}")
    });
    if !quiet {
        eprintln!("wrote {}", output.display());
    }
    println!(
        "reference {}×{}: {} spp{} in {:.2} s, seed {}, mean relative standard error {} ({})",
        outcome.width,
        outcome.height,
        outcome.spp,
        match &outcome.light {
            Some(l) => format!(
                " + {} light-traced particles ({} batches, {:.2} s; the paths L S … D E: a light, then a specular hit)",
                l.particles, l.batches, l.seconds
            ),
            None if args.no_light_trace => " (light tracing off)".into(),
            None => " (no light tracing: no specular object)".into(),
        },
        outcome.elapsed.as_secs_f64(),
        args.seed,
        std_error_text,
        glimpse::measure::STD_ERROR_DEFINITION
    );
    Ok(())
}

/// `glimpse reference SCENE --masks-of REF.exr`: the feature masks of an existing reference,
/// recomputed from the scene and its `lpt` layers and written back in place (atomically).
fn remask_reference(scene_args: &SceneArgs, path: &std::path::Path, quiet: bool) -> Result<()> {
    let scene = load_scene(scene_args)?;
    let mut img = glimpse::image::read_exr(path)
        .with_context(|| format!("{}: cannot read the reference (--masks-of)", path.display()))?;
    let rgb = img.rgb("").with_context(|| {
        format!(
            "{}: no R, G, B channels; give a reference from `glimpse reference`",
            path.display()
        )
    })?;
    let (w, h) = (img.width as u32, img.height as u32);
    if img
        .rgb(&format!("lpt.{}.", glimpse::features::CAUSTIC_TYPE))
        .is_none()
    {
        tracing::warn!(
            "{}: no lpt.{}.R/G/B layer, so no caustic mask (render the reference again with this version)",
            path.display(),
            glimpse::features::CAUSTIC_TYPE
        );
    }
    add_reference_masks(scene, &mut img, &rgb, w, h);
    glimpse::image::write_exr(path, &img)?;
    glimpse::features::write_overlay(&path.with_extension("features.png"), &img, &rgb)?;
    if !quiet {
        for f in glimpse::features::Feature::ALL {
            let n = img
                .channel(f.channel())
                .map_or(0, |m| m.iter().filter(|&&v| v > 0.0).count());
            eprintln!("{}: {n} pixels", f.channel());
        }
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// `glimpse reference SCENE --combine A.exr B.exr … -o OUT.exr`: independent references
/// combined into one (`glimpse::measure::combine_references`), its masks recomputed, written
/// atomically; prints the combined header and how far the first two parts differ.
fn combine_references(
    scene_args: &SceneArgs,
    parts: &[PathBuf],
    output: &std::path::Path,
    quiet: bool,
) -> Result<()> {
    for p in parts {
        if same_file(p, output) {
            bail!(
                "{}: -o names one of the --combine parts; write the combined reference elsewhere",
                output.display()
            );
        }
    }
    let named = parts
        .iter()
        .map(|p| {
            glimpse::image::read_exr(p)
                .with_context(|| format!("{}: cannot read the reference (--combine)", p.display()))
                .map(|img| (p.display().to_string(), img))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut img = glimpse::measure::combine_references(&named)?;
    let scene = load_scene(scene_args)?;
    let rgb = img.rgb("").expect("checked by combine_references");
    let (w, h) = (img.width, img.height);
    add_reference_masks(scene, &mut img, &rgb, w as u32, h as u32);
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    glimpse::image::write_exr(output, &img)?;
    glimpse::image::write_png(&output.with_extension("png"), w, h, &rgb)?;
    glimpse::features::write_overlay(&output.with_extension("features.png"), &img, &rgb)?;
    // How far the parts are apart: the floor of an image judged against one of them.
    let (a, b) = (
        named[0].1.rgb("").expect("checked"),
        named[1].1.rgb("").expect("checked"),
    );
    let rel = glimpse::metrics::rel_mse(&a, &b, glimpse::metrics::DEFAULT_REL_MSE_EPS);
    let flip = glimpse::metrics::hdr_flip(&a, &b, w, h, &Default::default());
    let attr = |k: &str| match img.attribute(k) {
        Some(glimpse::image::Attribute::Text(t)) => t.clone(),
        Some(glimpse::image::Attribute::I32(v)) => v.to_string(),
        Some(glimpse::image::Attribute::F32(v)) => format!("{v:.5}"),
        None => "undefined".into(),
    };
    if !quiet {
        eprintln!("wrote {}", output.display());
    }
    println!(
        "reference {w}×{h}: {} parts combined, {} spp + {} light-traced particles, seeds {}, mean relative standard error {}",
        named.len(),
        attr("referenceSpp"),
        attr("referenceLightParticles"),
        attr("referenceSeed"),
        attr("referenceStdErr"),
    );
    println!(
        "{} against {}: relMSE {:.6}, HDR-FLIP {:.4} (two independent references' own disagreement)",
        named[0].0, named[1].0, rel.value, flip.mean
    );
    Ok(())
}

/// A reference's feature masks (`mask.shadow`, `mask.caustic`), computed from `scene` and the
/// image's `lpt` layers, replacing any it has.
fn add_reference_masks(
    scene: Arc<Scene>,
    img: &mut glimpse::image::ChannelImage,
    rgb: &[glam::Vec3],
    w: u32,
    h: u32,
) {
    let data = glimpse::pipeline::prepare_scene(scene);
    let camera = glimpse::camera::RasterCamera::new(&data.scene.camera, w, h);
    img.channels
        .retain(|(n, _)| !glimpse::features::Feature::is_mask_channel(n));
    glimpse::features::add_masks(img, rgb, &data.scene, &data.accel, &data.lights, &camera);
}

/// Whether `a` and `b` name the same file (the same canonical path; a path that does not exist
/// yet is the same only when spelled the same).
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// `reference_light`: a `glimpse reference` run, with its light tracing (`None` inside: none).
fn run_render(
    args: RenderArgs,
    reference_light: Option<Option<glimpse::systems::light_tracing::LightTraceSettings>>,
    quiet: bool,
    timings: &Timings,
) -> Result<(glimpse::pipeline::RenderOutcome, PathBuf)> {
    let wall = Instant::now();
    let reference_run = reference_light.is_some();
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
    let lpt = if !args.lpt_layers() {
        None
    } else {
        let set = args.lpt.to_set().context("invalid light path types")?;
        for line in set.report().lines() {
            tracing::info!("{line}");
        }
        Some(Arc::new(set))
    };
    let scene = load_scene(&args.scene)?;
    let (width, height) = resolution(&args.scene, &scene);
    let output = args.output.clone().unwrap_or_else(|| {
        let stem = if reference_run {
            "reference".to_string()
        } else {
            args.method.name()
        };
        PathBuf::from("out")
            .join(&scene.name)
            .join(format!("{stem}.exr"))
    });
    if output.extension().and_then(|e| e.to_str()) != Some("exr") {
        bail!(
            "{}: the output must be an .exr path (the PNG is written beside it)",
            output.display()
        );
    }
    // Checked before rendering: a missing or mismatched reference fails at once.
    let reference = match &args.reference {
        Some(path) => Some(glimpse::measure::ReferenceImage::load(path, width, height)?),
        None => None,
    };
    let interrupt = Interrupt::default();
    {
        let flag = interrupt.0.clone();
        // Ignore failure: a second handler (e.g. in tests) is not fatal.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    }
    let bar = if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        let (len, template) = if args.method.is_incremental() {
            (None, "{spinner} [{elapsed_precise}] step {pos}  {msg}")
        } else {
            (
                Some(args.spp as u64),
                "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} spp  {msg}",
            )
        };
        let b = ProgressBar::with_draw_target(len, ProgressDrawTarget::stderr());
        b.set_style(ProgressStyle::with_template(template).unwrap());
        b
    };
    let time_limit = args.time.map(Duration::from_secs_f64);
    let settings = RenderSettings {
        method: args.method,
        spp: args.spp,
        time_limit,
        every: args.every.map(Duration::from_secs_f64),
        seed: args.seed,
        path: PathParams {
            max_depth: args.max_depth,
            ..PathParams::default()
        },
    };
    let bar2 = bar.clone();
    let mut job = RenderJob {
        scene: scene.clone(),
        width,
        height,
        settings,
        output: Some(output.clone()),
        intermediates: !args.no_intermediates,
        interrupt,
        on_pass: Some(Box::new(move |spp, _, elapsed| {
            bar2.set_position(spp as u64);
            bar2.set_message(format!("{:.1} s", elapsed.as_secs_f64()));
        })),
        lpt,
        photons: None,
        estimate: glimpse::components::EstimateMethod::Full,
        incremental: None,
        segmenter: Default::default(),
        reference,
        reference_run,
        light_trace: reference_light.flatten(),
    };
    if let glimpse::components::Method::Incremental(preset) = args.method {
        job.photons = Some(
            args.photons
                .settings(&scene, args.seed)
                .map_err(anyhow::Error::msg)?,
        );
        job.incremental = Some(
            args.incremental
                .settings(preset.kind)
                .map_err(anyhow::Error::msg)?,
        );
        if preset.adaptive {
            job.estimate =
                glimpse::components::EstimateMethod::Adaptive(glimpse::adaptive::GridParams {
                    threshold: args.incremental.overlap,
                    ..Default::default()
                });
        }
        if let Some(b) = args.incremental.budget {
            job.settings.time_limit = Some(Duration::from_secs_f64(b));
        }
    }
    let job_blur = job
        .incremental
        .as_ref()
        .map_or(glimpse::incremental::BlurMode::Masked, |s| s.blur);
    let pool = thread_pool(args.scene.threads)?;
    let outcome = pool.install(|| render(job))?;
    bar.finish_and_clear();
    if args.method.is_incremental() {
        if !quiet {
            eprintln!(
                "{}: {}×{} {} in {:.2} s: {}; wrote {} and {} intermediates",
                scene.name,
                outcome.width,
                outcome.height,
                args.method,
                outcome.elapsed.as_secs_f64(),
                outcome.stop.describe(),
                output.display(),
                outcome.intermediates,
            );
            let budget = args.incremental.budget.is_some();
            for line in component_summary(&outcome.components, budget) {
                eprintln!("{line}");
            }
            match outcome.seams.as_slice() {
                [] => eprintln!(
                    "seam step: none ({}; no rendered/approximated neighbours inside one approximation cell)",
                    job_blur.name()
                ),
                [run, rest @ ..] => {
                    let other = rest
                        .iter()
                        .map(|s| format!("; {} {:.4} / {:.4}", s.blur.name(), s.mean, s.offset))
                        .collect::<String>();
                    eprintln!(
                        "seam step: {:.4} ({}), offset {:.4}; on the same rendered parts{other} (mean |luminance step| / per-cell offset over {} rendered/approximated neighbour pairs)",
                        run.mean,
                        run.blur.name(),
                        run.offset,
                        run.pairs
                    );
                }
            }
            if let Some(line) = visible_line(&outcome) {
                eprintln!("{line}");
            }
        }
        if args.stats {
            println!("{}", timings.table(&outcome.stages, wall.elapsed()));
        }
        write_render_stats_json(&args, &scene.name, &outcome, timings, wall)?;
        return Ok((outcome, output));
    }
    let samples_per_s = outcome.counters.samples as f64 / outcome.elapsed.as_secs_f64().max(1e-9);
    if !quiet && !reference_run {
        eprintln!(
            "{}: {}×{} {} spp in {:.2} s ({:.2} M samples/s, {} passes, {}); wrote {} and {} intermediates",
            scene.name,
            outcome.width,
            outcome.height,
            outcome.spp,
            outcome.elapsed.as_secs_f64(),
            samples_per_s * 1e-6,
            outcome.passes,
            outcome.stop.describe(),
            output.display(),
            outcome.intermediates,
        );
        if let Some(line) = visible_line(&outcome) {
            eprintln!("{line}");
        }
    }
    if outcome.counters.invalid_samples > 0 {
        tracing::warn!(
            "{} invalid (NaN/Inf) samples were dropped",
            outcome.counters.invalid_samples
        );
    }
    if args.stats {
        println!("{}", timings.table(&outcome.stages, wall.elapsed()));
        println!(
            "samples: {}   invalid samples (NaN/Inf, dropped): {}   samples/s: {:.0}",
            outcome.counters.samples, outcome.counters.invalid_samples, samples_per_s
        );
    }
    write_render_stats_json(&args, &scene.name, &outcome, timings, wall)?;
    Ok((outcome, output))
}

/// The summary line of when the reference's shadow and caustic became visible for good.
fn visible_line(outcome: &glimpse::pipeline::RenderOutcome) -> Option<String> {
    let [shadow, caustic, both] = outcome.visible?;
    Some(format!(
        "visible (feature error ≤ {} from then on): shadow {}, caustic {}, both {}",
        glimpse::features::VISIBLE_ERROR,
        shadow.text(),
        caustic.text(),
        both.text()
    ))
}

/// `--stats-json`: the timing report of a render.
fn write_render_stats_json(
    args: &RenderArgs,
    scene: &str,
    outcome: &glimpse::pipeline::RenderOutcome,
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

fn run_compare(
    test: &std::path::Path,
    reference: &std::path::Path,
    map: Option<&std::path::Path>,
) -> Result<()> {
    if let Some(m) = map
        && m.extension().and_then(|e| e.to_str()) != Some("png")
    {
        bail!("{}: --map must be a .png path", m.display());
    }
    let read = |p: &std::path::Path| {
        glimpse::image::read_exr(p).with_context(|| format!("cannot read {}", p.display()))
    };
    let img = read(test)?;
    let (w, h) = (img.width, img.height);
    let t = img.rgb("").with_context(|| {
        format!(
            "{}: no R, G, B channels (compare needs an RGB image)",
            test.display()
        )
    })?;
    // Read once: the RGB, and the feature masks a `glimpse reference` holds.
    let reference_img = read(reference)?;
    let r =
        glimpse::measure::ReferenceImage::from_image(reference, &reference_img).map_err(|_| {
            anyhow::anyhow!(
                "{}: no R, G, B channels (compare needs an RGB image)",
                reference.display()
            )
        })?;
    if (w, h) != (r.width, r.height) {
        bail!(
            "{} is {w}×{h} but the reference {} is {}×{}: compare images of one size",
            test.display(),
            reference.display(),
            r.width,
            r.height
        );
    }
    let rel = glimpse::metrics::rel_mse(&t, &r.rgb, glimpse::metrics::DEFAULT_REL_MSE_EPS);
    let flip = glimpse::metrics::hdr_flip(&t, &r.rgb, w, h, &Default::default());
    let features: String = glimpse::features::Feature::ALL
        .iter()
        .zip(r.feature_errors(&t))
        .filter_map(|(f, e)| Some(format!("  {} error {:.4}", f.name(), e?)))
        .collect();
    println!(
        "relMSE {:.6}  HDR-FLIP {:.4}{features}  ({w}×{h}; invalid pixels: {} / {})",
        rel.value, flip.mean, rel.invalid, flip.invalid
    );
    if let Some(e) = flip.exposures {
        let each: Vec<String> = flip
            .exposure_means
            .iter()
            .enumerate()
            .map(|(i, m)| format!("{:+.1}: {m:.4}", e.exposure(i)))
            .collect();
        println!(
            "  HDR-FLIP is the per-pixel maximum over {} exposures (stops, mean FLIP at each): {}",
            e.count,
            each.join(", ")
        );
    }
    if let Some(m) = map {
        let bytes: Vec<u8> = flip
            .error_map
            .iter()
            .flat_map(|&e| glimpse::estimate::false_colour(e))
            .collect();
        glimpse::image::write_png_rgb8(m, w, h, &bytes)?;
        println!("wrote {} (HDR-FLIP per pixel, blue 0 → red 1)", m.display());
    }
    Ok(())
}

/// A job that runs the analysis (photons, estimate, segmentation) of `scene`.
fn analysis_job(
    scene: &Arc<Scene>,
    (width, height): (u32, u32),
    photons: glimpse::components::PhotonSettings,
    lpt: Arc<glimpse::lpt::LptSet>,
    method: glimpse::components::EstimateMethod,
    seed: u64,
) -> RenderJob {
    let mut job = RenderJob::new(
        scene.clone(),
        width,
        height,
        RenderSettings::new(glimpse::components::Method::Pt, 1, seed),
    );
    job.lpt = Some(lpt);
    job.photons = Some(photons);
    job.estimate = method;
    job
}

fn run_estimate(args: EstimateArgs, quiet: bool, timings: &Timings) -> Result<()> {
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
    let job_segmenter = job.segmenter.name();
    let analysis = pool.install(|| glimpse::pipeline::analyse(job))?;
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let files = glimpse::estimate::write_estimate_images(&dir, &analysis)?;
    if !quiet {
        let (paths, stored, dg) = analysis.photon_counts;
        eprintln!(
            "{}: {}×{} estimate ({:.1}% of the pixels estimated) from {} photons ({} D/G, {} paths), k {}, radius {:.4}, {} segments, {} photon segments ({}: {}) in {:.2} s; wrote {} files to {}",
            scene.name,
            width,
            height,
            100.0 * analysis.estimate.iter().filter(|e| e.estimated).count() as f64
                / analysis.estimate.len().max(1) as f64,
            stored,
            dg,
            paths,
            photons.k,
            photons.radius,
            analysis.segments.len(),
            analysis.lpt_segments.len(),
            job_segmenter,
            analysis
                .lpt
                .types()
                .iter()
                .enumerate()
                .map(|(t, ty)| format!(
                    "{} {}",
                    ty.name,
                    analysis.lpt_segments.iter().filter(|s| s.lpt == t).count()
                ))
                .collect::<Vec<_>>()
                .join(", "),
            analysis.elapsed.as_secs_f64(),
            files,
            dir.display()
        );
    }
    if args.stats {
        println!("{}", timings.table(&analysis.stages, wall.elapsed()));
    }
    if let Some(path) = &args.stats_json {
        let method = match args.estimate {
            glimpse::cli::EstimateKind::Full => "full".to_string(),
            glimpse::cli::EstimateKind::Adaptive => format!("adaptive D={}", args.overlap),
        };
        let report = timings.report(
            ("estimate", &scene.name, &method),
            (width, height),
            &analysis.stages,
            wall.elapsed(),
        );
        write_json(path, &report)?;
    }
    Ok(())
}

/// `glimpse segment`: reads the channels, segments, reports, writes the outputs.
fn run_segment(args: SegmentCommandArgs, quiet: bool) -> Result<()> {
    use glimpse::{
        image::{ChannelImage, read_exr, write_exr, write_png_rgb8},
        segment::{Image, Labels, adjusted_rand_index, label_colours},
    };
    let segmenter = args.segment.segmenter().map_err(anyhow::Error::msg)?;
    if let Some(out) = &args.output
        && out.extension().and_then(|e| e.to_str()) != Some("png")
    {
        bail!(
            "{}: the output must be a .png path (the labels go beside it as <stem>.labels.exr)",
            out.display()
        );
    }
    let path = &args.image;
    if !path.is_file() {
        bail!(
            "{}: no such file; give the path of an EXR image",
            path.display()
        );
    }
    let input = read_exr(path)?;
    let (w, h) = (input.width, input.height);
    if w == 0 || h == 0 {
        bail!("{}: the image is empty ({w}×{h})", path.display());
    }
    let available = || {
        input
            .channels
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let find = |name: &str| -> Result<&[f32]> {
        input.channel(name).with_context(|| {
            format!(
                "{}: no channel '{name}' (it has: {}); choose with --channels",
                path.display(),
                available()
            )
        })
    };
    let names: Vec<String> = if args.channels.is_empty() {
        input
            .channels
            .iter()
            .map(|(n, _)| n.clone())
            .filter(|n| Some(n) != args.geometry.as_ref())
            .collect()
    } else {
        args.channels.clone()
    };
    if names.is_empty() || names.iter().any(|n| n.is_empty()) {
        bail!(
            "{}: no channels to segment (it has: {}); name them with --channels",
            path.display(),
            if input.channels.is_empty() {
                "none".to_string()
            } else {
                available()
            }
        );
    }
    let planes = names.iter().map(|n| find(n)).collect::<Result<Vec<_>>>()?;
    let mut image = Image::new(w, h, planes.len());
    let mut invalid = 0usize;
    for (k, plane) in planes.iter().enumerate() {
        for (i, &v) in plane.iter().enumerate() {
            image.data[i * planes.len() + k] = if v.is_finite() {
                v
            } else {
                invalid += 1;
                0.0
            };
        }
    }
    if invalid > 0 {
        tracing::warn!(
            "{}: {invalid} NaN/infinite values were read as 0",
            path.display()
        );
    }
    let geometry = match &args.geometry {
        None => None,
        Some(name) => {
            let ids: Vec<Option<u32>> = find(name)
                .with_context(|| "the --geometry channel must exist")?
                .iter()
                .map(|&v| (v.is_finite() && v >= 0.0).then(|| v.round() as u32))
                .collect();
            Some(glimpse::systems::segmentation::object_labels(w, h, &ids))
        }
    };
    let truth = match &args.truth {
        None => None,
        Some(t) => {
            if !t.is_file() {
                bail!("{}: no such file (--truth)", t.display());
            }
            let img = read_exr(t)?;
            if (img.width, img.height) != (w, h) {
                bail!(
                    "{}: the ground truth is {}×{}, the image {w}×{h}",
                    t.display(),
                    img.width,
                    img.height
                );
            }
            let labels = img.channel("label").with_context(|| {
                format!("{}: the ground truth needs a 'label' channel", t.display())
            })?;
            Some(Labels::new(
                w,
                h,
                labels.iter().map(|&v| v.max(0.0).round() as u32).collect(),
            ))
        }
    };
    let pool = thread_pool(args.threads)?;
    let result = pool.install(|| segmenter.segment(&image, geometry.as_ref()));
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let total = result.timings.last().map_or(0.0, |(_, d)| ms(*d));
    let stages = result
        .timings
        .iter()
        .filter(|(n, _)| *n != "total")
        .map(|(n, d)| format!("{n} {:.1} ms", ms(*d)))
        .collect::<Vec<_>>()
        .join(", ");
    println!(
        "{}: {w}×{h}, {} channel(s) [{}], {}: {} regions in {total:.1} ms ({stages})",
        path.display(),
        names.len(),
        names.join(", "),
        segmenter.name(),
        result.labels.count
    );
    if let Some(truth) = &truth {
        println!(
            "adjusted Rand index against {}: {:.4}",
            args.truth.as_ref().unwrap().display(),
            adjusted_rand_index(&result.labels, truth)
        );
    }
    if let Some(out) = &args.output {
        write_png_rgb8(out, w, h, &label_colours(&result.labels))?;
        let labels_path = out.with_extension("labels.exr");
        let mut img = ChannelImage::new(w, h);
        img.push_channel(
            "label",
            result.labels.labels.iter().map(|&l| l as f32).collect(),
        );
        write_exr(&labels_path, &img)?;
        if !quiet {
            eprintln!("wrote {} and {}", out.display(), labels_path.display());
        }
    }
    Ok(())
}

/// `bench synthetic`: the segmentation test images with their ground truth.
fn write_synthetic(dir: &std::path::Path, per_set: u64) -> Result<()> {
    use glimpse::image::{ChannelImage, write_atomically, write_exr};
    if per_set == 0 {
        bail!("--per-set must be at least 1");
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut index = Vec::new();
    for set in glimpse::bench::synthetic_sets(per_set) {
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
                glimpse::bench::npy_bytes("<f4", (h, w), &values),
            )];
            for (kind, labels) in [("truth", &s.truth), ("resolvable", &s.resolvable)] {
                let mut exr = ChannelImage::new(w, h);
                exr.push_channel("label", labels.labels.iter().map(|&l| l as f32).collect());
                write_exr(&dir.join(format!("{name}.{kind}.exr")), &exr)?;
                let bytes: Vec<u8> = labels.labels.iter().flat_map(|v| v.to_le_bytes()).collect();
                files.push((
                    format!("{name}.{kind}.npy"),
                    glimpse::bench::npy_bytes("<u4", (h, w), &bytes),
                ));
            }
            for (file, bytes) in files {
                let path = dir.join(file);
                write_atomically(&path, |tmp| {
                    std::fs::write(tmp, &bytes)
                        .with_context(|| format!("cannot write {}", path.display()))
                })?;
            }
            index.push(serde_json::json!({
                "name": name, "set": set.name, "width": w, "height": h,
                "hr": set.hr, "regions": s.truth.count,
                "resolvable_regions": s.resolvable.count,
            }));
        }
    }
    let path = dir.join("index.json");
    let text = serde_json::to_string_pretty(&index)?;
    write_atomically(&path, |tmp| {
        std::fs::write(tmp, &text).with_context(|| format!("cannot write {}", path.display()))
    })?;
    println!(
        "wrote {} synthetic images to {}",
        index.len(),
        dir.display()
    );
    Ok(())
}

fn run_bench(what: BenchCommand) -> Result<()> {
    match what {
        BenchCommand::Synthetic { output, per_set } => write_synthetic(&output, per_set),
        BenchCommand::Rays {
            scene: sargs,
            repeats,
        } => {
            let scene = load_scene(&sargs)?;
            let (w, h) = resolution(&sargs, &scene);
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
                println!("scene {}  {} triangles  {} BVH nodes  build {:.3} s  threads {}", scene.name, scene.triangle_count(), accel.node_count(), build, rayon::current_num_threads());
                println!("primary rays   {:>9} rays ({} hit)  median {:>7.2} M rays/s  (min {:.2}, max {:.2})", primary.dirs.len(), p_hits, bench::median(p_rates.clone()) * 1e-6, p_rates.iter().cloned().fold(f64::INFINITY, f64::min) * 1e-6, p_rates.iter().cloned().fold(0.0, f64::max) * 1e-6);
                println!("diffuse bounce {:>9} rays            median {:>7.2} M rays/s  (min {:.2}, max {:.2})", bounce.dirs.len(), bench::median(b_rates.clone()) * 1e-6, b_rates.iter().cloned().fold(f64::INFINITY, f64::min) * 1e-6, b_rates.iter().cloned().fold(0.0, f64::max) * 1e-6);
            });
            Ok(())
        }
        BenchCommand::Estimate {
            scene: sargs,
            photons,
            reference,
            overlaps,
            csv,
        } => {
            use glimpse::components::EstimateMethod;
            if let Some(d) = overlaps.iter().find(|d| !(**d > 0.0 && **d <= 1.0)) {
                bail!("--overlaps: every D must be in (0, 1] (got {d})");
            }
            let scene = load_scene(&sargs)?;
            let (w, h) = resolution(&sargs, &scene);
            let settings = photons.settings(&scene, 0).map_err(anyhow::Error::msg)?;
            let reference_image = glimpse::image::read_exr(&reference)
                .with_context(|| format!("cannot read the reference {}", reference.display()))?;
            if (reference_image.width, reference_image.height) != (w as usize, h as usize) {
                bail!(
                    "{}: the reference is {}×{}, the estimate {w}×{h}: pass --resolution {}x{}",
                    reference.display(),
                    reference_image.width,
                    reference_image.height,
                    reference_image.width,
                    reference_image.height
                );
            }
            let lpt = Arc::new(glimpse::lpt::LptSet::thesis_default());
            let names: Vec<String> = lpt.types().iter().map(|t| t.name.clone()).collect();
            let pool = thread_pool(sargs.threads)?;
            let run = |method| {
                let job = analysis_job(&scene, (w, h), settings, lpt.clone(), method, 0);
                pool.install(|| glimpse::pipeline::analyse(job))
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
            println!("| type | share of the image | reference mean | estimate mean | error |");
            println!("|------|-------------------:|---------------:|--------------:|------:|");
            for a in &acc {
                let err = a
                    .error()
                    .map_or("—".into(), |e| format!("{:+.1}%", 100.0 * e));
                let mark = if a.share >= 0.05 { "" } else { " (< 5%)" };
                println!(
                    "| {} | {:.1}%{mark} | {:.5} | {:.5} | {err} |",
                    a.name,
                    100.0 * a.share,
                    a.reference,
                    a.estimate
                );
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
            for &d in &overlaps {
                let a = run(EstimateMethod::Adaptive(glimpse::adaptive::GridParams {
                    threshold: d,
                    ..Default::default()
                }))?;
                let l1 = bench::relative_l1(&a.estimate, &full.estimate, names.len());
                let fraction = a.estimate.iter().filter(|e| e.estimated).count() as f64
                    / a.estimate.len().max(1) as f64;
                // The worst type among those carrying ≥ 5% of the image.
                let worst = acc
                    .iter()
                    .enumerate()
                    .filter(|(_, t)| t.share >= 0.05)
                    .map(|(t, ty)| (l1[t], &ty.name))
                    .max_by(|a, b| a.0.total_cmp(&b.0));
                let a_ref = bench::reference_l1(&names, &a.estimate, &reference_image)?;
                println!(
                    "| adaptive D = {d:.2} | {:.1}% | {:.3} | {:.2}% | {} | {:.2}% |",
                    100.0 * fraction,
                    a.elapsed.as_secs_f64(),
                    100.0 * l1[names.len()],
                    worst.map_or("—".into(), |(e, n)| format!("{n} {:.2}%", 100.0 * e)),
                    100.0 * a_ref
                );
                rows += &format!(
                    "{},{},{},adaptive,{d},{:.6},{fraction:.6},{:.6e},{a_ref:.6e}\n",
                    scene.name,
                    settings.photons,
                    settings.k,
                    a.elapsed.as_secs_f64(),
                    l1[names.len()]
                );
            }
            if let Some(path) = &csv {
                glimpse::image::write_atomically(path, |tmp| {
                    std::fs::write(tmp, &rows)
                        .with_context(|| format!("cannot write {}", path.display()))
                })?;
            }
            Ok(())
        }
        BenchCommand::Photons {
            scene: sargs,
            photons,
            estimate,
            overlap,
            repeats,
        } => {
            if !(overlap > 0.0 && overlap <= 1.0) {
                bail!("--overlap must be in (0, 1] (got {overlap})");
            }
            let scene = load_scene(&sargs)?;
            let (w, h) = resolution(&sargs, &scene);
            let settings = photons.settings(&scene, 0).map_err(anyhow::Error::msg)?;
            let pool = thread_pool(sargs.threads)?;
            let data = glimpse::pipeline::prepare_scene(scene.clone());
            let lpt = glimpse::lpt::LptSet::thesis_default();
            let camera = RasterCamera::new(&scene.camera, w, h);
            let (mut shoot, mut est) = (Vec::new(), Vec::new());
            let mut counts = (0, 0, 0);
            let mut fraction = 1.0;
            pool.install(|| {
                for _ in 0..repeats.max(1) {
                    let t0 = Instant::now();
                    let map = glimpse::photon::PhotonContext {
                        scene: &data.scene,
                        accel: &data.accel,
                        lights: &data.lights,
                        lpt: &lpt,
                    }
                    .shoot(&glimpse::photon::PhotonParams::new(settings.photons, 0));
                    shoot.push(t0.elapsed().as_secs_f64());
                    counts = (map.paths, map.len(), map.searchable.len());
                    let ctx = glimpse::estimate::EstimateContext {
                        scene: &data.scene,
                        accel: &data.accel,
                        lights: &data.lights,
                        camera: &camera,
                        map: &map,
                        lpt: &lpt,
                        k: settings.k,
                        radius: settings.radius,
                        seed: 0,
                    };
                    let t0 = Instant::now();
                    // What the estimate systems run (without storing into the pixels).
                    match estimate {
                        glimpse::cli::EstimateKind::Full => {
                            std::hint::black_box(ctx.estimate_image());
                        }
                        glimpse::cli::EstimateKind::Adaptive => {
                            let params = glimpse::adaptive::GridParams {
                                threshold: overlap,
                                ..Default::default()
                            };
                            let grid =
                                glimpse::adaptive::adaptive_estimate(w, h, &params, |x, y, s| {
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
        BenchCommand::Pt {
            scene: sargs,
            spp,
            max_depth,
            repeats,
        } => {
            let scene = load_scene(&sargs)?;
            let (w, h) = resolution(&sargs, &scene);
            let pool = thread_pool(sargs.threads)?;
            let mut rates = Vec::new();
            for _ in 0..repeats.max(1) {
                let job = RenderJob::in_memory(scene.clone(), w, h, spp, max_depth, 0);
                let out = pool.install(|| render(job))?;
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
    }
}

/// At most this many component ids per status in the run summary.
const SUMMARY_IDS: usize = 24;

/// The run summary's component lines: counts per status, then per status the component ids
/// (those not rendered last), so a reader sees which components finished.
fn component_summary(
    components: &[(
        u32,
        usize,
        usize,
        Option<glimpse::systems::components::Rendered>,
    )],
    budget: bool,
) -> Vec<String> {
    let limit = if budget {
        "out of its budget share"
    } else {
        "cut by --time"
    };
    use glimpse::incremental::ComponentStatus;
    use glimpse::systems::components::Renderer;
    let mut by: std::collections::BTreeMap<(ComponentStatus, Renderer, bool), Vec<u32>> =
        Default::default();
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
    let list = |ids: &[u32]| {
        let mut s: Vec<String> = ids.iter().take(SUMMARY_IDS).map(u32::to_string).collect();
        if ids.len() > SUMMARY_IDS {
            s.push(format!("… (+{})", ids.len() - SUMMARY_IDS));
        }
        s.join(" ")
    };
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
        out.push(format!("  {s}{}{note}: {}", r.tag(), list(ids)));
    }
    if !missing.is_empty() {
        out.push(format!(
            "  not rendered (shown as the approximation): {}",
            list(&missing)
        ));
    }
    out
}
