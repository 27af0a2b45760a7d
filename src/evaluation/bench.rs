//! `glimpse bench`: throughput measurements. Timings are medians of repeated runs in one
//! process; nothing here runs in the test suite.

use std::time::Instant;

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::{
    render::accel::{Accel, offset_ray_origin},
    render::camera::RasterCamera,
    render::geometry::SurfacePoint,
    render::sampling::{Frame, SampleRng, square_to_cosine_hemisphere},
    scene::Scene,
};

/// Median of a non-empty list.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A batch of rays to trace.
pub struct RayBatch {
    pub origins: Vec<Vec3>,
    pub dirs: Vec<Vec3>,
}

/// One jittered camera ray per pixel.
pub fn primary_rays(camera: &RasterCamera) -> RayBatch {
    let n = (camera.width * camera.height) as usize;
    let mut dirs = Vec::with_capacity(n);
    for y in 0..camera.height {
        for x in 0..camera.width {
            let mut rng = SampleRng::new(y * camera.width + x, 0, 0x5EED);
            dirs.push(camera.ray_direction(x, y, rng.next_2d()));
        }
    }
    RayBatch {
        origins: vec![camera.origin; n],
        dirs,
    }
}

/// From every primary hit, one cosine-distributed bounce direction about the (two-sided)
/// shading normal: the incoherent rays of a diffuse bounce.
pub fn bounce_rays(scene: &Scene, accel: &Accel, primary: &RayBatch) -> RayBatch {
    let mut out = RayBatch {
        origins: Vec::new(),
        dirs: Vec::new(),
    };
    for (i, (o, d)) in primary.origins.iter().zip(&primary.dirs).enumerate() {
        if let Some(hit) = accel.intersect(*o, *d, f32::INFINITY) {
            let sp = SurfacePoint::from_hit(scene, &hit, *o, *d);
            let (ng, ns) = if sp.ng.dot(*d) > 0.0 {
                (-sp.ng, -sp.ns)
            } else {
                (sp.ng, sp.ns)
            };
            let mut rng = SampleRng::new(i as u32, 1, 0x5EED);
            let u: Vec2 = rng.next_2d();
            out.origins.push(offset_ray_origin(sp.p, ng));
            out.dirs
                .push(Frame::from_normal(ns).to_world(square_to_cosine_hemisphere(u)));
        }
    }
    out
}

/// Traces the batch (closest hit) in parallel; returns (seconds, hits).
pub fn trace_batch(accel: &Accel, batch: &RayBatch) -> (f64, usize) {
    let t0 = Instant::now();
    let hits: usize = batch
        .origins
        .par_chunks(1024)
        .zip(batch.dirs.par_chunks(1024))
        .map(|(o, d)| {
            o.iter()
                .zip(d)
                .filter(|(o, d)| accel.intersect(**o, **d, f32::INFINITY).is_some())
                .count()
        })
        .sum();
    (t0.elapsed().as_secs_f64(), hits)
}

/// Per light path type: the estimate's image-mean radiance against a reference's.
#[derive(Clone, Debug)]
pub struct TypeAccuracy {
    pub name: String,
    /// Image-mean luminance of the type in the estimate.
    pub estimate: f64,
    /// Image-mean luminance of the type in the reference (its `lpt.<name>` layer).
    pub reference: f64,
    /// The type's share of the reference image's luminance.
    pub share: f64,
}

impl TypeAccuracy {
    /// Relative error of the estimate's mean (`None` when the reference mean is zero).
    pub fn error(&self) -> Option<f64> {
        (self.reference > 0.0).then(|| self.estimate / self.reference - 1.0)
    }
}

/// Image-mean luminance of type `t` over the estimates.
pub fn estimate_mean(estimate: &[crate::analysis::estimate::LptEstimate], t: usize) -> f64 {
    use crate::image::luminance;
    let sum: f64 = estimate
        .iter()
        .map(|e| e.rgb.get(t).map_or(0.0, |&c| f64::from(luminance(c))))
        .sum();
    sum / estimate.len().max(1) as f64
}

/// Compares the per-type image means of `estimate` (types `names`) with the `lpt.<name>`
/// layers of `reference`; a type the reference lacks is an error naming it.
pub fn type_accuracy(
    names: &[String],
    estimate: &[crate::analysis::estimate::LptEstimate],
    reference: &crate::image::ChannelImage,
) -> anyhow::Result<Vec<TypeAccuracy>> {
    use crate::image::luminance;
    let mut means = Vec::with_capacity(names.len());
    for name in names {
        let layer = reference.rgb(&format!("lpt.{name}.")).ok_or_else(|| {
            anyhow::anyhow!(
                "the reference has no layer lpt.{name}.R/G/B: render it with `glimpse render \
                 --aov lpt` and the same light path types"
            )
        })?;
        let sum: f64 = layer.iter().map(|&c| f64::from(luminance(c))).sum();
        means.push(sum / layer.len().max(1) as f64);
    }
    let total: f64 = means.iter().sum();
    Ok(names
        .iter()
        .zip(means)
        .enumerate()
        .map(|(t, (name, reference))| TypeAccuracy {
            name: name.clone(),
            estimate: estimate_mean(estimate, t),
            reference,
            share: if total > 0.0 { reference / total } else { 0.0 },
        })
        .collect())
}

