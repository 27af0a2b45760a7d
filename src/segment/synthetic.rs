//! Synthetic test images with ground truth: piecewise-constant shapes on a background (values in
//! [0, 1], soft edges, Gaussian noise), the gapped boundary that defeats edge detection, and
//! thesis-like relative-contribution images. All randomness is a splitmix64 hash of
//! (seed, index), so every image is reproducible on any machine and thread count.

use super::image::box_blur;
use super::image::{Connectivity, Image, Labels};
use super::regions::{FREE, connected_components, grow, relabel_contiguous};

/// splitmix64 (Steele, Lea & Flood 2014): a tiny, statistically decent generator.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator started at `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.state)
    }

    /// Uniform in [0, 1).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }

    /// Uniform integer in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// The splitmix64 output function.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of (seed, index) — independent random bits per pixel without a sequential generator.
pub fn hash(seed: u64, index: u64) -> u64 {
    mix(mix(seed ^ 0x5851_F42D_4C95_7F2D).wrapping_add(index.wrapping_mul(0x9E37_79B9_7F4A_7C15)))
}

/// A standard normal sample for (seed, index), by Box–Muller from two hashes.
pub fn gaussian(seed: u64, index: u64) -> f32 {
    let u1 = ((hash(seed, 2 * index) >> 11) as f64 + 1.0) / (1u64 << 53) as f64; // (0, 1]
    let u2 = (hash(seed, 2 * index + 1) >> 11) as f64 / (1u64 << 53) as f64;
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// A synthetic image, its noise-free version and its ground-truth regions.
#[derive(Clone, Debug, PartialEq)]
pub struct Synthetic {
    /// The input to segment (blurred and noisy).
    pub image: Image,
    /// The piecewise-constant image before blur and noise.
    pub clean: Image,
    /// Ground truth: the 4-connected regions of equal value of `clean`.
    pub truth: Labels,
    /// The ground truth as the blurred image can show it: each truth region split where its
    /// parts meet only through passages narrower than the blur ([`resolvable_truth`]).
    pub resolvable: Labels,
}

/// Soft edges: a separable box blur of half-width `radius` per channel (clamped borders).
pub fn blur(image: &Image, radius: usize) -> Image {
    if radius == 0 {
        return image.clone();
    }
    let mut out = image.clone();
    for k in 0..image.channels {
        let b = box_blur(&image.channel(k), image.width, image.height, radius);
        for (i, v) in b.into_iter().enumerate() {
            out.data[i * image.channels + k] = v;
        }
    }
    out
}

/// Adds N(0, σ²) noise to every value (clamped to [0, 1]); with `skip_zero`, exact zeros stay
/// zero (a shadow receives no photons, so its relative contribution has no noise).
pub fn add_noise(image: &Image, sigma: f32, seed: u64, skip_zero: bool) -> Image {
    noisy(image, sigma, seed, skip_zero, true)
}

/// [`add_noise`], clamped to [0, 1] or not. Unclamped, the noise stays Gaussian whatever σ;
/// clamped, a level within about σ of 0 or 1 loses a tail, so its mean moves inward and the
/// contrast to its neighbours shrinks (at σ = 0.36, levels 0.1 and 0.9 read as ≈ 0.20 and 0.80).
fn noisy(image: &Image, sigma: f32, seed: u64, skip_zero: bool, clamp: bool) -> Image {
    let mut out = image.clone();
    if sigma > 0.0 {
        for (i, v) in out.data.iter_mut().enumerate() {
            if skip_zero && *v == 0.0 {
                continue;
            }
            *v += sigma * gaussian(seed, i as u64);
            if clamp {
                *v = v.clamp(0.0, 1.0);
            }
        }
    }
    out
}

/// Random piecewise-constant shapes on a background.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapesSpec {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Shapes attempted (discs, rectangles, star polygons); a shape is skipped when no level
    /// differs from everything it touches.
    pub shapes: usize,
    /// Step between the palette's levels 0.1, 0.1 + contrast, … ≤ 0.9; touching regions always
    /// differ by at least this.
    pub contrast: f32,
    /// Soft edges: box-blur half-width in pixels.
    pub blur_radius: usize,
    /// Standard deviation of the additive Gaussian noise.
    pub noise_sigma: f32,
    /// `None`: shapes may overlap and touch (later ones paint over earlier ones, which can leave
    /// slivers and narrow passages). `Some(g)`: a shape is only placed where it keeps at least
    /// `g` pixels from every earlier shape and from the image border — separate blobs.
    pub separation: Option<usize>,
    /// `true`: a shape's level must be exactly one palette step from every level it touches, so
    /// every edge has contrast exactly `contrast` (a soft edge then never passes through a third
    /// level). `false`: any level different from those it touches (edges of 0.2, 0.4, …).
    pub one_step_edges: bool,
    /// Clamp the noisy values to [0, 1] (the benchmarks' images; see [`add_noise`]). `false`
    /// keeps the noise Gaussian at any σ.
    pub clamp_noise: bool,
    /// Seed of every random choice.
    pub seed: u64,
}

