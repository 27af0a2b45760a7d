//! The out-of-reach parts of a reference: after the path tracer's last pass, the paths whose
//! first hit after the light is specular ([`crate::render::lighttrace`]'s split: out of its
//! reach for point lights, left to the light tracer for area lights) are light traced, and
//! the point-light ones seen through a specular chain, which the light tracer cannot connect
//! either, are gathered from photons ([`crate::render::gather`]); both parts are added to the
//! image, its variance and its `lpt` layers.

use bevy_ecs::prelude::*;

use crate::{
    analysis::lpt::LptSet,
    model::stages::PipelineSystems,
    model::{Film, Interrupt, LptTypes, Progress, RenderSettings, SceneData},
    render::gather::{CausticGather, GatherParams},
    render::lighttrace::{LightImage, LightTracer, Paths},
};

/// How much to light trace (present only in runs that light trace: `glimpse reference`).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct LightTraceSettings {
    /// Particles in all; `None`: as many as the path tracer took samples (spp × pixels).
    pub particles: Option<u64>,
    /// Batches they are split into (the variance comes from the batch means).
    pub batches: u32,
    /// The photon gather of the point-light paths `L S … [DG] S+ E` (`None`: left out).
    pub gather: Option<GatherSettings>,
}

/// How much a reference gathers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GatherSettings {
    /// Photons per iteration; `None`: [`PHOTONS_PER_SPP`] × the path tracer's samples per pixel
    /// (its radius is the scene's, not the pixels', so its noise follows the photons alone).
    pub photons: Option<u64>,
    pub iterations: u32,
}

/// Default photons per iteration per path-traced sample per pixel: 2¹⁸ at 1024 spp.
pub const PHOTONS_PER_SPP: u64 = 256;

impl Default for GatherSettings {
    fn default() -> Self {
        Self {
            photons: None,
            iterations: GatherParams::default().iterations,
        }
    }
}

impl Default for LightTraceSettings {
    fn default() -> Self {
        Self {
            particles: None,
            batches: 64,
            gather: Some(GatherSettings::default()),
        }
    }
}

/// The light-traced image, once traced (`None` before, or when nothing can contribute).
#[derive(Resource, Clone, Debug, Default)]
pub struct LightTraced(pub Option<LightImage>);

/// The gathered image, once gathered (`None` before, when left out, or when nothing can
/// contribute: no point light or no specular object).
#[derive(Resource, Clone, Debug, Default)]
pub struct Gathered(pub Option<LightImage>);

pub fn add_systems(finish: &mut Schedule) {
    finish.add_systems(
        (light_trace_out_of_reach, gather_out_of_reach)
            .run_if(resource_exists::<LightTraceSettings>)
            .in_set(PipelineSystems::Render),
    );
}

/// The run's light path types (the thesis's when it has none of its own).
fn types_of<'a>(lpt: &'a Option<Res<LptTypes>>) -> std::borrow::Cow<'a, LptSet> {
    match lpt {
        Some(l) => std::borrow::Cow::Borrowed(&l.0),
        None => std::borrow::Cow::Owned(LptSet::thesis_default()),
    }
}

/// Gathers the point-light paths seen through a specular chain for the whole image; the seed
/// is the run's (the gather's photons and eye paths have their own salts). Stops early on
/// Ctrl-C (keeping the iterations done).
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn gather_out_of_reach(
    data: Res<SceneData>,
    film: Res<Film>,
    settings: Res<RenderSettings>,
    lt: Res<LightTraceSettings>,
    lpt: Option<Res<LptTypes>>,
    (progress, interrupt): (Res<Progress>, Res<Interrupt>),
    mut out: ResMut<Gathered>,
) {
    let Some(gs) = lt.gather else {
        out.0 = None;
        return;
    };
    let gp = GatherParams {
        photons: gs
            .photons
            .unwrap_or(PHOTONS_PER_SPP * u64::from(progress.spp_done))
            .max(1024),
        iterations: gs.iterations.max(1),
        ..GatherParams::default()
    };
    let set = types_of(&lpt);
    let gather = CausticGather::new(
        &data.scene,
        &data.accel,
        &data.lights,
        &film.camera,
        &set,
        settings.path,
    );
    if !gather.can_contribute() {
        out.0 = None;
        return;
    }
    let image = gather
        .render_image(&gp, settings.seed, &|| interrupt.is_set())
        .image;
    tracing::info!(
        "photon gather (paths L S … [DG] S+ E, point lights): {} photons in {} iterations, {:.2} s",
        image.particles,
        image.batches,
        image.seconds
    );
    out.0 = Some(image);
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
    let set = types_of(&lpt);
    let tracer = LightTracer::new(
        &data.scene,
        &data.accel,
        &data.lights,
        &film.camera,
        &set,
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
