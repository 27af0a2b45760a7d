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

/// An image of named channels (EXR semantics: `R`, `G`, `B`, `variance`, `lpt.direct.R`,
/// `label`, ...), row-major, top row first: floating-point channels, and 32-bit unsigned
/// integer ones (EXR `UINT`) for labels and ids, which a float cannot hold exactly past 2^24.
/// A name belongs to one channel of either kind.
#[derive(Clone, Debug, Default)]
pub struct ChannelImage {
    pub width: usize,
    pub height: usize,
    /// Float channels (written as 32-bit float; 16-bit ones read as f32).
    pub channels: Vec<(String, Vec<f32>)>,
    /// Unsigned integer channels (EXR `UINT`).
    pub uint_channels: Vec<(String, Vec<u32>)>,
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

    /// Adds a 32-bit unsigned integer channel (EXR `UINT`): labels, ids.
    pub fn push_uint_channel(&mut self, name: &str, data: Vec<u32>) {
        assert_eq!(data.len(), self.width * self.height);
        self.uint_channels.push((name.to_string(), data));
    }

    /// The float channel `name`.
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, d)| d.as_slice())
    }

    /// The unsigned integer channel `name`.
    pub fn uint_channel(&self, name: &str) -> Option<&[u32]> {
        self.uint_channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, d)| d.as_slice())
    }

    /// The integer ids (labels) of channel `name`: a `UINT` channel as it is, or, as files
    /// written before labels were `UINT` have them, a float channel rounded to the nearest
    /// integer (negative and NaN values read as 0).
    pub fn ids(&self, name: &str) -> Option<Vec<u32>> {
        if let Some(ids) = self.uint_channel(name) {
            return Some(ids.to_vec());
        }
        self.channel(name)
            .map(|v| v.iter().map(|&x| x.max(0.0).round() as u32).collect())
    }

    /// The names of every channel, float ones first.
    pub fn channel_names(&self) -> impl Iterator<Item = &str> {
        self.channels
            .iter()
            .map(|(n, _)| n.as_str())
            .chain(self.uint_channels.iter().map(|(n, _)| n.as_str()))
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

/// Writes `image` as a single-part, ZIP-compressed EXR: its float channels as 32-bit float,
/// its integer channels as `UINT`.
pub fn write_exr(path: &Path, image: &ChannelImage) -> Result<()> {
    use exr::prelude::*;
    if image.channels.is_empty() && image.uint_channels.is_empty() {
        bail!("{}: an EXR needs at least one channel", path.display());
    }
    let mut names: Vec<&str> = image.channel_names().collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        bail!("{}: two channels named {}", path.display(), w[0]);
    }
    let channels: smallvec::SmallVec<[AnyChannel<FlatSamples>; 4]> = image
        .channels
        .iter()
        .map(|(name, data)| AnyChannel::new(name.as_str(), FlatSamples::F32(data.clone())))
        .chain(
            image
                .uint_channels
                .iter()
                .map(|(name, data)| AnyChannel::new(name.as_str(), FlatSamples::U32(data.clone()))),
        )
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

/// Reads every channel of the first layer of an EXR file, with its custom attributes: `UINT`
/// channels into [`ChannelImage::uint_channels`], half and float ones as f32.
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
        match &ch.sample_data {
            FlatSamples::U32(ids) => out.uint_channels.push((ch.name.to_string(), ids.clone())),
            other => out
                .channels
                .push((ch.name.to_string(), other.values_as_f32().collect())),
        }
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

/// The tone-mapping curves, shared by HDR-FLIP (which maps every exposure it evaluates with one
/// of them) and the PNGs' [`Display`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ToneMapper {
    /// The ACES filmic fit (Narkowicz), with FLIP's 0.6 pre-exposure
    /// cancellation. FLIP's default.
    #[default]
    Aces,
    /// Hable's (Uncharted 2) filmic curve as fitted by FLIP.
    Hable,
    /// Luminance-based Reinhard: `c / (1 + L)`.
    Reinhard,
}

impl ToneMapper {
    /// Coefficients `[a, b, c, d, e, f]` of `(a x² + b x + c) / (d x² + e x + f)`.
    pub(crate) fn coefficients(self) -> [f32; 6] {
        match self {
            ToneMapper::Reinhard => [0.0, 1.0, 0.0, 0.0, 1.0, 1.0],
            ToneMapper::Aces => [
                0.6 * 0.6 * 2.51,
                0.6 * 0.03,
                0.0,
                0.6 * 0.6 * 2.43,
                0.6 * 0.59,
                0.14,
            ],
            ToneMapper::Hable => [0.231683, 0.013791, 0.0, 0.18, 0.3, 0.018],
        }
    }