impl Default for ShapesSpec {
    /// 128², 8 overlapping shapes, contrast 0.2, blur 2, σ = 0.02.
    fn default() -> Self {
        Self {
            width: 128,
            height: 128,
            shapes: 8,
            contrast: 0.2,
            blur_radius: 2,
            noise_sigma: 0.02,
            separation: None,
            one_step_edges: false,
            clamp_noise: true,
            seed: 1,
        }
    }
}

impl ShapesSpec {
    /// The quality grid's image (BENCHMARKS, "Mean shift ≥ 0.9 where the noise is below the
    /// contrast"): 128², 12 shapes, every edge exactly `contrast`, blur 2, noise σ.
    pub fn one_step(contrast: f32, noise_sigma: f32, seed: u64) -> Self {
        Self {
            one_step_edges: true,
            shapes: 12,
            contrast,
            noise_sigma,
            seed,
            ..Default::default()
        }
    }
}

/// The palette 0.1, 0.1 + contrast, … ≤ 0.9.
fn palette(contrast: f32) -> Vec<f32> {
    let mut levels = Vec::new();
    let mut level = 0.1f32;
    while level <= 0.9 + 1e-4 {
        levels.push(level);
        level += contrast.max(1e-3);
    }
    levels
}

/// Even–odd point-in-polygon test.
fn in_polygon(px: f32, py: f32, vertices: &[(f32, f32)]) -> bool {
    let mut inside = false;
    let mut j = vertices.len() - 1;
    for i in 0..vertices.len() {
        let (xi, yi) = vertices[i];
        let (xj, yj) = vertices[j];
        if (yi > py) != (yj > py) && px < (xj - xi) * (py - yi) / (yj - yi) + xi {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Ground truth of a piecewise-constant image: its 4-connected regions of equal value (a shape
/// cut in two by a later one is two regions; touching pieces of equal value are one).
pub fn truth_of(clean: &Image) -> Labels {
    connected_components(clean.width, clean.height, Connectivity::Four, |i, j| {
        clean.pixel(i) == clean.pixel(j)
    })
}

/// The ground truth a box blur of half-width `radius` leaves visible. A pixel is a *core* pixel
/// of its region when the region holds most of its (2 radius + 1)² window (clamped at the image
/// border, as [`blur`] clamps), i.e. when its blurred value is mostly its own region's level.
/// Each region is split into the 4-connected pieces of its core; its other pixels join the
/// piece nearest to them inside the region (grown from all cores at once, a tie to the lower
/// piece id, so the result does not depend on scan order); a region without core pixels (a
/// sliver) stays whole. So the parts of a background that meet
/// only through a gap of 1–2 px between two shapes (`radius` 2) — where the blurred image
/// never comes near the background's level — are separate regions here, while a 3-px gap, whose
/// middle is still mostly background, keeps them one. Every region of the result lies inside
/// one region of `truth`.
pub fn resolvable_truth(truth: &Labels, radius: usize) -> Labels {
    let (w, h) = (truth.width, truth.height);
    if radius == 0 || w == 0 || h == 0 {
        return truth.clone();
    }
    let r = radius as isize;
    let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
    let window = (2 * radius + 1) * (2 * radius + 1);
    let core: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as isize, (i / w) as isize);
            let own = truth.labels[i];
            let mut count = 0;
            for dy in -r..=r {
                let row = clamp(y + dy, h) * w;
                for dx in -r..=r {
                    count += usize::from(truth.labels[row + clamp(x + dx, w)] == own);
                }
            }
            2 * count > window
        })
        .collect();
    let pieces = connected_components(w, h, Connectivity::Four, |i, j| {
        core[i] && core[j] && truth.labels[i] == truth.labels[j]
    });
    // Core pixels carry their piece; the rest grow from the cores inside their own region.
    let mut piece: Vec<u32> = (0..w * h)
        .map(|i| if core[i] { pieces.labels[i] } else { FREE })
        .collect();
    grow(
        w,
        h,
        Connectivity::Four,
        &mut piece,
        |i, j| truth.labels[i] == truth.labels[j],
        |_, candidates| candidates.iter().copied().min(),
    );
    // Regions without a core keep their truth label, after the pieces' ids.
    let offset = pieces.count as u32;
    let labels: Vec<u32> = (0..w * h)
        .map(|i| {
            if piece[i] == FREE {
                offset + truth.labels[i]
            } else {
                piece[i]
            }
        })
        .collect();
    let mut out = Labels {
        width: w,
        height: h,
        labels,
        count: offset as usize + truth.count,
    };
    relabel_contiguous(&mut out);
    out
}

/// Finishes a clean image: blur, noise (clamped to [0, 1] with `clamp`), ground truth.
fn finish(
    clean: Image,
    blur_radius: usize,
    sigma: f32,
    seed: u64,
    skip_zero: bool,
    clamp: bool,
) -> Synthetic {
    let truth = truth_of(&clean);
    let resolvable = resolvable_truth(&truth, blur_radius);
    let image = noisy(&blur(&clean, blur_radius), sigma, seed, skip_zero, clamp);
    Synthetic {
        image,
        clean,
        truth,
        resolvable,
    }
}

/// Random shapes (see [`ShapesSpec`]).
pub fn shapes(spec: &ShapesSpec) -> Synthetic {
    let (w, h) = (spec.width, spec.height);
    let mut rng = SplitMix64::new(spec.seed);
    let palette = palette(spec.contrast);
    let background = palette[rng.below(palette.len())];
    let mut values = vec![background; w * h];
    let mut ids = vec![0u32; w * h];
    let size = w.min(h) as f32;
    let margin = spec.blur_radius as isize + 1;
    for s in 1..=spec.shapes {
        let (cx, cy) = (rng.range(0.0, w as f32), rng.range(0.0, h as f32));
        let radius = rng.range(size / 12.0, size / 4.0);
        let kind = rng.below(3);
        let (hw, hh) = (radius * rng.range(0.5, 1.0), radius * rng.range(0.5, 1.0));
        let vertices: Vec<(f32, f32)> = if kind == 2 {
            let k = 3 + rng.below(5);
            let mut angles: Vec<f32> = (0..k)
                .map(|_| rng.range(0.0, std::f32::consts::TAU))
                .collect();
            angles.sort_by(f32::total_cmp);
            angles
                .iter()
                .map(|&a| {
                    let r = radius * rng.range(0.6, 1.0);
                    (cx + r * a.cos(), cy + r * a.sin())
                })
                .collect()
        } else {
            Vec::new()
        };
        let inside = |x: usize, y: usize| -> bool {
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            match kind {
                0 => (px - cx).powi(2) + (py - cy).powi(2) < radius * radius,
                1 => (px - cx).abs() < hw && (py - cy).abs() < hh,
                _ => in_polygon(px, py, &vertices),
            }
        };
        let footprint: Vec<usize> = (0..w * h).filter(|&i| inside(i % w, i / w)).collect();
        if footprint.len() < 16 {
            continue;
        }
        if let Some(gap) = spec.separation {
            let g = gap as isize;
            let clear = footprint.iter().all(|&i| {
                let (x, y) = ((i % w) as isize, (i / w) as isize);
                x >= g
                    && y >= g
                    && x + g < w as isize
                    && y + g < h as isize
                    && (-g..=g).all(|dy| {
                        (-g..=g).all(|dx| ids[((y + dy) * w as isize + x + dx) as usize] == 0)
                    })
            });
            if !clear {
                continue;
            }
        }
        // Levels the shape would touch (within the blur's reach): the new level must differ.
        let mut touched = vec![false; palette.len()];
        for &i in &footprint {
            let (x, y) = ((i % w) as isize, (i / w) as isize);
            for dy in -margin..=margin {
                for dx in -margin..=margin {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        continue;
                    }
                    let v = values[ny as usize * w + nx as usize];
                    if let Some(k) = palette.iter().position(|&p| (p - v).abs() < 1e-6) {
                        touched[k] = true;
                    }
                }
            }
        }
        let allowed: Vec<f32> = (0..palette.len())
            .filter(|&k| {
                if spec.one_step_edges {
                    (0..palette.len()).all(|t| !touched[t] || k.abs_diff(t) == 1)
                } else {
                    !touched[k]
                }
            })
            .map(|k| palette[k])
            .collect();
        if allowed.is_empty() {
            continue;
        }
        let v = allowed[rng.below(allowed.len())];
        for &i in &footprint {
            values[i] = v;
            ids[i] = s as u32;
        }
    }
    let clean = Image::from_channel(w, h, values);
    finish(
        clean,
        spec.blur_radius,
        spec.noise_sigma,
        spec.seed ^ 0xA5A5,
        false,
        spec.clamp_noise,
    )
}

