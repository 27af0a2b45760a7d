//! Pixel entities: one per image pixel, spawned once before the first pass.

use bevy_ecs::prelude::*;

use crate::components::{Film, LptOutput, LptStats, LptTypes, Pixel, SampleStats};

/// Spawns one entity per pixel with empty sample statistics (and empty per-type statistics
/// when the path tracer classifies by light path type).
pub fn spawn_pixels(
    mut commands: Commands,
    film: Res<Film>,
    output: Option<Res<LptOutput>>,
    lpt: Option<Res<LptTypes>>,
) {
    let pixels = (0..film.height).flat_map(|y| (0..film.width).map(move |x| Pixel { x, y }));
    match (output, lpt) {
        (Some(_), Some(lpt)) => {
            let n = lpt.0.len();
            let batch: Vec<_> = pixels
                .map(|p| (p, SampleStats::default(), LptStats::new(n)))
                .collect();
            commands.spawn_batch(batch);
        }
        _ => {
            let batch: Vec<_> = pixels.map(|p| (p, SampleStats::default())).collect();
            commands.spawn_batch(batch);
        }
    }
}

/// Gathers per-pixel values into a row-major buffer (entity order is not pixel order).
pub fn gather<T: Copy + Default>(film: &Film, items: impl Iterator<Item = (Pixel, T)>) -> Vec<T> {
    let mut out = vec![T::default(); film.pixel_count()];
    for (p, v) in items {
        out[(p.y * film.width + p.x) as usize] = v;
    }
    out
}

/// [`gather`] for values that are `Clone` but not `Copy`.
pub fn gather_cloned<T: Clone + Default>(
    film: &Film,
    items: impl Iterator<Item = (Pixel, T)>,
) -> Vec<T> {
    let mut out = vec![T::default(); film.pixel_count()];
    for (p, v) in items {
        out[(p.y * film.width + p.x) as usize] = v;
    }
    out
}
