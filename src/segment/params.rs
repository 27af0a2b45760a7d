//! Typed parameters of the mean-shift segmenter, with named presets (the obvhs
//! `BvhBuildParams::medium_build()` pattern): [`MeanShiftParams::edison`] is Comaniciu & Meer's
//! reference pipeline, [`MeanShiftParams::thesis`] adds every refinement of thesis §5.6–§5.7
//! exactly as the thesis ran them, [`MeanShiftParams::glimpse`] (the default) swaps the
//! thesis's order-dependent rounding for the order-independent one, and
//! [`MeanShiftParams::robust`] is EDISON with fusion by region means and boundary refinement.

use super::image::Connectivity;

/// The profile `g` that weights the points of the window in the mean (the "shadow" of the
/// density kernel, Comaniciu & Meer 2002 eq. 13–20). The joint kernel is the product of a
/// spatial and a range profile (C&M eq. 35); every profile is truncated at normalised distance 1,
/// so all three scan the same (2hs+1)² window and `hr` keeps its meaning "window radius".
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Kernel {
    /// Uniform weights inside the window (EDISON). Climbs an Epanechnikov density estimate.
    #[default]
    Flat,
    /// Weights `1 − d²`. Climbs a biweight density estimate.
    Epanechnikov,
    /// Weights `exp(−d²/(2σ²))` with σ = h/3, cut off at d = 1 (3σ, weight e^−4.5 ≈ 0.011).
    /// A Gaussian of standard deviation `s` therefore corresponds to a bandwidth `h = 3s`.
    Gaussian,
}

impl Kernel {
    /// Weight of a point at normalised squared distance `d2 < 1` in the mean.
    #[inline(always)]
    pub fn weight(self, d2: f32) -> f32 {
        match self {
            Kernel::Flat => 1.0,
            Kernel::Epanechnikov => 1.0 - d2,
            Kernel::Gaussian => (-4.5 * d2).exp(),
        }
    }

    /// The density profile `k` whose gradient this kernel's mean shift climbs (`g = −k′` up to
    /// a constant), used for the pilot density of the variable bandwidth.
    #[inline(always)]
    pub fn density(self, d2: f32) -> f32 {
        match self {
            Kernel::Flat => 1.0 - d2,
            Kernel::Epanechnikov => (1.0 - d2) * (1.0 - d2),
            Kernel::Gaussian => (-4.5 * d2).exp(),
        }
    }
}

/// How the spatial bandwidth `hs` (pixels) and the range bandwidth `hr` (range units) are
/// chosen (thesis §5.6.1, docs/method.md, Segment).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bandwidth {
    /// The same `hr` for every channel and pixel; the thesis's empirical `hr = 0.02`.
    Fixed {
        /// Spatial window radius in pixels.
        hs: f32,
        /// Range window radius.
        hr: f32,
    },
    /// Silverman's rule per range channel: `h = (4σ⁵ / 3n)^{1/5} ≈ 1.06 σ n^{−1/5}`, σ the
    /// channel's standard deviation over the image, n its pixel count.
    Silverman {
        /// Spatial window radius in pixels.
        hs: f32,
    },
    /// Variable-bandwidth mean shift (Comaniciu, Ramesh & Meer 2001) on the range bandwidth:
    /// a pilot density f̂ at each pixel with the fixed `(hs, hr)`, then
    /// `h(xᵢ) = hr · (λ / f̂(xᵢ))^{1/2}` with `log λ = n⁻¹ Σ log f̂(xᵢ)`; each data point weighs
    /// in with its own bandwidth (sample-point estimator). The thesis found it worse.
    Variable {
        /// Spatial window radius in pixels (not varied).
        hs: f32,
        /// The pilot range bandwidth `h₀`.
        hr: f32,
    },
}

impl Bandwidth {
    /// The spatial bandwidth.
    pub fn hs(&self) -> f32 {
        match *self {
            Bandwidth::Fixed { hs, .. }
            | Bandwidth::Silverman { hs }
            | Bandwidth::Variable { hs, .. } => hs,
        }
    }
}