/// A random Mondrian: the image split recursively into axis-aligned rectangles (sides ≥
/// `min_side`), neighbouring rectangles at levels at least `contrast` apart — adjacent regions
/// everywhere, no slivers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MondrianSpec {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Smallest rectangle side.
    pub min_side: usize,
    /// Level step of the palette (as [`ShapesSpec::contrast`]).
    pub contrast: f32,
    /// Soft edges: box-blur half-width.
    pub blur_radius: usize,
    /// Additive Gaussian noise σ.
    pub noise_sigma: f32,
    /// Seed.
    pub seed: u64,
}

impl Default for MondrianSpec {
    /// 128², sides ≥ 20, contrast 0.2, blur 2, σ = 0.02.
    fn default() -> Self {
        Self {
            width: 128,
            height: 128,
            min_side: 20,
            contrast: 0.2,
            blur_radius: 2,
            noise_sigma: 0.02,
            seed: 1,
        }
    }
}

/// A random Mondrian (see [`MondrianSpec`]).
pub fn mondrian(spec: &MondrianSpec) -> Synthetic {
    let (w, h) = (spec.width, spec.height);
    let mut rng = SplitMix64::new(spec.seed);
    let mut leaves = Vec::new();
    let mut stack = vec![(0usize, 0usize, w, h)];
    while let Some((x, y, rw, rh)) = stack.pop() {
        let can_x = rw >= 2 * spec.min_side;
        let can_y = rh >= 2 * spec.min_side;
        // Stop at random once the rectangle is smaller than a quarter of the image side.
        let small = rw.max(rh) < w.max(h) / 3;
        if (!can_x && !can_y) || (small && rng.next_f32() < 0.4) {
            leaves.push((x, y, rw, rh));
            continue;
        }
        let split_x = can_x && (!can_y || rw >= rh);
        if split_x {
            let at = spec.min_side + rng.below(rw - 2 * spec.min_side + 1);
            stack.push((x, y, at, rh));
            stack.push((x + at, y, rw - at, rh));
        } else {
            let at = spec.min_side + rng.below(rh - 2 * spec.min_side + 1);
            stack.push((x, y, rw, at));
            stack.push((x, y + at, rw, rh - at));
        }
    }
    let mut ids = vec![0u32; w * h];
    for (k, &(x, y, rw, rh)) in leaves.iter().enumerate() {
        for yy in y..y + rh {
            ids[yy * w + x..yy * w + x + rw].fill(k as u32);
        }
    }
    // Greedy colouring: each rectangle picks at random among the levels no coloured neighbour
    // uses (or, if all are taken, the level farthest from its neighbours').
    let mut neighbours = vec![Vec::new(); leaves.len()];
    for y in 0..h {
        for x in 0..w {
            let a = ids[y * w + x];
            for (nx, ny) in [(x + 1, y), (x, y + 1)] {
                if nx < w && ny < h {
                    let b = ids[ny * w + nx];
                    if a != b && !neighbours[a as usize].contains(&b) {
                        neighbours[a as usize].push(b);
                        neighbours[b as usize].push(a);
                    }
                }
            }
        }
    }
    let palette = palette(spec.contrast);
    // Most-constrained first (Welsh–Powell order); a few random restarts usually find a
    // colouring without equal neighbours. Any that remain simply merge in the ground truth.
    let mut order: Vec<usize> = (0..leaves.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(neighbours[k].len()));
    let mut best: (usize, Vec<f32>) = (usize::MAX, Vec::new());
    for _ in 0..32 {
        let mut level: Vec<Option<f32>> = vec![None; leaves.len()];
        let mut conflicts = 0;
        for &k in &order {
            let used: Vec<f32> = neighbours[k]
                .iter()
                .filter_map(|&n| level[n as usize])
                .collect();
            let free: Vec<f32> = palette
                .iter()
                .copied()
                .filter(|p| used.iter().all(|u| (u - p).abs() > 1e-6))
                .collect();
            level[k] = Some(if free.is_empty() {
                conflicts += 1;
                palette[rng.below(palette.len())]
            } else {
                free[rng.below(free.len())]
            });
        }
        if conflicts < best.0 {
            best = (
                conflicts,
                level.into_iter().map(|l| l.unwrap_or(0.0)).collect(),
            );
        }
        if conflicts == 0 {
            break;
        }
    }
    let level = best.1;
    let clean = Image::from_channel(w, h, ids.iter().map(|&k| level[k as usize]).collect());
    finish(
        clean,
        spec.blur_radius,
        spec.noise_sigma,
        spec.seed ^ 0x5A5A,
        false,
        true,
    )
}

