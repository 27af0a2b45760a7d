//! Segmentations of the image (SPEC §5). So far the geometric one (thesis §3.3.2).

use std::collections::BTreeMap;

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::{
    components::{Film, PhotonSettings, Pixel, PrimaryObject, SceneData, Segment},
    pipeline::PipelineSystems,
};

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        segment_by_object
            .run_if(resource_exists::<PhotonSettings>)
            .in_set(PipelineSystems::Segment),
    );
}

/// Traces the primary ray through every pixel centre, stores the object hit on the pixel
/// ([`PrimaryObject`]) and spawns one [`Segment`] entity per object seen (and one for the
/// background, if any pixel sees nothing).
pub fn segment_by_object(
    mut commands: Commands,
    data: Res<SceneData>,
    film: Res<Film>,
    pixels: Query<(Entity, &Pixel)>,
) {
    let items: Vec<(Entity, Pixel)> = pixels.iter().map(|(e, p)| (e, *p)).collect();
    let objects: Vec<(Entity, PrimaryObject)> = items
        .par_iter()
        .map(|(e, p)| {
            let dir = film.camera.ray_direction(p.x, p.y, glam::Vec2::splat(0.5));
            let hit = data.accel.intersect(film.camera.origin, dir, f32::INFINITY);
            (
                *e,
                PrimaryObject(hit.map(|h| data.scene.triangle_object[h.triangle as usize])),
            )
        })
        .collect();
    let mut grid = vec![None; film.pixel_count()];
    for ((_, p), (_, o)) in items.iter().zip(&objects) {
        grid[(p.y * film.width + p.x) as usize] = o.0;
    }
    commands.insert_batch(objects);
    commands.spawn_batch(geometric_segments(film.width, film.height, &grid));
}

/// The segments of a per-pixel object-id image (row-major, `width × height`), each grown by
/// one pixel: pixel `i` is in the segment of object `o` when it or one of its 4-neighbours
/// sees `o`. Segments come in object order, the background (`None`) first.
pub fn geometric_segments(width: u32, height: u32, objects: &[Option<u32>]) -> Vec<Segment> {
    let (w, h) = (width as usize, height as usize);
    let mut segments: BTreeMap<Option<u32>, Vec<u32>> = BTreeMap::new();
    let mut around = Vec::with_capacity(5);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            around.clear();
            around.push(objects[i]);
            if x > 0 {
                around.push(objects[i - 1]);
            }
            if x + 1 < w {
                around.push(objects[i + 1]);
            }
            if y > 0 {
                around.push(objects[i - w]);
            }
            if y + 1 < h {
                around.push(objects[i + w]);
            }
            around.sort_unstable();
            around.dedup();
            for o in &around {
                segments.entry(*o).or_default().push(i as u32);
            }
        }
    }
    segments
        .into_iter()
        .map(|(object, pixels)| Segment { object, pixels })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the definition, on a random-ish id image: every pixel is in the segment of its
    /// own object and of each 4-neighbour's, and in no other.
    #[test]
    fn segments_are_grown_by_one_pixel() {
        let (w, h) = (13u32, 9u32);
        let ids: Vec<Option<u32>> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                match (x * 7 + y * 3) % 11 {
                    0 => None,
                    v => Some(v / 4 + (x / 5)),
                }
            })
            .collect();
        let segs = geometric_segments(w, h, &ids);
        for (i, &own) in ids.iter().enumerate() {
            let (x, y) = (i as u32 % w, i as u32 / w);
            let mut expect = vec![own];
            for (dx, dy) in [(-1i32, 0i32), (1, 0), (0, -1), (0, 1)] {
                let (nx, ny) = (x as i32 + dx, y as i32 + dy);
                if nx >= 0 && ny >= 0 && nx < w as i32 && ny < h as i32 {
                    expect.push(ids[(ny as u32 * w + nx as u32) as usize]);
                }
            }
            for s in &segs {
                let member = s.pixels.binary_search(&(i as u32)).is_ok();
                assert_eq!(
                    member,
                    expect.contains(&s.object),
                    "pixel {i}, segment {:?}",
                    s.object
                );
            }
        }
        // Borders exist, so some pixel is in two segments.
        let total: usize = segs.iter().map(|s| s.pixels.len()).sum();
        assert!(total > ids.len());
    }

    /// One object everywhere: one segment with every pixel.
    #[test]
    fn a_uniform_image_is_one_segment() {
        let segs = geometric_segments(4, 3, &[Some(2); 12]);
        assert_eq!(
            segs,
            vec![Segment {
                object: Some(2),
                pixels: (0..12).collect()
            }]
        );
    }
}