/// Relative L1 difference of `approx` against `full` over all pixels, per type and (last)
/// for the sum of all types: Σ|Y_a − Y_f| / Σ Y_f (luminance).
pub fn relative_l1(
    approx: &[crate::analysis::estimate::LptEstimate],
    full: &[crate::analysis::estimate::LptEstimate],
    types: usize,
) -> Vec<f64> {
    use crate::image::luminance;
    let y = |e: &crate::analysis::estimate::LptEstimate, t: usize| {
        e.rgb.get(t).map_or(0.0, |&c| f64::from(luminance(c)))
    };
    let mut out = Vec::with_capacity(types + 1);
    for t in 0..=types {
        let (mut diff, mut sum) = (0.0, 0.0);
        for (a, f) in approx.iter().zip(full) {
            let (ya, yf) = if t < types {
                (y(a, t), y(f, t))
            } else {
                (
                    (0..types).map(|u| y(a, u)).sum(),
                    (0..types).map(|u| y(f, u)).sum(),
                )
            };
            diff += (ya - yf).abs();
            sum += yf;
        }
        out.push(if sum > 0.0 { diff / sum } else { 0.0 });
    }
    out
}

/// Relative L1 error of the estimate (all `names` types summed, luminance per pixel) against
/// the reference's `lpt.<name>` layers summed: Σ|e − r| / Σ r (0 when the reference is black).
/// Includes the reference's own noise, which is the same for every estimate it judges.
pub fn reference_l1(
    names: &[String],
    estimate: &[crate::analysis::estimate::LptEstimate],
    reference: &crate::image::ChannelImage,
) -> anyhow::Result<f64> {
    use crate::image::luminance;
    let mut sum_ref = vec![0.0f64; reference.width * reference.height];
    for name in names {
        let layer = reference.rgb(&format!("lpt.{name}.")).ok_or_else(|| {
            anyhow::anyhow!(
                "the reference has no layer lpt.{name}.R/G/B: render it with `glimpse render \
                 --aov lpt` and the same light path types"
            )
        })?;
        for (s, c) in sum_ref.iter_mut().zip(layer) {
            *s += f64::from(luminance(c));
        }
    }
    if estimate.len() != sum_ref.len() {
        anyhow::bail!(
            "the estimate has {} pixels, the reference {}",
            estimate.len(),
            sum_ref.len()
        );
    }
    let (mut diff, mut sum) = (0.0, 0.0);
    for (e, r) in estimate.iter().zip(&sum_ref) {
        let y: f64 = (0..names.len())
            .map(|t| e.rgb.get(t).map_or(0.0, |&c| f64::from(luminance(c))))
            .sum();
        diff += (y - r).abs();
        sum += r;
    }
    Ok(if sum > 0.0 { diff / sum } else { 0.0 })
}

/// One set of synthetic segmentation images scored with one range bandwidth.
pub struct SyntheticSet {
    /// Short name (file-name safe).
    pub name: &'static str,
    /// Range bandwidth the set is scored with.
    pub hr: f32,
    /// The images, seeds 1 … n.
    pub images: Vec<crate::segment::synthetic::Synthetic>,
}

/// The synthetic sets of the segmentation quality table (tests/segment_bench.rs) with `n`
/// images each, plus one 512² image for timing: what `bench synthetic` exports.
pub fn synthetic_sets(n: u64) -> Vec<SyntheticSet> {
    use crate::segment::synthetic::{self, MondrianSpec, ShapesSpec};
    let seeds = || 1..=n;
    vec![
        SyntheticSet {
            name: "shapes-one-step",
            hr: 0.1,
            images: seeds()
                .map(|seed| {
                    synthetic::shapes(&ShapesSpec {
                        one_step_edges: true,
                        shapes: 12,
                        seed,
                        ..Default::default()
                    })
                })
                .collect(),
        },
        SyntheticSet {
            name: "blobs",
            hr: 0.1,
            images: seeds()
                .map(|seed| {
                    synthetic::shapes(&ShapesSpec {
                        one_step_edges: true,
                        separation: Some(3),
                        shapes: 12,
                        seed,
                        ..Default::default()
                    })
                })
                .collect(),
        },
        SyntheticSet {
            name: "shapes-any-step",
            hr: 0.1,
            images: seeds()
                .map(|seed| {
                    synthetic::shapes(&ShapesSpec {
                        seed,
                        ..Default::default()
                    })
                })
                .collect(),
        },
        SyntheticSet {
            name: "mondrian",
            hr: 0.1,
            images: seeds()
                .map(|seed| {
                    synthetic::mondrian(&MondrianSpec {
                        seed,
                        ..Default::default()
                    })
                })
                .collect(),
        },
        SyntheticSet {
            name: "shadows",
            hr: 0.02,
            images: seeds()
                .map(|seed| {
                    synthetic::shadow_scene(128, 0.004 * seed as f32 + 0.004, 2, 0.002, seed)
                })
                .collect(),
        },
        SyntheticSet {
            name: "shapes-512",
            hr: 0.1,
            images: vec![synthetic::shapes(&ShapesSpec {
                width: 512,
                height: 512,
                shapes: 60,
                one_step_edges: true,
                noise_sigma: 0.02,
                ..Default::default()
            })],
        },
    ]
}

/// A NumPy `.npy` file (format 1.0, C order) of `shape` little-endian values of `dtype`
/// (`<f4`, `<u4`), `data` their bytes.
pub fn npy_bytes(dtype: &str, shape: (usize, usize), data: &[u8]) -> Vec<u8> {
    let mut header = format!(
        "{{'descr': '{dtype}', 'fortran_order': False, 'shape': ({}, {}), }}",
        shape.0, shape.1
    );
    // Magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    out.extend(data);
    out
}
