//! The mean-shift segmentation pipeline (thesis §5.5–§5.7, docs/method.md, Segment): filter → connected regions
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
/// The stages of [`MeanShiftStages`], run one after another.
pub fn segment_mean_shift(
    image: &Image,
    geometry: Option<&Labels>,
    params: &MeanShiftParams,
) -> MeanShiftSegmentation {
    let mut stages = MeanShiftStages::new(image.clone(), geometry.cloned(), *params);
    stages.filter();
    stages.connect();
    stages.merge();
    stages.refine_boundaries();
    stages.round();
    stages.refine_with_geometry();
    stages.finish()
}

/// The mean-shift segmentation of one image, stage by stage: the pipeline runs each stage as a
/// system of its own (over every light path type at once), [`segment_mean_shift`] runs them in
/// a row. Each stage must be called once, in the order of the methods; each records its wall
/// time in [`MeanShiftTimings`].
pub struct MeanShiftStages {
    image: Image,
    geometry: Option<Labels>,
    params: MeanShiftParams,
    /// σ̂ per channel (empty when no stage needs it).
    noise: Vec<f32>,
    filtered: Option<Filtered>,
    /// The bandwidth's hr (fusion, pruning and boundaries judge distances in it) and its inverse.
    hr: Vec<f32>,
    inv_hr: Vec<f32>,
    /// Connected regions of close modes (after the strip dissolve).
    connected: Option<Labels>,
    ramp: Option<RampMap>,
    labels: Option<Labels>,
    fused_regions: usize,
    timings: MeanShiftTimings,
}

impl MeanShiftStages {
    /// The segmentation of `image` before any stage ran.
    pub fn new(image: Image, geometry: Option<Labels>, params: MeanShiftParams) -> Self {
        Self {
            image,
            geometry,
            params,
            noise: Vec::new(),
            filtered: None,
            hr: Vec::new(),
            inv_hr: Vec::new(),
            connected: None,
            ramp: None,
            labels: None,
            fused_regions: 0,
            timings: MeanShiftTimings::default(),
        }
    }

    /// The stage timings so far.
    pub fn timings(&self) -> &MeanShiftTimings {
        &self.timings
    }

    fn filtered(&self) -> &Filtered {
        self.filtered.as_ref().expect("filter() runs first")
    }

    fn labels(&mut self) -> &mut Labels {
        self.labels.as_mut().expect("merge() runs first")
    }

    /// The noise estimate σ̂ (when a later stage needs it) and mean-shift filtering.
    pub fn filter(&mut self) {
        let params = &self.params;
        let clock = Instant::now();
        // σ̂ for the filter's noise floor, the standard errors of fusion by means and the
        // boundary box; estimated once.
        let noise = (params.filter_noise_floor.is_some()
            || matches!(params.fusion, Fusion::Means(_))
            || params.boundaries.is_some()
            || params.ramps.is_some())
        .then(|| estimate_noise(&self.image));
        self.timings.noise = clock.elapsed();
        let clock = Instant::now();
        let filtered = mean_shift_filter_with_noise(&self.image, params, noise.as_deref());
        self.timings.filter = clock.elapsed();
        // Fusion, pruning and boundaries judge distances in the bandwidth's hr, not the filter's.
        self.hr = if params.filter_noise_floor.is_some() {
            resolve_bandwidth(&self.image, &params.bandwidth).1
        } else {
            filtered.hr.clone()
        };
        self.inv_hr = self.hr.iter().map(|h| 1.0 / h).collect();
        self.noise = noise.unwrap_or_default();
        self.filtered = Some(filtered);
    }

    /// Connected regions of close modes, and soft-edge strips dissolved.
    pub fn connect(&mut self) {
        let clock = Instant::now();
        let params = &self.params;
        let mut connected = connect_modes(self.filtered(), params);
        // Pixels on a ramp (with the dissolve's test, or its default when it is off): the strip
        // dissolve's and the strip sides' input, and the boundary refinement's flat ground.
        let ramp_test = params.ramps.unwrap_or(RampDissolve::DEFAULT);
        let ramp = (params.ramps.is_some()
            || params
                .boundaries
                .is_some_and(|b| b.flat_levels || b.strip_sides))
        .then(|| RampMap::new(&self.image, &self.noise, &self.inv_hr, &ramp_test));
        if let (Some(ramps), Some(map)) = (&params.ramps, &ramp) {
            connected = dissolve_ramps_with(
                &connected,
                &self.image,
                map,
                &self.inv_hr,
                ramps,
                params.connectivity,
            );
        }
        self.ramp = ramp;
        self.connected = Some(connected);
        self.timings.connect = clock.elapsed();
    }

    /// Fusion of neighbouring regions (transitive, or by region means), then pruning of small
    /// regions: one region graph, contracted in place, pixels relabelled once.
    pub fn merge(&mut self) {
        let clock = Instant::now();
        let (params, image, inv_hr) = (&self.params, &self.image, &self.inv_hr);
        let filtered = self.filtered.as_ref().expect("filter() runs first");
        let connected = self.connected.as_ref().expect("connect() runs first");
        let mut graph = match params.fusion {
            Fusion::Transitive => {
                let mut graph = RegionGraph::new(connected, filtered, params.connectivity);
                graph.fuse(inv_hr, params);
                graph
            }
            Fusion::Means(fusion) => {
                let fusion = MeanFusion {
                    input_check: fusion
                        .input_check
                        .filter(|c| c.applies(&self.noise, &self.hr)),
                    ..fusion
                };
                let input = (fusion.mean_of == MeanOf::Input || fusion.input_check.is_some())
                    .then_some(image);
                let mut graph =
                    RegionGraph::with_input(connected, filtered, input, params.connectivity)
                        .count_near_zero(connected, filtered, inv_hr, params);
                match fusion.order {
                    FusionOrder::Passes => {
                        graph.fuse_by_means(inv_hr, &self.noise, &fusion, params)
                    }
                    FusionOrder::ClosestFirst => graph.fuse_by_means_closest_first(
                        inv_hr,
                        &self.noise,
                        &fusion,
                        params,
                        None,
                    ),
                }
                graph
            }
        };
        self.fused_regions = graph.len();
        self.timings.fuse = clock.elapsed();
        let clock = Instant::now();
        graph.prune(inv_hr, image.len(), params);
        self.labels = Some(graph.relabel(connected));
        self.timings.prune = clock.elapsed();
    }

