//! The light-traced part of a reference (issue 5): after the path tracer's last pass, the paths
//! whose first hit after the light is specular ([`crate::render::lighttrace`]'s split: out of its reach
//! for point lights, left to the light tracer for area lights) are light
//! traced and added to the image, its variance and its `lpt` layers.

use bevy_ecs::prelude::*;

use crate::{
    analysis::lpt::LptSet,
    model::stages::PipelineSystems,
    model::{Film, Interrupt, LptTypes, Progress, RenderSettings, SceneData},
    render::lighttrace::{LightImage, LightTracer, Paths},
};

/// How much to light trace (present only in runs that light trace: `glimpse reference`).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct LightTraceSettings {
    /// Particles in all; `None`: as many as the path tracer took samples (spp × pixels).
    pub particles: Option<u64>,
    /// Batches they are split into (the variance comes from the batch means).
    pub batches: u32,
}

impl Default for LightTraceSettings {
    fn default() -> Self {
        Self {
            particles: None,
            batches: 64,
        }
    }
}

/// The light-traced image, once traced (`None` before, or when nothing can contribute).
#[derive(Resource, Clone, Debug, Default)]
pub struct LightTraced(pub Option<LightImage>);

pub fn add_systems(finish: &mut Schedule) {
    finish.add_systems(
        light_trace_out_of_reach
            .run_if(resource_exists::<LightTraceSettings>)
            .in_set(PipelineSystems::Render),
    );
}

/// Light traces the out-of-reach paths for the whole image; the seed is the run's (particles
/// have their own salt). Stops early on Ctrl-C (keeping the batches done).
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn light_trace_out_of_reach(
    data: Res<SceneData>,
    film: Res<Film>,
    settings: Res<RenderSettings>,
    lt: Res<LightTraceSettings>,
    lpt: Option<Res<LptTypes>>,
    progress: Res<Progress>,
    interrupt: Res<Interrupt>,
    mut out: ResMut<LightTraced>,
) {
    let default_set;
    let set: &LptSet = match &lpt {
        Some(l) => &l.0,
        None => {
            default_set = LptSet::thesis_default();
            &default_set
        }
    };
    let tracer = LightTracer::new(
        &data.scene,
        &data.accel,
        &data.lights,
        &film.camera,
        set,
        settings.path,
        Paths::Split,
    );
    if !tracer.can_contribute() {
        out.0 = None;
        return;
    }
    let batches = lt.batches.max(1);
    let particles = lt
        .particles
        .unwrap_or(u64::from(progress.spp_done) * film.pixel_count() as u64)
        .max(u64::from(batches));
    let per_batch = particles.div_ceil(u64::from(batches));
    let image = tracer.render_image(per_batch, batches, settings.seed, &|| interrupt.is_set());
    tracing::info!(
        "light tracing (paths L S … D E): {} particles in {} batches, {:.2} s",
        image.particles,
        image.batches,
        image.seconds
    );
    out.0 = Some(image);
}
