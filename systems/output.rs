//! Writing images: intermediates during the render (doubling spp or every N seconds) and the
//! final image, atomically, each followed by its row of the CSV log ([`csv_log`]).

use bevy_ecs::prelude::*;
use glam::Vec3;

use crate::{
    evaluation::measure::{ReferenceImage, ReferenceRun},
    evaluation::metrics::ImageError,
    image::{Attribute, ChannelImage},
    model::stages::PipelineSystems,
    model::{Film, LogRow, LptTypes, OutputPlan, Progress, RenderSettings},
    systems::{
        composite::FinalImage,
        csv_log,
        light_tracing::{Gathered, LightTraced},
        pixels::{PixelSamples, sample_means, type_means},
        writer::{ImageOutput, file_name, write_image_pair},
    },
};

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        write_intermediate
            .run_if(crate::systems::path_tracing::method_is_pt)
            .in_set(PipelineSystems::Output),
    );
}

/// An image's EXR channels: RGB, `variance` (of each pixel's mean luminance) and one
/// `lpt.<name>.R/G/B` layer per `(name, pixels)` of `layers`.
fn channels(
    film: &Film,
    rgb: &[Vec3],
    variance: Vec<f32>,
    layers: &[(String, Vec<Vec3>)],
) -> ChannelImage {
    let mut img = ChannelImage::new(film.width as usize, film.height as usize);
    img.push_rgb("", rgb);
    img.push_channel("variance", variance);
    for (name, layer) in layers {
        img.push_rgb(&format!("lpt.{name}."), layer);
    }
    img
}

/// The header attributes of a `pt` image.
fn pt_attributes(settings: &RenderSettings, progress: &Progress) -> Vec<(String, Attribute)> {
    vec![
        (
            "renderTimeSeconds".into(),
            Attribute::F32(progress.elapsed().as_secs_f32()),
        ),
        (
            "samplesPerPixel".into(),
            Attribute::I32(progress.spp_done as i32),
        ),
        ("seed".into(), Attribute::Text(settings.seed.to_string())),
        (
            "method".into(),
            Attribute::Text(settings.method.name().to_string()),
        ),
        ("maxDepth".into(), Attribute::I32(settings.path.max_depth)),
    ]
}

/// The current image of the path tracer as EXR channels (RGB + variance of the mean
/// luminance, and one `lpt.<name>.R/G/B` layer per light path type when the path tracer
/// classifies) with the header attributes of the run.
pub fn current_image(
    film: &Film,
    settings: &RenderSettings,
    progress: &Progress,
    lpt: Option<&LptTypes>,
    pixels: &PixelSamples,
) -> (ChannelImage, Vec<Vec3>) {
    let (rgb, variance) = sample_means(film, pixels);
    let layers = lpt.map_or_else(Vec::new, |lpt| type_means(film, lpt, pixels));
    let mut img = channels(film, &rgb, variance, &layers);
    img.attributes = pt_attributes(settings, progress);
    (img, rgb)
}

/// The error of `rgb` against the reference, if the run has one; the time it takes is left
/// out of the run's elapsed time.
pub fn measure(
    reference: Option<&ReferenceImage>,
    progress: Option<&mut Progress>,
    rgb: &[Vec3],
) -> ImageError {
    let Some(reference) = reference else {
        return ImageError::default();
    };
    let t0 = std::time::Instant::now();
    // Its own row in `--stats` (stage Measure), inside the output system that calls it.
    let _s = tracing::info_span!("measure_reference", stage = "Measure").entered();
    let error = reference.measure(rgb);
    if let Some(p) = progress {
        p.excluded += t0.elapsed();
    }
    error
}

/// Writes `<stem>.<step:04>.exr/.png` when the next intermediate is due.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn write_intermediate(
    film: Res<Film>,
    settings: Res<RenderSettings>,
    mut progress: ResMut<Progress>,
    mut plan: ResMut<OutputPlan>,
    mut out: ImageOutput,
    lpt: Option<Res<LptTypes>>,
    reference: Option<Res<ReferenceImage>>,
    pixels: PixelSamples,
) {
    if !plan.intermediates {
        return;
    }
    let due = match plan.next_time {
        Some(t) => progress.elapsed() >= t,
        None => progress.spp_done >= plan.next_spp,
    };
    if !due {
        return;
    }
    plan.step += 1;
    let path = plan.step_path(plan.step, "exr");
    let (image, rgb) = current_image(&film, &settings, &progress, lpt.as_deref(), &pixels);
    let seconds = progress.elapsed().as_secs_f64();
    let error = measure(reference.as_deref(), Some(&mut progress), &rgb);
    let row = LogRow {
        step: plan.step,
        pass: progress.pass,
        spp: progress.spp_done,
        seconds,
        file: file_name(&path),
        component: String::new(),
        error,
    };
    out.image_pair(path, image, rgb, plan.display, &row);
    plan.log.push(row);
    match (plan.next_time, settings.every) {
        (Some(_), Some(every)) => {
            while plan.next_time.is_some_and(|t| t <= progress.elapsed()) {
                plan.next_time = plan.next_time.map(|t| t + every);
            }
        }
        _ => {
            while plan.next_spp <= progress.spp_done {
                plan.next_spp = plan.next_spp.saturating_mul(2);
            }
        }
    }
}