/// Two levels, the left half `low` and the right half `high`, no blur, no noise.
pub fn two_level_step(width: usize, height: usize, low: f32, high: f32) -> Synthetic {
    let ids: Vec<u32> = (0..width * height)
        .map(|i| u32::from(i % width >= width / 2))
        .collect();
    let clean = Image::from_channel(
        width,
        height,
        ids.iter()
            .map(|&k| if k == 0 { low } else { high })
            .collect(),
    );
    finish(clean, 0, 0.0, 0, false, true)
}

/// A closed boundary with a gap: a `size`² image whose disc (radius 0.3·size, value
/// 0.5 − contrast/2) and outside (0.5 + contrast/2) are separated by a dark ring (0.05, 3 px
/// thick) broken over `gap` pixels of arc facing +x. With a `contrast` below the edge detector's
/// sensitivity the gap in the ring is a gap in the detected edges. Ground truth: inside, outside
/// and ring.
pub fn gapped_ring(size: usize, gap: f32, contrast: f32, noise_sigma: f32, seed: u64) -> Synthetic {
    let c = size as f32 / 2.0;
    let radius = 0.3 * size as f32;
    let half_angle = 0.5 * gap / radius;
    let mut ids = vec![0u32; size * size];
    let mut values = vec![0.0f32; size * size];
    for y in 0..size {
        for x in 0..size {
            let (dx, dy) = (x as f32 + 0.5 - c, y as f32 + 0.5 - c);
            let d = (dx * dx + dy * dy).sqrt();
            // The gap faces +x: angle measured from the +x axis.
            let in_gap = dy.atan2(dx).abs() < half_angle;
            let (id, v) = if (d - radius).abs() < 1.5 && !in_gap {
                (2, 0.05)
            } else if d < radius {
                (1, 0.5 - 0.5 * contrast)
            } else {
                (0, 0.5 + 0.5 * contrast)
            };
            ids[y * size + x] = id;
            values[y * size + x] = v;
        }
    }
    let clean = Image::from_channel(size, size, values);
    finish(clean, 0, noise_sigma, seed, false, true)
}