/// EDISON's basin-of-attraction speed-ups. Both are sequential by nature; here they run
/// sequentially inside fixed 32×32 tiles (tiles in parallel, each with its own mode table), so
/// the result does not depend on the thread count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SpeedUp {
    /// Every pixel climbs to its own mode.
    None,
    /// A pixel whose lattice site a trajectory passes (range within `basin_radius`) is given
    /// that trajectory's mode; a trajectory reaching a site that already has a mode stops there
    /// and takes it.
    #[default]
    Medium,
    /// Medium, and also every pixel of the tile within the joint ball
    /// ‖(Δxy/hs, Δr/hr)‖ < `basin_radius` around each point of the path. (EDISON takes every
    /// pixel of the spatial window whose range is close; that lost 0.055 of ARI against no
    /// speed-up on our synthetic set, the ball about 0.02.)
    High,
}

/// The adaptive minimum region size of thesis §5.6.3 (docs/method.md, Segment step 3):
/// `M_field = √A / C` and
/// `M(region) = M_field · (1 + (α − 1)·(e^{β(1 − L/Lmax)} − 1)/(e^β − 1))`, α = √A,
/// so the most important region (L = Lmax) needs `M_field` pixels and a zero one `α·M_field = A/C`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveMinRegion {
    /// `C` in `M_field = √A / C` (thesis: 4).
    pub c: f32,
    /// Shape parameter β (thesis: 5).
    pub beta: f32,
    /// The region's `L` is the larger of its own mean's length and that of its *core*: the
    /// brightest region of at least `M_field` pixels it was merged from during pruning. The
    /// thesis (`false`) takes the region's mean alone, so a caustic whose brightness ramps from
    /// its peak down to 0 is judged by the mean of the whole ramp, far below `Lmax` (which its
    /// own peak sets), and needs many times the pixels of a flat caustic as bright as its core;
    /// with `true`, merging a spot's fainter rim into its core never makes it less important.
    /// Uniform regions are unaffected (core and region have the same mean). Only regions that
    /// pruning merges have a core, so this matters with [`PruneOrder::SmallestFirst`], where
    /// a spot's rings join into a core before anything joins them to the floor.
    pub inherit_core: bool,
}

impl AdaptiveMinRegion {
    /// The thesis's constants, C = 4 and β = 5, `L` from the region's own mean.
    pub const THESIS: Self = Self {
        c: 4.0,
        beta: 5.0,
        inherit_core: false,
    };

    /// glimpse's default: the thesis's constants, `L` inherited from the region's core.
    pub const GLIMPSE: Self = Self {
        inherit_core: true,
        ..Self::THESIS
    };

    /// `M_field` for an image of `area` pixels.
    pub fn field(&self, area: usize) -> f32 {
        (area as f32).sqrt() / self.c
    }

    /// `M(region)` for a region whose range vector has length `l`, `lmax` the largest in the
    /// image. With `lmax = 0` (nothing stands out) every region gets `M_field`.
    pub fn min_size(&self, area: usize, l: f32, lmax: f32) -> f32 {
        let alpha = (area as f32).sqrt();
        let ratio = if lmax > 0.0 {
            (l / lmax).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let shape = ((self.beta * (1.0 - ratio)).exp() - 1.0) / (self.beta.exp() - 1.0);
        self.field(area) * (1.0 + (alpha - 1.0) * shape)
    }
}

/// The order in which pruning merges small regions into their neighbours.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PruneOrder {
    /// Every small region of a pass chooses its neighbour from the statistics at the start of
    /// the pass, all choices are joined at once (union–find), and passes repeat. A chain of
    /// small regions — the one-pixel rings mean shift cuts a smooth ramp into at a small hr —
    /// joins end to end in one pass into whatever its outermost ring chose, usually the floor.
    #[default]
    Passes,
    /// One merge at a time: the smallest small region (ties: the one whose first pixel comes
    /// first in raster order) joins its neighbour closest in range, and the merged region's
    /// mean, size and minimum size are re-evaluated before the next choice. Small fragments
    /// join their most similar neighbours before larger regions are considered, so the rings
    /// of one ramp join each other before they join the floor. Depends only on areas, means
    /// and first pixels — not on how regions are numbered.
    SmallestFirst,
}

/// Which values a region's mean is taken over in [`Fusion::Means`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeanOf {
    /// The filtered modes (spatially smoothed: the better estimate for small regions).
    Modes,
    /// The input values (unbiased by the filter's choice of mode near edges).
    Input,
}

