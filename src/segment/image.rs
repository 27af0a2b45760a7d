//! The two rasters every segmenter reads and writes: a float [`Image`] of range vectors and an
//! integer [`Labels`] map, plus the small geometric types they share.

/// A row-major image of `channels` floats per pixel (interleaved): the *range vector* of each
/// pixel, e.g. one relative light-path-type contribution (§5.3) or several.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Floats per pixel (≥ 1).
    pub channels: usize,
    /// `width * height * channels` values; pixel `i` is `data[i * channels..(i + 1) * channels]`.
    pub data: Vec<f32>,
}

impl Image {
    /// An all-zero image.
    pub fn new(width: usize, height: usize, channels: usize) -> Self {
        assert!(channels >= 1, "an image needs at least one channel");
        Self {
            width,
            height,
            channels,
            data: vec![0.0; width * height * channels],
        }
    }

    /// A single-channel image from its values (row-major).
    pub fn from_channel(width: usize, height: usize, data: Vec<f32>) -> Self {
        assert_eq!(data.len(), width * height, "one value per pixel");
        Self {
            width,
            height,
            channels: 1,
            data,
        }
    }

    /// An image whose pixel `(x, y)` is `f(x, y)` (one value per channel, `f` writes them).
    pub fn from_fn(
        width: usize,
        height: usize,
        channels: usize,
        mut f: impl FnMut(usize, usize, &mut [f32]),
    ) -> Self {
        let mut image = Self::new(width, height, channels);
        for y in 0..height {
            for x in 0..width {
                let i = (y * width + x) * channels;
                f(x, y, &mut image.data[i..i + channels]);
            }
        }
        image
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// `true` for a 0×0 (or 0×h) image.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The range vector of pixel `i` (row-major index).
    pub fn pixel(&self, i: usize) -> &[f32] {
        &self.data[i * self.channels..(i + 1) * self.channels]
    }

    /// The range vector of pixel `(x, y)`.
    pub fn at(&self, x: usize, y: usize) -> &[f32] {
        self.pixel(y * self.width + x)
    }

    /// Channel `c` as its own plane.
    pub fn channel(&self, c: usize) -> Vec<f32> {
        assert!(c < self.channels);
        self.data
            .iter()
            .skip(c)
            .step_by(self.channels)
            .copied()
            .collect()
    }
}

/// A label per pixel (row-major). Labels lie in `0..count`; every segmenter returns them
/// *contiguous* (each id in `0..count` is used) unless its documentation says otherwise.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Labels {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width * height` region ids.
    pub labels: Vec<u32>,
    /// One more than the largest id (the number of regions when contiguous).
    pub count: usize,
}

impl Labels {
    /// Labels from raw ids; `count` becomes `max + 1`.
    pub fn new(width: usize, height: usize, labels: Vec<u32>) -> Self {
        assert_eq!(labels.len(), width * height, "one label per pixel");
        let count = labels.iter().max().map_or(0, |&m| m as usize + 1);
        Self {
            width,
            height,
            labels,
            count,
        }
    }

    /// Contiguous labels from arbitrary ids (object ids, the labels of a file): the distinct
    /// ids numbered 0, 1, … in increasing order, so `count` is their number however large the
    /// ids are.
    pub fn dense<T: Ord + Copy>(width: usize, height: usize, ids: &[T]) -> Self {
        assert_eq!(ids.len(), width * height, "one label per pixel");
        let mut distinct = ids.to_vec();
        distinct.sort_unstable();
        distinct.dedup();
        let labels = ids
            .iter()
            .map(|id| distinct.binary_search(id).expect("every id is listed") as u32)
            .collect();
        Self {
            width,
            height,
            labels,
            count: distinct.len(),
        }
    }

    /// Every pixel in region 0.
    pub fn constant(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            labels: vec![0; width * height],
            count: usize::from(width * height > 0),
        }
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// `true` when there are no pixels.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The label of pixel `(x, y)`.
    pub fn at(&self, x: usize, y: usize) -> u32 {
        self.labels[y * self.width + x]
    }

    /// Pixel count per id (`count` entries).
    pub fn areas(&self) -> Vec<usize> {
        let mut areas = vec![0; self.count];
        for &l in &self.labels {
            areas[l as usize] += 1;
        }
        areas
    }

    /// `true` when every id in `0..count` labels at least one pixel.
    pub fn is_contiguous(&self) -> bool {
        self.areas().iter().all(|&a| a > 0)
    }

