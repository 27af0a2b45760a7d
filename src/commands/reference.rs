//! `glimpse reference`: a converged path-traced reference, its masks recomputed in place
//! (`--masks-of`), or references made in parts combined into one (`--combine`).

use std::{
    path::{Path, PathBuf},
    sync::Arc,
};

use anyhow::{Context, Result, bail};
use clap::Parser;

use super::common::{load_scene, same_file};
use crate::{
    cli::{Aov, Cli, Command, ReferenceArgs, RenderArgs, SceneArgs},
    evaluation::features::{self, Feature},
    evaluation::measure,
    evaluation::metrics,
    image::{self, Attribute, ChannelImage},
    model::Method,
    scene::Scene,
    systems::light_tracing::LightTraceSettings,
    timing::Timings,
};

use super::common::UNTIL_THE_TIME_LIMIT;

/// `glimpse reference`: a `pt` render without intermediates whose final EXR carries the
/// reference attributes; prints them.
pub fn run(args: ReferenceArgs, quiet: bool, timings: &Timings) -> Result<()> {
    let display = args.display.display();
    if let Some(path) = &args.masks_of {
        return remask(&args.scene, path, &display, quiet);
    }
    if !args.combine.is_empty() {
        let output = args
            .output
            .as_deref()
            .expect("clap requires -o with --combine");
        return combine(&args.scene, &args.combine, output, &display, quiet);
    }
    let (render_args, light) = render_args(&args)?;
    let (outcome, output) = super::render::render(render_args, Some(light), quiet, timings)?;
    let std_error = measure::relative_std_error(&outcome.image, &outcome.variance);
    let std_error_text = std_error.map_or("undefined (fewer than 2 spp)".to_string(), |e| {
        format!("{e:.5}")
    });
    if !quiet {
        eprintln!("wrote {}", output.display());
    }
    println!(
        "reference {}×{}: {} spp{}{} in {:.2} s, seed {}, mean relative standard error {} ({})",
        outcome.width,
        outcome.height,
        outcome.spp,
        match &outcome.light {
            Some(l) => format!(
                " + {} light-traced particles ({} batches, {:.2} s; the paths L S … D E: a light, then a specular hit)",
                l.particles, l.batches, l.seconds
            ),
            None if args.no_light_trace => " (light tracing off)".into(),
            None => " (no light tracing: no specular object)".into(),
        },
        match &outcome.gathered {
            Some(g) => format!(
                " + {} gathered photons ({} iterations, {:.2} s; the point-light paths L S … S E: seen through a specular surface)",
                g.particles, g.batches, g.seconds
            ),
            None => String::new(),
        },
        outcome.elapsed.as_secs_f64(),
        args.seed,
        std_error_text,
        measure::STD_ERROR_DEFINITION
    );
    Ok(())
}

/// The render a reference is: every render flag at its default, then the reference's own
/// (`pt`, no intermediates, always the `lpt` layers the caustic mask reads); and its light
/// tracing (`None`: off).
pub fn render_args(args: &ReferenceArgs) -> Result<(RenderArgs, Option<LightTraceSettings>)> {
    let Command::Render(mut r) = Cli::parse_from(["glimpse", "render"]).command else {
        unreachable!("`glimpse render` parses as a render")
    };
    if args.spp == Some(0) {
        bail!("--spp must be at least 1");
    }
    r.spp = match (args.spp, args.time) {
        (Some(n), _) => n,
        (None, None) => 1024,
        (None, Some(_)) => UNTIL_THE_TIME_LIMIT,
    };
    r.method = Method::Pt;
    r.time = args.time;
    r.max_depth = args.max_depth;
    r.seed = args.seed;
    r.no_intermediates = true;
    // Always per light path type: the caustic mask (`crate::evaluation::features`) reads the layers.
    r.aov = args.aov.clone();
    if !r.aov.contains(&Aov::Lpt) {
        r.aov.push(Aov::Lpt);
    }
    r.lpt = args.lpt.clone();
    r.scene = args.scene.clone();
    r.output = args.output.clone();
    r.display = args.display;
    if args.light_batches == 0 {
        bail!("--light-batches must be at least 1");
    }
    if args.gather_iterations == 0 || args.gather_photons == Some(0) {
        bail!("--gather-iterations and --gather-photons must be at least 1 (or --no-gather)");
    }
    let light = (!args.no_light_trace).then_some(LightTraceSettings {
        particles: args.light_particles,
        batches: args.light_batches,
        gather: (!args.no_gather).then_some(crate::systems::light_tracing::GatherSettings {
            photons: args.gather_photons,
            iterations: args.gather_iterations,
        }),
    });
    Ok((r, light))
}

