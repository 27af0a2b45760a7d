//! `glimpse segment`: segments the channels of an EXR image, reports the regions and timings,
//! and writes the false-colour picture and the exact labels.

use std::{
    path::{Path, PathBuf},
    time::Duration,
};

use anyhow::{Context, Result, bail};

use super::common::thread_pool;
use crate::{
    cli::SegmentCommandArgs,
    image::{ChannelImage, read_exr, write_exr, write_png_rgb8},
    segment::{Image, Labels, Segmentation, adjusted_rand_index, label_colours},
};

/// `glimpse segment`: reads the channels, segments, reports, writes the outputs.
pub fn run(args: SegmentCommandArgs, quiet: bool) -> Result<()> {
    let segmenter = args.segment.segmenter().map_err(anyhow::Error::msg)?;
    if let Some(out) = &args.output
        && out.extension().and_then(|e| e.to_str()) != Some("png")
    {
        bail!(
            "{}: the output must be a .png path (the labels go beside it as <stem>.labels.exr)",
            out.display()
        );
    }
    let path = &args.image;
    if !path.is_file() {
        bail!(
            "{}: no such file; give the path of an EXR image",
            path.display()
        );
    }
    let input = read_exr(path)?;
    let (w, h) = (input.width, input.height);
    if w == 0 || h == 0 {
        bail!("{}: the image is empty ({w}×{h})", path.display());
    }
    let names = channel_names(&input, path, &args.channels, args.geometry.as_deref())?;
    let image = range_image(&input, path, &names)?;
    let geometry = match &args.geometry {
        None => None,
        Some(name) => Some(geometry_labels(&input, path, name)?),
    };
    let truth = match &args.truth {
        None => None,
        Some(t) => Some(read_truth(t, w, h)?),
    };
    let pool = thread_pool(args.threads)?;
    let result = pool.install(|| segmenter.segment(&image, geometry.as_ref()));
    println!(
        "{}: {w}×{h}, {} channel(s) [{}], {}: {} regions in {}",
        path.display(),
        names.len(),
        names.join(", "),
        segmenter.name(),
        result.labels.count,
        timing_text(&result)
    );
    if let (Some(truth), Some(t)) = (&truth, &args.truth) {
        println!(
            "adjusted Rand index against {}: {:.4}",
            t.display(),
            adjusted_rand_index(&result.labels, truth)
        );
    }
    if let Some(out) = &args.output {
        let labels_path = write_labels(out, &result.labels)?;
        if !quiet {
            eprintln!("wrote {} and {}", out.display(), labels_path.display());
        }
    }
    Ok(())
}

/// The total time and each stage's: `<total> ms (<stage> <t> ms, …)`.
fn timing_text(result: &Segmentation) -> String {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let total = result.timings.last().map_or(0.0, |(_, d)| ms(*d));
    let stages = result
        .timings
        .iter()
        .filter(|(n, _)| *n != "total")
        .map(|(n, d)| format!("{n} {:.1} ms", ms(*d)))
        .collect::<Vec<_>>()
        .join(", ");
    format!("{total:.1} ms ({stages})")
}

/// The image's channel names, comma-separated.
fn available(input: &ChannelImage) -> String {
    input.channel_names().collect::<Vec<_>>().join(", ")
}

/// Channel `name` of `input` as floats (an integer channel converted), or an error listing the
/// channels it has.
fn find<'a>(
    input: &'a ChannelImage,
    path: &Path,
    name: &str,
) -> Result<std::borrow::Cow<'a, [f32]>> {
    if let Some(v) = input.channel(name) {
        return Ok(v.into());
    }
    if let Some(ids) = input.uint_channel(name) {
        return Ok(ids.iter().map(|&i| i as f32).collect::<Vec<_>>().into());
    }
    bail!(
        "{}: no channel '{name}' (it has: {}); choose with --channels",
        path.display(),
        available(input)
    )
}

