//! Image segmentation kernels (docs/method.md, Segment, thesis §3.6.1 and §5.3–§5.8): pure image processing on
//! an [`Image`] of range vectors (per-pixel relative light-path-type contributions), producing
//! [`Labels`]. The ECS systems and the `segment` command build on these.
//!
//! - [`segment_mean_shift`] — Comaniciu & Meer's joint spatial–range mean shift as in EDISON
//!   ([`mean_shift_filter`] → [`connect_modes`] → [`fuse_regions`] → [`prune_regions`];
//!   or fusion by region means with standard errors from [`estimate_noise`], and
//!   [`refine_boundaries`] after pruning — [`Fusion`], [`BoundaryRefinement`]), with
//!   the thesis's refinements switchable in [`MeanShiftParams`]: near-zero protection (§5.6.2),
//!   adaptive minimum size (§5.6.3), rounding (§5.7, [`round_sequential`] as the thesis did it
//!   and the order-independent [`round_symmetric`]) and [`refine_with_geometry`].
//! - [`pyramid_segment`] — DD05's rectangular quadtree (§3.6.1).
//! - [`edge_segment`] — Laplacian zero crossings and a flood fill (§5.4), kept to show its leak.
//! - [`Segmenter`] — the one place a method choice maps to its kernel; [`label_colours`] for
//!   false-colour pictures of label maps.
//! - [`synthetic`] — test images with ground truth; [`adjusted_rand_index`] to score against it.
//!
//! Conventions: 8-connectivity by default (EDISON's fill; [`Connectivity::Four`] selectable),
//! region numbering never influences a partition except in the thesis's sequential rounding,
//! and all parallel work is split into fixed chunks so results do not depend on thread count.

#![warn(missing_docs)]

mod ari;
mod boundary;
mod edges;
mod filter;
mod image;
mod mean_shift;
mod merge;
mod noise;
mod params;
mod pyramid;
mod ramps;
mod regions;
mod rounding;
mod segmenter;
pub mod synthetic;

pub use ari::adjusted_rand_index;
pub use boundary::{refine_boundaries, split_disconnected, split_unexplained};
pub use edges::{EdgeParams, EdgeSegmentation, edge_segment, laplacian, zero_crossings};
pub use filter::{
    FilterStats, Filtered, TILE, mean_shift_filter, pilot_density, resolve_bandwidth, silverman_hr,
    variable_scale,
};
pub use image::{Connectivity, Image, Labels, Rect, box_blur};
pub use mean_shift::{
    MeanShiftSegmentation, MeanShiftStages, MeanShiftTimings, segment_mean_shift,
};
pub use merge::{connect_modes, fuse_regions, prune_regions};
pub use noise::estimate_noise;
pub use params::{
    AdaptiveMinRegion, Bandwidth, BlobSplit, BoundaryRefinement, FilterBorder, Fusion, FusionOrder,
    InputCheck, Kernel, MeanFusion, MeanOf, MeanShiftParams, MinRegion, NEAR_ZERO_EPSILON,
    NeckSplit, PruneOrder, RampDissolve, Rejoin, Rounding, RoundingMode, SpeedUp,
};
pub use pyramid::{Pyramid, PyramidParams, pyramid_segment, rectangle_error};
pub use ramps::{dissolve_ramps, ramp_pixels, split_necks};
pub use regions::{Adjacency, RegionStats, connected_components, relabel_contiguous};
pub use rounding::{refine_with_geometry, round_sequential, round_symmetric};
pub use segmenter::{Segmentation, Segmenter, label_colours, region_colour};