/// Writes the final image ([`FinalImage`], the Blur stage's) as EXR + PNG and then its row of
/// the CSV log (step `final`; through the writer when the run has one, so it follows every
/// intermediate's row). A `glimpse reference` run adds the reference attributes.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn write_final(
    film: Res<Film>,
    settings: Res<RenderSettings>,
    mut progress: ResMut<Progress>,
    mut plan: ResMut<OutputPlan>,
    mut out: ImageOutput,
    final_image: Res<FinalImage>,
    composite: Option<Res<crate::systems::components::CompositeImage>>,
    (reference, reference_run, data): (
        Option<Res<ReferenceImage>>,
        Option<Res<ReferenceRun>>,
        Res<crate::model::SceneData>,
    ),
    (light, gathered): (Option<Res<LightTraced>>, Option<Res<Gathered>>),
) {
    let light = light.as_ref().and_then(|l| l.0.as_ref());
    let gathered = gathered.as_ref().and_then(|g| g.0.as_ref());
    let seconds = progress.elapsed().as_secs_f64();
    let FinalImage {
        image: rgb,
        variance,
        lpt_layers,
    } = &*final_image;
    let mut img = channels(&film, rgb, variance.clone(), lpt_layers);
    img.attributes = match composite {
        Some(c) => composite_attributes(&settings, seconds, progress.pass, &c.0),
        None => pt_attributes(&settings, &progress),
    };
    if reference_run.is_some() {
        img.attributes
            .extend(crate::evaluation::measure::reference_attributes(
                progress.spp_done,
                seconds,
                settings.seed,
                crate::evaluation::measure::relative_std_error(rgb, variance),
            ));
        img.attributes
            .extend(crate::evaluation::measure::light_attributes(light));
        img.attributes
            .extend(crate::evaluation::measure::gather_attributes(gathered));
        crate::evaluation::features::add_masks(
            &mut img,
            rgb,
            &data.scene,
            &data.accel,
            &data.lights,
            &film.camera,
        );
    }
    if let Err(e) = write_image_pair(&plan.final_exr, &img, rgb, &plan.display) {
        out.errors.0.push(format!("{e:#}"));
        return;
    }
    if reference_run.is_some()
        && let Err(e) = crate::evaluation::features::write_overlay(
            &plan.sibling("features.png"),
            &img,
            rgb,
            &plan.display,
        )
    {
        out.errors.0.push(format!("{e:#}"));
    }
    let error = measure(reference.as_deref(), Some(&mut progress), rgb);
    plan.final_row = (seconds, error);
    out.row(csv_log::record(
        "final",
        (progress.pass, progress.spp_done, seconds),
        &file_name(&plan.final_exr),
        "",
        &error,
    ));
}

/// The header attributes of an incremental image after `step` components.
fn composite_attributes(
    run: &RenderSettings,
    seconds: f64,
    step: u32,
    composite: &crate::method::incremental::Composite,
) -> Vec<(String, Attribute)> {
    vec![
        ("renderTimeSeconds".into(), Attribute::F32(seconds as f32)),
        ("step".into(), Attribute::I32(step as i32)),
        ("seed".into(), Attribute::Text(run.seed.to_string())),
        ("method".into(), Attribute::Text(run.method.name())),
        ("maxDepth".into(), Attribute::I32(run.path.max_depth)),
        (
            "renderedFraction".into(),
            Attribute::F32(composite.rendered_fraction() as f32),
        ),
    ]
}

/// The composite as EXR channels (RGB + variance of the rendered parts) with the run's header.
pub fn composite_image(
    film: &Film,
    run: &RenderSettings,
    seconds: f64,
    step: u32,
    composite: &crate::method::incremental::Composite,
) -> (ChannelImage, Vec<Vec3>) {
    let (rgb, variance) = composite.image();
    let mut img = channels(film, &rgb, variance, &[]);
    img.attributes = composite_attributes(run, seconds, step, composite);
    (img, rgb)
}
