//! Random numbers and the warps every integrator and the photon shooter share.
//!
//! Randomness is counter-based: a random number is a pure function of
//! (stream, sample index, dimension, seed), where the stream is a pixel index for eye paths and a
//! photon index for light paths. Nothing is carried between pixels or threads, so an image does
//! not depend on how work was split over threads or in which order chunks ran (STYLE
//! "Determinism"), and any single sample can be replayed in isolation when debugging.
//!
//! The warps map `[0,1)²` onto directions and points; each comes with the density it produces so
//! that multiple importance sampling and the chi-square tests (tests/bsdf_sampling.rs) can check
//! the pair against each other.

use std::f32::consts::{FRAC_1_PI, PI, TAU};

use glam::{Vec2, Vec3};

/// 2^64 / φ: the odd increment of SplitMix64. Adding it before a mix keeps zero inputs from
/// mapping to zero (the mixer fixes 0) and spreads consecutive counters over the whole ring.
const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// Stafford's "Mix13" 64-bit finaliser, the output function of SplitMix64.
///
/// It is a bijection on `u64` (xor-shifts and multiplications by odd constants are invertible),
/// so distinct inputs never collide, and it avalanches: flipping any input bit flips each output
/// bit with probability close to ½. SplitMix64 built on it passes BigCrush.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The part of [`hash4`] that depends on `(a, b, seed)` only; [`SampleRng`] computes it once per
/// path instead of once per random number.
#[inline]
fn stream_key(a: u32, b: u32, seed: u64) -> u64 {
    let seed_key = mix64(seed.wrapping_add(GOLDEN));
    // Packing (a, b) into one word and mixing it is injective in (a, b) for a fixed seed.
    mix64(seed_key ^ ((u64::from(a) << 32) | u64::from(b)))
}

/// The part of [`hash4`] that depends on the dimension `c`: SplitMix64's output for counter `c`
/// of a generator whose state starts at `key`.
#[inline]
fn finish(key: u64, c: u32) -> u32 {
    let h = mix64(key.wrapping_add((u64::from(c) + 1).wrapping_mul(GOLDEN)));
    // The high half of a multiply-based mix is the better-mixed half.
    (h >> 32) as u32
}

/// Counter-based, stateless hashing: every random number is a pure function of
/// (pixel, sample index, dimension, seed).
///
/// Construction: three rounds of the SplitMix64 finaliser (`mix64`, a bijective full-avalanche
/// mixer). Round one mixes the seed; round two folds in `(a, b)` packed into one 64-bit word;
/// round three treats the result as the state of a SplitMix64 generator and returns its output
/// for counter `c` (high 32 bits). For fixed `(a, b, seed)` consecutive `c` therefore form a
/// SplitMix64 stream, and changing any single argument changes the 64-bit pre-image, so the
/// output changes except for the unavoidable 2⁻³² chance of a 32-bit collision.
#[inline]
pub fn hash4(a: u32, b: u32, c: u32, seed: u64) -> u32 {
    finish(stream_key(a, b, seed), c)
}

/// Maps 32 random bits to a float uniform in `[0, 1)`.
///
/// Only the top 24 bits are used: that is every float of the form k·2⁻²⁴, all exactly
/// representable, so the largest value is 1 − 2⁻²⁴ and 1.0 can never come out (using all 32
/// bits would round values near 1 up to 1.0).
#[inline]
pub fn unit_f32(bits: u32) -> f32 {
    const SCALE: f32 = 1.0 / (1u32 << 24) as f32;
    (bits >> 8) as f32 * SCALE
}

/// The largest `f32` below one; used to clamp sample values that must stay in `[0, 1)`.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// The random numbers of one path: stream (pixel or photon index), sample index and seed are
/// fixed at construction, the dimension advances with every number drawn.
///
/// Value `d` of `SampleRng::new(s, i, seed)` is exactly `unit_f32(hash4(s, i, d, seed))`; the
/// struct only caches the `(s, i, seed)` part of the hash. It is deliberately not `Copy`: a
/// silent copy would replay the same dimensions in two places.
#[derive(Clone, Debug)]
pub struct SampleRng {
    /// `stream_key(stream, sample_index, seed)`.
    key: u64,
    /// The dimension the next call to [`SampleRng::next_f32`] returns.
    dimension: u32,
}

