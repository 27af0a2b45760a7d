//! The pipeline is the architecture: one chain of system sets, assembled here, run as bevy_ecs
//! schedules over a `World` whose entities are the image's pixels.
//!
//! * `Startup` (once): spawn the pixel entities.
//! * `Pass` (repeated until a stop condition): [`PipelineSystems::Render`] adds samples,
//!   [`PipelineSystems::Output`] writes the intermediates that are due.
//! * `Finish` (once): write the final image and the log.
//!
//! The analysis stages of the method (photon shooting, estimation, segmentation, …) join this
//! chain as their own sets.

use std::{path::PathBuf, sync::Arc, time::Duration};

use anyhow::{Result, bail};
use bevy_ecs::{prelude::*, schedule::ScheduleLabel};
use glam::Vec3;

use crate::{
    accel::Accel, camera::RasterCamera, components::*, lights::Lights, scene::Scene, systems,
};

/// The stages of one pass, in order. Set enums end in `Systems` (bevy's convention).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PipelineSystems {
    /// Creates the per-pixel entities.
    Prepare,
    /// Adds samples to pixels.
    Render,
    /// Writes images and logs.
    Output,
}

impl PipelineSystems {
    pub const ALL: [PipelineSystems; 3] = [
        PipelineSystems::Prepare,
        PipelineSystems::Render,
        PipelineSystems::Output,
    ];
}

#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Startup;
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Pass;
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Finish;

/// Errors raised inside output systems, reported by the driver after the schedule ran.
#[derive(Resource, Default, Debug)]
pub struct OutputErrors(pub Vec<String>);

/// The three schedules of a render.
pub struct Schedules {
    pub startup: Schedule,
    pub pass: Schedule,
    pub finish: Schedule,
}

/// Assembles the pipeline; `write_outputs` false leaves out the writing systems (tests).
pub fn build_schedules(write_outputs: bool) -> Schedules {
    let mut startup = Schedule::new(Startup);
    startup.add_systems(systems::pixels::spawn_pixels.in_set(PipelineSystems::Prepare));

    let mut pass = Schedule::new(Pass);
    pass.configure_sets(
        (
            PipelineSystems::Prepare,
            PipelineSystems::Render,
            PipelineSystems::Output,
        )
            .chain(),
    );
    systems::path_tracing::add_systems(&mut pass);
    if write_outputs {
        systems::output::add_systems(&mut pass);
    }

    let mut finish = Schedule::new(Finish);
    if write_outputs {
        finish.add_systems(systems::output::write_final.in_set(PipelineSystems::Output));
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

/// Called after every pass with (spp done, target spp, elapsed): progress bars.
pub type PassCallback = Box<dyn FnMut(u32, u32, Duration) + Send>;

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
    /// Called after every pass with (spp done, target spp, elapsed).
    pub on_pass: Option<PassCallback>,
}

impl RenderJob {
    /// A progressive path-tracing job that writes no files (benchmarks, tests).
    pub fn in_memory(
        scene: Arc<Scene>,
        width: u32,
        height: u32,
        spp: u32,
        max_depth: i32,
        seed: u64,
    ) -> Self {
        Self {
            scene,
            width,
            height,
            settings: RenderSettings {
                method: Method::Pt,
                spp,
                time_limit: None,
                every: None,
                seed,
                path: crate::integrator::PathParams {
                    max_depth,
                    ..Default::default()
                },
            },
            output: None,
            intermediates: false,
            interrupt: Interrupt::default(),
            on_pass: None,
        }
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

/// Runs a render to completion: startup, passes until a stop condition, finish.
pub fn render(mut job: RenderJob) -> Result<RenderOutcome> {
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
    let data = prepare_scene(job.scene.clone());
    let mut world = World::new();
    let camera = RasterCamera::new(&job.scene.camera, job.width, job.height);
    world.insert_resource(Film {
        width: job.width,
        height: job.height,
        camera,
    });
    world.insert_resource(data);
    world.insert_resource(job.settings.clone());
    world.insert_resource(job.interrupt.clone());
    world.insert_resource(RenderCounters::default());
    world.insert_resource(OutputErrors::default());
    let write = job.output.is_some();
    world.insert_resource(OutputPlan::new(
        job.output.clone().unwrap_or_default(),
        job.settings.every,
        write && job.intermediates,
    ));

    let mut schedules = build_schedules(write);
    schedules.startup.run(&mut world);
    // The clock starts once the scene is ready: render time excludes loading and BVH build.
    world.insert_resource(Progress::new());
    loop {
        schedules.pass.run(&mut world);
        check_output_errors(&mut world)?;
        let p = world.resource::<Progress>();
        let (spp, elapsed, stop) = (p.spp_done, p.elapsed(), p.stop);
        if let Some(cb) = job.on_pass.as_mut() {
            cb(spp, job.settings.spp, elapsed);
        }
        if stop.is_some() {
            break;
        }
    }
    schedules.finish.run(&mut world);
    check_output_errors(&mut world)?;

    let mut stages = stage_map(&schedules.startup);
    stages.extend(stage_map(&schedules.pass));
    stages.extend(stage_map(&schedules.finish));

    let film = world.resource::<Film>().clone();
    let mut q = world.query::<(&Pixel, &SampleStats)>();
    let stats = systems::pixels::gather(&film, q.iter(&world).map(|(p, s)| (*p, *s)));
    let progress = world.resource::<Progress>();
    Ok(RenderOutcome {
        width: film.width,
        height: film.height,
        image: stats.iter().map(SampleStats::mean).collect(),
        variance: stats.iter().map(SampleStats::variance_of_mean).collect(),
        spp: progress.spp_done,
        passes: progress.pass,
        elapsed: progress.elapsed(),
        stop: progress.stop.unwrap_or(StopReason::SampleCount),
        counters: world.resource::<RenderCounters>().clone(),
        stages,
        intermediates: world.resource::<OutputPlan>().step,
    })
}

fn check_output_errors(world: &mut World) -> Result<()> {
    let mut errors = world.resource_mut::<OutputErrors>();
    if let Some(e) = errors.0.drain(..).next() {
        bail!("{e}");
    }
    Ok(())
}
