//! The per-pixel light path type estimate (SPEC §4) from the photon map.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::{
    adaptive::adaptive_estimate,
    components::{EstimateMethod, Film, LptEstimate, LptTypes, PhotonSettings, Pixel, SceneData},
    estimate::{EstimateContext, rgb_to_luv},
    photon::PhotonMap,
    pipeline::PipelineSystems,
};

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        (
            estimate_pixels.run_if(method_is_full),
            estimate_adaptive.run_if(not(method_is_full)),
        )
            .run_if(resource_exists::<PhotonMap>)
            .in_set(PipelineSystems::Estimate),
    );
}

fn method_is_full(method: Option<Res<EstimateMethod>>) -> bool {
    method.is_none_or(|m| *m == EstimateMethod::Full)
}

fn context<'a>(
    data: &'a SceneData,
    film: &'a Film,
    lpt: &'a LptTypes,
    settings: &PhotonSettings,
    map: &'a PhotonMap,
) -> EstimateContext<'a> {
    EstimateContext {
        scene: &data.scene,
        accel: &data.accel,
        lights: &data.lights,
        camera: &film.camera,
        map,
        lpt: &lpt.0,
        k: settings.k,
        radius: settings.radius,
        seed: settings.seed,
    }
}

/// The adaptive grid (SPEC §4 AB): estimates the grid's corners from the photon map and
/// interpolates the rest; [`LptEstimate::estimated`] tells which is which.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn estimate_adaptive(
    mut commands: Commands,
    data: Res<SceneData>,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    settings: Res<PhotonSettings>,
    map: Res<PhotonMap>,
    method: Res<EstimateMethod>,
    pixels: Query<(Entity, &Pixel)>,
) {
    let EstimateMethod::Adaptive(params) = *method else {
        return;
    };
    let ctx = context(&data, &film, &lpt, &settings, &map);
    let grid = adaptive_estimate(film.width, film.height, &params, |x, y| {
        ctx.estimate_pixel(x, y, &mut Vec::new())
    });
    let estimates: Vec<(Entity, LptEstimate)> = pixels
        .iter()
        .map(|(e, p)| {
            let i = (p.y * film.width + p.x) as usize;
            let est = &grid.pixels[i];
            (
                e,
                LptEstimate {
                    luv: est.rgb.iter().map(|&c| rgb_to_luv(c)).collect(),
                    rgb: est.rgb.clone(),
                    hit: est.hit,
                    estimated: grid.estimated[i],
                },
            )
        })
        .collect();
    commands.insert_batch(estimates);
}

/// Estimates every pixel (in parallel; each pixel depends only on its own position, so the
/// result does not depend on the thread count) and inserts an [`LptEstimate`] on it.
pub fn estimate_pixels(
    mut commands: Commands,
    data: Res<SceneData>,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    settings: Res<PhotonSettings>,
    map: Res<PhotonMap>,
    pixels: Query<(Entity, &Pixel)>,
) {
    let ctx = context(&data, &film, &lpt, &settings, &map);
    let items: Vec<(Entity, Pixel)> = pixels.iter().map(|(e, p)| (e, *p)).collect();
    let estimates: Vec<(Entity, LptEstimate)> = items
        .par_chunks(64)
        .flat_map_iter(|chunk| {
            let mut found = Vec::new();
            chunk
                .iter()
                .map(|(e, p)| {
                    let est = ctx.estimate_pixel(p.x, p.y, &mut found);
                    let luv = est.rgb.iter().map(|&c| rgb_to_luv(c)).collect();
                    (
                        *e,
                        LptEstimate {
                            rgb: est.rgb,
                            luv,
                            hit: est.hit,
                            estimated: true,
                        },
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect();
    commands.insert_batch(estimates);
}