/// `glimpse reference SCENE --masks-of REF.exr`: the feature masks of an existing reference,
/// recomputed from the scene and its `lpt` layers and written back in place (atomically), and
/// its feature overlay through `display`.
pub fn remask(
    scene_args: &SceneArgs,
    path: &Path,
    display: &image::Display,
    quiet: bool,
) -> Result<()> {
    let scene = load_scene(scene_args)?;
    let mut img = image::read_exr(path)
        .with_context(|| format!("{}: cannot read the reference (--masks-of)", path.display()))?;
    let rgb = img.rgb("").with_context(|| {
        format!(
            "{}: no R, G, B channels; give a reference from `glimpse reference`",
            path.display()
        )
    })?;
    let (w, h) = (img.width as u32, img.height as u32);
    if img
        .rgb(&format!("lpt.{}.", features::CAUSTIC_TYPE))
        .is_none()
    {
        tracing::warn!(
            "{}: no lpt.{}.R/G/B layer, so no caustic mask (render the reference again with this version)",
            path.display(),
            features::CAUSTIC_TYPE
        );
    }
    add_masks(scene, &mut img, &rgb, w, h);
    image::write_exr(path, &img)?;
    features::write_overlay(&path.with_extension("features.png"), &img, &rgb, display)?;
    if !quiet {
        for f in Feature::ALL {
            let n = f
                .mask(&img)
                .map_or(0, |m| m.iter().filter(|&&v| v > 0.0).count());
            eprintln!("{}: {n} pixels", f.channel());
        }
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Reads the `--combine` parts, each with the name its errors cite; `-o` must not be one.
fn read_parts(parts: &[PathBuf], output: &Path) -> Result<Vec<(String, ChannelImage)>> {
    for p in parts {
        if same_file(p, output) {
            bail!(
                "{}: -o names one of the --combine parts; write the combined reference elsewhere",
                output.display()
            );
        }
    }
    parts
        .iter()
        .map(|p| {
            image::read_exr(p)
                .with_context(|| format!("{}: cannot read the reference (--combine)", p.display()))
                .map(|img| (p.display().to_string(), img))
        })
        .collect()
}

/// `glimpse reference SCENE --combine A.exr B.exr … -o OUT.exr`: independent references
/// combined into one (`crate::evaluation::measure::combine_references`), its masks recomputed, written
/// atomically; prints the combined header and how far the first two parts differ.
pub fn combine(
    scene_args: &SceneArgs,
    parts: &[PathBuf],
    output: &Path,
    display: &image::Display,
    quiet: bool,
) -> Result<()> {
    let named = read_parts(parts, output)?;
    let mut img = measure::combine_references(&named)?;
    let scene = load_scene(scene_args)?;
    let rgb = img.rgb("").expect("checked by combine_references");
    let (w, h) = (img.width, img.height);
    add_masks(scene, &mut img, &rgb, w as u32, h as u32);
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    image::write_exr(output, &img)?;
    image::write_png(&output.with_extension("png"), w, h, &rgb, display)?;
    features::write_overlay(&output.with_extension("features.png"), &img, &rgb, display)?;
    // How far the parts are apart: the floor of an image judged against one of them.
    let (a, b) = (
        named[0].1.rgb("").expect("checked"),
        named[1].1.rgb("").expect("checked"),
    );
    let rel = metrics::rel_mse(&a, &b, metrics::DEFAULT_REL_MSE_EPS);
    let flip = metrics::hdr_flip(&a, &b, w, h, &Default::default());
    if !quiet {
        eprintln!("wrote {}", output.display());
    }
    println!(
        "reference {w}×{h}: {} parts combined, {} spp + {} light-traced particles, seeds {}, mean relative standard error {}",
        named.len(),
        attribute_text(&img, "referenceSpp"),
        attribute_text(&img, "referenceLightParticles"),
        attribute_text(&img, "referenceSeed"),
        attribute_text(&img, "referenceStdErr"),
    );
    println!(
        "{} against {}: relMSE {:.6}, HDR-FLIP {:.4} (two independent references' own disagreement)",
        named[0].0, named[1].0, rel.value, flip.mean
    );
    Ok(())
}

/// A header attribute as the combined summary prints it (floats to five decimals).
fn attribute_text(img: &ChannelImage, key: &str) -> String {
    match img.attribute(key) {
        Some(Attribute::Text(t)) => t.clone(),
        Some(Attribute::I32(v)) => v.to_string(),
        Some(Attribute::F32(v)) => format!("{v:.5}"),
        None => "undefined".into(),
    }
}

/// A reference's feature masks (`feature.shadow`, `feature.caustic`), computed from `scene`
/// and the image's `lpt` layers, replacing any it has (an older reference's `mask.*` too).
pub fn add_masks(scene: Arc<Scene>, img: &mut ChannelImage, rgb: &[glam::Vec3], w: u32, h: u32) {
    let data = crate::pipeline::prepare_scene(scene);
    let camera = crate::render::camera::RasterCamera::new(&data.scene.camera, w, h);
    img.channels.retain(|(n, _)| !Feature::is_mask_channel(n));
    features::add_masks(img, rgb, &data.scene, &data.accel, &data.lights, &camera);
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;

    fn reference_args(flags: &[&str]) -> ReferenceArgs {
        let mut argv = vec!["glimpse", "reference"];
        argv.extend(flags);
        match Cli::try_parse_from(argv).unwrap().command {
            Command::Reference(a) => a,
            _ => unreachable!(),
        }
    }

    #[test]
    fn a_reference_is_a_pt_render_with_lpt_layers_and_no_intermediates() {
        let (r, light) = render_args(&reference_args(&["--seed", "7"])).unwrap();
        assert_eq!(r.method, Method::Pt);
        assert_eq!(r.spp, 1024);
        assert_eq!(r.seed, 7);
        assert!(r.no_intermediates);
        assert_eq!(r.aov, [Aov::Lpt]);
        let light = light.unwrap();
        assert_eq!((light.particles, light.batches), (None, 64));
        // With --time and no --spp, the time decides.
        let (r, _) = render_args(&reference_args(&["--time", "3"])).unwrap();
        assert_eq!((r.spp, r.time), (1 << 30, Some(3.0)));
        let (r, _) = render_args(&reference_args(&["--time", "3", "--spp", "9"])).unwrap();
        assert_eq!(r.spp, 9);
        let (_, light) = render_args(&reference_args(&["--no-light-trace"])).unwrap();
        assert!(light.is_none());
        // The PNGs' display is the render's, default aces at 0 EV.
        assert_eq!(r.display.display(), image::Display::default());
        let (r, _) =
            render_args(&reference_args(&["--exposure=-1", "--tone-map", "clamp"])).unwrap();
        assert_eq!(
            r.display.display(),
            image::Display::new(-1.0, image::ToneMap::Clamp).unwrap()
        );
    }

    #[test]
    fn zero_spp_or_light_batches_are_errors() {
        let e = |flags: &[&str]| render_args(&reference_args(flags)).unwrap_err().to_string();
        assert_eq!(e(&["--spp", "0"]), "--spp must be at least 1");
        assert_eq!(
            e(&["--light-batches", "0"]),
            "--light-batches must be at least 1"
        );
    }

    /// A 2×1 reference part of `lit-quad` with constant colour `c`, variance `v` and `seed`.
    fn part(dir: &Path, name: &str, c: [f32; 2], v: f32, seed: u64) -> PathBuf {
        let mut img = ChannelImage::new(2, 1);
        img.push_rgb("", &[Vec3::splat(c[0]), Vec3::splat(c[1])]);
        img.push_channel("variance", vec![v, v]);
        img.attributes = measure::reference_attributes(16, 1.0, seed, Some(0.1));
        img.attributes.extend(measure::light_attributes(None));
        let path = dir.join(name);
        image::write_exr(&path, &img).unwrap();
        path
    }

    fn lit_quad() -> SceneArgs {
        SceneArgs {
            scene: Some(
                concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/lit-quad.gltf").to_string(),
            ),
            resolution: None,
            threads: Some(1),
        }
    }

    /// Two parts of equal sample counts combine into their mean (the sample-count-weighted
    /// mean), the variance of the mean Σv / N², and the summed sample count.
    #[test]
    fn combining_two_parts_gives_their_mean() {
        let dir = tempfile::tempdir().unwrap();
        let a = part(dir.path(), "a.exr", [0.2, 1.0], 0.04, 1);
        let b = part(dir.path(), "b.exr", [0.6, 3.0], 0.08, 2);
        let out = dir.path().join("sub/ab.exr");
        let display = image::Display::new(1.0, image::ToneMap::Hable).unwrap();
        combine(&lit_quad(), &[a, b], &out, &display, true).unwrap();
        let img = image::read_exr(&out).unwrap();
        let rgb = img.rgb("").unwrap();
        // Its PNG is the combined radiance through the display.
        let png = std::fs::read(out.with_extension("png")).unwrap();
        let mut reader = png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .unwrap();
        let mut bytes = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut bytes).unwrap();
        assert_eq!(&bytes[..info.buffer_size()], display.encode(&rgb));
        assert!(
            (rgb[0] - Vec3::splat(0.4)).abs().max_element() < 1e-6,
            "{rgb:?}"
        );
        assert!(
            (rgb[1] - Vec3::splat(2.0)).abs().max_element() < 1e-6,
            "{rgb:?}"
        );
        let var = img.channel("variance").unwrap();
        assert!((var[0] - 0.03).abs() < 1e-7, "{var:?}");
        assert_eq!(attribute_text(&img, "referenceSpp"), "32");
        assert!(out.with_extension("png").exists());
        assert!(out.with_extension("features.png").exists());
    }

    /// `--masks-of` on a reference written before the rename: its `mask.*` channels are
    /// replaced by `feature.*` ones, the other channels kept.
    #[test]
    fn remasking_an_old_reference_renames_its_masks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.exr");
        let mut img = ChannelImage::new(4, 3);
        img.push_rgb("", &[Vec3::splat(0.5); 12]);
        img.push_channel("variance", vec![0.01; 12]);
        img.push_channel("mask.shadow", vec![1.0; 12]);
        img.push_channel("mask.caustic", vec![1.0; 12]);
        image::write_exr(&path, &img).unwrap();
        remask(&lit_quad(), &path, &image::Display::default(), true).unwrap();
        let back = image::read_exr(&path).unwrap();
        let mut names: Vec<&str> = back.channel_names().collect();
        names.sort_unstable();
        assert_eq!(names, ["B", "G", "R", "feature.shadow", "variance"]);
        assert!(path.with_extension("features.png").exists());
    }

    #[test]
    fn combining_into_one_of_the_parts_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let a = part(dir.path(), "a.exr", [0.2, 1.0], 0.04, 1);
        let b = part(dir.path(), "b.exr", [0.6, 3.0], 0.08, 2);
        let spelled = dir.path().join(".").join("b.exr");
        let e = combine(
            &lit_quad(),
            &[a.clone(), b],
            &spelled,
            &Default::default(),
            true,
        )
        .unwrap_err();
        assert!(
            e.to_string().ends_with(
                "-o names one of the --combine parts; write the combined reference elsewhere"
            ),
            "{e}"
        );
        // The same seed twice: not independent.
        let c = part(dir.path(), "c.exr", [0.6, 3.0], 0.08, 1);
        let e = combine(
            &lit_quad(),
            &[a, c],
            &dir.path().join("o.exr"),
            &Default::default(),
            true,
        )
        .unwrap_err();
        assert!(e.to_string().contains("the same seed 1"), "{e}");
    }

    #[test]
    fn attributes_print_as_the_summary_shows_them() {
        let mut img = ChannelImage::new(1, 1);
        img.attributes = vec![
            ("t".into(), Attribute::Text("12".into())),
            ("i".into(), Attribute::I32(-3)),
            ("f".into(), Attribute::F32(0.123456)),
        ];
        assert_eq!(attribute_text(&img, "t"), "12");
        assert_eq!(attribute_text(&img, "i"), "-3");
        assert_eq!(attribute_text(&img, "f"), "0.12346");
        assert_eq!(attribute_text(&img, "none"), "undefined");
    }
}
