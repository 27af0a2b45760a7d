//! Pixel entities: one per image pixel, spawned once before the first pass.

use bevy_ecs::prelude::*;
use glam::Vec3;

use crate::{
    analysis::estimate::LptEstimate,
    model::{Film, LptOutput, LptStats, LptTypes, PhotonSettings, Pixel},
    render::integrator::SampleStats,
};

/// Spawns one entity per pixel with empty sample statistics (and empty per-type statistics
/// when the path tracer classifies by light path type, and an empty estimate when the job
/// runs the analysis, so the estimate systems fill it in place rather than moving every
/// pixel to a new archetype).
pub fn spawn_pixels(
    mut commands: Commands,
    film: Res<Film>,
    output: Option<Res<LptOutput>>,
    lpt: Option<Res<LptTypes>>,
    analysis: Option<Res<PhotonSettings>>,
) {
    let pixels = (0..film.height).flat_map(|y| (0..film.width).map(move |x| Pixel { x, y }));
    let lpt_stats = output.and(lpt).map(|lpt| lpt.0.len());
    match (lpt_stats, analysis.is_some()) {
        (Some(n), true) => commands.spawn_batch(
            pixels
                .map(|p| {
                    let e = LptEstimate::default();
                    (p, SampleStats::default(), LptStats::new(n), e)
                })
                .collect::<Vec<_>>(),
        ),
        (Some(n), false) => commands.spawn_batch(
            pixels
                .map(|p| (p, SampleStats::default(), LptStats::new(n)))
                .collect::<Vec<_>>(),
        ),
        (None, true) => commands.spawn_batch(
            pixels
                .map(|p| (p, SampleStats::default(), LptEstimate::default()))
                .collect::<Vec<_>>(),
        ),
        (None, false) => commands.spawn_batch(
            pixels
                .map(|p| (p, SampleStats::default()))
                .collect::<Vec<_>>(),
        ),
    }
}

/// The pixel entities in row-major order, for systems that address pixels by index (the
/// components' pixel lists).
#[derive(Resource, Clone, Debug, Default)]
pub struct PixelEntities(pub Vec<Entity>);

impl PixelEntities {
    /// Indexes the pixel entities of `film`.
    pub fn of(film: &Film, pixels: impl Iterator<Item = (Entity, Pixel)>) -> Self {
        Self(scatter(
            film,
            Entity::PLACEHOLDER,
            pixels.map(|(e, p)| (p, e)),
        ))
    }
}

/// Gathers per-pixel values into a row-major buffer (entity order is not pixel order);
/// pixels `items` leave out keep `fill`.
fn scatter<T: Clone>(film: &Film, fill: T, items: impl Iterator<Item = (Pixel, T)>) -> Vec<T> {
    let mut out = vec![fill; film.pixel_count()];
    for (p, v) in items {
        out[(p.y * film.width + p.x) as usize] = v;
    }
    out
}

/// Gathers per-pixel values into a row-major buffer (entity order is not pixel order).
pub fn gather<T: Clone + Default>(film: &Film, items: impl Iterator<Item = (Pixel, T)>) -> Vec<T> {
    scatter(film, T::default(), items)
}

/// The pixels as the image writers read them: each one's samples and, when the path tracer
/// classifies by light path type, its per-type sums.
pub type PixelSamples<'w, 's> = Query<
    'w,
    's,
    (
        &'static Pixel,
        &'static SampleStats,
        Option<&'static LptStats>,
    ),
>;

/// Every pixel's sample mean and the variance of that mean (non-finite variances, from a pixel
/// with too few samples, as 0: no NaN reaches an image), row-major.
pub fn sample_means(film: &Film, pixels: &PixelSamples) -> (Vec<Vec3>, Vec<f32>) {
    let stats = gather(film, pixels.iter().map(|(p, s, _)| (*p, *s)));
    let rgb = stats.iter().map(SampleStats::mean).collect();
    let variance = stats
        .iter()
        .map(|s| {
            let v = s.variance_of_mean();
            if v.is_finite() { v } else { 0.0 }
        })
        .collect();
    (rgb, variance)
}

/// The per-type mean images `(type name, pixels)` of the pixels' [`LptStats`] (none when the
/// pixels carry no such sums).
pub fn type_means(film: &Film, lpt: &LptTypes, pixels: &PixelSamples) -> Vec<(String, Vec<Vec3>)> {
    if !pixels.iter().any(|(_, _, l)| l.is_some()) {
        return Vec::new();
    }
    lpt.0
        .types()
        .iter()
        .enumerate()
        .map(|(t, ty)| {
            let layer = gather(
                film,
                pixels
                    .iter()
                    .filter_map(|(p, s, l)| l.map(|l| (*p, l.mean(t, s.count)))),
            );
            (ty.name.clone(), layer)
        })
        .collect()
}
