//! The pipeline is the architecture: one chain of system sets, assembled here, run as bevy_ecs
//! schedules over a `World` whose entities are the image's pixels.
//!
//! * `Startup` (once): [`PipelineSystems::Prepare`] spawns the pixel entities; when the run
//!   needs the photon map, [`PipelineSystems::ShootPhotons`] shoots it and
//!   [`PipelineSystems::Estimate`] computes the per-pixel light-path-type estimate.
//! * `Pass` (repeated until a stop condition): [`PipelineSystems::Render`] adds samples,
//!   [`PipelineSystems::Output`] writes the intermediates that are due.
//! * `Finish` (once): write the final image and its row of the log (created, with its header,
//!   when the pipeline is; every written image appends its row).
//!
//! The analysis stages of the method (photon shooting, estimation, segmentation, …) join this
//! chain as their own sets.

use std::{path::PathBuf, sync::Arc, time::Duration};

use anyhow::{Result, bail};
use bevy_ecs::prelude::*;
use glam::Vec3;

pub use crate::model::stages::{
    Finish, OutputErrors, Pass, PipelineSystems, Startup, configure_stages,
};

use crate::{
    analysis::estimate::LptEstimate,
    analysis::lpt::LptSet,
    model::progress::{PassReport as ProgressReport, ProgressEvent, ProgressSink},
    model::*,
    render::accel::Accel,
    render::camera::RasterCamera,
    render::lights::Lights,
    scene::Scene,
    systems,
};

/// The three schedules of a render.
pub struct Schedules {
    pub startup: Schedule,
    pub pass: Schedule,
    pub finish: Schedule,
}

/// Assembles the pipeline; `write_outputs` false leaves out the writing systems (tests),
/// `live_view` adds the systems that stream the images to tev (`--tev`).
pub fn build_schedules(write_outputs: bool, live_view: bool) -> Schedules {
    let mut startup = Schedule::new(Startup);
    let mut pass = Schedule::new(Pass);
    let mut finish = Schedule::new(Finish);
    for s in [&mut startup, &mut pass, &mut finish] {
        configure_stages(s);
    }
    // The analysis runs once, in the startup schedule (its systems run only when the run has
    // `PhotonSettings`); so do the incremental methods' components, approximations, first
    // priorities and step 0.
    startup.add_systems(systems::pixels::spawn_pixels.in_set(PipelineSystems::Prepare));
    systems::photon_shooting::add_systems(&mut startup);
    systems::estimation::add_systems(&mut startup);
    systems::segmentation::add_systems(&mut startup);
    systems::segmenters::add_systems(&mut startup);
    systems::components::add_systems(&mut startup);
    systems::approximation::add_systems(&mut startup);
    systems::priorities::add_systems(&mut startup, &mut pass);
    systems::composite::add_systems(&mut startup);
    // Every stage of the startup schedule is announced to the job's progress sink as it begins.
    systems::progress::add_startup_systems(&mut startup);

    // Every pass: samples (pt) or one component (incremental), then the composed image.
    systems::path_tracing::add_systems(&mut pass);
    systems::component_render::add_systems(&mut pass);
    systems::composite::add_systems(&mut pass);

    // The end: light tracing (pt's split), the seam, the final image.
    systems::light_tracing::add_systems(&mut finish);
    systems::composite::add_finish_systems(&mut finish);

    if write_outputs {
        systems::step_output::add_step_systems(&mut startup);
        systems::output::add_systems(&mut pass);
        systems::step_output::add_step_systems(&mut pass);
        // The final image's log row goes through the writer, behind the intermediates' rows.
        finish.add_systems(
            systems::output::write_final
                .before(systems::writer::flush_writer)
                .in_set(PipelineSystems::Output),
        );
        systems::step_output::add_finish_systems(&mut finish);
        systems::writer::add_finish_systems(&mut finish);
    }
    if live_view {
        systems::live_view::add_startup_systems(&mut startup);
        systems::live_view::add_pass_systems(&mut pass);
        systems::live_view::add_finish_systems(&mut finish);
    }
    Schedules {
        startup,
        pass,
        finish,
    }
}

