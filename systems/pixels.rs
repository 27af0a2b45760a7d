//! Pixel entities: one per image pixel, spawned once before the first pass.

use bevy_ecs::prelude::*;

use crate::components::{Film, Pixel, SampleStats};

/// Spawns one entity per pixel with empty sample statistics.
pub fn spawn_pixels(mut commands: Commands, film: Res<Film>) {
    let pixels: Vec<_> = (0..film.height)
        .flat_map(|y| (0..film.width).map(move |x| (Pixel { x, y }, SampleStats::default())))
        .collect();
    commands.spawn_batch(pixels);
}

/// Gathers per-pixel values into a row-major buffer (entity order is not pixel order).
pub fn gather<T: Copy + Default>(film: &Film, items: impl Iterator<Item = (Pixel, T)>) -> Vec<T> {
    let mut out = vec![T::default(); film.pixel_count()];
    for (p, v) in items {
        out[(p.y * film.width + p.x) as usize] = v;
    }
    out
}