    /// With [`BoundaryRefinement`](super::BoundaryRefinement): unexplained blobs split off,
    /// boundaries refined by local means, strip sides, disconnected pieces split, flat
    /// neighbours rejoined, necks split.
    pub fn refine_boundaries(&mut self) {
        let clock = Instant::now();
        if let Some(b) = self.params.boundaries {
            let mut labels = self.labels.take().expect("merge() runs first");
            let (params, image, inv_hr, noise) =
                (&self.params, &self.image, &self.inv_hr, &self.noise);
            let filtered = self.filtered.as_ref().expect("filter() runs first");
            // One set of box means for the blob split and the refinement.
            let boxes = BoxMeans::new(image, b.radius_for(noise, &self.hr));
            if let Some(blobs) = b.blobs.filter(|s| s.applies(noise, &self.hr)) {
                labels = split_unexplained_with(
                    &labels,
                    image,
                    &boxes,
                    inv_hr,
                    noise,
                    &blobs,
                    params.connectivity,
                );
            }
            labels = refine_boundaries_with(
                &labels,
                image,
                &boxes,
                self.ramp
                    .as_ref()
                    .filter(|_| b.flat_levels)
                    .map(|m| &m.on[..]),
                inv_hr,
                b.max_passes,
                params.connectivity,
            );
            if b.strip_sides
                && let Some(map) = &self.ramp
            {
                let min_piece = b.necks.unwrap_or(NeckSplit::DEFAULT).min_core;
                let keep_radius = params.ramps.unwrap_or(RampDissolve::DEFAULT).keep_radius;
                labels = strips_to_sides(
                    &labels,
                    image,
                    map,
                    inv_hr,
                    keep_radius,
                    min_piece,
                    params.connectivity,
                );
            }
            if b.split {
                let pieces = split_disconnected(&labels, params.connectivity);
                if pieces.count != labels.count {
                    let mut graph = RegionGraph::new(&pieces, filtered, params.connectivity);
                    graph.prune(inv_hr, image.len(), params);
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
                let flat = flat_regions(&labels, image, noise, rejoin.max_variance);
                let mut graph =
                    RegionGraph::with_input(&labels, filtered, Some(image), params.connectivity)
                        .count_near_zero(&labels, filtered, inv_hr, params);
                graph.fuse_by_means_closest_first(inv_hr, noise, &fusion, params, Some(&flat));
                labels = graph.relabel(&labels);
            }
            if let Some(necks) = b.necks {
                let flat = flat_regions(&labels, image, noise, necks.max_variance);
                labels = split_necks(
                    &labels,
                    necks.radius,
                    necks.min_core,
                    params.connectivity,
                    &flat,
                );
            }
            self.labels = Some(labels);
        }
        self.timings.boundaries = clock.elapsed();
    }

    /// Rounding (§5.7), sequential as the thesis did it or order-independent.
    pub fn round(&mut self) {
        let clock = Instant::now();
        if let Some(rounding) = self.params.rounding {
            let geometry = self.geometry.as_ref();
            let labels = self.labels.as_ref().expect("merge() runs first");
            let mut rounded = match rounding.mode {
                RoundingMode::Sequential => {
                    let order: Vec<u32> = (0..labels.count as u32).collect();
                    round_sequential(labels, geometry, rounding.radius, &order)
                }
                RoundingMode::Symmetric => round_symmetric(labels, geometry, rounding.radius),
            };
            relabel_contiguous(&mut rounded);
            *self.labels() = rounded;
        }
        self.timings.round = clock.elapsed();
    }

    /// Refinement by the geometric segmentation (regions split at object borders).
    pub fn refine_with_geometry(&mut self) {
        let clock = Instant::now();
        if self.params.refine_with_geometry
            && let Some(geometry) = &self.geometry
        {
            let labels = self.labels.as_ref().expect("merge() runs first");
            let refined = refine_with_geometry(labels, geometry, self.params.connectivity);
            *self.labels() = refined;
        }
        self.timings.refine = clock.elapsed();
    }

    /// The connected regions of close modes (after [`connect`](Self::connect)).
    pub fn connected_labels(&self) -> Option<&Labels> {
        self.connected.as_ref()
    }

    /// The current regions (after the last stage that ran; `None` before merging).
    pub fn current_labels(&self) -> Option<&Labels> {
        self.labels.as_ref()
    }

    /// The result, once every stage ran.
    pub fn finish(self) -> MeanShiftSegmentation {
        MeanShiftSegmentation {
            labels: self.labels.expect("every stage ran"),
            filtered: self.filtered.expect("every stage ran"),
            connected_regions: self.connected.map_or(0, |c| c.count),
            fused_regions: self.fused_regions,
            timings: self.timings,
        }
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
