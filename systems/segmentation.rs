//! Segmentations of the image (docs/method.md, Segment): the geometric one (thesis §3.3.2), then per light
//! path type the photon segmentation of its relative contribution (§5.3–§5.7, §6.1).

use std::collections::BTreeMap;

use bevy_ecs::prelude::*;
use glam::Vec3;
use rayon::prelude::*;

use crate::{
    analysis::estimate::LptEstimate,
    image::luminance,
    model::stages::PipelineSystems,
    model::{
        Film, LptSegment, LptTypes, PhotonSettings, Pixel, PrimaryObject, SceneData, Segment,
        SegmentSettings,
    },
    segment::{Image, Labels, MeanShiftStages, Segmenter},
    systems::mean_shift::{PhotonSegmentation, SegmentationRecord, TypeSegmentation},
};

pub fn add_systems(schedule: &mut Schedule) {
    // Chained: the photon segmentation reads the `PrimaryObject`s the geometric one inserts.
    // Mean shift's stages follow in their own sets (`systems::mean_shift`); the segments are
    // spawned after the last of them.
    schedule.add_systems(
        (
            segment_by_object,
            prepare_photon_segmentation.run_if(photon_segments_wanted),
        )
            .chain()
            .run_if(resource_exists::<PhotonSettings>)
            .in_set(PipelineSystems::Segment),
    );
    schedule.add_systems(
        spawn_photon_segments
            .run_if(resource_exists::<PhotonSegmentation>)
            .after(crate::systems::mean_shift::refine_by_geometry)
            .in_set(PipelineSystems::Refine),
    );
}

/// The photon segmentation is needed by the analysis and by every incremental preset except
/// OM (DD05), whose components and approximation are geometric.
fn photon_segments_wanted(
    settings: Option<Res<crate::systems::components::IncrementalSettings>>,
) -> bool {
    settings.is_none_or(|s| s.kind != crate::model::PresetKind::Om)
}

/// Starts the photon segmentation of every light path type (docs/method.md, Segment): per type with energy
/// somewhere, its relative contribution Y_type / ΣY as an image, with the geometric
/// segmentation ([`PrimaryObject`]) for rounding and refinement, handed to the
/// [`SegmentSettings`] segmenter, whose systems ([`crate::systems::segmenters`]) run next.
pub fn prepare_photon_segmentation(
    mut commands: Commands,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    settings: Option<Res<SegmentSettings>>,
    pixels: Query<(&Pixel, &LptEstimate, &PrimaryObject)>,
) {
    let types = lpt.0.len();
    let (w, h) = (film.width as usize, film.height as usize);
    let mut rgb = vec![Vec3::ZERO; w * h * types];
    let mut objects = vec![None; w * h];
    for (p, e, o) in &pixels {
        let i = p.y as usize * w + p.x as usize;
        for (t, c) in e.rgb.iter().take(types).enumerate() {
            rgb[i * types + t] = *c;
        }
        objects[i] = o.0;
    }
    let segmenter = settings.map(|s| s.0).unwrap_or_default();
    let geometry = object_labels(w, h, &objects);
    let per_type = (0..types)
        .into_par_iter()
        .map(|t| {
            if !type_is_lit(&rgb, types, t) {
                return TypeSegmentation::Unlit;
            }
            let image = relative_contribution(w, h, types, &rgb, t);
            match segmenter {
                Segmenter::MeanShift(params) => TypeSegmentation::MeanShift(Box::new(
                    MeanShiftStages::new(image, Some(geometry.clone()), params),
                )),
                _ => TypeSegmentation::Waiting(image),
            }
        })
        .collect();
    commands.insert_resource(PhotonSegmentation {
        width: w,
        height: h,
        rgb,
        geometry,
        per_type,
    });
    commands.insert_resource(SegmentationRecord::default());
}

/// Spawns one [`LptSegment`] per final region, in type order, then region id order, and drops
/// the work.
pub fn spawn_photon_segments(
    mut commands: Commands,
    work: Res<PhotonSegmentation>,
    mut record: ResMut<SegmentationRecord>,
) {
    let types = work.per_type.len();
    let mut segments = Vec::new();
    for (t, s) in work.per_type.iter().enumerate() {
        match s {
            TypeSegmentation::Done(labels) => {
                record.note_final(t, labels);
                segments.extend(segments_of(labels, |i| work.rgb[i * types + t], t));
            }
            TypeSegmentation::Unlit => {}
            TypeSegmentation::Waiting(_) | TypeSegmentation::MeanShift(_) => panic!(
                "light path type {t} was left unsegmented: the run's segmenter has no systems \
                 (add a line for it in systems::segmenters::segmenters)"
            ),
        }
    }
    tracing::debug!("{} photon segments over {types} types", segments.len());
    commands.spawn_batch(segments);
    commands.remove_resource::<PhotonSegmentation>();
}