/// `(system name, stage name)` for every system of an initialised schedule, for the timing table.
pub fn stage_map(schedule: &Schedule) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let Ok(systems) = schedule.systems() else {
        return out;
    };
    let systems: Vec<_> = systems.map(|(k, s)| (k, s.name().to_string())).collect();
    for set in PipelineSystems::ALL {
        if let Ok(keys) = schedule.graph().systems_in_set(set.intern()) {
            for (k, name) in &systems {
                if keys.contains(k) {
                    out.push((name.clone(), format!("{set:?}")));
                }
            }
        }
    }
    out
}

/// A render to run.
pub struct RenderJob {
    pub scene: Arc<Scene>,
    pub width: u32,
    pub height: u32,
    pub settings: RenderSettings,
    /// Final EXR path; `None` writes nothing (the image is returned).
    pub output: Option<PathBuf>,
    /// Write intermediate images (only with `output`).
    pub intermediates: bool,
    pub interrupt: Interrupt,
    /// Told when the clock starts, each stage of the analysis, the components formed, each
    /// component as it starts rendering and every pass ([`ProgressEvent`]): progress bars.
    pub progress: Option<ProgressSink>,
    /// Classify the path tracer's contributions by these light path types (per-type layers
    /// `lpt.<name>.R/G/B`); `None` renders only the beauty image.
    pub lpt: Option<Arc<LptSet>>,
    /// Shoot photons (and estimate per pixel) before rendering; the light path types are
    /// `lpt`'s, else the thesis's default set.
    pub photons: Option<PhotonSettings>,
    /// How the estimate is computed (with `photons`).
    pub estimate: EstimateMethod,
    /// Settings of an incremental method (`settings.method` is one); `None` takes the
    /// preset's defaults.
    pub incremental: Option<crate::systems::components::IncrementalSettings>,
    /// How each light path type's photon segmentation is computed (with `photons`).
    pub segmenter: crate::segment::Segmenter,
    /// Measure every written image against this reference (the log's `relmse,flip`).
    pub reference: Option<crate::evaluation::measure::ReferenceImage>,
    /// A `glimpse reference` run: the final EXR gets the reference attributes.
    pub reference_run: bool,
    /// Light trace the split's paths ([`crate::render::lighttrace`]: a light, then a specular hit)
    /// after the path tracer's last pass and add them; the path tracer leaves those of area
    /// lights to it (`glimpse reference`; with `--method pt` only).
    pub light_trace: Option<crate::systems::light_tracing::LightTraceSettings>,
    /// Stream every intermediate image to the tev viewer at this `HOST:PORT` (`--tev`); the
    /// images written are the same without it.
    pub tev: Option<String>,
    /// How the PNGs show the radiance (`--exposure`, `--tone-map`); the EXRs stay linear.
    pub display: crate::image::Display,
}

impl RenderJob {
    /// A path-tracing job with no files, no per-type output and no photons.
    pub fn new(scene: Arc<Scene>, width: u32, height: u32, settings: RenderSettings) -> Self {
        Self {
            scene,
            width,
            height,
            settings,
            output: None,
            intermediates: false,
            interrupt: Interrupt::default(),
            progress: None,
            lpt: None,
            photons: None,
            estimate: EstimateMethod::Full,
            incremental: None,
            segmenter: Default::default(),
            reference: None,
            reference_run: false,
            light_trace: None,
            tev: None,
            display: Default::default(),
        }
    }

    /// A progressive path-tracing job that writes no files (benchmarks, tests).
    pub fn in_memory(
        scene: Arc<Scene>,
        width: u32,
        height: u32,
        spp: u32,
        max_depth: i32,
        seed: u64,
    ) -> Self {
        Self::new(
            scene,
            width,
            height,
            RenderSettings {
                path: crate::render::integrator::PathParams {
                    max_depth,
                    ..Default::default()
                },
                ..RenderSettings::new(Method::Pt, spp, seed)
            },
        )
    }
}