    /// Tone maps linear `rgb` scaled by `scale` and clamps to `[0, 1]`.
    /// Evaluated in f64 with a saturation guard so that no finite input can
    /// overflow into NaN.
    pub fn apply(self, rgb: [f32; 3], scale: f64) -> [f32; 3] {
        const SAT: f64 = 1e30;
        let c = rgb.map(|v| (v as f64 * scale).clamp(0.0, SAT));
        match self {
            ToneMapper::Reinhard => {
                let lum = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
                let k = 1.0 / (1.0 + lum);
                c.map(|v| (v * k).clamp(0.0, 1.0) as f32)
            }
            _ => {
                let t = self.coefficients().map(|v| v as f64);
                c.map(|x| {
                    let num = x * x * t[0] + x * t[1] + t[2];
                    let den = x * x * t[3] + x * t[4] + t[5];
                    (num / den).clamp(0.0, 1.0) as f32
                })
            }
        }
    }

    /// The grey input at which the curve reaches 1 (white, and clips above): the positive root
    /// of `(a − d) x² + (b − e) x + (c − f) = 0`; infinite for Reinhard, whose greys never
    /// reach white (ACES ≈ 12.07, Hable ≈ 5.60).
    pub fn white(self) -> f64 {
        let t = self.coefficients().map(f64::from);
        let (a, b, c) = (t[0] - t[3], t[1] - t[4], t[2] - t[5]);
        if a == 0.0 {
            return if b > 0.0 { -c / b } else { f64::INFINITY };
        }
        (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
    }
}

/// How radiance becomes a PNG's [0, 1]: clipped, or one of the tone-mapping curves.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ToneMap {
    /// Clip at 1: the PNGs of earlier versions (a brightly lit wall burns out white).
    Clamp,
    /// The ACES filmic fit FLIP uses: highlights roll off, white at 12.07.
    #[default]
    Aces,
    /// Hable's filmic curve as FLIP fits it: white at 5.60.
    Hable,
    /// `c / (1 + Y)` on the luminance Y: greys never reach white; saturated colours can clip.
    Reinhard,
}

impl ToneMap {
    pub fn name(self) -> &'static str {
        match self {
            ToneMap::Clamp => "clamp",
            ToneMap::Aces => "aces",
            ToneMap::Hable => "hable",
            ToneMap::Reinhard => "reinhard",
        }
    }

    /// The curve (none for `clamp`).
    pub fn curve(self) -> Option<ToneMapper> {
        match self {
            ToneMap::Clamp => None,
            ToneMap::Aces => Some(ToneMapper::Aces),
            ToneMap::Hable => Some(ToneMapper::Hable),
            ToneMap::Reinhard => Some(ToneMapper::Reinhard),
        }
    }
}

/// The display transform of every PNG of a radiance image (final, intermediates, region
/// pictures, contact-sheet thumbnails, a reference's feature overlay): radiance × 2^`exposure`,
/// then the tone map, then the sRGB encoding in 8 bits. Non-finite channels show as 0. EXRs
/// stay linear: this is only how they are looked at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Display {
    /// Stops: radiance is multiplied by 2^exposure before the tone map.
    pub exposure: f32,
    pub tone_map: ToneMap,
}

impl Default for Display {
    /// `aces` at 0 EV: the default scene (glass-egg: the back wall under the light at radiance
    /// 1.1–1.5, its caustic ≈ 11) stays below ACES's white (12.07), where clipping at 1 burned
    /// 29 % of its pixels to white.
    fn default() -> Self {
        Self {
            exposure: 0.0,
            tone_map: ToneMap::Aces,
        }
    }
}

impl Display {
    /// Clipped sRGB at 0 EV: the PNGs of earlier versions.
    pub const CLAMP: Display = Display {
        exposure: 0.0,
        tone_map: ToneMap::Clamp,
    };
    /// The widest exposure accepted, in stops either way.
    pub const MAX_EXPOSURE: f32 = 64.0;

    /// A display of `exposure` stops (finite, at most [`Self::MAX_EXPOSURE`] either way).
    pub fn new(exposure: f32, tone_map: ToneMap) -> Result<Self> {
        if !(exposure.is_finite() && exposure.abs() <= Self::MAX_EXPOSURE) {
            bail!(
                "the exposure must be a finite number of stops between -{m} and {m} (got {exposure})",
                m = Self::MAX_EXPOSURE
            );
        }
        Ok(Self { exposure, tone_map })
    }

    /// The factor radiance is multiplied by.
    pub fn scale(&self) -> f32 {
        self.exposure.exp2()
    }