/// Thesis-like relative contribution of direct light (§5.6.2): a `size`² image with a lit third
/// (0.8), a large shadow third (exactly 0) and a penumbra third of small value `small` (< hr),
/// soft edges of half-width `blur_radius`, noise σ on the non-zero pixels only.
pub fn shadow_scene(
    size: usize,
    small: f32,
    blur_radius: usize,
    noise_sigma: f32,
    seed: u64,
) -> Synthetic {
    let third = size / 3;
    let ids: Vec<u32> = (0..size * size)
        .map(|i| {
            let x = i % size;
            if x < third {
                0
            } else if x < 2 * third {
                1
            } else {
                2
            }
        })
        .collect();
    let clean = Image::from_channel(
        size,
        size,
        ids.iter().map(|&k| [0.8, 0.0, small][k as usize]).collect(),
    );
    finish(clean, blur_radius, noise_sigma, seed, true, true)
}

/// Thesis-like test of the adaptive minimum size (§5.6.3): a `size`² background of 0.4 with a
/// small *important* square (0.9, a caustic) and an equally small *unimportant* one (0.1), both
/// `side × side`, no blur, no noise. Ground truth: background, caustic, spot.
pub fn importance_scene(size: usize, side: usize) -> Synthetic {
    let mut ids = vec![0u32; size * size];
    let (y0, xa, xb) = (
        size / 2 - side / 2,
        size / 4 - side / 2,
        3 * size / 4 - side / 2,
    );
    for y in y0..y0 + side {
        for x in 0..side {
            ids[y * size + xa + x] = 1;
            ids[y * size + xb + x] = 2;
        }
    }
    let clean = Image::from_channel(
        size,
        size,
        ids.iter().map(|&k| [0.4, 0.9, 0.1][k as usize]).collect(),
    );
    finish(clean, 0, 0.0, 0, false, true)
}

/// A caustic-like spot: on a `size`² background of exactly 0, a radially symmetric smooth ramp
/// `peak · cos²(π r / 2R)` for r < R around the centre, no blur, no noise — the shape of the
/// caustic spots in glass-egg's caustic type, whose brightness falls smoothly from the peak to
/// the floor. Ground truth: the spot's support (value > 0) and the background.
pub fn ramp_spot(size: usize, radius: f32, peak: f32) -> Synthetic {
    let c = size as f32 / 2.0;
    let values: Vec<f32> = (0..size * size)
        .map(|i| {
            let (x, y) = ((i % size) as f32 + 0.5 - c, (i / size) as f32 + 0.5 - c);
            let r = (x * x + y * y).sqrt();
            if r < radius {
                peak * (std::f32::consts::FRAC_PI_2 * r / radius).cos().powi(2)
            } else {
                0.0
            }
        })
        .collect();
    let clean = Image::from_channel(size, size, values);
    let truth = connected_components(size, size, Connectivity::Four, |i, j| {
        (clean.data[i] > 0.0) == (clean.data[j] > 0.0)
    });
    Synthetic {
        image: clean.clone(),
        clean,
        resolvable: truth.clone(),
        truth,
    }
}
