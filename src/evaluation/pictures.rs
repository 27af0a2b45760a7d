//! Pictures of an incremental run for a reader (thesis Appendix B): the region a step rendered,
//! highlighted on its intermediate image; small thumbnails of the intermediates; and a contact
//! sheet of them labelled with step, cumulative time and light path type. Pure functions over
//! linear RGB (`&[Vec3]`, row-major) producing 8-bit sRGB bytes (3 per pixel); the systems in
//! `systems/components.rs` write them.
//!
//! Text is drawn in the embedded DejaVu Sans (the charts' font, [`crate::evaluation::chart`]),
//! antialiased, at [`TEXT_PX`] pixels; characters the font lacks draw as its missing-glyph box.

use glam::Vec3;

use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont, point};

use crate::image::{Display, luminance};

/// Luminance factor of the pixels outside the highlighted region.
pub const DIM: f32 = 0.35;

/// Colour of the highlighted region's outline (magenta: rare in renders).
pub const OUTLINE: [u8; 3] = [255, 0, 255];

/// Longest side of a thumbnail in pixels.
pub const THUMB_SIZE: usize = 128;

/// Size of the text in pixels (the font's em): 12 px, legible under a 128-pixel thumbnail.
pub const TEXT_PX: f32 = 12.0;

/// The embedded DejaVu Sans, parsed once.
fn font() -> &'static FontRef<'static> {
    static FONT: std::sync::OnceLock<FontRef<'static>> = std::sync::OnceLock::new();
    FONT.get_or_init(|| {
        FontRef::try_from_slice(crate::evaluation::chart::FONT).expect("the embedded font parses")
    })
}

/// Height of a line of text in pixels: the font's ascent to descent at [`TEXT_PX`], plus one
/// pixel of spacing.
pub fn line_height() -> usize {
    let f = font().as_scaled(PxScale::from(TEXT_PX));
    (f.ascent() - f.descent()).ceil() as usize + 1
}

/// The glyphs of `text` laid out on one line from x = 0 (advances and kerning): each glyph's
/// id and the x of its origin, and the line's width.
fn layout(text: &str) -> (Vec<(GlyphId, f32)>, f32) {
    let f = font().as_scaled(PxScale::from(TEXT_PX));
    let mut x = 0.0f32;
    let mut last: Option<GlyphId> = None;
    let mut glyphs = Vec::with_capacity(text.len());
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(prev) = last {
            x += f.kern(prev, id);
        }
        glyphs.push((id, x));
        x += f.h_advance(id);
        last = Some(id);
    }
    (glyphs, x)
}