impl SampleRng {
    /// Starts the path `(stream, sample_index)` at dimension 0. `stream` is the pixel index for
    /// eye paths or the photon index for light paths.
    #[inline]
    pub fn new(stream: u32, sample_index: u32, seed: u64) -> Self {
        Self {
            key: stream_key(stream, sample_index, seed),
            dimension: 0,
        }
    }

    /// Uniform in `[0, 1)`, never 1.0; the dimension advances by one.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        let v = unit_f32(finish(self.key, self.dimension));
        self.dimension = self.dimension.wrapping_add(1);
        v
    }

    /// Two consecutive dimensions as a point in `[0, 1)²`.
    #[inline]
    pub fn next_2d(&mut self) -> Vec2 {
        let x = self.next_f32();
        let y = self.next_f32();
        Vec2::new(x, y)
    }

    /// The dimension the next draw will use.
    #[inline]
    pub fn dimension(&self) -> u32 {
        self.dimension
    }

    /// Jumps to `dimension`, so that a caller can give each bounce a fixed block of dimensions
    /// and keep later bounces' numbers unchanged when an earlier bounce draws more or fewer.
    #[inline]
    pub fn seek(&mut self, dimension: u32) {
        self.dimension = dimension;
    }
}

/// An orthonormal, right-handed frame `(t, b, n)` with `t × b = n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// First tangent.
    pub t: Vec3,
    /// Second tangent (bitangent).
    pub b: Vec3,
    /// The normal; local `z`.
    pub n: Vec3,
}

impl Frame {
    /// The branchless orthonormal basis of Duff et al. 2017 ("Building an Orthonormal Basis,
    /// Revisited", JCGT 6(1)).
    ///
    /// Frisvad's construction divides by `1 + n.z` and falls apart near `n = (0,0,-1)`; taking
    /// the sign of `n.z` instead keeps the denominator in `[1, 2]` for every unit normal, and
    /// `copysign` makes `-0.0` safe too. `n` must be unit length.
    #[inline]
    pub fn from_normal(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Self {
            t: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            b: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }

    /// World → local (`z` along `n`).
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }

    /// Local → world.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}

/// Cosine-weighted direction on the upper (`z > 0`) hemisphere.
///
/// Polar map of the unit disk (r = √u₀) lifted to the hemisphere (Malley's method). Because
/// `u₀ ≤ 1 − 2⁻²⁴`, `z = √(1 − u₀) ≥ 2⁻¹²`: the sample is never exactly in the tangent plane, so
/// its pdf is never zero.
#[inline]
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let r = u.x.sqrt();
    let (s, c) = (TAU * u.y).sin_cos();
    let z = (1.0 - u.x).max(0.0).sqrt();
    Vec3::new(r * c, r * s, z)
}

