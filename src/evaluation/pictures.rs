//! Pictures of an incremental run for a reader (thesis Appendix B): the region a step rendered,
//! highlighted on its intermediate image; small thumbnails of the intermediates; and a contact
//! sheet of them labelled with step, cumulative time and light path type. Pure functions over
//! linear RGB (`&[Vec3]`, row-major) producing 8-bit sRGB bytes (3 per pixel); the systems in
//! `systems/components.rs` write them.
//!
//! Text uses an embedded 5×7 bitmap font ([`glyph`]): digits, ASCII letters of both cases and
//! the punctuation light path type names and expressions contain (`. - _ + * ( ) [ ] | : / % = #`);
//! any other character draws as `?`.

use glam::Vec3;

use crate::image::{Display, luminance};

/// Luminance factor of the pixels outside the highlighted region.
pub const DIM: f32 = 0.35;

/// Colour of the highlighted region's outline (magenta: rare in renders).
pub const OUTLINE: [u8; 3] = [255, 0, 255];

/// Longest side of a thumbnail in pixels.
pub const THUMB_SIZE: usize = 128;

/// Glyph cell: 5×7 pixels drawn, 6 advanced (one pixel of spacing), 9 per line.
pub const GLYPH_W: usize = 5;
pub const GLYPH_H: usize = 7;
const ADVANCE: usize = GLYPH_W + 1;
const LINE: usize = GLYPH_H + 2;

/// Rows of the 5×7 glyph of `c`, top first; bit 4 is the leftmost column. `None` for characters
/// the font lacks.
pub fn glyph(c: char) -> Option<[u8; 7]> {
    Some(match c {
        ' ' => [0, 0, 0, 0, 0, 0, 0],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        'a' => [0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F],
        'b' => [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E],
        'c' => [0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E],
        'd' => [0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F],
        'e' => [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E],
        'f' => [0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08],
        'g' => [0x00, 0x00, 0x0F, 0x11, 0x0F, 0x01, 0x0E],
        'h' => [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11],
        'i' => [0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E],
        'j' => [0x02, 0x00, 0x06, 0x02, 0x02, 0x12, 0x0C],
        'k' => [0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12],
        'l' => [0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'm' => [0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11],
        'n' => [0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11],
        'o' => [0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E],
        'p' => [0x00, 0x00, 0x1E, 0x11, 0x1E, 0x10, 0x10],
        'q' => [0x00, 0x00, 0x0D, 0x13, 0x0F, 0x01, 0x01],
        'r' => [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10],
        's' => [0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E],
        't' => [0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06],
        'u' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D],
        'v' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'w' => [0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A],
        'x' => [0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11],
        'y' => [0x00, 0x00, 0x11, 0x11, 0x0F, 0x01, 0x0E],
        'z' => [0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        '-' => [0x00, 0x00, 0x00, 0x0E, 0x00, 0x00, 0x00],
        '_' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        '*' => [0x00, 0x04, 0x15, 0x0E, 0x15, 0x04, 0x00],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '[' => [0x0E, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0E],
        ']' => [0x0E, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0E],
        '|' => [0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        '/' => [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
        '#' => [0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A],
        '?' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04],
        _ => return None,
    })
}

/// An 8-bit RGB picture.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Picture {
    pub width: usize,
    pub height: usize,
    /// 3 bytes per pixel, row-major.
    pub bytes: Vec<u8>,
}

impl Picture {
    /// A `width × height` picture filled with `colour`.
    pub fn filled(width: usize, height: usize, colour: [u8; 3]) -> Self {
        Self {
            width,
            height,
            bytes: colour.repeat(width * height),
        }
    }

    /// Sets pixel (x, y) when it lies inside the picture.
    pub fn put(&mut self, x: usize, y: usize, colour: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y * self.width + x);
            self.bytes[i..i + 3].copy_from_slice(&colour);
        }
    }

    pub fn get(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.bytes[i], self.bytes[i + 1], self.bytes[i + 2]]
    }

    /// Copies `other` with its top-left corner at (x, y), clipped to this picture.
    pub fn blit(&mut self, other: &Picture, x: usize, y: usize) {
        for oy in 0..other.height {
            for ox in 0..other.width {
                self.put(x + ox, y + oy, other.get(ox, oy));
            }
        }
    }

    /// Draws `text` in the 5×7 font with its top-left corner at (x, y), clipped to the picture;
    /// returns the width drawn.
    pub fn text(&mut self, x: usize, y: usize, text: &str, colour: [u8; 3]) -> usize {
        let mut cx = x;
        for c in text.chars() {
            let g = glyph(c).or_else(|| glyph('?')).expect("the font has '?'");
            for (row, bits) in g.iter().enumerate() {
                for col in 0..GLYPH_W {
                    if bits & (0x10 >> col) != 0 {
                        self.put(cx + col, y + row, colour);
                    }
                }
            }
            cx += ADVANCE;
        }
        cx - x
    }
}