    /// `c` exposed and tone mapped: the linear display value in [0, 1] the sRGB encoding takes.
    pub fn linear(&self, c: Vec3) -> Vec3 {
        let c = Vec3::from_array(c.to_array().map(|v| if v.is_finite() { v } else { 0.0 }));
        match self.tone_map.curve() {
            None => (c * self.scale()).clamp(Vec3::ZERO, Vec3::ONE),
            Some(curve) => Vec3::from_array(curve.apply(c.to_array(), f64::from(self.scale()))),
        }
    }

    /// The 8-bit sRGB of one pixel.
    pub fn pixel(&self, c: Vec3) -> [u8; 3] {
        self.linear(c).to_array().map(srgb8)
    }

    /// 8-bit sRGB bytes (3 per pixel) of linear RGB pixels.
    pub fn encode(&self, rgb: &[Vec3]) -> Vec<u8> {
        rgb.iter().flat_map(|&c| self.pixel(c)).collect()
    }

    /// `exposure +0 EV, tone map aces`.
    pub fn describe(&self) -> String {
        format!(
            "exposure {:+} EV, tone map {}",
            self.exposure,
            self.tone_map.name()
        )
    }
}

/// A linear display value in [0, 1] as an 8-bit sRGB code.
#[inline]
fn srgb8(x: f32) -> u8 {
    (linear_to_srgb(x) * 255.0 + 0.5) as u8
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

/// Writes linear RGB as an sRGB PNG through `display`.
pub fn write_png(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[Vec3],
    display: &Display,
) -> Result<()> {
    write_png_rgb8(path, width, height, &display.encode(rgb))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The clipped sRGB of earlier versions, as it was written: the specification `clamp` at
    /// 0 EV must reproduce bit for bit.
    fn old_srgb8(v: f32) -> u8 {
        let x = if v.is_finite() {
            v.clamp(0.0, 1.0)
        } else {
            0.0
        };
        (linear_to_srgb(x) * 255.0 + 0.5) as u8
    }

    fn inputs() -> Vec<f32> {
        let mut v: Vec<f32> = (0..=20_000).map(|i| i as f32 / 10_000.0 - 0.5).collect();
        v.extend([
            0.003_130_8,
            f32::MIN_POSITIVE,
            -0.0,
            1e-30,
            1e30,
            f32::MAX,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ]);
        v
    }

    #[test]
    fn clamp_at_zero_ev_is_the_old_png_bit_for_bit() {
        let d = Display::new(0.0, ToneMap::Clamp).unwrap();
        assert_eq!(d, Display::CLAMP);
        let vals = inputs();
        let rgb: Vec<Vec3> = vals
            .iter()
            .map(|&v| Vec3::new(v, 0.5 * v, 1.0 - v))
            .collect();
        let old: Vec<u8> = rgb
            .iter()
            .flat_map(|c| c.to_array().map(old_srgb8))
            .collect();
        assert_eq!(d.encode(&rgb), old);
    }

    /// +1 EV is the image at twice the radiance, for every tone map, and −1 EV half.
    #[test]
    fn one_stop_doubles_the_radiance_before_the_tone_map() {
        for tm in [
            ToneMap::Clamp,
            ToneMap::Aces,
            ToneMap::Hable,
            ToneMap::Reinhard,
        ] {
            let (d0, d1, dm) = (
                Display::new(0.0, tm).unwrap(),
                Display::new(1.0, tm).unwrap(),
                Display::new(-1.0, tm).unwrap(),
            );
            for &v in &inputs() {
                let c = Vec3::new(v, 0.3 * v, 2.0 * v);
                if !c.is_finite() || c.abs().max_element() > 1e29 {
                    continue;
                }
                assert_eq!(d1.linear(c), d0.linear(2.0 * c), "{tm:?} {c}");
                assert_eq!(dm.linear(2.0 * c), d0.linear(c), "{tm:?} {c}");
            }
            // And it shows: a mid grey is brighter at +1 EV.
            let g = Vec3::splat(0.18);
            assert!(d1.pixel(g)[0] > d0.pixel(g)[0], "{tm:?}");
        }
    }

    /// The curves map 0 to 0, never fall as radiance rises, stay below white below their
    /// stated white point and reach it above; `aces` keeps radiance 10 off white where `clamp`
    /// clips everything above 1.
    #[test]
    fn filmic_curves_are_monotone_and_do_not_clip_below_their_white() {
        for tm in [ToneMapper::Aces, ToneMapper::Hable, ToneMapper::Reinhard] {
            assert_eq!(tm.apply([0.0; 3], 1.0), [0.0; 3], "{tm:?}");
            let white = tm.white();
            let mut last = 0.0f32;
            for i in 1..=100_000 {
                let x = i as f32 * 1e-4 * 30.0;
                let y = tm.apply([x; 3], 1.0)[0];
                assert!(y >= last, "{tm:?} falls at {x}: {y} < {last}");
                if f64::from(x) < white * (1.0 - 1e-4) {
                    assert!(y < 1.0, "{tm:?} clips at {x} below its white {white}");
                }
                last = y;
            }
            if white.is_finite() {
                assert_eq!(
                    tm.apply([(white * 1.001) as f32; 3], 1.0),
                    [1.0; 3],
                    "{tm:?}"
                );
            } else {
                assert!(last < 1.0, "{tm:?}");
            }
        }
        assert!((ToneMapper::Aces.white() - 12.07).abs() < 0.01);
        assert!((ToneMapper::Hable.white() - 5.60).abs() < 0.01);
        let aces = Display::default();
        assert_eq!(aces.tone_map, ToneMap::Aces);
        assert!(aces.pixel(Vec3::splat(10.0))[0] < 255);
        assert!(aces.pixel(Vec3::splat(1.5))[0] < aces.pixel(Vec3::splat(3.0))[0]);
        assert_eq!(Display::CLAMP.pixel(Vec3::splat(1.5)), [255; 3]);
        // Non-finite channels show as black, as before.
        assert_eq!(aces.pixel(Vec3::new(f32::NAN, f32::INFINITY, 0.0)), [0; 3]);
    }

    /// Labels past 2^24 survive a round trip as `UINT` exactly — as f32 they would not
    /// (2^24 + 1 rounds to 2^24) — and sit beside float channels of the same file.
    #[test]
    fn uint_channels_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("labels.exr");
        let ids = vec![0, 1, (1 << 24) + 1, u32::MAX - 1, u32::MAX, 123_456_789];
        assert_ne!(
            ((1u32 << 24) + 1) as f32 as u32,
            (1 << 24) + 1,
            "f32 cannot hold it"
        );
        let mut img = ChannelImage::new(3, 2);
        img.push_uint_channel("label", ids.clone());
        img.push_channel("Y", vec![0.5; 6]);
        write_exr(&path, &img).unwrap();
        let back = read_exr(&path).unwrap();
        assert_eq!(back.uint_channel("label"), Some(&ids[..]));
        assert_eq!(back.ids("label"), Some(ids));
        assert_eq!(
            back.channel("label"),
            None,
            "an integer channel, not a float one"
        );
        assert_eq!(back.channel("Y"), Some(&[0.5; 6][..]));
        assert_eq!(back.channel_names().collect::<Vec<_>>(), ["Y", "label"]);
        // The file says UINT.
        let meta = exr::meta::MetaData::read_from_file(&path, false).unwrap();
        let list = &meta.headers[0].channels.list;
        let label = list.iter().find(|c| c.name.to_string() == "label").unwrap();
        assert_eq!(label.sample_type, exr::meta::attribute::SampleType::U32);
        // One name, one channel.
        let mut twice = img.clone();
        twice.push_channel("label", vec![0.0; 6]);
        let e = write_exr(&dir.path().join("twice.exr"), &twice).unwrap_err();
        assert!(e.to_string().contains("two channels named label"), "{e}");
    }

    /// Labels written as f32 by earlier versions still read as ids (rounded; negative and
    /// NaN as 0).
    #[test]
    fn float_labels_of_older_files_still_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.exr");
        let mut img = ChannelImage::new(5, 1);
        img.push_channel("label", vec![0.0, 3.0, 1_000_000.0, -1.0, f32::NAN]);
        write_exr(&path, &img).unwrap();
        let back = read_exr(&path).unwrap();
        assert!(back.uint_channels.is_empty());
        assert_eq!(back.ids("label"), Some(vec![0, 3, 1_000_000, 0, 0]));
        assert_eq!(back.ids("nothing"), None);
    }

    #[test]
    fn bad_exposures_are_refused() {
        for bad in [f32::NAN, f32::INFINITY, -f32::INFINITY, 65.0, -100.0] {
            let e = Display::new(bad, ToneMap::Aces).unwrap_err().to_string();
            assert!(e.contains("finite number of stops"), "{bad}: {e}");
        }
        assert_eq!(Display::new(-64.0, ToneMap::Hable).unwrap().exposure, -64.0);
        assert_eq!(
            Display::new(1.5, ToneMap::Aces).unwrap().describe(),
            "exposure +1.5 EV, tone map aces"
        );
    }
}