/// What a finished render produced.
pub struct RenderOutcome {
    pub width: u32,
    pub height: u32,
    pub image: Vec<Vec3>,
    /// Variance of each pixel's mean luminance.
    pub variance: Vec<f32>,
    pub spp: u32,
    pub passes: u32,
    pub elapsed: Duration,
    pub stop: StopReason,
    pub counters: RenderCounters,
    /// `(system, stage)` pairs of the schedules, for the timing table.
    pub stages: Vec<(String, String)>,
    pub intermediates: u32,
    /// What writing the intermediates cost, when they were written.
    pub writer: Option<systems::writer::WriterReport>,
    /// Per-type mean images `(type name, pixels)` when the job classified by light path type.
    pub lpt_layers: Vec<(String, Vec<Vec3>)>,
    /// The per-pixel estimate (row-major) when the job shot photons.
    pub estimate: Option<Vec<LptEstimate>>,
    /// Photon map statistics when the job shot photons: (paths, stored, D/G stored).
    pub photon_counts: Option<(u64, usize, usize)>,
    /// Incremental methods: every component as (id, type, pixels, how it was rendered).
    pub components: Vec<(u32, usize, usize, Option<systems::components::Rendered>)>,
    /// Incremental methods: the seam between rendered and approximated parts of the final
    /// composite with the run's blur, then with the other of masked / seam-free on the same
    /// rendered parts (empty without such a border; the second is left out with `--blur none`).
    pub seams: Vec<crate::method::incremental::SeamStep>,
    /// The light-traced part (the split's paths: a light, then a specular hit) when the job
    /// light traced:
    /// already added to `image`, `variance` and `lpt_layers`.
    pub light: Option<crate::render::lighttrace::LightImage>,
    /// The gathered part (point-light paths `L S … [DG] S+ E`, [`crate::render::gather`]) when
    /// the job gathered: already added to `image`, `variance` and `lpt_layers`.
    pub gathered: Option<crate::render::lighttrace::LightImage>,
    /// With a `--reference` that marks a shadow or a caustic: when each (and both) became
    /// visible for good ([`crate::evaluation::features`]).
    pub visible: Option<[crate::evaluation::features::Visible; 3]>,
}

/// Builds the scene's BVH and light distribution (spans named for the timing table).
pub fn prepare_scene(scene: Arc<Scene>) -> SceneData {
    let accel = {
        let _s = tracing::info_span!("build_bvh", stage = "Prepare").entered();
        Arc::new(Accel::build(&scene))
    };
    let lights = {
        let _s = tracing::info_span!("build_lights", stage = "Prepare").entered();
        Arc::new(Lights::new(&scene))
    };
    SceneData {
        scene,
        accel,
        lights,
    }
}

/// The world of a job: its resources, before any schedule ran.
fn build_world(job: &RenderJob) -> World {
    let data = prepare_scene(job.scene.clone());
    let mut world = World::new();
    let camera = RasterCamera::new(&job.scene.camera, job.width, job.height);
    world.insert_resource(Film {
        width: job.width,
        height: job.height,
        camera,
    });
    world.insert_resource(data);
    let mut settings = job.settings.clone();
    if job.light_trace.is_some() && matches!(settings.method, Method::Pt) {
        // With a light-traced part, the path tracer leaves it the split's paths.
        settings.path.caustics_by_light = true;
    }
    world.insert_resource(settings);
    world.insert_resource(job.interrupt.clone());
    world.insert_resource(RenderCounters::default());
    if let Some(lpt) = &job.lpt {
        world.insert_resource(LptTypes(lpt.clone()));
        world.insert_resource(LptOutput);
    }
    // The incremental methods need the analysis: photons with the scene's defaults unless
    // given, and the adaptive grid exactly for `+ab`.
    let (photons, estimate) = match job.settings.method {
        Method::Pt => (job.photons, job.estimate),
        Method::Incremental(preset) => {
            let photons = job
                .photons
                .unwrap_or_else(|| PhotonSettings::for_scene(&job.scene, job.settings.seed));
            let estimate = match (preset.adaptive, job.estimate) {
                (false, _) => EstimateMethod::Full,
                (true, EstimateMethod::Adaptive(g)) => EstimateMethod::Adaptive(g),
                (true, EstimateMethod::Full) => EstimateMethod::Adaptive(Default::default()),
            };
            world.insert_resource(job.incremental.clone().unwrap_or_else(|| {
                crate::systems::components::IncrementalSettings::for_preset(preset.kind)
            }));
            // The render stage's shared light tracing and the contact sheets' thumbnails.
            world.insert_resource(systems::component_render::SharedLightTracing::default());
            world.insert_resource(systems::component_render::SharedGather::default());
            world.insert_resource(systems::step_output::Thumbnails::default());
            // Incremental rendering shows approximations, not the path tracer's per-type sums:
            // its per-type layers are the composite's.
            if world.remove_resource::<LptOutput>().is_some() {
                world.insert_resource(CompositeLptOutput);
            }
            (Some(photons), estimate)
        }
    };
    if let Some(photons) = photons {
        if job.lpt.is_none() {
            world.insert_resource(LptTypes(Arc::new(LptSet::thesis_default())));
        }
        world.insert_resource(photons);
        world.insert_resource(estimate);
        world.insert_resource(SegmentSettings(job.segmenter));
    }
    world.insert_resource(OutputErrors::default());
    if let Some(r) = &job.reference {
        world.insert_resource(r.clone());
    }
    if job.reference_run {
        world.insert_resource(crate::evaluation::measure::ReferenceRun);
    }
    if let (Some(lt), Method::Pt) = (job.light_trace, job.settings.method) {
        world.insert_resource(lt);
        world.insert_resource(systems::light_tracing::LightTraced::default());
        world.insert_resource(systems::light_tracing::Gathered::default());
    }
    if let Some(sink) = &job.progress {
        world.insert_resource(sink.clone());
    }
    if let Some(address) = &job.tev {
        world.insert_resource(systems::live_view::LiveView::new(
            address,
            &job.scene.name,
            &job.settings.method.name(),
            job.settings.method.is_incremental(),
        ));
    }
    let write = job.output.is_some();
    world.insert_resource(OutputPlan {
        display: job.display,
        ..OutputPlan::new(
            job.output.clone().unwrap_or_default(),
            job.settings.every,
            write && job.intermediates,
        )
    });
    if write && job.intermediates {
        world.insert_resource(systems::writer::ImageWriter::spawn());
    }

    world
}