/// The order in which [`Fusion::Means`] joins regions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FusionOrder {
    /// Passes to a fixed point: in each pass every region joins its closest neighbour in range
    /// among those *larger* than itself (area, ties: the earlier first pixel) when the pair
    /// passes the test, all choices at once. Joining only into a larger neighbour keeps
    /// chains from crossing an edge: the two sides of an edge are each larger than the strips
    /// of intermediate modes between them, so a strip joins one side and never links the two.
    /// But when noise of the order of the contrast breaks a region into many fragments, its
    /// largest fragment has only the other side as a larger neighbour, and when that fragment
    /// is mixed enough to pass the test the whole region follows it across the edge.
    Passes,
    /// One merge at a time, the passing pair of neighbours whose means are closest first
    /// (ties: the pair's first pixels), the merged region's pairs tested again after each
    /// merge (statistical region merging's order, Nock & Nielsen 2004). A region's fragments,
    /// whose means are far closer than hr, join each other before any pair across an edge
    /// (2·radius·hr apart) comes up, so by then each side is judged by the mean and size of
    /// all its fragments together: about 0.9 c of noise where the passes held c / 2
    /// (BENCHMARKS). Cost: every merge re-tests all neighbours of the merged region (the heap
    /// keeps one entry per region, so a background absorbing thousands of fragments costs
    /// tests, not heap traffic) — 0.6 s on a 512² image at σ = 0.75 c where the passes take
    /// 30 ms (128²: milliseconds).
    #[default]
    ClosestFirst,
}

/// Fusion by region means with standard errors: neighbouring regions join when the distance
/// between their means is below `radius · hr + z · σ̂ · √(1/nₐ + 1/n_b)` (σ̂ the image's noise
/// estimate, [`estimate_noise`](super::estimate_noise), per channel in units of hr), in the
/// [`FusionOrder`] of `order`. Means average the noise out in proportion to region size, so
/// large fragments of one region fuse while regions `2·radius·hr` apart stay apart, and small
/// fragments (whose means are uncertain) join their most similar neighbour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanFusion {
    /// Distance between means, in units of hr, below which regions fuse for sure (1: half
    /// the contrast when hr = contrast / 2).
    pub radius: f32,
    /// Standard errors of the difference of the two means added to the radius.
    pub z: f32,
    /// Modes or input values.
    pub mean_of: MeanOf,
    /// Passes, or closest pair first.
    pub order: FusionOrder,
    /// With `Some`, a pair must also pass the test on the means of its *input* values
    /// ([`InputCheck`]); the order, and the first test, stay on `mean_of`.
    pub input_check: Option<InputCheck>,
}

/// The second test of [`MeanFusion::input_check`]: the distance of the two regions' mean
/// *input* values must also be below `radius · hr + z · SE`, on images whose noise σ̂ is at
/// most `max_noise · hr` (every channel). Why: the mean shift filter pulls the modes of a
/// thin strip or a small shape between two levels towards the nearer side, so a strip of a
/// frame between a background and an inner rectangle of the background's level can have mean
/// modes within hr of both, join one, and link the two; its input values keep the full
/// contrast. Above `max_noise · hr` the fragments, formed by modes that follow their own
/// noisy values, have input means further apart than the test allows and the background
/// falls apart (σ = 0.9 c: several images below 0.9 — BENCHMARKS, third round).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputCheck {
    /// Radius of the second test, in units of hr.
    pub radius: f32,
    /// The check applies when σ̂ ≤ `max_noise` · hr on every channel.
    pub max_noise: f32,
}

impl InputCheck {
    /// Radius 1, up to σ̂ = 1.25 hr (between σ = c/2, where it helps, and 0.75 c, where it
    /// neither helps nor harms, at hr = c/2).
    pub const DEFAULT: Self = Self {
        radius: 1.0,
        max_noise: 1.25,
    };

    /// Whether the check applies to an image of noise σ̂ `noise` at bandwidth `hr` (per
    /// channel).
    pub fn applies(&self, noise: &[f32], hr: &[f32]) -> bool {
        noise.iter().zip(hr).all(|(s, h)| *s <= self.max_noise * h)
    }
}

