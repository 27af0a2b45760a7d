//! Image files: EXR (linear, any named channels, header attributes) and PNG (sRGB), always
//! written atomically — to a temporary name in the same directory, then renamed — so a reader
//! never sees a half-written file and an interrupted run leaves the previous image intact.
//! Also the one colour helper every layer shares, [`luminance`].

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use glam::Vec3;

/// Rec. 709 luminance.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// A header attribute value for EXR files.
#[derive(Clone, Debug, PartialEq)]
pub enum Attribute {
    F32(f32),
    I32(i32),
    Text(String),
}

/// A floating-point image of named channels (EXR semantics: `R`, `G`, `B`, `variance`,
/// `lpt.direct.R`, ...), row-major, top row first.
#[derive(Clone, Debug, Default)]
pub struct ChannelImage {
    pub width: usize,
    pub height: usize,
    pub channels: Vec<(String, Vec<f32>)>,
    pub attributes: Vec<(String, Attribute)>,
}

impl ChannelImage {
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            ..Default::default()
        }
    }

    /// Adds an RGB triple of channels `prefix R/G/B` (prefix "" or e.g. "lpt.direct.").
    pub fn push_rgb(&mut self, prefix: &str, rgb: &[Vec3]) {
        for (c, name) in ["R", "G", "B"].iter().enumerate() {
            self.channels.push((
                format!("{prefix}{name}"),
                rgb.iter().map(|v| v[c]).collect(),
            ));
        }
    }

    pub fn push_channel(&mut self, name: &str, data: Vec<f32>) {
        assert_eq!(data.len(), self.width * self.height);
        self.channels.push((name.to_string(), data));
    }

    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, d)| d.as_slice())
    }

    /// The RGB triple `prefix R/G/B`, if all three channels exist.
    pub fn rgb(&self, prefix: &str) -> Option<Vec<Vec3>> {
        let r = self.channel(&format!("{prefix}R"))?;
        let g = self.channel(&format!("{prefix}G"))?;
        let b = self.channel(&format!("{prefix}B"))?;
        Some(
            r.iter()
                .zip(g)
                .zip(b)
                .map(|((r, g), b)| Vec3::new(*r, *g, *b))
                .collect(),
        )
    }

    pub fn attribute(&self, name: &str) -> Option<&Attribute> {
        self.attributes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, a)| a)
    }
}

/// `dir/.name.tmp-PID`, beside the final file so the rename stays on one filesystem.
fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes with `write` to a temporary file, then renames it to `path`; on error the
/// temporary file is removed and `path` is untouched.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create directory {}", dir.display()))?;
    }
    let tmp = temporary_path(path);
    let result = write(&tmp).and_then(|()| {
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `image` as a single-part, ZIP-compressed, 32-bit float EXR.
pub fn write_exr(path: &Path, image: &ChannelImage) -> Result<()> {
    use exr::prelude::*;
    if image.channels.is_empty() {
        bail!("{}: an EXR needs at least one channel", path.display());
    }
    let channels: smallvec::SmallVec<[AnyChannel<FlatSamples>; 4]> = image
        .channels
        .iter()
        .map(|(name, data)| AnyChannel::new(name.as_str(), FlatSamples::F32(data.clone())))
        .collect();
    let mut attrs = LayerAttributes::default();
    for (name, value) in &image.attributes {
        let v = match value {
            self::Attribute::F32(f) => AttributeValue::F32(*f),
            self::Attribute::I32(i) => AttributeValue::I32(*i),
            self::Attribute::Text(t) => AttributeValue::Text(Text::from(t.as_str())),
        };
        attrs.other.insert(Text::from(name.as_str()), v);
    }
    let layer = Layer::new(
        (image.width, image.height),
        attrs,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(channels),
    );
    let exr_image = Image::from_layer(layer);
    write_atomically(path, |tmp| {
        exr_image
            .write()
            .to_file(tmp)
            .with_context(|| format!("cannot write EXR {}", path.display()))
    })
}

/// Reads every channel of the first layer of an EXR file, with its custom attributes.
pub fn read_exr(path: &Path) -> Result<ChannelImage> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .with_context(|| format!("cannot read EXR {}", path.display()))?;
    let layer = &image.layer_data;
    let size = layer.size;
    let mut out = ChannelImage::new(size.0, size.1);
    for ch in &layer.channel_data.list {
        out.channels.push((
            ch.name.to_string(),
            ch.sample_data.values_as_f32().collect(),
        ));
    }
    for (name, value) in layer
        .attributes
        .other
        .iter()
        .chain(image.attributes.other.iter())
    {
        let v = match value {
            AttributeValue::F32(f) => self::Attribute::F32(*f),
            AttributeValue::I32(i) => self::Attribute::I32(*i),
            AttributeValue::Text(t) => self::Attribute::Text(t.to_string()),
            _ => continue,
        };
        out.attributes.push((name.to_string(), v));
    }
    out.attributes.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

/// Linear → sRGB transfer function.
#[inline]
pub fn linear_to_srgb(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// 8-bit sRGB bytes of linear RGB pixels, clamped to [0, 1]; non-finite values become 0.
pub fn to_srgb8(rgb: &[Vec3]) -> Vec<u8> {
    let mut out = Vec::with_capacity(rgb.len() * 3);
    for v in rgb {
        for c in 0..3 {
            let x = if v[c].is_finite() {
                v[c].clamp(0.0, 1.0)
            } else {
                0.0
            };
            out.push((linear_to_srgb(x) * 255.0 + 0.5) as u8);
        }
    }
    out
}

/// Writes 8-bit RGB bytes as a PNG.
pub fn write_png_rgb8(path: &Path, width: usize, height: usize, bytes: &[u8]) -> Result<()> {
    let png = encode_png_rgb8(width, height, bytes)?;
    write_atomically(path, |tmp| {
        std::fs::write(tmp, &png).with_context(|| format!("cannot write {}", tmp.display()))
    })
}

/// 8-bit sRGB bytes (3 per pixel, row-major) as the bytes of a PNG file.
pub fn encode_png_rgb8(width: usize, height: usize, bytes: &[u8]) -> Result<Vec<u8>> {
    assert_eq!(bytes.len(), width * height * 3);
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width as u32, height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = enc.write_header().context("PNG header")?;
        writer.write_image_data(bytes).context("PNG data")?;
    }
    Ok(out)
}

/// Writes linear RGB as an sRGB PNG (clamped).
pub fn write_png(path: &Path, width: usize, height: usize, rgb: &[Vec3]) -> Result<()> {
    write_png_rgb8(path, width, height, &to_srgb8(rgb))
}
