//! One place that maps a segmenter choice to its kernel ([`Segmenter`]), with the timings of
//! each stage, and the false-colour picture of a label map ([`label_colours`]) that
//! `glimpse estimate` and `glimpse segment` write.

use std::time::{Duration, Instant};

use super::edges::{EdgeParams, edge_segment};
use super::image::{Image, Labels};
use super::mean_shift::segment_mean_shift;
use super::params::MeanShiftParams;
use super::pyramid::{PyramidParams, pyramid_segment};

/// Which segmenter runs, with its parameters (`--segment`).
// One value per run (a settings resource, passed by reference): boxing the mean-shift
// parameters would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Segmenter {
    /// Mean shift (§5.5–§5.7) with the thesis's refinements as the parameters select.
    MeanShift(MeanShiftParams),
    /// DD05's rectangular pyramid (§3.6.1). Ignores the geometry: its rectangles are the
    /// quadtree's, as DD05 had them.
    Pyramid(PyramidParams),
    /// Edge detection and flood fill (§5.4). Ignores the geometry.
    Edges(EdgeParams),
}

impl Default for Segmenter {
    /// Mean shift with [`MeanShiftParams::glimpse`].
    fn default() -> Self {
        Segmenter::MeanShift(MeanShiftParams::glimpse())
    }
}

/// What [`Segmenter::segment`] produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    /// Regions, contiguous ids.
    pub labels: Labels,
    /// Wall time of each stage, in order (`("filter", …)`, …; one `("total", …)` entry last).
    pub timings: Vec<(&'static str, Duration)>,
}

impl Segmenter {
    /// `meanshift`, `pyramid` or `edges` (the `--segment` value).
    pub fn name(&self) -> &'static str {
        match self {
            Segmenter::MeanShift(_) => "meanshift",
            Segmenter::Pyramid(_) => "pyramid",
            Segmenter::Edges(_) => "edges",
        }
    }

    /// Segments `image`; `geometry` (object ids per pixel) is used by mean shift's rounding and
    /// refinement only.
    pub fn segment(&self, image: &Image, geometry: Option<&Labels>) -> Segmentation {
        let t0 = Instant::now();
        let (labels, mut timings) = match self {
            Segmenter::MeanShift(params) => {
                let s = segment_mean_shift(image, geometry, params);
                let t = s.timings;
                (
                    s.labels,
                    vec![
                        ("filter", t.filter),
                        ("connect", t.connect),
                        ("fuse", t.fuse),
                        ("prune", t.prune),
                        ("boundaries", t.boundaries),
                        ("round", t.round),
                        ("refine", t.refine),
                    ],
                )
            }
            Segmenter::Pyramid(params) => {
                let p = pyramid_segment(image, params);
                (p.labels, vec![("pyramid", t0.elapsed())])
            }
            Segmenter::Edges(params) => {
                let e = edge_segment(image, params);
                (e.labels, vec![("edges", t0.elapsed())])
            }
        };
        timings.push(("total", t0.elapsed()));
        Segmentation { labels, timings }
    }
}

/// The false colour of region `id`: hues stepped by the golden angle so that consecutive ids
/// (which the segmenters give to neighbouring regions more often than not) differ strongly, with
/// saturation and value cycling so that ids far apart rarely share a colour. Never black.
pub fn region_colour(id: u32) -> [u8; 3] {
    let hue = (id as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let sat = [0.85, 0.55, 1.0][(id / 7 % 3) as usize];
    let val = [0.95, 0.75, 0.6][(id / 3 % 3) as usize];
    let c = val * sat;
    let x = c * (1.0 - (hue % 2.0 - 1.0).abs());
    let m = val - c;
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let byte = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    [byte(r), byte(g), byte(b)]
}

/// 8-bit RGB bytes (row-major) of a label map, one [`region_colour`] per region.
pub fn label_colours(labels: &Labels) -> Vec<u8> {
    let palette: Vec<[u8; 3]> = (0..labels.count as u32).map(region_colour).collect();
    labels
        .labels
        .iter()
        .flat_map(|&l| palette[l as usize])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first few hundred ids all get different colours, none black.
    #[test]
    fn region_colours_are_distinct() {
        let colours: Vec<[u8; 3]> = (0..300).map(region_colour).collect();
        let mut sorted = colours.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), colours.len());
        assert!(colours.iter().all(|c| c.iter().any(|&v| v > 40)));
    }

    /// Every method returns contiguous labels and a total timing.
    #[test]
    fn every_method_segments_a_step() {
        let image = Image::from_fn(24, 16, 1, |x, _, v| v[0] = if x < 12 { 0.2 } else { 0.8 });
        for s in [
            Segmenter::default(),
            Segmenter::Pyramid(PyramidParams::default()),
            Segmenter::Edges(EdgeParams::default()),
        ] {
            let out = s.segment(&image, None);
            assert!(out.labels.is_contiguous(), "{}", s.name());
            assert!(out.labels.count >= 2, "{}: {}", s.name(), out.labels.count);
            assert_eq!(out.timings.last().unwrap().0, "total");
        }
    }
}