/// Whether type `t` has energy at some pixel (`rgb` holds `types` values per pixel).
fn type_is_lit(rgb: &[Vec3], types: usize, t: usize) -> bool {
    rgb.iter()
        .skip(t)
        .step_by(types.max(1))
        .any(|&c| luminance(c) > 0.0)
}

/// The relative contribution Y_t / ΣY of type `t` per pixel (`rgb` holds `types` values per
/// pixel, row-major); 0 where the pixel receives nothing (ΣY = 0) or a value is not finite.
pub fn relative_contribution(
    width: usize,
    height: usize,
    types: usize,
    rgb: &[Vec3],
    t: usize,
) -> Image {
    assert_eq!(
        rgb.len(),
        width * height * types,
        "one value per pixel and type"
    );
    let data = rgb
        .chunks_exact(types)
        .map(|px| {
            let total: f32 = px.iter().map(|&c| luminance(c).max(0.0)).sum();
            let y = luminance(px[t]).max(0.0);
            let r = y / total;
            if total > 0.0 && r.is_finite() {
                r.min(1.0)
            } else {
                0.0
            }
        })
        .collect();
    Image::from_channel(width, height, data)
}

/// The geometric label map of a per-pixel object-id image: the background (`None`) and each
/// object its own id, numbered contiguously.
pub fn object_labels(width: usize, height: usize, objects: &[Option<u32>]) -> Labels {
    // `None` sorts first: the background is 0 when there is one, the objects follow in id
    // order, whatever their ids (a `UINT` id channel may use all 32 bits).
    Labels::dense(width, height, objects)
}

