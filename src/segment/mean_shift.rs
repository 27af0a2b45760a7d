//! The mean-shift segmentation pipeline (thesis §5.5–§5.7, SPEC §5): filter → connected regions
//! of close modes → soft-edge strips dissolved → fusion (transitive, or by region means) →
//! pruning → unexplained blobs split off → boundary refinement → rejoin → necks split →
//! rounding → refinement by the geometry.

use std::time::{Duration, Instant};

use super::boundary::{refine_boundaries_with, split_disconnected, split_unexplained_with};
use super::filter::{Filtered, mean_shift_filter_with_noise, resolve_bandwidth};
use super::image::{Image, Labels};
use super::merge::{RegionGraph, connect_modes};
use super::noise::estimate_noise;
use super::params::{
    Fusion, FusionOrder, MeanFusion, MeanOf, MeanShiftParams, NeckSplit, RampDissolve, RoundingMode,
};
use super::ramps::{RampMap, dissolve_ramps_with, split_necks, strips_to_sides};
use super::regions::{BoxMeans, RegionStats, relabel_contiguous};
use super::rounding::{refine_with_geometry, round_sequential, round_symmetric};

/// Wall-clock time of each stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MeanShiftTimings {
    /// The noise estimate σ̂ (when a stage needs it).
    pub noise: Duration,
    /// Mean-shift filtering.
    pub filter: Duration,
    /// Connected regions of close modes.
    pub connect: Duration,
    /// Fusion of neighbouring regions.
    pub fuse: Duration,
    /// Pruning of small regions.
    pub prune: Duration,
    /// Boundary refinement by local means.
    pub boundaries: Duration,
    /// Rounding.
    pub round: Duration,
    /// Refinement by the geometric segmentation.
    pub refine: Duration,
}

impl MeanShiftTimings {
    /// Filtering + fusion + pruning (with the noise estimate, connecting and boundary
    /// refinement): the stage of the speed target.
    pub fn core(&self) -> Duration {
        self.noise + self.filter + self.connect + self.fuse + self.prune + self.boundaries
    }

    /// All stages.
    pub fn total(&self) -> Duration {
        self.core() + self.round + self.refine
    }
}

/// The result of [`segment_mean_shift`].
#[derive(Clone, Debug, PartialEq)]
pub struct MeanShiftSegmentation {
    /// Final regions, contiguous ids.
    pub labels: Labels,
    /// The filtered image (modes) and filter statistics.
    pub filtered: Filtered,
    /// Regions after connecting, before fusion (count only).
    pub connected_regions: usize,
    /// Regions after fusion, before pruning.
    pub fused_regions: usize,
    /// Stage timings.
    pub timings: MeanShiftTimings,
}