/// Width in pixels of `text` drawn by [`Picture::text`].
pub fn text_width(text: &str) -> usize {
    text.chars().count() * ADVANCE
}

/// The step's region highlight (thesis Appendix B (b) rows): the image `rgb` (`width × height`)
/// through `display`, outside `region` greyscale at [`DIM`] × its luminance, inside at full colour, and the
/// pixels just outside `region` (4-neighbours of a region pixel) in [`OUTLINE`] — a one-pixel
/// border that never hides a rendered pixel. Indices of `region` outside the image are ignored.
///
/// # Panics
/// If `rgb.len() != width * height`.
pub fn region_highlight(
    rgb: &[Vec3],
    width: usize,
    height: usize,
    region: &[u32],
    display: &Display,
) -> Picture {
    let n = width * height;
    assert_eq!(rgb.len(), n, "image size");
    let mut inside = vec![false; n];
    for &i in region {
        if let Some(v) = inside.get_mut(i as usize) {
            *v = true;
        }
    }
    let mut bytes = display.encode(rgb);
    for i in (0..n).filter(|&i| !inside[i]) {
        let y = if rgb[i].is_finite() {
            luminance(rgb[i]) * DIM
        } else {
            0.0
        };
        bytes[3 * i..3 * i + 3].copy_from_slice(&display.pixel(Vec3::splat(y)));
    }
    let mut pic = Picture {
        width,
        height,
        bytes,
    };
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            if inside[i] {
                continue;
            }
            let near = (x > 0 && inside[i - 1])
                || (x + 1 < width && inside[i + 1])
                || (y > 0 && inside[i - width])
                || (y + 1 < height && inside[i + width]);
            if near {
                pic.put(x, y, OUTLINE);
            }
        }
    }
    pic
}

/// A thumbnail of `rgb` (`width × height`, linear) whose longer side is at most `size` pixels:
/// box-filtered by an integer factor in linear light, then through `display`. Non-finite
/// pixels count as black.
///
/// # Panics
/// If `rgb.len() != width * height` or `size == 0`.
pub fn thumbnail(
    rgb: &[Vec3],
    width: usize,
    height: usize,
    size: usize,
    display: &Display,
) -> Picture {
    assert_eq!(rgb.len(), width * height, "image size");
    assert!(size > 0, "thumbnail size");
    let f = width.max(height).div_ceil(size).max(1);
    let (tw, th) = (width.div_ceil(f), height.div_ceil(f));
    let mut small = vec![Vec3::ZERO; tw * th];
    for (t, px) in small.iter_mut().enumerate() {
        let (tx, ty) = (t % tw, t / tw);
        let mut sum = Vec3::ZERO;
        let mut count = 0.0f32;
        for y in ty * f..((ty + 1) * f).min(height) {
            for x in tx * f..((tx + 1) * f).min(width) {
                let v = rgb[y * width + x];
                if v.is_finite() {
                    sum += v;
                }
                count += 1.0;
            }
        }
        *px = sum / count.max(1.0);
    }
    Picture {
        width: tw,
        height: th,
        bytes: display.encode(&small),
    }
}

/// One cell of a contact sheet: an intermediate's thumbnail and the lines under it.
#[derive(Clone, Debug)]
pub struct SheetEntry {
    pub thumb: Picture,
    pub lines: Vec<String>,
}

/// Background and text colours of the sheet.
const SHEET_BG: [u8; 3] = [24, 24, 24];
const SHEET_FG: [u8; 3] = [235, 235, 235];
/// Margin around and between cells.
const PAD: usize = 6;

