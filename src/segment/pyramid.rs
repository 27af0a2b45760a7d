//! DD05's rectangular pyramid (thesis §3.6.1, docs/method.md, Segment): a quadtree from the whole image down to
//! single pixels; a rectangle is accepted when the estimated error of its mean is below a
//! threshold, otherwise split into four.

use super::image::{Image, Labels, Rect};

/// Parameters of [`pyramid_segment`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PyramidParams {
    /// Accept a rectangle when its error (below) is at most this.
    pub threshold: f64,
    /// Absolute floor on |mean| in the relative error, so near-zero channels (a shadow's zero
    /// contribution) are judged by their absolute standard error divided by this floor.
    pub mean_floor: f64,
}

impl Default for PyramidParams {
    /// 1% relative standard error; means below 10⁻³ judged absolutely.
    fn default() -> Self {
        Self {
            threshold: 0.01,
            mean_floor: 1e-3,
        }
    }
}

/// The accepted rectangles and the label map they induce (label k = `rects[k]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Pyramid {
    /// One label per accepted rectangle.
    pub labels: Labels,
    /// Accepted rectangles in quadtree (depth-first: top-left, top-right, bottom-left,
    /// bottom-right) order.
    pub rects: Vec<Rect>,
}

/// Summed-area tables of each channel and of its square (f64, one extra row and column).
struct Integrals {
    stride: usize,
    channels: usize,
    sum: Vec<f64>,
    sum2: Vec<f64>,
}

impl Integrals {
    fn new(image: &Image) -> Self {
        let (w, h, c) = (image.width, image.height, image.channels);
        let stride = w + 1;
        let mut sum = vec![0.0; stride * (h + 1) * c];
        let mut sum2 = vec![0.0; stride * (h + 1) * c];
        for y in 0..h {
            for x in 0..w {
                for (k, &v) in image.at(x, y).iter().enumerate() {
                    let at = |xx: usize, yy: usize| (yy * stride + xx) * c + k;
                    let val = f64::from(v);
                    sum[at(x + 1, y + 1)] =
                        val + sum[at(x, y + 1)] + sum[at(x + 1, y)] - sum[at(x, y)];
                    sum2[at(x + 1, y + 1)] =
                        val * val + sum2[at(x, y + 1)] + sum2[at(x + 1, y)] - sum2[at(x, y)];
                }
            }
        }
        Self {
            stride,
            channels: c,
            sum,
            sum2,
        }
    }

    /// (Σv, Σv²) of channel `k` over `r`.
    fn sums(&self, r: Rect, k: usize) -> (f64, f64) {
        let at = |x: usize, y: usize| (y * self.stride + x) * self.channels + k;
        let (x0, y0, x1, y1) = (r.x, r.y, r.x + r.width, r.y + r.height);
        let box_sum = |t: &[f64]| t[at(x1, y1)] - t[at(x0, y1)] - t[at(x1, y0)] + t[at(x0, y0)];
        (box_sum(&self.sum), box_sum(&self.sum2))
    }
}

/// The estimated error of a rectangle's mean: per channel the standard error of the mean
/// `s/√n` (s the sample standard deviation) relative to `max(|mean|, mean_floor)`, maximised over
/// channels. A single pixel has error 0 (it cannot be split).
pub fn rectangle_error(image: &Image, rect: Rect, params: &PyramidParams) -> f64 {
    rect_error(&Integrals::new(image), rect, params)
}

fn rect_error(integrals: &Integrals, rect: Rect, params: &PyramidParams) -> f64 {
    let n = rect.area() as f64;
    if n < 2.0 {
        return 0.0;
    }
    (0..integrals.channels)
        .map(|k| {
            let (s, s2) = integrals.sums(rect, k);
            let mean = s / n;
            let var = ((s2 - s * mean) / (n - 1.0)).max(0.0);
            let sem = (var / n).sqrt();
            sem / mean.abs().max(params.mean_floor)
        })
        .fold(0.0, f64::max)
}

/// Splits `r` at its midlines into up to four children (two when one side is a single pixel).
fn quarters(r: Rect) -> Vec<Rect> {
    let (wl, hl) = (r.width.div_ceil(2), r.height.div_ceil(2));
    let mut out = Vec::with_capacity(4);
    for (y, h) in [(r.y, hl), (r.y + hl, r.height - hl)] {
        for (x, w) in [(r.x, wl), (r.x + wl, r.width - wl)] {
            if w > 0 && h > 0 {
                out.push(Rect {
                    x,
                    y,
                    width: w,
                    height: h,
                });
            }
        }
    }
    out
}

/// The rectangular pyramid segmentation of `image`.
pub fn pyramid_segment(image: &Image, params: &PyramidParams) -> Pyramid {
    let integrals = Integrals::new(image);
    let (w, h) = (image.width, image.height);
    let mut rects = Vec::new();
    let mut stack = vec![Rect {
        x: 0,
        y: 0,
        width: w,
        height: h,
    }];
    while let Some(r) = stack.pop() {
        if r.area() == 0 {
            continue;
        }
        if r.area() == 1 || rect_error(&integrals, r, params) <= params.threshold {
            rects.push(r);
        } else {
            // Reversed so the top-left child is popped first.
            stack.extend(quarters(r).into_iter().rev());
        }
    }
    let mut labels = vec![0u32; w * h];
    for (k, r) in rects.iter().enumerate() {
        for y in r.y..r.y + r.height {
            labels[y * w + r.x..y * w + r.x + r.width].fill(k as u32);
        }
    }
    Pyramid {
        labels: Labels {
            width: w,
            height: h,
            labels,
            count: rects.len(),
        },
        rects,
    }
}