impl MeanFusion {
    /// radius 1, z = 3, means of the modes, closest pair first.
    pub const DEFAULT: Self = Self {
        radius: 1.0,
        z: 3.0,
        mean_of: MeanOf::Modes,
        order: FusionOrder::ClosestFirst,
        input_check: None,
    };
}

/// How neighbouring regions of close modes are fused after connecting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fusion {
    /// EDISON's: neighbours whose mean modes are closer than `fuse_radius · hr` join,
    /// transitively, passes repeated until none joins. With noise of the order of hr the
    /// modes scatter and chains of such pairs cross edges.
    Transitive,
    /// See [`MeanFusion`].
    Means(MeanFusion),
}

/// Boundary refinement after pruning ([`refine_boundaries`](super::refine_boundaries)): a
/// pixel on a region border joins the neighbouring region whose mean input value is closest to
/// the pixel's (2·`radius`+1)² box mean, in passes until nothing moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundaryRefinement {
    /// Box half-width (2: the ramp of a blur of half-width ≥ 2 stays linear across the box).
    pub radius: usize,
    /// Box half-width when the image's noise σ̂ ([`estimate_noise`](super::estimate_noise))
    /// exceeds hr on some channel (3: with truth's own regions as the start, a 7×7 box leaves
    /// ARI 0.92–0.95 at σ = 0.9 c against 0.90–0.95 for 5×5, while at σ ≤ c/2 the 5×5 box is
    /// as good or better — BENCHMARKS).
    pub noisy_radius: usize,
    /// At most this many passes (a border moves at most one pixel per pass).
    pub max_passes: u32,
    /// Split the regions the refinement leaves in several pieces into one region per connected
    /// piece, then prune the pieces too small to be regions
    /// ([`split_disconnected`](super::split_disconnected)). A border that moves back across a thin part — the side of a
    /// frame that fusion ran through — cuts a region in two; without the split the two pieces
    /// keep one label.
    pub split: bool,
    /// Before the refinement, give the blobs a region's mean does not explain a region of their
    /// own ([`split_unexplained`](super::split_unexplained)); the refinement then places their
    /// borders.
    pub blobs: Option<BlobSplit>,
    /// After the refinement (and the split), join neighbouring regions whose mean input
    /// values do not differ ([`Rejoin`]).
    pub rejoin: Option<Rejoin>,
    /// Last, split regions that are cores joined by thin necks ([`NeckSplit`]).
    pub necks: Option<NeckSplit>,
    /// Compare the box means with each region's *level* — its mean over its pixels off a ramp
    /// ([`ramp_pixels`](super::ramp_pixels), with [`RampDissolve`]'s test), when it has at
    /// least 9 of them — instead of its mean. A shadow that received the strip pixels on its
    /// side of a lit edge (0.8 → 0) has a mean of 0.011, above the 0.008 of the penumbra beside
    /// it, and refined by means the penumbra takes six columns of shadow (thesis-like shadow
    /// set, seed 1, with `near_zero`: ARI 0.869 → 0.999).
    pub flat_levels: bool,
    /// After the refinement, give the ramp pixels of a region that lies between the two
    /// sides of their ramp to the nearer side (`ramps::strips_to_sides`,
    /// needs the ramp test of `flat_levels`).
    pub strip_sides: bool,
}

/// The last step of [`BoundaryRefinement`] ([`split_necks`](super::split_necks)): a region that
/// is not flat (input variance above `max_variance` × σ̂², as [`Rejoin`] measures it) and whose
/// core — the pixels whose (2·`radius`+1)² window lies in the region — falls into two or more
/// connected pieces of at least `min_core` pixels becomes one region per piece. Why: two
/// rectangles of one level that a soft edge's strip of that level joins (a strip between 0.3 and
/// 0.7 passes 0.5, and runs from one 0.5 rectangle to another at a T-junction), or that meet
/// at a blurred corner, are one region after fusion; the strip or corner is a neck a few pixels
/// wide. Mondrian seed 8: ARI 0.742 → 0.919 (with [`RampDissolve`]). The cost: a
/// background whose parts connect through a gap narrower than the window is cut there (the
/// ground truth keeps it one region).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeckSplit {
    /// Half-width of the core's window (2: necks up to 4 pixels wide).
    pub radius: usize,
    /// Smallest core piece that becomes a region.
    pub min_core: usize,
    /// Regions with input variance at most this × σ̂² are flat and never split (2, as
    /// [`Rejoin::max_variance`]: without the condition held-out seed 21 at contrast 0.4,
    /// σ = c/2 falls 0.910 → 0.833).
    pub max_variance: f32,
}

