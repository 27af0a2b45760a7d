//! Progressive path tracing (`--method pt`): every pass adds samples to every pixel.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::{
    model::stages::PipelineSystems,
    model::{
        Film, Interrupt, LptStats, LptTypes, OutputPlan, Pixel, Progress, RenderCounters,
        RenderSettings, SceneData, StopReason,
    },
    render::integrator::RenderContext,
    render::integrator::SampleStats,
};

/// Aim for about this many samples per pass: small images get several spp per pass so the
/// per-pass overhead stays negligible; large ones one spp, so stops are prompt.
const SAMPLES_PER_PASS: u32 = 1 << 18;

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        (plan_pass, trace_pass, advance_progress)
            .chain()
            .run_if(method_is_pt)
            .in_set(PipelineSystems::Render),
    );
}

/// Run condition: the job renders progressively (`--method pt`).
pub fn method_is_pt(settings: Res<RenderSettings>) -> bool {
    settings.method == crate::model::Method::Pt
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
    lpt: Option<Res<LptTypes>>,
    mut pixels: Query<(&Pixel, &mut SampleStats, Option<&mut LptStats>)>,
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
    let lpt = lpt.as_ref().map(|l| &*l.0);
    let mut items: Vec<_> = pixels.iter_mut().collect();
    let invalid: u64 = items
        .par_chunks_mut(64)
        .map(|chunk| {
            let mut invalid = 0u64;
            let mut per_type = vec![glam::Vec3::ZERO; lpt.map_or(0, |l| l.len())];
            for (p, stats, lpt_stats) in chunk.iter_mut() {
                let before = stats.invalid;
                match (lpt, lpt_stats.as_mut()) {
                    (Some(lpt), Some(lpt_stats)) => {
                        for s in first..first + n {
                            per_type.fill(glam::Vec3::ZERO);
                            let v = ctx.sample_pixel_lpt(p.x, p.y, s, seed, lpt, &mut per_type);
                            stats.add(v);
                            // Dropped samples are dropped from every type too.
                            if v.is_finite() {
                                lpt_stats.add(&per_type);
                            }
                        }
                    }
                    _ => {
                        for s in first..first + n {
                            stats.add(ctx.sample_pixel(p.x, p.y, s, seed));
                        }
                    }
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

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use bevy_ecs::system::RunSystemOnce;

    use super::*;
    use crate::model::Method;

    fn world(w: u32, h: u32, spp: u32, intermediates: bool) -> World {
        let mut world = World::new();
        let camera = crate::render::camera::RasterCamera::new(
            &crate::scene::Camera {
                name: "c".into(),
                world_from_camera: glam::Mat4::IDENTITY,
                yfov: 1.0,
                aspect_ratio: None,
            },
            w,
            h,
        );
        world.insert_resource(Film {
            width: w,
            height: h,
            camera,
        });
        world.insert_resource(RenderSettings::new(Method::Pt, spp, 0));
        world.insert_resource(OutputPlan::new(PathBuf::from("x.exr"), None, intermediates));
        world.insert_resource(Progress::new());
        world.insert_resource(Interrupt::default());
        world
    }

    /// Passes never step over a doubling sample count at which an intermediate is due, and never
    /// past the requested total.
    #[test]
    fn passes_stop_at_every_intermediate_and_at_the_total() {
        let mut w = world(4, 4, 100, true);
        let mut seen = Vec::new();
        loop {
            w.run_system_once(plan_pass).unwrap();
            w.run_system_once(advance_progress).unwrap();
            let spp = w.resource::<Progress>().spp_done;
            seen.push(spp);
            // What write_intermediate does to the plan once an image is written.
            let mut plan = w.resource_mut::<OutputPlan>();
            while plan.next_spp <= spp {
                plan.next_spp *= 2;
            }
            if w.resource::<Progress>().stop.is_some() {
                break;
            }
        }
        for p in [1, 2, 4, 8, 16, 32, 64] {
            assert!(seen.contains(&p), "no pass ended at {p} spp: {seen:?}");
        }
        assert_eq!(*seen.last().unwrap(), 100);
        assert_eq!(w.resource::<Progress>().stop, Some(StopReason::SampleCount));
    }

    /// Without intermediates a small image takes large passes (2^18 samples each).
    #[test]
    fn small_images_take_several_samples_per_pass() {
        let mut w = world(64, 64, 1000, false);
        w.run_system_once(plan_pass).unwrap();
        assert_eq!(w.resource::<Progress>().pass_spp, (1 << 18) / (64 * 64));
    }

    /// Ctrl-C (the interrupt flag) stops after the pass.
    #[test]
    fn interrupt_stops_after_the_pass() {
        let mut w = world(4, 4, 1_000_000, false);
        w.resource::<Interrupt>()
            .0
            .store(true, std::sync::atomic::Ordering::Relaxed);
        w.run_system_once(plan_pass).unwrap();
        w.run_system_once(advance_progress).unwrap();
        let p = w.resource::<Progress>();
        assert_eq!(p.stop, Some(StopReason::Interrupted));
        assert!(p.spp_done > 0);
    }
}