/// Solid-angle density of [`square_to_cosine_hemisphere`]: cos θ / π, zero below the horizon.
/// Two-sided callers pass |cos θ|.
#[inline]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// Uniform direction on the unit sphere (Archimedes: z uniform in [−1, 1]).
#[inline]
pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (TAU * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Solid-angle density of [`square_to_uniform_sphere`]: 1 / 4π.
pub const UNIFORM_SPHERE_PDF: f32 = 1.0 / (4.0 * PI);

/// Barycentrics `(b1, b2)` of a point uniform by area on a triangle (`b0 = 1 − b1 − b2`).
///
/// √u₀ is the marginal of the distance from vertex 0 (the cross-section grows linearly), u₁
/// places the point uniformly along that cross-section.
#[inline]
pub fn square_to_uniform_triangle(u: Vec2) -> Vec2 {
    let su = u.x.sqrt();
    Vec2::new(1.0 - su, u.y * su)
}

/// Veach's power heuristic with β = 2 for one sample from each of two strategies:
/// `f² / (f² + g²)`.
///
/// Written as `1 / (1 + (g/f)²)` so it can neither overflow (f² for f > 1.8e19) nor divide zero
/// by zero: f = 0 (or NaN, or negative) gives 0; f = ∞ gives 1 unless g is also infinite (then ½,
/// the two strategies being indistinguishable); g = ∞ with finite f gives 0.
#[inline]
pub fn power_heuristic(f_pdf: f32, g_pdf: f32) -> f32 {
    if f_pdf.is_nan() || f_pdf <= 0.0 {
        return 0.0;
    }
    let g = g_pdf.max(0.0); // NaN → 0
    if f_pdf.is_infinite() {
        return if g.is_infinite() { 0.5 } else { 1.0 };
    }
    let r = g / f_pdf;
    1.0 / (1.0 + r * r)
}

/// Discrete distribution for picking lights/triangles by weight.
///
/// Sampling inverts the cumulative distribution by binary search. The CDF is accumulated in f64
/// and rounded once per entry, so a zero weight yields two *equal* CDF entries — an empty
/// interval no `u` can fall into. That is what guarantees a zero-weight index is never returned
/// (a light with no power is never picked, so its pmf of 0 never becomes a division by zero).
/// The converse is only approximate: a positive weight smaller than the CDF's f32 resolution
/// (≈ 6e-8 of the total) may be unreachable, like any event rarer than the 2⁻²⁴ granularity of
/// [`unit_f32`].
#[derive(Clone, Debug)]
pub struct Distribution1D {
    /// Normalised weights.
    pmf: Vec<f32>,
    /// `cdf[i] = Σ_{j<i} pmf[j]`; `cdf[0] = 0`, `cdf[len] = 1` exactly; length `len + 1`.
    cdf: Vec<f32>,
    total: f32,
}

impl Distribution1D {
    /// `None` if `weights` is empty, if no weight is positive and finite, or if their sum
    /// overflows f32.
    ///
    /// Negative, NaN and infinite weights count as zero (pmf 0, never sampled), so that one
    /// degenerate light or triangle cannot take the whole distribution down with it; index
    /// positions are kept, so `pmf(i)` still answers for the caller's `i`.
    pub fn new(weights: &[f32]) -> Option<Self> {
        let usable = |w: f32| {
            if w.is_finite() && w > 0.0 {
                f64::from(w)
            } else {
                0.0
            }
        };
        let mut prefix = Vec::with_capacity(weights.len() + 1);
        let mut acc = 0.0f64;
        prefix.push(0.0f64);
        for &w in weights {
            acc += usable(w);
            prefix.push(acc);
        }
        let total = acc;
        if total <= 0.0 || !(total as f32).is_finite() {
            return None;
        }
        let cdf = prefix.iter().map(|&p| (p / total) as f32).collect();
        let pmf = weights
            .iter()
            .map(|&w| (usable(w) / total) as f32)
            .collect();
        Some(Self {
            pmf,
            cdf,
            total: total as f32,
        })
    }

    /// Picks an index with probability proportional to its weight from `u ∈ [0, 1)`.
    ///
    /// Returns `(index, pmf, u_remapped)`, where `u_remapped` is the position of `u` inside the
    /// chosen bin rescaled to `[0, 1)`, so one uniform number can pick a light and then a point on
    /// it. `u` outside `[0, 1)` (or NaN) is clamped; the result still never has zero weight.
    #[inline]
    pub fn sample(&self, u: f32) -> (usize, f32, f32) {
        let u = if u >= 0.0 {
            u.min(ONE_MINUS_EPSILON)
        } else {
            0.0
        };
        // First i with cdf[i + 1] > u. Exists because cdf[len] = 1 > u; and cdf[i] ≤ u by
        // minimality, so the bin [cdf[i], cdf[i + 1]) contains u and is non-empty.
        let i = self.cdf[1..].partition_point(|&c| c <= u);
        let lo = self.cdf[i];
        let width = self.cdf[i + 1] - lo;
        let remapped = ((u - lo) / width).clamp(0.0, ONE_MINUS_EPSILON);
        (i, self.pmf[i], remapped)
    }

    /// Probability of index `i` (0 outside the range).
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.pmf.get(i).copied().unwrap_or(0.0)
    }

    /// Number of entries, zero weights included.
    #[inline]
    pub fn len(&self) -> usize {
        self.pmf.len()
    }

    /// Always false: construction refuses empty input. Present because `len` is.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.pmf.is_empty()
    }

    /// Sum of the usable (positive, finite) weights given to [`Distribution1D::new`].
    #[inline]
    pub fn total(&self) -> f32 {
        self.total
    }
}