impl NeckSplit {
    /// Window 5×5, cores of at least 64 pixels, regions with variance above 2 σ̂².
    pub const DEFAULT: Self = Self {
        radius: 2,
        min_core: 64,
        max_variance: 2.0,
    };
}

/// The last step of [`BoundaryRefinement`]: neighbouring *flat* regions join, closest pair
/// first, while their mean input values differ by less than `radius`·hr + `z`·SE — the blob
/// split's test read the other way, so what one splits off the other leaves alone. Flat: the
/// variance of the region's input values at most `max_variance` × σ̂² — a plateau, not a strip
/// along a soft edge (on the Mondrian set, strips of a ramp's middle level joined each other and
/// the rectangles of that level into one network: ARI 0.68–0.80 → 0.51–0.65 without the
/// condition). Fusion judged the
/// regions by the means of their modes, before the refinement moved their borders; this
/// judges the final regions by their values. It takes back what fusion split at high noise —
/// two regions of one level whose modes the filter pulled apart, the background's corner cut
/// off by a shape's region that refinement then pulled back — and nothing that differs by
/// more than half of fusion's radius. Measured on the seed grids (BENCHMARKS, sixth round):
/// σ = c/2 minima over seeds 1–12 0.926 → 0.945–0.948 at contrast 0.1–0.2, seed 18 at
/// contrast 0.4, σ = 0.9 c 0.783 → 0.940, no cell of seeds 1–24 worse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rejoin {
    /// Distance between mean input values, in units of hr, below which regions join besides
    /// `z` standard errors (0.5, the blob split's: 1 and 0.75 lose shapes from σ = 0.75 c, 0.3
    /// is worse at σ = c).
    pub radius: f32,
    /// Standard errors of the difference of the two means.
    pub z: f32,
    /// Largest variance of a region's input values, in units of σ̂², for it to take part (2:
    /// the one-step grids come out as without the condition — 1.5 loses seed 17 at contrast
    /// 0.4, 0.75 c, 0.885 → 0.858 — while a Mondrian edge strip, whose ramp spreads its values
    /// by several σ̂, stays out; at 4 some join, Mondrian 0.59–0.69).
    pub max_variance: f32,
}

impl Rejoin {
    /// Radius 0.5, z = 3, variance at most 2 σ̂².
    pub const DEFAULT: Self = Self {
        radius: 0.5,
        z: 3.0,
        max_variance: 2.0,
    };
}

/// Which connected regions [`dissolve_ramps`](super::dissolve_ramps) dissolves: those more than
/// `min_fraction` of whose pixels lie on a slope ([`ramp_pixels`](super::ramp_pixels)) that is
/// significant against the noise at `chi2` and at least `min_slope` hr per pixel — the strips a
/// soft edge leaves at its intermediate levels when it climbs several hr in a few pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RampDissolve {
    /// χ² (two degrees of freedom per channel) the 3×3 plane fit's slope must exceed.
    pub chi2: f32,
    /// Smallest slope, in hr per pixel.
    pub min_slope: f32,
    /// Fraction of a region's pixels on a ramp above which it is dissolved.
    pub min_fraction: f32,
    /// A region on a ramp whose mean input value lies within this many hr of a neighbour's
    /// that stays is not dissolved (fusion joins it there).
    pub keep_radius: f32,
}

impl RampDissolve {
    /// χ² > 16 (p ≈ 3·10⁻⁴ on flat ground, one channel), slope ≥ 0.2 hr per pixel, more than
    /// half of the region.
    pub const DEFAULT: Self = Self {
        chi2: 16.0,
        min_slope: 0.2,
        min_fraction: 0.5,
        keep_radius: 0.5,
    };
}