/// What the analysis (photons, estimate, segmentation) produced, without rendering.
pub struct Analysis {
    pub width: u32,
    pub height: u32,
    pub lpt: Arc<LptSet>,
    /// Per-pixel estimate, row-major.
    pub estimate: Vec<LptEstimate>,
    /// Object of each pixel's primary hit, row-major.
    pub objects: Vec<Option<u32>>,
    /// Geometric segments.
    pub segments: Vec<Segment>,
    /// Photon segments of every light path type, by type, then by first pixel.
    pub lpt_segments: Vec<LptSegment>,
    /// (photon paths, stored photons, stored D/G photons).
    pub photon_counts: (u64, usize, usize),
    /// `(system, stage)` pairs of the startup schedule, for the timing table.
    pub stages: Vec<(String, String)>,
    pub elapsed: Duration,
}

/// Runs only the analysis stages of `job` (which must have `photons`): photon shooting, the
/// per-pixel estimate, the geometric segmentation and the photon segmentation of each type.
pub fn analyse(job: RenderJob) -> Result<Analysis> {
    if job.width == 0 || job.height == 0 {
        bail!(
            "the resolution must be at least 1×1 (got {}×{})",
            job.width,
            job.height
        );
    }
    if job.photons.is_none() {
        bail!("the analysis needs photon settings");
    }
    let t0 = std::time::Instant::now();
    let mut world = build_world(&job);
    if let Some(sink) = &job.progress {
        sink.send(&ProgressEvent::Clock {
            started: std::time::Instant::now(),
        });
    }
    // The types classify the estimate; no path tracing follows, so no per-type sample sums.
    world.remove_resource::<LptOutput>();
    let mut schedules = build_schedules(false, false);
    schedules.startup.run(&mut world);
    let film = world.resource::<Film>().clone();
    let lpt = world.resource::<LptTypes>().0.clone();
    let mut q = world.query::<(&Pixel, &LptEstimate)>();
    let estimate = systems::pixels::gather(&film, q.iter(&world).map(|(p, e)| (*p, e.clone())));
    let mut q = world.query::<(&Pixel, &PrimaryObject)>();
    let objects = systems::pixels::gather(&film, q.iter(&world).map(|(p, o)| (*p, o.0)));
    let mut q = world.query::<&Segment>();
    let mut segments: Vec<Segment> = q.iter(&world).cloned().collect();
    segments.sort_by_key(|s| s.object);
    let mut q = world.query::<&LptSegment>();
    let mut lpt_segments: Vec<LptSegment> = q.iter(&world).cloned().collect();
    lpt_segments.sort_by_key(|s| (s.lpt, s.pixels.first().copied()));
    let map = world.resource::<crate::analysis::photon::PhotonMap>();
    Ok(Analysis {
        width: film.width,
        height: film.height,
        lpt,
        estimate,
        objects,
        segments,
        lpt_segments,
        photon_counts: (map.paths, map.len(), map.searchable.len()),
        stages: stage_map(&schedules.startup),
        elapsed: t0.elapsed(),
    })
}