/// Segments `image` by mean shift. `geometry` (object ids per pixel) holds rounding back from
/// geometric borders and drives the refinement; without it both treat the image as one object.
pub fn segment_mean_shift(
    image: &Image,
    geometry: Option<&Labels>,
    params: &MeanShiftParams,
) -> MeanShiftSegmentation {
    let mut timings = MeanShiftTimings::default();
    let mut clock = Instant::now();
    let mut lap = |slot: &mut Duration| {
        let now = Instant::now();
        *slot = now - clock;
        clock = now;
    };
    // σ̂ for the filter's noise floor, the standard errors of fusion by means and the
    // boundary box; estimated once.
    let noise = (params.filter_noise_floor.is_some()
        || matches!(params.fusion, Fusion::Means(_))
        || params.boundaries.is_some()
        || params.ramps.is_some())
    .then(|| estimate_noise(image));
    lap(&mut timings.noise);
    let filtered = mean_shift_filter_with_noise(image, params, noise.as_deref());
    lap(&mut timings.filter);
    // Fusion, pruning and boundaries judge distances in the bandwidth's hr, not the filter's.
    let hr = if params.filter_noise_floor.is_some() {
        resolve_bandwidth(image, &params.bandwidth).1
    } else {
        filtered.hr.clone()
    };
    let inv_hr: Vec<f32> = hr.iter().map(|h| 1.0 / h).collect();
    let noise = noise.unwrap_or_default();
    let mut connected = connect_modes(&filtered, params);
    // Pixels on a ramp (with the dissolve's test, or its default when it is off): the strip
    // dissolve's and the strip sides' input, and the boundary refinement's flat ground.
    let ramp_test = params.ramps.unwrap_or(RampDissolve::DEFAULT);
    let ramp = (params.ramps.is_some()
        || params
            .boundaries
            .is_some_and(|b| b.flat_levels || b.strip_sides))
    .then(|| RampMap::new(image, &noise, &inv_hr, &ramp_test));
    if let (Some(ramps), Some(map)) = (&params.ramps, &ramp) {
        connected =
            dissolve_ramps_with(&connected, image, map, &inv_hr, ramps, params.connectivity);
    }
    lap(&mut timings.connect);
    // One region graph for fusion and pruning: built from the connected regions, contracted in
    // place, pixels relabelled once.
    let mut graph = match params.fusion {
        Fusion::Transitive => {
            let mut graph = RegionGraph::new(&connected, &filtered, params.connectivity);
            graph.fuse(&inv_hr, params);
            graph
        }
        Fusion::Means(fusion) => {
            let fusion = MeanFusion {
                input_check: fusion.input_check.filter(|c| c.applies(&noise, &hr)),
                ..fusion
            };
            let input =
                (fusion.mean_of == MeanOf::Input || fusion.input_check.is_some()).then_some(image);
            let mut graph =
                RegionGraph::with_input(&connected, &filtered, input, params.connectivity)
                    .count_near_zero(&connected, &filtered, &inv_hr, params);
            match fusion.order {
                FusionOrder::Passes => graph.fuse_by_means(&inv_hr, &noise, &fusion, params),
                FusionOrder::ClosestFirst => {
                    graph.fuse_by_means_closest_first(&inv_hr, &noise, &fusion, params, None)
                }
            }
            graph
        }
    };
    let fused_regions = graph.len();
    lap(&mut timings.fuse);
    graph.prune(&inv_hr, image.len(), params);
    let mut labels = graph.relabel(&connected);
    lap(&mut timings.prune);
    if let Some(b) = params.boundaries {
        // One set of box means for the blob split and the refinement.
        let boxes = BoxMeans::new(image, b.radius_for(&noise, &hr));
        if let Some(blobs) = b.blobs.filter(|s| s.applies(&noise, &hr)) {
            labels = split_unexplained_with(
                &labels,
                image,
                &boxes,
                &inv_hr,
                &noise,
                &blobs,
                params.connectivity,
            );
        }
        labels = refine_boundaries_with(
            &labels,
            image,
            &boxes,
            ramp.as_ref().filter(|_| b.flat_levels).map(|m| &m.on[..]),
            &inv_hr,
            b.max_passes,
            params.connectivity,
        );
        if b.strip_sides
            && let Some(map) = &ramp
        {
            let min_piece = b.necks.unwrap_or(NeckSplit::DEFAULT).min_core;
            labels = strips_to_sides(
                &labels,
                image,
                map,
                &inv_hr,
                ramp_test.keep_radius,
                min_piece,
                params.connectivity,
            );
        }
        if b.split {
            let pieces = split_disconnected(&labels, params.connectivity);
            if pieces.count != labels.count {
                let mut graph = RegionGraph::new(&pieces, &filtered, params.connectivity);
                graph.prune(&inv_hr, image.len(), params);
                labels = graph.relabel(&pieces);
            }
        }
        if let Some(rejoin) = b.rejoin {
            let fusion = MeanFusion {
                radius: rejoin.radius,
                z: rejoin.z,
                mean_of: MeanOf::Input,
                order: FusionOrder::ClosestFirst,
                input_check: None,
            };
            let flat = flat_regions(&labels, image, &noise, rejoin.max_variance);
            let mut graph =
                RegionGraph::with_input(&labels, &filtered, Some(image), params.connectivity)
                    .count_near_zero(&labels, &filtered, &inv_hr, params);
            graph.fuse_by_means_closest_first(&inv_hr, &noise, &fusion, params, Some(&flat));
            labels = graph.relabel(&labels);
        }
        if let Some(necks) = b.necks {
            let flat = flat_regions(&labels, image, &noise, necks.max_variance);
            labels = split_necks(
                &labels,
                necks.radius,
                necks.min_core,
                params.connectivity,
                &flat,
            );
        }
    }
    lap(&mut timings.boundaries);
    if let Some(rounding) = params.rounding {
        labels = match rounding.mode {
            RoundingMode::Sequential => {
                let order: Vec<u32> = (0..labels.count as u32).collect();
                round_sequential(&labels, geometry, rounding.radius, &order)
            }
            RoundingMode::Symmetric => round_symmetric(&labels, geometry, rounding.radius),
        };
        relabel_contiguous(&mut labels);
    }
    lap(&mut timings.round);
    if params.refine_with_geometry
        && let Some(geometry) = geometry
    {
        labels = refine_with_geometry(&labels, geometry, params.connectivity);
    }
    lap(&mut timings.refine);
    MeanShiftSegmentation {
        labels,
        filtered,
        connected_regions: connected.count,
        fused_regions,
        timings,
    }
}

/// Whether each region of `labels` is flat: the sample variance of its input values is at most
/// `max_variance` × σ̂² (`noise`) on every channel, as for a region of one level with noise σ̂
/// and a few border pixels. A strip along a soft edge holds the ramp's spread besides the noise.
fn flat_regions(labels: &Labels, image: &Image, noise: &[f32], max_variance: f32) -> Vec<bool> {
    let stats = RegionStats::compute(labels, image);
    let c = image.channels;
    // Σ (v − mean)² per region and channel.
    let mut squares = vec![0f64; labels.count * c];
    for (i, &l) in labels.labels.iter().enumerate() {
        let l = l as usize;
        for (k, (&v, &m)) in image.pixel(i).iter().zip(stats.mean(l)).enumerate() {
            squares[l * c + k] += f64::from(v - m).powi(2);
        }
    }
    (0..labels.count)
        .map(|l| {
            let n = stats.area[l] as f64;
            n >= 2.0
                && (0..c).all(|k| {
                    squares[l * c + k] / (n - 1.0)
                        <= f64::from(noise[k]).powi(2) * f64::from(max_variance)
                })
        })
        .collect()
}
