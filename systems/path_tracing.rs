//! Progressive path tracing (`--method pt`): every pass adds samples to every pixel.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::{
    components::{
        Film, Interrupt, OutputPlan, Pixel, Progress, RenderCounters, RenderSettings, SampleStats,
        SceneData, StopReason,
    },
    integrator::RenderContext,
    pipeline::PipelineSystems,
};

/// Aim for about this many samples per pass: small images get several spp per pass so the
/// per-pass overhead stays negligible; large ones one spp, so stops are prompt.
const SAMPLES_PER_PASS: u32 = 1 << 18;

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        (plan_pass, trace_pass, advance_progress)
            .chain()
            .in_set(PipelineSystems::Render),
    );
}

/// Chooses how many samples per pixel this pass adds: never past the requested count, and never
/// past the next sample count at which an intermediate image is due.
pub fn plan_pass(
    film: Res<Film>,
    settings: Res<RenderSettings>,
    plan: Res<OutputPlan>,
    mut progress: ResMut<Progress>,
) {
    let mut n = (SAMPLES_PER_PASS / film.pixel_count().max(1) as u32).max(1);
    n = n.min(settings.spp.saturating_sub(progress.spp_done));
    if plan.intermediates && plan.next_time.is_none() && plan.next_spp > progress.spp_done {
        n = n.min(plan.next_spp - progress.spp_done);
    }
    progress.pass_spp = n;
}

/// Traces `pass_spp` samples for every pixel in parallel. Each sample's random numbers depend
/// only on (pixel, sample index, seed), and each pixel accumulates its samples in order, so the
/// image does not depend on the number of threads.
pub fn trace_pass(
    data: Res<SceneData>,
    film: Res<Film>,
    settings: Res<RenderSettings>,
    progress: Res<Progress>,
    mut counters: ResMut<RenderCounters>,
    mut pixels: Query<(&Pixel, &mut SampleStats)>,
) {
    let ctx = RenderContext {
        scene: &data.scene,
        accel: &data.accel,
        lights: &data.lights,
        camera: &film.camera,
        params: settings.path,
    };
    let first = progress.spp_done;
    let n = progress.pass_spp;
    let seed = settings.seed;
    let mut items: Vec<(&Pixel, Mut<SampleStats>)> = pixels.iter_mut().collect();
    let invalid: u64 = items
        .par_chunks_mut(64)
        .map(|chunk| {
            let mut invalid = 0u64;
            for (p, stats) in chunk.iter_mut() {
                let before = stats.invalid;
                for s in first..first + n {
                    stats.add(ctx.sample_pixel(p.x, p.y, s, seed));
                }
                invalid += (stats.invalid - before) as u64;
            }
            invalid
        })
        .sum();
    counters.samples += n as u64 * film.pixel_count() as u64;
    counters.invalid_samples += invalid;
}

/// Books the pass and decides whether to stop: sample count, time limit or Ctrl-C.
pub fn advance_progress(
    settings: Res<RenderSettings>,
    interrupt: Res<Interrupt>,
    mut progress: ResMut<Progress>,
) {
    progress.spp_done += progress.pass_spp;
    progress.pass += 1;
    progress.stop = if progress.spp_done >= settings.spp {
        Some(StopReason::SampleCount)
    } else if settings.time_limit.is_some_and(|t| progress.elapsed() >= t) {
        Some(StopReason::TimeLimit)
    } else if interrupt.is_set() {
        Some(StopReason::Interrupted)
    } else {
        None
    };
}