/// Runs a render to completion: startup, passes until a stop condition, finish.
pub fn render(job: RenderJob) -> Result<RenderOutcome> {
    Pipeline::new(job)?.run()
}

/// A render, schedule by schedule: the world and the three schedules of a job, to run with
/// [`run`](Self::run), or step by step to look at the world in between (the stage snapshot
/// tests). A system of one's own joins the method by adding it to a schedule in its stage's
/// set before the run, e.g.
/// `pipeline.schedules.startup.add_systems(my_priority.in_set(PipelineSystems::Prioritise))`.
pub struct Pipeline {
    pub world: World,
    pub schedules: Schedules,
    incremental: bool,
    progress: Option<ProgressSink>,
    stopped: bool,
}

impl Pipeline {
    /// Checks the job and builds its world and schedules; nothing runs yet.
    pub fn new(mut job: RenderJob) -> Result<Self> {
        check_job(&job)?;
        let mut world = build_world(&job);
        // The log exists from the start, its header only; every image adds its row.
        if job.output.is_some() {
            let path = world.resource::<OutputPlan>().sibling("csv");
            world.insert_resource(systems::csv_log::CsvLog::create(&path)?);
        }
        let schedules = build_schedules(job.output.is_some(), job.tev.is_some());
        Ok(Self {
            world,
            schedules,
            incremental: job.settings.method.is_incremental(),
            progress: job.progress.take(),
            stopped: false,
        })
    }

    /// The startup schedule: scene preparation, the analysis, the components and step 0.
    pub fn run_startup(&mut self) -> Result<()> {
        // The clock starts once the scene is ready: render time excludes loading and BVH
        // build; for the incremental methods it includes the analysis (their cumulative time).
        if self.incremental {
            self.start_clock();
        }
        self.schedules.startup.run(&mut self.world);
        if !self.incremental {
            self.start_clock();
        }
        check_output_errors(&mut self.world)
    }

    /// Starts the run's clock ([`Progress`]) and tells the progress sink.
    fn start_clock(&mut self) {
        let progress = Progress::new();
        if let Some(sink) = &self.progress {
            sink.send(&ProgressEvent::Clock {
                started: progress.started,
            });
        }
        self.world.insert_resource(progress);
    }

    /// One pass; `true` once a stop condition holds.
    pub fn run_pass(&mut self) -> Result<bool> {
        self.schedules.pass.run(&mut self.world);
        check_output_errors(&mut self.world)?;
        let progress = self.world.resource::<Progress>();
        self.stopped = progress.stop.is_some();
        if let Some(sink) = &self.progress {
            sink.send(&ProgressEvent::Pass(pass_report(progress)));
        }
        Ok(self.stopped)
    }

    /// The finish schedule: light tracing, the seam, the final image and its files.
    pub fn run_finish(&mut self) -> Result<()> {
        self.schedules.finish.run(&mut self.world);
        check_output_errors(&mut self.world)
    }

    /// Startup, passes until a stop condition, finish; what the render produced.
    pub fn run(mut self) -> Result<RenderOutcome> {
        self.run_startup()?;
        while !self.run_pass()? {}
        self.run_finish()?;
        Ok(self.outcome())
    }

    /// What the render produced (after [`run_finish`](Self::run_finish)).
    pub fn outcome(mut self) -> RenderOutcome {
        let mut stages = stage_map(&self.schedules.startup);
        stages.extend(stage_map(&self.schedules.pass));
        stages.extend(stage_map(&self.schedules.finish));
        outcome(&mut self.world, stages)
    }
}

/// The run's progress after a pass.
fn pass_report(progress: &Progress) -> ProgressReport {
    ProgressReport {
        pass: progress.pass,
        spp: progress.spp_done,
        elapsed: progress.elapsed(),
        excluded: progress.excluded,
        stop: progress.stop,
    }
}