/// The photon segments of every type (the work of the photon segmentation's systems, without
/// the ECS): per type with energy somewhere, the regions of `segmenter` on its relative contribution,
/// geometry from `objects`; in type order, then region id order. Types run in parallel; each
/// segmentation is deterministic, so the result does not depend on the thread count.
pub fn segment_light_path_types(
    width: usize,
    height: usize,
    types: usize,
    rgb: &[Vec3],
    objects: &[Option<u32>],
    segmenter: &Segmenter,
) -> Vec<LptSegment> {
    assert_eq!(objects.len(), width * height, "one object per pixel");
    let geometry = object_labels(width, height, objects);
    let per_type: Vec<Vec<LptSegment>> = (0..types)
        .into_par_iter()
        .map(|t| {
            if !type_is_lit(rgb, types, t) {
                return Vec::new();
            }
            let image = relative_contribution(width, height, types, rgb, t);
            let seg = segmenter.segment(&image, Some(&geometry));
            tracing::debug!(
                "type {t}: {} regions; {}",
                seg.labels.count,
                seg.timings
                    .iter()
                    .map(|(n, d)| format!("{n} {:.1} ms", d.as_secs_f64() * 1e3))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            segments_of(&seg.labels, |i| rgb[i * types + t], t)
        })
        .collect();
    per_type.into_iter().flatten().collect()
}

/// One [`LptSegment`] per region of `labels` (contiguous ids), `value(i)` the type's radiance
/// at pixel `i`.
fn segments_of(labels: &Labels, value: impl Fn(usize) -> Vec3, lpt: usize) -> Vec<LptSegment> {
    let mut pixels: Vec<Vec<u32>> = vec![Vec::new(); labels.count];
    let mut sums = vec![[0.0f64; 3]; labels.count];
    for (i, &l) in labels.labels.iter().enumerate() {
        pixels[l as usize].push(i as u32);
        let v = value(i);
        for c in 0..3 {
            if v[c].is_finite() {
                sums[l as usize][c] += f64::from(v[c]);
            }
        }
    }
    pixels
        .into_iter()
        .zip(sums)
        .filter(|(p, _)| !p.is_empty())
        .map(|(pixels, s)| {
            let n = pixels.len() as f64;
            LptSegment {
                lpt,
                area: pixels.len(),
                mean: Vec3::new((s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32),
                pixels,
            }
        })
        .collect()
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
    use crate::segment::{MeanShiftParams, synthetic};

    /// `types` values per pixel from `f(x, y, type)`.
    fn per_type(
        w: usize,
        h: usize,
        types: usize,
        f: impl Fn(usize, usize, usize) -> f32,
    ) -> Vec<Vec3> {
        (0..w * h)
            .flat_map(|i| (0..types).map(move |t| (i, t)))
            .map(|(i, t)| Vec3::splat(f(i % w, i / w, t)))
            .collect()
    }

    /// Every pixel in exactly one segment of each type that has any; ascending pixel lists.
    fn assert_partitions(segs: &[LptSegment], pixels: usize, lit: &[usize]) {
        for &t in lit {
            let mut seen = vec![0u32; pixels];
            for s in segs.iter().filter(|s| s.lpt == t) {
                assert_eq!(s.area, s.pixels.len());
                assert!(s.pixels.windows(2).all(|p| p[0] < p[1]));
                for &p in &s.pixels {
                    seen[p as usize] += 1;
                }
            }
            assert!(
                seen.iter().all(|&n| n == 1),
                "type {t} does not partition the image"
            );
        }
    }

    /// Type 0 lights the left half only, type 1 the right half plus a little everywhere, type 2
    /// nothing: two segments each for 0 and 1 split at the middle, with the type's mean
    /// radiance; none for 2.
    #[test]
    fn each_type_is_segmented_on_its_relative_contribution() {
        let (w, h) = (40, 30);
        let rgb = per_type(w, h, 3, |x, _, t| {
            let left = x < 20;
            [[0.5, 0.0], [0.1, 0.6], [0.0, 0.0]][t][usize::from(!left)]
        });
        let segs =
            segment_light_path_types(w, h, 3, &rgb, &vec![Some(0); w * h], &Segmenter::default());
        assert_partitions(&segs, w * h, &[0, 1]);
        assert!(
            segs.iter().all(|s| s.lpt != 2),
            "a dark type has no segments"
        );
        for (t, left, right) in [(0, 0.5, 0.0), (1, 0.1, 0.6)] {
            let mut of_type: Vec<&LptSegment> = segs.iter().filter(|s| s.lpt == t).collect();
            of_type.sort_by_key(|s| s.pixels[0]);
            assert_eq!(of_type.len(), 2, "type {t}");
            let (a, b) = (of_type[0], of_type[1]);
            assert_eq!((a.area, b.area), (600, 600));
            assert!(a.pixels.iter().all(|&p| (p as usize % w) < 20));
            assert!(
                (a.mean - Vec3::splat(left)).abs().max_element() < 1e-6,
                "{}",
                a.mean
            );
            assert!(
                (b.mean - Vec3::splat(right)).abs().max_element() < 1e-6,
                "{}",
                b.mean
            );
        }
    }

    /// A uniform type over two objects: one segment without the geometric refinement (and
    /// without rounding, which also reads the geometry), two split at the object border with it.
    #[test]
    fn geometry_splits_segments_at_object_borders() {
        let (w, h) = (32, 24);
        let rgb = per_type(w, h, 1, |_, _, _| 0.3);
        let objects: Vec<Option<u32>> = (0..w * h).map(|i| Some(u32::from(i / w >= 10))).collect();
        let plain = MeanShiftParams {
            refine_with_geometry: false,
            rounding: None,
            ..MeanShiftParams::glimpse()
        };
        let one = segment_light_path_types(w, h, 1, &rgb, &objects, &Segmenter::MeanShift(plain));
        assert_eq!(one.len(), 1);
        let two = segment_light_path_types(w, h, 1, &rgb, &objects, &Segmenter::default());
        assert_eq!(two.len(), 2);
        assert_eq!(two.iter().map(|s| s.area).min(), Some(10 * w));
        assert_partitions(&two, w * h, &[0]);
    }

    /// The system on spawned pixel entities: one [`LptSegment`] entity per region, carrying
    /// its type; with the pyramid selected through [`SegmentSettings`] the regions are its
    /// rectangles.
    #[test]
    fn the_system_spawns_segment_entities() {
        use bevy_ecs::system::RunSystemOnce;
        let (w, h) = (16u32, 8u32);
        let camera = crate::scene::Camera {
            name: "test".into(),
            world_from_camera: glam::Mat4::IDENTITY,
            yfov: 1.0,
            aspect_ratio: None,
        };
        let types = crate::analysis::lpt::LptSet::thesis_default();
        let n = types.len();
        let run = |settings: Option<SegmentSettings>| {
            let mut world = World::new();
            world.insert_resource(Film {
                width: w,
                height: h,
                camera: crate::render::camera::RasterCamera::new(&camera, w, h),
            });
            world.insert_resource(LptTypes(std::sync::Arc::new(types.clone())));
            if let Some(s) = settings {
                world.insert_resource(s);
            }
            for y in 0..h {
                for x in 0..w {
                    let mut rgb = vec![Vec3::ZERO; n];
                    // Type 1 lights the left half, type 3 everything a little.
                    rgb[1] = Vec3::splat(if x < 8 { 1.0 } else { 0.0 });
                    rgb[3] = Vec3::splat(0.25);
                    world.spawn((
                        Pixel { x, y },
                        LptEstimate {
                            rgb,
                            ..Default::default()
                        },
                        PrimaryObject(Some(0)),
                    ));
                }
            }
            // The photon segmentation's systems in their schedule order.
            world.run_system_once(prepare_photon_segmentation).unwrap();
            world
                .run_system_once(crate::systems::segmenters::pyramid::segment_pyramid)
                .unwrap();
            world
                .run_system_once(crate::systems::segmenters::edges::segment_edges)
                .unwrap();
            {
                use crate::systems::mean_shift::*;
                world.run_system_once(mean_shift_filter).unwrap();
                world.run_system_once(connect_modes).unwrap();
                world.run_system_once(merge_regions).unwrap();
                world.run_system_once(refine_boundaries).unwrap();
                world.run_system_once(round_regions).unwrap();
                world.run_system_once(refine_by_geometry).unwrap();
            }
            world.run_system_once(spawn_photon_segments).unwrap();
            assert!(!world.contains_resource::<PhotonSegmentation>());
            let mut q = world.query::<&LptSegment>();
            let mut segs: Vec<LptSegment> = q.iter(&world).cloned().collect();
            segs.sort_by_key(|s| (s.lpt, s.pixels[0]));
            segs
        };
        let segs = run(None);
        assert_partitions(&segs, (w * h) as usize, &[1, 3]);
        // The systems, stage by stage, give what the one-call function gives.
        let flat: Vec<Vec3> = (0..w * h)
            .flat_map(|i| {
                let x = i % w;
                (0..n).map(move |t| match t {
                    1 => Vec3::splat(if x < 8 { 1.0 } else { 0.0 }),
                    3 => Vec3::splat(0.25),
                    _ => Vec3::ZERO,
                })
            })
            .collect();
        let mut direct = segment_light_path_types(
            w as usize,
            h as usize,
            n,
            &flat,
            &vec![Some(0); (w * h) as usize],
            &Segmenter::default(),
        );
        direct.sort_by_key(|s| (s.lpt, s.pixels[0]));
        assert_eq!(segs, direct);
        let of = |t: usize| segs.iter().filter(|s| s.lpt == t).count();
        assert_eq!((of(0), of(1), of(2), of(3)), (0, 2, 0, 2));
        assert!((segs[0].mean - Vec3::ONE).abs().max_element() < 1e-6);
        let pyramid = run(Some(SegmentSettings(Segmenter::Pyramid(
            crate::segment::PyramidParams::default(),
        ))));
        assert_partitions(&pyramid, (w * h) as usize, &[1, 3]);
        // Both relative contributions step at x = 8 (type 3's is 0.2 left, 1 right): the
        // quadtree splits each once into its four uniform 8×4 quarters.
        let areas = |t: usize| -> Vec<usize> {
            pyramid
                .iter()
                .filter(|s| s.lpt == t)
                .map(|s| s.area)
                .collect()
        };
        assert_eq!(areas(1), [32; 4]);
        assert_eq!(areas(3), [32; 4]);
    }

    /// The same segments with one worker thread as with three.
    #[test]
    fn segments_do_not_depend_on_the_thread_count() {
        let (w, h) = (96, 80);
        let a = synthetic::shapes(&synthetic::ShapesSpec {
            width: w,
            height: h,
            ..Default::default()
        });
        let b = synthetic::mondrian(&synthetic::MondrianSpec {
            width: w,
            height: h,
            ..Default::default()
        });
        let rgb = per_type(w, h, 2, |x, y, t| {
            let img = if t == 0 { &a.image } else { &b.image };
            img.at(x, y)[0]
        });
        let objects: Vec<Option<u32>> = (0..w * h).map(|i| Some((i % w / 40) as u32)).collect();
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    segment_light_path_types(w, h, 2, &rgb, &objects, &Segmenter::default())
                })
        };
        let one = run(1);
        assert!(one.len() > 4);
        assert_eq!(one, run(3));
    }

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
