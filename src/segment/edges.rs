//! Segmentation by edge detection (thesis §5.4): 5×5 box blur, the Laplacian
//! [−1 −1 −1; −1 8 −1; −1 −1 −1], zero crossings above a sensitivity, then a flood fill of the
//! non-edge pixels. Kept as the alternative the thesis abandoned: a gap in the edges lets the
//! fill leak from one region into the next.

use super::image::box_blur;
use super::image::{Connectivity, Image, Labels};
use super::regions::{FREE, connected_components, grow, relabel_contiguous};

/// Parameters of [`edge_segment`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeParams {
    /// A pixel is an edge when its neighbourhood holds Laplacian values ≥ sensitivity/2 and
    /// ≤ −sensitivity/2 (see [`zero_crossings`]). A straight step of contrast c gives lobes of
    /// ±3c/(2r+1) after the blur, so the default 0.1 detects steps above ≈ 0.08.
    pub sensitivity: f32,
    /// Half-width of the box blur (2 → the thesis's 5×5).
    pub blur_radius: usize,
}

impl Default for EdgeParams {
    fn default() -> Self {
        Self {
            sensitivity: 0.1,
            blur_radius: 2,
        }
    }
}

/// Everything [`edge_segment`] computed.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSegmentation {
    /// Regions after the fill, edge pixels assigned to a neighbouring region.
    pub labels: Labels,
    /// The detected edge pixels.
    pub edges: Vec<bool>,
    /// The Laplacian of the blurred image (first channel).
    pub laplacian: Vec<f32>,
}

/// The 8-neighbour Laplacian `8v − Σ neighbours` with clamped borders.
pub fn laplacian(plane: &[f32], width: usize, height: usize) -> Vec<f32> {
    let (w, h) = (width as isize, height as isize);
    let at =
        |x: isize, y: isize| plane[y.clamp(0, h - 1) as usize * width + x.clamp(0, w - 1) as usize];
    let mut out = vec![0.0f32; plane.len()];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if dx != 0 || dy != 0 {
                        s += at(x + dx, y + dy);
                    }
                }
            }
            out[(y * w + x) as usize] = 8.0 * at(x, y) - s;
        }
    }
    out
}

/// Zero crossings: pixels whose neighbourhood of radius `reach` holds a Laplacian value
/// ≥ `sensitivity / 2` and one ≤ `−sensitivity / 2` (so the difference across the crossing
/// exceeds the sensitivity). The reach must span the two lobes of a blurred step: after a box
/// blur of half-width r the Laplacian of a step is a negative and a positive lobe 2r + 1 pixels
/// apart with exact zeros between, so [`edge_segment`] uses `reach = r + 1` (a 3×3 test would
/// see no crossing at all, and would fire on rounding noise of the flat zeros).
pub fn zero_crossings(
    lap: &[f32],
    width: usize,
    height: usize,
    sensitivity: f32,
    reach: usize,
) -> Vec<bool> {
    let half = 0.5 * sensitivity;
    // Separable max/min filters: first along rows, then along columns.
    let r = reach as isize;
    let (w, h) = (width as isize, height as isize);
    let mut row_max = vec![f32::NEG_INFINITY; lap.len()];
    let mut row_min = vec![f32::INFINITY; lap.len()];
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            for nx in (x - r).max(0)..=(x + r).min(w - 1) {
                let v = lap[(y * w + nx) as usize];
                row_max[i] = row_max[i].max(v);
                row_min[i] = row_min[i].min(v);
            }
        }
    }
    let mut edges = vec![false; lap.len()];
    for y in 0..h {
        for x in 0..w {
            let (mut hi, mut lo) = (f32::NEG_INFINITY, f32::INFINITY);
            for ny in (y - r).max(0)..=(y + r).min(h - 1) {
                let j = (ny * w + x) as usize;
                hi = hi.max(row_max[j]);
                lo = lo.min(row_min[j]);
            }
            edges[(y * w + x) as usize] = hi >= half && lo <= -half;
        }
    }
    edges
}

/// Edge-detection segmentation: regions are the 4-connected fills of non-edge pixels (a
/// one-pixel-thick 8-connected edge stops a 4-connected fill); afterwards edge pixels join, layer
/// by layer from the filled regions outward, the adjacent region whose mean (of the input over
/// its filled pixels) is closest to the pixel's value. Channels: a pixel is an edge if it is one
/// in any channel.
pub fn edge_segment(image: &Image, params: &EdgeParams) -> EdgeSegmentation {
    let (w, h, c) = (image.width, image.height, image.channels);
    let mut edges = vec![false; w * h];
    let mut first_laplacian = Vec::new();
    for k in 0..c {
        let blurred = box_blur(&image.channel(k), w, h, params.blur_radius);
        let lap = laplacian(&blurred, w, h);
        for (e, z) in edges.iter_mut().zip(zero_crossings(
            &lap,
            w,
            h,
            params.sensitivity,
            params.blur_radius + 1,
        )) {
            *e |= z;
        }
        if k == 0 {
            first_laplacian = lap;
        }
    }
    if edges.iter().all(|&e| e) {
        return EdgeSegmentation {
            labels: Labels::constant(w, h),
            edges,
            laplacian: first_laplacian,
        };
    }

    // Fill: components of non-edge pixels; edge pixels start as singletons and are re-assigned.
    let fill = connected_components(w, h, Connectivity::Four, |i, j| !edges[i] && !edges[j]);
    let mut label: Vec<u32> = (0..w * h)
        .map(|i| if edges[i] { FREE } else { fill.labels[i] })
        .collect();
    let mut sum = vec![0f64; fill.count * c];
    let mut area = vec![0usize; fill.count];
    for (i, &l) in label.iter().enumerate() {
        if l != FREE {
            let l = l as usize;
            area[l] += 1;
            for (s, &v) in sum[l * c..(l + 1) * c].iter_mut().zip(image.pixel(i)) {
                *s += f64::from(v);
            }
        }
    }
    let mean = |l: u32, k: usize| (sum[l as usize * c + k] / area[l as usize].max(1) as f64) as f32;
    // Layers decided from the labels of the previous layer only, so order does not matter.
    grow(
        w,
        h,
        Connectivity::Eight,
        &mut label,
        |_, _| true,
        |i, candidates| {
            let v = image.pixel(i);
            candidates
                .iter()
                .map(|&l| {
                    let d: f32 = (0..c).map(|k| (v[k] - mean(l, k)).powi(2)).sum();
                    (d, l)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .map(|(_, l)| l)
        },
    );
    let mut labels = Labels {
        width: w,
        height: h,
        labels: label,
        count: fill.count,
    };
    relabel_contiguous(&mut labels);
    EdgeSegmentation {
        labels,
        edges,
        laplacian: first_laplacian,
    }
}
