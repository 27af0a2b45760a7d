//! The per-pixel light path type estimate (docs/method.md, Estimate) from the photon map.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::{
    analysis::adaptive::adaptive_estimate,
    analysis::estimate::LptEstimate,
    analysis::estimate::{EstimateContext, PixelEstimate, rgb_to_luv},
    analysis::photon::PhotonMap,
    model::stages::PipelineSystems,
    model::{EstimateMethod, Film, LptTypes, PhotonSettings, Pixel, SceneData},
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

pub(crate) fn context<'a>(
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

/// The adaptive grid (docs/method.md, Estimate AB): estimates the grid's corners from the photon map and
/// interpolates the rest; [`LptEstimate::estimated`] tells which is which.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn estimate_adaptive(
    data: Res<SceneData>,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    settings: Res<PhotonSettings>,
    map: Res<PhotonMap>,
    method: Res<EstimateMethod>,
    mut pixels: Query<(&Pixel, &mut LptEstimate)>,
) {
    let EstimateMethod::Adaptive(params) = *method else {
        return;
    };
    let ctx = context(&data, &film, &lpt, &settings, &map);
    let grid = adaptive_estimate(film.width, film.height, &params, |x, y, scratch| {
        ctx.estimate_pixel(x, y, scratch)
    });
    store_estimates(&mut pixels, film.width, grid.pixels, &grid.estimated);
}

/// Writes the estimates (in image order) into the pixels' [`LptEstimate`]s, converting to
/// L*u*v* in parallel.
fn store_estimates(
    pixels: &mut Query<(&Pixel, &mut LptEstimate)>,
    width: u32,
    estimates: Vec<PixelEstimate>,
    estimated: &[bool],
) {
    let mut done: Vec<LptEstimate> = estimates
        .into_par_iter()
        .zip(estimated.par_iter())
        .map(|(est, &estimated)| LptEstimate {
            luv: est.rgb.iter().map(|&c| rgb_to_luv(c)).collect(),
            rgb: est.rgb.to_vec(),
            hit: est.hit,
            estimated,
        })
        .collect();
    for (p, mut e) in pixels.iter_mut() {
        *e = std::mem::take(&mut done[(p.y * width + p.x) as usize]);
    }
}

/// Estimates every pixel (in parallel; each pixel depends only on its own position, so the
/// result does not depend on the thread count) and inserts an [`LptEstimate`] on it.
pub fn estimate_pixels(
    data: Res<SceneData>,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    settings: Res<PhotonSettings>,
    map: Res<PhotonMap>,
    mut pixels: Query<(&Pixel, &mut LptEstimate)>,
) {
    let ctx = context(&data, &film, &lpt, &settings, &map);
    let w = film.width;
    let estimates = ctx.estimate_image();
    let estimated = vec![true; estimates.len()];
    store_estimates(&mut pixels, w, estimates, &estimated);
}