/// Which blobs [`split_unexplained`](super::split_unexplained) splits off: connected pixels of
/// one region whose box means (the refinement's box) lie more than `deviation`·hr from the
/// region's mean input value and within `deviation`·hr of each other, at least `min_area` of
/// them, whose mean input value differs from the rest of the region — and from every other
/// region they touch — by more than `radius`·hr + `z`·SE.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlobSplit {
    /// In units of hr (1: at hr = c/2, half the contrast — the box mean is nearer a level one
    /// contrast away than its region's).
    pub deviation: f32,
    /// Distance between means, in units of hr, a split blob must exceed besides `z` standard
    /// errors (0.5: half of fusion's radius; 0 splits borders' strips at low noise).
    pub radius: f32,
    /// Standard errors of the difference of the two mean input values.
    pub z: f32,
    /// Smallest blob split off, in pixels.
    pub min_area: usize,
    /// Only on images whose noise σ̂ exceeds `min_noise · hr` on some channel (1.25: above
    /// σ = c/2, where the input check keeps small shapes, at hr = c/2). With less noise fusion
    /// keeps the shapes, and at hr well below the contrast a soft edge's ramp deviates by more
    /// than hr from both sides — the split would cut it into strips (ARI 0.909 → 0.732 at
    /// σ 0.01, hr 0.02, 512²).
    pub min_noise: f32,
}

impl BlobSplit {
    /// Deviation 1, radius 0.5, z = 3, at least 20 pixels, above σ̂ = 1.25 hr.
    pub const DEFAULT: Self = Self {
        deviation: 1.0,
        radius: 0.5,
        z: 3.0,
        min_area: 20,
        min_noise: 1.25,
    };

    /// Whether the split applies to an image of noise σ̂ `noise` at bandwidth `hr` (per
    /// channel).
    pub fn applies(&self, noise: &[f32], hr: &[f32]) -> bool {
        noise.iter().zip(hr).any(|(s, h)| *s > self.min_noise * h)
    }
}

impl BoundaryRefinement {
    /// Box 5×5 (7×7 above σ̂ = hr), up to 8 passes, regions by their flat levels, unexplained
    /// blobs and disconnected pieces split, regions of one level rejoined, necks split.
    pub const DEFAULT: Self = Self {
        radius: 2,
        noisy_radius: 3,
        max_passes: 8,
        split: true,
        blobs: Some(BlobSplit::DEFAULT),
        rejoin: Some(Rejoin::DEFAULT),
        necks: Some(NeckSplit::DEFAULT),
        flat_levels: true,
        strip_sides: true,
    };

    /// The box half-width for an image of noise `noise` (σ̂ per channel) at range bandwidth
    /// `hr` (per channel).
    pub fn radius_for(&self, noise: &[f32], hr: &[f32]) -> usize {
        if noise.iter().zip(hr).any(|(s, h)| s > h) {
            self.noisy_radius
        } else {
            self.radius
        }
    }
}

/// Which regions pruning merges away.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MinRegion {
    /// No pruning.
    None,
    /// Regions with fewer pixels than this (EDISON's `minRegion`, default 20).
    Fixed(usize),
    /// Thesis §5.6.3.
    Adaptive(AdaptiveMinRegion),
}

/// The two rounding variants of §5.7.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoundingMode {
    /// The thesis's: region after region (ascending id), each closing applied to the current
    /// map and every pixel it adds taken over. Depends on the order.
    Sequential,
    /// All closings from the same input; a pixel claimed by other regions goes to the candidate
    /// owning most of its radius-n disc. Independent of how regions are numbered.
    Symmetric,
}

/// Rounding of region borders (thesis §5.7): per region, dilate then erode by `radius`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rounding {
    /// Radius n in pixels (thesis default 10; need not be an integer).
    pub radius: f32,
    /// Sequential (thesis) or order-independent.
    pub mode: RoundingMode,
}

/// What the filter's spatial window sees beyond the image border.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FilterBorder {
    /// The window is clipped to the image (EDISON). Near the border it holds only the pixels
    /// on the image side, so their spatial mean lies inward of the window's centre: a
    /// trajectory started at a border pixel drifts into the image even in a flat region, and a
    /// strip of background between a shape and the border climbs towards the shape's mode.
    #[default]
    Clip,
    /// The image is mirrored about its outermost pixels (`…, 2, 1, 0, 1, 2, …`), so a window
    /// near the border is full and a flat region's spatial mean stays at the centre: the
    /// density seen from a border pixel is that of an image continued smoothly, and no pixel
    /// drifts because of the border alone.
    Reflect,
}