/// The channels of the range vector: `--channels`, else every channel but the geometry one.
pub fn channel_names(
    input: &ChannelImage,
    path: &Path,
    channels: &[String],
    geometry: Option<&str>,
) -> Result<Vec<String>> {
    let names: Vec<String> = if channels.is_empty() {
        input
            .channel_names()
            .filter(|&n| Some(n) != geometry)
            .map(str::to_string)
            .collect()
    } else {
        channels.to_vec()
    };
    if names.is_empty() || names.iter().any(|n| n.is_empty()) {
        bail!(
            "{}: no channels to segment (it has: {}); name them with --channels",
            path.display(),
            if input.channel_names().next().is_none() {
                "none".to_string()
            } else {
                available(input)
            }
        );
    }
    Ok(names)
}

/// The pixels' range vectors (`names` interleaved); NaN and infinite values read as 0, with a
/// warning.
pub fn range_image(input: &ChannelImage, path: &Path, names: &[String]) -> Result<Image> {
    let planes = names
        .iter()
        .map(|n| find(input, path, n))
        .collect::<Result<Vec<_>>>()?;
    let mut image = Image::new(input.width, input.height, planes.len());
    let mut invalid = 0usize;
    for (k, plane) in planes.iter().enumerate() {
        for (i, &v) in plane.iter().enumerate() {
            image.data[i * planes.len() + k] = if v.is_finite() {
                v
            } else {
                invalid += 1;
                0.0
            };
        }
    }
    if invalid > 0 {
        tracing::warn!(
            "{}: {invalid} NaN/infinite values were read as 0",
            path.display()
        );
    }
    Ok(image)
}

/// The `--geometry` channel's object ids as labels: a `UINT` channel as it is, a float one
/// rounded (negative or non-finite: no object).
fn geometry_labels(input: &ChannelImage, path: &Path, name: &str) -> Result<Labels> {
    let ids: Vec<Option<u32>> = match input.uint_channel(name) {
        Some(ids) => ids.iter().map(|&i| Some(i)).collect(),
        None => find(input, path, name)
            .with_context(|| "the --geometry channel must exist")?
            .iter()
            .map(|&v| (v.is_finite() && v >= 0.0).then(|| v.round() as u32))
            .collect(),
    };
    Ok(crate::systems::segmentation::object_labels(
        input.width,
        input.height,
        &ids,
    ))
}

/// The `--truth` labels: the `label` channel (`UINT`, or float from earlier versions) of an
/// EXR of the image's size, numbered 0, 1, … in id order.
pub fn read_truth(t: &Path, w: usize, h: usize) -> Result<Labels> {
    if !t.is_file() {
        bail!("{}: no such file (--truth)", t.display());
    }
    let img = read_exr(t)?;
    if (img.width, img.height) != (w, h) {
        bail!(
            "{}: the ground truth is {}×{}, the image {w}×{h}",
            t.display(),
            img.width,
            img.height
        );
    }
    // UINT, or the float labels of files written by earlier versions; numbered densely (the
    // Rand index does not depend on the numbering, and ids may be as large as 2^32 − 1).
    let labels = img
        .ids("label")
        .with_context(|| format!("{}: the ground truth needs a 'label' channel", t.display()))?;
    Ok(Labels::dense(w, h, &labels))
}