/// A contact sheet: `entries` in rows of `columns`, each thumbnail with its lines of text
/// under it. Cells are as wide as the widest thumbnail or line and as tall as the tallest
/// thumbnail plus the most lines. An empty sheet is a single padding-sized picture.
pub fn contact_sheet(entries: &[SheetEntry], columns: usize) -> Picture {
    if entries.is_empty() {
        return Picture::filled(2 * PAD, 2 * PAD, SHEET_BG);
    }
    let columns = columns.max(1);
    // As wide as the widest thumbnail or line of text.
    let cw = entries
        .iter()
        .flat_map(|e| std::iter::once(e.thumb.width).chain(e.lines.iter().map(|l| text_width(l))))
        .max()
        .unwrap_or(0);
    let th = entries.iter().map(|e| e.thumb.height).max().unwrap_or(0);
    let lines = entries.iter().map(|e| e.lines.len()).max().unwrap_or(0);
    let ch = th + 2 + lines * LINE;
    let cols = columns.min(entries.len());
    let rows = entries.len().div_ceil(columns);
    let (w, h) = (PAD + cols * (cw + PAD), PAD + rows * (ch + PAD));
    let mut sheet = Picture::filled(w, h, SHEET_BG);
    for (k, e) in entries.iter().enumerate() {
        let (x, y) = (
            PAD + (k % columns) * (cw + PAD),
            PAD + (k / columns) * (ch + PAD),
        );
        sheet.blit(&e.thumb, x, y);
        let mut cell = Picture::filled(cw, lines * LINE, SHEET_BG);
        for (l, s) in e.lines.iter().enumerate() {
            cell.text(0, l * LINE + 1, s, SHEET_FG);
        }
        sheet.blit(&cell, x, y + th + 2);
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_font_covers_the_type_names_and_labels() {
        let names = crate::analysis::lpt::LptSet::thesis_default();
        let mut text: String = names.types().iter().map(|t| t.name.as_str()).collect();
        text += "rest approximation 0123456789 s . + * ( ) | [ ] - _ : / % = # ";
        text += "ABCDEFGHIJKLMNOPQRSTUVWXYZ abcdefghijklmnopqrstuvwxyz";
        for c in text.chars() {
            assert!(glyph(c).is_some(), "no glyph for {c:?}");
        }
        assert!(glyph('€').is_none());
        // Every glyph but the space sets a pixel, within its 5 columns, and they differ.
        let all: Vec<[u8; 7]> = text.chars().filter_map(glyph).collect();
        for (c, g) in text.chars().zip(&all) {
            assert!(c == ' ' || g.iter().any(|&r| r != 0), "{c:?} is empty");
            assert!(g.iter().all(|&r| r < 0x20), "{c:?} wider than 5");
        }
        let mut distinct: Vec<(char, [u8; 7])> = text.chars().zip(all).collect();
        distinct.sort();
        distinct.dedup();
        for w in distinct.windows(2) {
            assert!(w[0].1 != w[1].1, "{:?} and {:?} look alike", w[0].0, w[1].0);
        }
    }

    #[test]
    fn text_sets_the_glyph_pixels_and_unknown_characters_draw_a_question_mark() {
        let mut p = Picture::filled(20, 9, [0; 3]);
        let w = p.text(1, 1, "1€", [255; 3]);
        assert_eq!(w, 12);
        let on = |p: &Picture, x, y| p.get(x, y) == [255; 3];
        // '1' row 0 is 0x04: only column 2.
        assert!(on(&p, 3, 1) && !on(&p, 1, 1) && !on(&p, 2, 1) && !on(&p, 4, 1));
        // Bottom row of '1' is 0x0E: columns 1–3.
        assert!(on(&p, 2, 7) && on(&p, 3, 7) && on(&p, 4, 7) && !on(&p, 5, 7));
        // '?' at x = 7: its last row is a dot at column 2, the row above empty.
        assert!(on(&p, 9, 7) && !on(&p, 9, 6));
        // Clipped at the border, no panic.
        p.text(18, 5, "888", [255; 3]);
    }

    #[test]
    fn region_highlight_dims_outside_keeps_inside_and_outlines_just_outside() {
        let (w, h) = (6, 5);
        let rgb = vec![Vec3::new(0.8, 0.2, 0.1); w * h];
        // A 2×2 region at (2, 1)–(3, 2).
        let region = [8, 9, 14, 15];
        let d = Display::default();
        let p = region_highlight(&rgb, w, h, &region, &d);
        let full = d.encode(&rgb[..1]);
        for &i in &region {
            assert_eq!(
                p.get(i as usize % w, i as usize / w),
                [full[0], full[1], full[2]]
            );
        }
        let g = d.pixel(Vec3::splat(luminance(rgb[0]) * DIM))[0];
        assert_eq!(p.get(0, 0), [g, g, g]);
        assert_eq!(p.get(5, 4), [g, g, g]);
        // The outline: the 4-neighbours of the region, not its diagonal corners.
        for (x, y) in [
            (2, 0),
            (3, 0),
            (1, 1),
            (4, 1),
            (1, 2),
            (4, 2),
            (2, 3),
            (3, 3),
        ] {
            assert_eq!(p.get(x, y), OUTLINE, "({x}, {y})");
        }
        assert_eq!(p.get(1, 0), [g, g, g]);
        assert_eq!(p.get(4, 3), [g, g, g]);
        // Out-of-range indices are ignored; NaN pixels are black.
        let mut bad = rgb.clone();
        bad[0] = Vec3::NAN;
        let p = region_highlight(&bad, w, h, &[1000], &d);
        assert_eq!(p.get(0, 0), [0, 0, 0]);
    }

    #[test]
    fn thumbnails_box_filter_in_linear_light() {
        // 4×2 image, left half black, right half white: factor 2 → 2×1 thumbnail.
        let rgb: Vec<Vec3> = (0..8)
            .map(|i| Vec3::splat(if i % 4 >= 2 { 1.0 } else { 0.0 }))
            .collect();
        let clamp = Display::CLAMP;
        let t = thumbnail(&rgb, 4, 2, 2, &clamp);
        assert_eq!((t.width, t.height), (2, 1));
        assert_eq!(t.get(0, 0), [0; 3]);
        assert_eq!(t.get(1, 0), [255; 3]);
        // Alternating black/white averages to linear 0.5 (sRGB 188), not 128.
        let rgb: Vec<Vec3> = (0..4).map(|i| Vec3::splat((i % 2) as f32)).collect();
        let t = thumbnail(&rgb, 4, 1, 1, &clamp);
        assert_eq!((t.width, t.height), (1, 1));
        assert_eq!(t.get(0, 0), [188; 3]);
        // Ragged edges: 5×3 at size 2 → factor 3 → 2×1.
        let t = thumbnail(&[Vec3::ONE; 15], 5, 3, 2, &clamp);
        assert_eq!((t.width, t.height), (2, 1));
        assert_eq!(t.get(1, 0), [255; 3]);
        // Through the display: a 4-wide radiance that clips to white stays grey with aces,
        // and 1 EV more is brighter.
        let bright = [Vec3::splat(4.0); 4];
        assert_eq!(thumbnail(&bright, 2, 2, 1, &clamp).get(0, 0), [255; 3]);
        let aces = thumbnail(&bright, 2, 2, 1, &Display::default()).get(0, 0);
        let up = Display::new(1.0, crate::image::ToneMap::Aces).unwrap();
        let brighter = thumbnail(&bright, 2, 2, 1, &up).get(0, 0);
        assert!(aces[0] < brighter[0] && brighter[0] < 255, "{aces:?} {brighter:?}");
    }

    #[test]
    fn the_contact_sheet_lays_out_rows_and_draws_the_labels() {
        let thumb = Picture::filled(10, 8, [200, 0, 0]);
        let entries: Vec<SheetEntry> = (0..7)
            .map(|k| SheetEntry {
                thumb: thumb.clone(),
                lines: vec![format!("{k}"), "x".into()],
            })
            .collect();
        let s = contact_sheet(&entries, 3);
        let ch = 8 + 2 + 2 * LINE;
        assert_eq!(s.width, PAD + 3 * (10 + PAD));
        assert_eq!(s.height, PAD + 3 * (ch + PAD));
        // Thumbnail 4 (row 1, column 1) is in place.
        let (x, y) = (PAD + (10 + PAD), PAD + (ch + PAD));
        assert_eq!(s.get(x, y), [200, 0, 0]);
        assert_eq!(s.get(x + 9, y + 7), [200, 0, 0]);
        // Under it some text pixels, and the last row has one cell only.
        let text_px = (0..10)
            .flat_map(|dx| (0..2 * LINE).map(move |dy| (dx, dy)))
            .filter(|&(dx, dy)| s.get(x + dx, y + 10 + dy) == SHEET_FG)
            .count();
        assert!(text_px > 10, "{text_px}");
        let last_row = PAD + 2 * (ch + PAD);
        assert_eq!(s.get(PAD + 2 * (10 + PAD), last_row), SHEET_BG);
        assert_eq!(s.get(PAD, last_row), [200, 0, 0]);
        // A line wider than the thumbnails widens the cells.
        let wide = [SheetEntry {
            thumb: thumb.clone(),
            lines: vec!["multi-diffuse".into()],
        }];
        assert_eq!(contact_sheet(&wide, 5).width, PAD + 13 * 6 + PAD);
        let empty = contact_sheet(&[], 5);
        assert_eq!((empty.width, empty.height), (PAD * 2, PAD * 2));
    }
}