/// Every knob of [`segment_mean_shift`](super::segment_mean_shift).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanShiftParams {
    /// Weight profile of the mean.
    pub kernel: Kernel,
    /// Bandwidth selection.
    pub bandwidth: Bandwidth,
    /// With `Some(k)`, the *filter's* range bandwidth is at least `k · σ̂` per channel (σ̂ from
    /// [`estimate_noise`](super::estimate_noise)), so that with noise above hr the window
    /// still averages the noise instead of each pixel climbing to a mode beside its own noisy
    /// value; connecting works at the filter's bandwidth, while fusion, pruning and boundary
    /// refinement keep the bandwidth's hr (the contrast that may be fused). Below σ̂ = hr / k
    /// nothing changes.
    pub filter_noise_floor: Option<f32>,
    /// The filter's window at the image border.
    pub filter_border: FilterBorder,
    /// Basin-of-attraction reuse.
    pub speedup: SpeedUp,
    /// Normalised distance within which a trajectory claims or adopts a pixel's basin: range
    /// distance / hr for the site under the path (EDISON: √0.5), joint distance for the high
    /// speed-up's ball. 0.5 for both.
    pub basin_radius: f32,
    /// A trajectory stops when its shift, in bandwidth-normalised joint units
    /// ‖(Δxy/hs, Δr/hr)‖, is below this. 0.02: EDISON's 0.1 in original units is ≈ 0.015 at its
    /// usual bandwidths; at 0.1 the Gaussian kernel, whose steps are short, stops almost at once.
    pub convergence: f32,
    /// … or after this many shifts.
    pub max_iterations: u32,
    /// Neighbourhood for regions, adjacency and rounding.
    pub connectivity: Connectivity,
    /// Neighbouring pixels join a region when their modes are closer than this × hr.
    pub connect_radius: f32,
    /// Neighbouring regions fuse (transitively, until stable) when their mean modes are closer
    /// than this × hr.
    pub fuse_radius: f32,
    /// The fusion rule (`fuse_radius` applies to [`Fusion::Transitive`]).
    pub fusion: Fusion,
    /// Thesis §5.6.2: with `Some(ε)`, a mode m is "near zero" when ‖m/hr‖² < ε, and a near-zero
    /// mode is never connected or fused with one that is not. A region is near zero when its
    /// mean mode is ([`Fusion::Transitive`]) or when most of its pixels' modes are
    /// ([`Fusion::Means`]).
    pub near_zero: Option<f32>,
    /// Pruning of small regions into the neighbour closest in range (ties: the larger).
    pub min_region: MinRegion,
    /// The order of pruning's merges.
    pub prune_order: PruneOrder,
    /// Soft-edge strips dissolved into their sides after connecting, before fusion.
    pub ramps: Option<RampDissolve>,
    /// Boundary refinement by local means, after pruning.
    pub boundaries: Option<BoundaryRefinement>,
    /// Border rounding (§5.7), geometric borders held fixed.
    pub rounding: Option<Rounding>,
    /// Split regions at the borders of the geometric segmentation (docs/method.md, Segment step 5).
    pub refine_with_geometry: bool,
}

/// ε of the near-zero test: ‖m‖ < √0.1·hr ≈ 0.32 hr (0.0063 at hr = 0.02). A shadow's relative
/// contribution is exactly 0, a penumbra's small value a few tenths of hr: the split lies between.
pub const NEAR_ZERO_EPSILON: f32 = 0.1;