/// Writes the regions as a false-colour PNG at `out` and the labels losslessly beside it;
/// returns the labels' path (`<stem>.labels.exr`).
fn write_labels(out: &Path, labels: &Labels) -> Result<PathBuf> {
    let (w, h) = (labels.width, labels.height);
    write_png_rgb8(out, w, h, &label_colours(labels))?;
    let labels_path = out.with_extension("labels.exr");
    let mut img = ChannelImage::new(w, h);
    img.push_uint_channel("label", labels.labels.clone());
    write_exr(&labels_path, &img)?;
    Ok(labels_path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_channels() -> ChannelImage {
        let mut img = ChannelImage::new(3, 1);
        img.push_channel("a", vec![0.1, f32::NAN, 0.3]);
        img.push_channel("b", vec![1.0, 2.0, f32::INFINITY]);
        img.push_channel("object", vec![0.0, 1.0, -1.0]);
        img
    }

    #[test]
    fn channels_default_to_all_but_the_geometry_one() {
        let img = two_channels();
        let p = Path::new("in.exr");
        assert_eq!(
            channel_names(&img, p, &[], None).unwrap(),
            ["a", "b", "object"]
        );
        assert_eq!(
            channel_names(&img, p, &[], Some("object")).unwrap(),
            ["a", "b"]
        );
        let picked = channel_names(&img, p, &["b".into()], Some("object")).unwrap();
        assert_eq!(picked, ["b"]);
        let e = channel_names(&img, p, &["".into()], None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "in.exr: no channels to segment (it has: a, b, object); name them with --channels"
        );
        let e = channel_names(&ChannelImage::new(1, 1), p, &[], None).unwrap_err();
        assert!(e.to_string().contains("(it has: none)"), "{e}");
    }

    #[test]
    fn range_vectors_interleave_the_channels_and_zero_non_finite_values() {
        let img = two_channels();
        let p = Path::new("in.exr");
        let image = range_image(&img, p, &["b".into(), "a".into()]).unwrap();
        assert_eq!((image.width, image.height, image.channels), (3, 1, 2));
        assert_eq!(image.data, [1.0, 0.1, 2.0, 0.0, 0.0, 0.3]);
        let e = range_image(&img, p, &["c".into()]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "in.exr: no channel 'c' (it has: a, b, object); choose with --channels"
        );
        // An integer channel (labels, ids) segments as its values, and is listed.
        let mut with_ids = img.clone();
        with_ids.push_uint_channel("id", vec![7, 8, 9]);
        assert_eq!(
            channel_names(&with_ids, p, &[], Some("object")).unwrap(),
            ["a", "b", "id"]
        );
        let image = range_image(&with_ids, p, &["id".into()]).unwrap();
        assert_eq!(image.data, [7.0, 8.0, 9.0]);
        let geometry = geometry_labels(&with_ids, p, "id").unwrap();
        assert_eq!((geometry.labels, geometry.count), (vec![0, 1, 2], 3));
        // Ids as large as UINT holds: three objects, no overflow, no huge allocation.
        let mut huge = ChannelImage::new(3, 1);
        huge.push_uint_channel("id", vec![u32::MAX, 0, u32::MAX - 1]);
        let geometry = geometry_labels(&huge, p, "id").unwrap();
        assert_eq!((geometry.labels, geometry.count), (vec![2, 0, 1], 3));
    }

    #[test]
    fn the_truth_must_exist_match_the_size_and_have_labels() {
        let dir = tempfile::tempdir().unwrap();
        let t = dir.path().join("t.exr");
        let e = read_truth(&t, 3, 1).unwrap_err().to_string();
        assert!(e.ends_with("t.exr: no such file (--truth)"), "{e}");
        let mut img = ChannelImage::new(3, 1);
        img.push_channel("label", vec![2.0, -1.0, 0.6]);
        write_exr(&t, &img).unwrap();
        // The float labels of earlier versions' files still read.
        let labels = read_truth(&t, 3, 1).unwrap();
        assert_eq!(labels.labels, [2, 0, 1]);
        let e = read_truth(&t, 4, 1).unwrap_err().to_string();
        assert!(e.ends_with("the ground truth is 3×1, the image 4×1"), "{e}");
        let u = dir.path().join("u.exr");
        write_exr(&u, &two_channels()).unwrap();
        let e = read_truth(&u, 3, 1).unwrap_err().to_string();
        assert!(
            e.ends_with("the ground truth needs a 'label' channel"),
            "{e}"
        );
    }

    #[test]
    fn labels_are_written_exactly_beside_the_picture() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("r.png");
        // Ids past 2^24, which an f32 label would round.
        let big = (1 << 24) + 1;
        let labels = Labels::new(2, 2, vec![0, big, big, 2]);
        let path = write_labels(&out, &labels).unwrap();
        assert_eq!(path, dir.path().join("r.labels.exr"));
        let back = read_exr(&path).unwrap();
        assert_eq!(back.uint_channel("label").unwrap(), [0, big, big, 2]);
        assert!(back.channel("label").is_none(), "UINT, not float");
        // And they read back as ground truth: the same partition, numbered densely.
        let truth = read_truth(&path, 2, 2).unwrap();
        assert_eq!((truth.labels, truth.count), (vec![0, 2, 2, 1], 3));
        assert!(out.exists());
    }
}