/// The job's parameters that no schedule can run with.
fn check_job(job: &RenderJob) -> Result<()> {
    if job.width == 0 || job.height == 0 {
        bail!(
            "the resolution must be at least 1×1 (got {}×{})",
            job.width,
            job.height
        );
    }
    if job.settings.spp == 0 {
        bail!("--spp must be at least 1");
    }
    if let Some(r) = &job.reference
        && (r.width, r.height) != (job.width as usize, job.height as usize)
    {
        bail!(
            "{}: the reference is {}×{} but the render is {}×{}; pass --resolution {}x{}",
            r.path.display(),
            r.width,
            r.height,
            job.width,
            job.height,
            r.width,
            r.height
        );
    }
    Ok(())
}

/// Reads a finished render's results off its world.
fn outcome(world: &mut World, stages: Vec<(String, String)>) -> RenderOutcome {
    let film = world.resource::<Film>().clone();
    let estimate = world
        .contains_resource::<crate::analysis::photon::PhotonMap>()
        .then(|| {
            let mut q = world.query::<(&Pixel, &LptEstimate)>();
            systems::pixels::gather(&film, q.iter(world).map(|(p, e)| (*p, e.clone())))
        });
    let photon_counts = world
        .get_resource::<crate::analysis::photon::PhotonMap>()
        .map(|m| (m.paths, m.len(), m.searchable.len()));
    let components = {
        let mut q = world.query::<(
            &systems::components::LightComponent,
            Option<&systems::components::Rendered>,
        )>();
        let mut v: Vec<_> = q
            .iter(world)
            .map(|(c, r)| (c.id, c.def.lpt, c.def.pixels.len(), r.copied()))
            .collect();
        v.sort_by_key(|c| c.0);
        v
    };
    let light = world
        .get_resource::<systems::light_tracing::LightTraced>()
        .and_then(|l| l.0.clone());
    let gathered = world
        .get_resource::<systems::light_tracing::Gathered>()
        .and_then(|l| l.0.clone());
    let seams = world
        .remove_resource::<systems::composite::Seams>()
        .unwrap_or_default()
        .0;
    let systems::composite::FinalImage {
        image,
        variance,
        lpt_layers,
    } = world
        .remove_resource::<systems::composite::FinalImage>()
        .expect("the finish schedule composes the final image");
    let progress = world.resource::<Progress>();
    let visible = world
        .get_resource::<crate::evaluation::measure::ReferenceImage>()
        .and_then(|_| visible(world.resource::<OutputPlan>()));
    RenderOutcome {
        light,
        gathered,
        visible,
        width: film.width,
        height: film.height,
        image,
        variance,
        components,
        seams,
        spp: progress.spp_done,
        passes: progress.pass,
        elapsed: progress.elapsed(),
        stop: progress.stop.unwrap_or(StopReason::SampleCount),
        counters: world.resource::<RenderCounters>().clone(),
        stages,
        intermediates: world.resource::<OutputPlan>().step,
        writer: world
            .get_resource::<systems::writer::WriterReport>()
            .copied(),
        lpt_layers,
        estimate,
        photon_counts,
    }
}

/// When the shadow and the caustic become visible for good ([`crate::evaluation::features`]),
/// from the logged images and the final one; `None` when the reference marks neither.
fn visible(plan: &OutputPlan) -> Option<[crate::evaluation::features::Visible; 3]> {
    let mut seconds: Vec<f64> = plan.log.iter().map(|r| r.seconds).collect();
    seconds.push(plan.final_row.0);
    let column = |f: usize| -> Vec<Option<f64>> {
        plan.log
            .iter()
            .map(|r| r.error.features[f])
            .chain([plan.final_row.1.features[f]])
            .collect()
    };
    let (shadow, caustic) = (column(0), column(1));
    let v = crate::evaluation::features::visible_times(&seconds, [&shadow, &caustic]);
    (v[2] != crate::evaluation::features::Visible::Absent).then_some(v)
}

fn check_output_errors(world: &mut World) -> Result<()> {
    let mut errors = world.resource_mut::<OutputErrors>();
    if let Some(e) = errors.0.drain(..).next() {
        bail!("{e}");
    }
    Ok(())
}