    /// The same partition with ids numbered by first occurrence in raster order, so two label
    /// maps describe the same partition exactly when their canonical forms are equal.
    pub fn canonical(&self) -> Labels {
        let mut map = vec![u32::MAX; self.count];
        let mut next = 0u32;
        let labels = self
            .labels
            .iter()
            .map(|&l| {
                let m = &mut map[l as usize];
                if *m == u32::MAX {
                    *m = next;
                    next += 1;
                }
                *m
            })
            .collect();
        Labels {
            width: self.width,
            height: self.height,
            labels,
            count: next as usize,
        }
    }

    /// `true` when both maps group the pixels identically (ids may differ).
    pub fn same_partition(&self, other: &Labels) -> bool {
        self.width == other.width
            && self.height == other.height
            && self.canonical() == other.canonical()
    }
}

/// Which pixels count as neighbours, for connected regions, adjacency and fills.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Connectivity {
    /// Left, right, up, down.
    Four,
    /// The 3×3 neighbourhood (EDISON's choice for its region fill).
    #[default]
    Eight,
}

impl Connectivity {
    /// Offsets `(dx, dy)` of the "forward" half of the neighbourhood (right and below), so that
    /// visiting them from every pixel visits every neighbouring pair exactly once.
    pub(crate) fn forward(self) -> &'static [(isize, isize)] {
        match self {
            Connectivity::Four => &[(1, 0), (0, 1)],
            Connectivity::Eight => &[(1, 0), (-1, 1), (0, 1), (1, 1)],
        }
    }

    /// Raster indices of the neighbours of pixel `i` that lie inside a `width` × `height`
    /// image.
    pub(crate) fn neighbours(
        self,
        i: usize,
        width: usize,
        height: usize,
    ) -> impl Iterator<Item = usize> {
        let (x, y) = ((i % width) as isize, (i / width) as isize);
        self.all().iter().filter_map(move |&(dx, dy)| {
            let (nx, ny) = (x + dx, y + dy);
            (nx >= 0 && ny >= 0 && nx < width as isize && ny < height as isize)
                .then(|| ny as usize * width + nx as usize)
        })
    }

    /// All neighbour offsets.
    pub(crate) fn all(self) -> &'static [(isize, isize)] {
        match self {
            Connectivity::Four => &[(1, 0), (-1, 0), (0, 1), (0, -1)],
            Connectivity::Eight => &[
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (-1, 1),
                (1, -1),
                (-1, -1),
            ],
        }
    }
}

/// Visits every unordered neighbouring pixel pair `(i, j)` once, `i < j` in raster order.
pub(crate) fn for_each_neighbour_pair(
    width: usize,
    height: usize,
    connectivity: Connectivity,
    mut f: impl FnMut(usize, usize),
) {
    let offsets = connectivity.forward();
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            for &(dx, dy) in offsets {
                let nx = x as isize + dx;
                let ny = y as isize + dy;
                if nx < 0 || nx >= width as isize || ny >= height as isize {
                    continue;
                }
                f(i, ny as usize * width + nx as usize);
            }
        }
    }
}

/// An axis-aligned pixel rectangle `[x, x + width) × [y, y + height)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Rect {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl Rect {
    /// Number of pixels.
    pub fn area(&self) -> usize {
        self.width * self.height
    }

    /// `true` when `(x, y)` lies inside.
    pub fn contains(&self, x: usize, y: usize) -> bool {
        x >= self.x && x < self.x + self.width && y >= self.y && y < self.y + self.height
    }
}

/// Box blur of half-width `r` with clamped borders (each output the plain mean of its
/// (2r+1)² window, summed in a fixed order).
pub fn box_blur(plane: &[f32], width: usize, height: usize, r: usize) -> Vec<f32> {
    let r = r as isize;
    let (w, h) = (width as isize, height as isize);
    let clamp = |v: isize, hi: isize| v.clamp(0, hi - 1) as usize;
    let mut rows = vec![0.0f32; plane.len()];
    for y in 0..height {
        for x in 0..w {
            let s: f32 = (-r..=r).map(|d| plane[y * width + clamp(x + d, w)]).sum();
            rows[y * width + x as usize] = s / (2 * r + 1) as f32;
        }
    }
    let mut out = vec![0.0f32; plane.len()];
    for y in 0..h {
        for x in 0..width {
            let s: f32 = (-r..=r).map(|d| rows[clamp(y + d, h) * width + x]).sum();
            out[y as usize * width + x] = s / (2 * r + 1) as f32;
        }
    }
    out
}