impl MeanShiftParams {
    /// Comaniciu & Meer's pipeline as EDISON runs it: flat kernel, medium speed-up, pixels
    /// connected when their modes (nearly) coincide — EDISON joins equal modes after rounding to
    /// integer Luv, ≈ 0.1–0.15 hr — transitive fusion at hr/2, pruning below 20 pixels, no
    /// thesis refinements.
    pub fn edison() -> Self {
        Self {
            kernel: Kernel::Flat,
            bandwidth: Bandwidth::Fixed { hs: 5.0, hr: 0.02 },
            filter_noise_floor: None,
            filter_border: FilterBorder::Clip,
            speedup: SpeedUp::Medium,
            basin_radius: 0.5,
            convergence: 0.02,
            max_iterations: 100,
            connectivity: Connectivity::Eight,
            connect_radius: 0.1,
            fuse_radius: 0.5,
            fusion: Fusion::Transitive,
            near_zero: None,
            min_region: MinRegion::Fixed(20),
            prune_order: PruneOrder::Passes,
            ramps: None,
            boundaries: None,
            rounding: None,
            refine_with_geometry: false,
        }
    }

    /// The thesis's photon segmentation as docs/method.md, Segment states it: hs = 5, hr = 0.02, pixels and
    /// regions merged within hr, near-zero protection, adaptive minimum size, sequential
    /// rounding of radius 10, refinement by the geometric segmentation. (Merging within a full
    /// hr chains across soft edges: see [`glimpse`](Self::glimpse).)
    pub fn thesis() -> Self {
        Self {
            connect_radius: 1.0,
            fuse_radius: 1.0,
            near_zero: Some(NEAR_ZERO_EPSILON),
            min_region: MinRegion::Adaptive(AdaptiveMinRegion::THESIS),
            rounding: Some(Rounding {
                radius: 10.0,
                mode: RoundingMode::Sequential,
            }),
            refine_with_geometry: true,
            ..Self::edison()
        }
    }

    /// glimpse's default: every refinement of [`thesis`](Self::thesis), but EDISON's merge
    /// radii (connect 0.1 hr, fuse 0.5 hr — merging within a full hr chained neighbouring
    /// regions through the intermediate modes of soft edges on the synthetic set), pruning
    /// smallest first with the core's importance inherited (so a caustic spot whose brightness
    /// ramps down to the floor stays a region: [`PruneOrder::SmallestFirst`],
    /// [`AdaptiveMinRegion::inherit_core`]) and the order-independent rounding. (It keeps
    /// EDISON's transitive fusion: [`robust`](Self::robust)'s two stages change the photon
    /// segmentations of the scenes, a change not yet judged — BENCHMARKS.)
    pub fn glimpse() -> Self {
        Self {
            connect_radius: 0.1,
            fuse_radius: 0.5,
            min_region: MinRegion::Adaptive(AdaptiveMinRegion::GLIMPSE),
            prune_order: PruneOrder::SmallestFirst,
            rounding: Some(Rounding {
                radius: 10.0,
                mode: RoundingMode::Symmetric,
            }),
            ..Self::thesis()
        }
    }

    /// EDISON's filter, connecting and pruning with [`RampDissolve`] before fusion,
    /// [`Fusion::Means`] (closest pair first,
    /// with the [`InputCheck`] up to σ̂ = 1.25 hr), [`BoundaryRefinement`] (by flat levels,
    /// with the [`BlobSplit`] above σ̂ = 1.25 hr, the strip sides, the split of disconnected
    /// pieces, the [`Rejoin`] of regions of one level and the [`NeckSplit`]), the filter's
    /// range bandwidth at least σ̂ ([`filter_noise_floor`](Self::filter_noise_floor) 1) and its
    /// window reflected at the image border ([`FilterBorder::Reflect`]): at hr = contrast / 2
    /// every one-step shapes image of seeds 1–24 scores ARI ≥ 0.9 with noise up to contrast / 2,
    /// and those of seeds 1–12 up to 0.75 × the contrast (over seeds 1–24, a few images per cell
    /// of σ = 0.75–0.9 c stay below: BENCHMARKS, "Mean shift ≥ 0.9 where the noise is below the
    /// contrast"). No thesis refinements.
    pub fn robust() -> Self {
        Self {
            filter_noise_floor: Some(1.0),
            filter_border: FilterBorder::Reflect,
            fusion: Fusion::Means(MeanFusion {
                input_check: Some(InputCheck::DEFAULT),
                ..MeanFusion::DEFAULT
            }),
            ramps: Some(RampDissolve::DEFAULT),
            boundaries: Some(BoundaryRefinement::DEFAULT),
            ..Self::edison()
        }
    }
}

impl Default for MeanShiftParams {
    fn default() -> Self {
        Self::glimpse()
    }
}