/// Width in pixels of `text` drawn by [`Picture::text`].
pub fn text_width(text: &str) -> usize {
    layout(text).1.ceil() as usize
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

    /// Draws `text` in DejaVu Sans at [`TEXT_PX`] with its line box's top-left corner at (x, y)
    /// (the baseline one ascent lower, on a whole pixel), antialiased over what is there and
    /// clipped to the picture; returns the width of the line ([`text_width`]).
    pub fn text(&mut self, x: usize, y: usize, text: &str, colour: [u8; 3]) -> usize {
        let scale = PxScale::from(TEXT_PX);
        let baseline = y as f32 + font().as_scaled(scale).ascent().round();
        let (glyphs, width) = layout(text);
        for (id, gx) in glyphs {
            let glyph = id.with_scale_and_position(scale, point(x as f32 + gx, baseline));
            let Some(outline) = font().outline_glyph(glyph) else {
                continue; // a space
            };
            let min = outline.px_bounds().min;
            outline.draw(|px, py, coverage| {
                let (gx, gy) = (min.x as i64 + i64::from(px), min.y as i64 + i64::from(py));
                let (Ok(gx), Ok(gy)) = (usize::try_from(gx), usize::try_from(gy)) else {
                    return;
                };
                if gx >= self.width || gy >= self.height {
                    return;
                }
                let a = coverage.clamp(0.0, 1.0);
                let old = self.get(gx, gy);
                let mixed: [u8; 3] = std::array::from_fn(|c| {
                    (f32::from(old[c]) * (1.0 - a) + f32::from(colour[c]) * a).round() as u8
                });
                self.put(gx, gy, mixed);
            });
        }
        width.ceil() as usize
    }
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
    let line = line_height();
    let ch = th + 2 + lines * line;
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
        let mut cell = Picture::filled(cw, lines * line, SHEET_BG);
        for (l, s) in e.lines.iter().enumerate() {
            cell.text(0, l * line, s, SHEET_FG);
        }
        sheet.blit(&cell, x, y + th + 2);
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pixels of `p` that differ from `bg`, as (x, y).
    fn inked(p: &Picture, bg: [u8; 3]) -> Vec<(usize, usize)> {
        (0..p.height)
            .flat_map(|y| (0..p.width).map(move |x| (x, y)))
            .filter(|&(x, y)| p.get(x, y) != bg)
            .collect()
    }

    /// Text inks pixels inside its line box only — from its left edge to its width, within a
    /// line's height — antialiased (some partly covered pixels), and different words ink
    /// differently.
    #[test]
    fn text_inks_its_line_box_antialiased() {
        let (bg, fg) = ([24; 3], [235; 3]);
        let mut p = Picture::filled(120, 40, bg);
        let w = p.text(10, 5, "caustic #12", fg);
        assert_eq!(w, text_width("caustic #12"));
        assert!((50..90).contains(&w), "{w}");
        let ink = inked(&p, bg);
        assert!(ink.len() > 60, "{} pixels", ink.len());
        let line = line_height();
        assert!((12..=18).contains(&line), "{line}");
        for &(x, y) in &ink {
            assert!(
                (10..10 + w + 1).contains(&x) && (5..5 + line).contains(&y),
                "({x}, {y})"
            );
        }
        // Ink reaches both ends of the line.
        assert!(ink.iter().any(|&(x, _)| x < 13) && ink.iter().any(|&(x, _)| x > 10 + w - 4));
        // Antialiased: nearly full and partial coverage, all between the two colours.
        assert!(ink.iter().any(|&(x, y)| p.get(x, y)[0] > 215));
        assert!(ink.iter().any(|&(x, y)| p.get(x, y)[0] < 200));
        assert!(
            ink.iter()
                .all(|&(x, y)| (24..=235).contains(&p.get(x, y)[0]))
        );
        let mut q = Picture::filled(120, 40, bg);
        q.text(10, 5, "direct #12", fg);
        assert_ne!(inked(&q, bg), ink);
        // Nothing for an empty line or spaces.
        let mut e = Picture::filled(30, 20, bg);
        assert_eq!(e.text(0, 0, "", fg), 0);
        e.text(0, 0, "   ", fg);
        assert!(inked(&e, bg).is_empty());
    }

    /// Any text draws without panicking: characters outside ASCII (DejaVu's own, or its
    /// missing-glyph box for those it lacks), control characters, and text running off any
    /// edge of the picture.
    #[test]
    fn any_text_draws_and_clips_without_panicking() {
        let bg = [0; 3];
        let mut p = Picture::filled(40, 16, bg);
        p.text(0, 0, "σ² → €", [255; 3]);
        assert!(!inked(&p, bg).is_empty());
        let mut q = Picture::filled(40, 16, bg);
        q.text(0, 0, "日本\u{0}\t\n\u{10FFFF}", [255; 3]);
        assert!(!inked(&q, bg).is_empty(), "missing glyphs draw a box");
        for (x, y) in [(35, 0), (0, 12), (39, 15), (1000, 1000)] {
            let mut r = Picture::filled(40, 16, bg);
            r.text(x, y, "multi-diffuse #15 Wgjy", [255; 3]);
        }
        let mut tiny = Picture::filled(1, 1, bg);
        tiny.text(0, 0, "W", [255; 3]);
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
        assert!(
            aces[0] < brighter[0] && brighter[0] < 255,
            "{aces:?} {brighter:?}"
        );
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
        let line = line_height();
        let ch = 8 + 2 + 2 * line;
        assert_eq!(s.width, PAD + 3 * (10 + PAD));
        assert_eq!(s.height, PAD + 3 * (ch + PAD));
        // Thumbnail 4 (row 1, column 1) is in place.
        let (x, y) = (PAD + (10 + PAD), PAD + (ch + PAD));
        assert_eq!(s.get(x, y), [200, 0, 0]);
        assert_eq!(s.get(x + 9, y + 7), [200, 0, 0]);
        // Under it the label's text pixels (its "4" and "x"), and the last row has one cell
        // only.
        let text_px = (0..10)
            .flat_map(|dx| (0..2 * line).map(move |dy| (dx, dy)))
            .filter(|&(dx, dy)| s.get(x + dx, y + 10 + dy) != SHEET_BG)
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
        let w = text_width("multi-diffuse");
        assert!(w > 10);
        assert_eq!(contact_sheet(&wide, 5).width, PAD + w + PAD);
        let empty = contact_sheet(&[], 5);
        assert_eq!((empty.width, empty.height), (PAD * 2, PAD * 2));
    }
}
