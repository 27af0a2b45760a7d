//! Writing images: intermediates during the render (doubling spp or every N seconds) and the
//! final image, atomically, each followed by its row of the CSV log ([`csv_log`]).

use bevy_ecs::prelude::*;
use glam::Vec3;

use crate::{
    evaluation::measure::{ReferenceImage, ReferenceRun},
    evaluation::metrics::ImageError,
    image::{Attribute, ChannelImage},
    model::stages::PipelineSystems,
    model::{Film, LogRow, LptStats, LptTypes, OutputPlan, Pixel, Progress, RenderSettings},
    render::integrator::SampleStats,
    render::lighttrace::LightImage,
    systems::{
        composite::FinalImage,
        csv_log,
        light_tracing::LightTraced,
        pixels::gather,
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

/// The pixels as the output systems read them.
pub type OutputPixels<'w, 's> = Query<
    'w,
    's,
    (
        &'static Pixel,
        &'static SampleStats,
        Option<&'static LptStats>,
    ),
>;

/// The current image as EXR channels (RGB + variance of the mean luminance, and one
/// `lpt.<name>.R/G/B` layer per light path type when the path tracer classifies) with the
/// header attributes of the run.
pub fn current_image(
    film: &Film,
    settings: &RenderSettings,
    progress: &Progress,
    lpt: Option<&LptTypes>,
    pixels: &OutputPixels,
    light: Option<&LightImage>,
) -> (ChannelImage, Vec<Vec3>) {
    let stats = gather(film, pixels.iter().map(|(p, s, _)| (*p, *s)));
    let mut rgb: Vec<Vec3> = stats.iter().map(SampleStats::mean).collect();
    let mut variance: Vec<f32> = stats
        .iter()
        .map(|s| {
            let v = s.variance_of_mean();
            if v.is_finite() { v } else { 0.0 }
        })
        .collect();
    // The light-traced part (a reference's out-of-reach paths): an independent estimate,
    // so the variances add.
    if let Some(l) = light {
        for (i, (c, v)) in rgb.iter_mut().zip(&mut variance).enumerate() {
            *c += l.rgb[i];
            *v += l.variance[i];
        }
    }
    let mut img = ChannelImage::new(film.width as usize, film.height as usize);
    img.push_rgb("", &rgb);
    img.push_channel("variance", variance);
    if let Some(lpt) = lpt {
        let mut layers = vec![vec![Vec3::ZERO; film.pixel_count()]; lpt.0.len()];
        for (p, s, l) in pixels.iter() {
            let Some(l) = l else { continue };
            let i = (p.y * film.width + p.x) as usize;
            for (t, layer) in layers.iter_mut().enumerate() {
                layer[i] = l.mean(t, s.count);
                if let Some(light) = light {
                    layer[i] += light.per_type[t][i];
                }
            }
        }
        if pixels.iter().any(|(_, _, l)| l.is_some()) {
            for (ty, layer) in lpt.0.types().iter().zip(&layers) {
                img.push_rgb(&format!("lpt.{}.", ty.name), layer);
            }
        }
    }
    img.attributes = vec![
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
    ];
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
    pixels: OutputPixels,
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
    let (image, rgb) = current_image(&film, &settings, &progress, lpt.as_deref(), &pixels, None);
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

/// Writes the final EXR + PNG and then its row of the CSV log (step `final`; through the
/// writer when the run has one, so it follows every intermediate's row). A `glimpse reference`
/// run adds the reference attributes.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn write_final(
    film: Res<Film>,
    settings: Res<RenderSettings>,
    mut progress: ResMut<Progress>,
    mut plan: ResMut<OutputPlan>,
    mut out: ImageOutput,
    lpt: Option<Res<LptTypes>>,
    pixels: OutputPixels,
    composite: Option<Res<crate::systems::components::CompositeImage>>,
    (reference, reference_run, data): (
        Option<Res<ReferenceImage>>,
        Option<Res<ReferenceRun>>,
        Res<crate::model::SceneData>,
    ),
    (light, final_image): (Option<Res<LightTraced>>, Option<Res<FinalImage>>),
) {
    let light = light.as_ref().and_then(|l| l.0.as_ref());
    let seconds = progress.elapsed().as_secs_f64();
    let (mut img, rgb) = match composite {
        Some(c) => {
            let (mut img, rgb) = composite_image(
                &film,
                &settings,
                progress.elapsed().as_secs_f64(),
                progress.pass,
                &c.0,
            );
            // `--aov lpt`: the composite's per-type layers (`compose_final`).
            for (name, layer) in final_image.iter().flat_map(|f| &f.lpt_layers) {
                img.push_rgb(&format!("lpt.{name}."), layer);
            }
            (img, rgb)
        }
        None => current_image(&film, &settings, &progress, lpt.as_deref(), &pixels, light),
    };
    if reference_run.is_some() {
        let stats = gather(&film, pixels.iter().map(|(p, s, _)| (*p, *s)));
        let mut variance: Vec<f32> = stats.iter().map(SampleStats::variance_of_mean).collect();
        if let Some(l) = light {
            for (v, lv) in variance.iter_mut().zip(&l.variance) {
                *v += lv;
            }
        }
        img.attributes
            .extend(crate::evaluation::measure::reference_attributes(
                progress.spp_done,
                seconds,
                settings.seed,
                crate::evaluation::measure::relative_std_error(&rgb, &variance),
            ));
        img.attributes
            .extend(crate::evaluation::measure::light_attributes(light));
        crate::evaluation::features::add_masks(
            &mut img,
            &rgb,
            &data.scene,
            &data.accel,
            &data.lights,
            &film.camera,
        );
    }
    if let Err(e) = write_image_pair(&plan.final_exr, &img, &rgb, &plan.display) {
        out.errors.0.push(format!("{e:#}"));
        return;
    }
    if reference_run.is_some()
        && let Err(e) = crate::evaluation::features::write_overlay(
            &plan.sibling("features.png"),
            &img,
            &rgb,
            &plan.display,
        )
    {
        out.errors.0.push(format!("{e:#}"));
    }
    let error = measure(reference.as_deref(), Some(&mut progress), &rgb);
    plan.final_row = (seconds, error);
    out.row(csv_log::record(
        "final",
        (progress.pass, progress.spp_done, seconds),
        &file_name(&plan.final_exr),
        "",
        &error,
    ));
}

/// The composite as EXR channels (RGB + variance of the rendered parts) with the run's header.
pub fn composite_image(
    film: &crate::model::Film,
    run: &crate::model::RenderSettings,
    seconds: f64,
    step: u32,
    composite: &crate::method::incremental::Composite,
) -> (crate::image::ChannelImage, Vec<glam::Vec3>) {
    use crate::image::{Attribute, ChannelImage};
    let (rgb, variance) = composite.image();
    let mut img = ChannelImage::new(film.width as usize, film.height as usize);
    img.push_rgb("", &rgb);
    img.push_channel("variance", variance);
    img.attributes = vec![
        ("renderTimeSeconds".into(), Attribute::F32(seconds as f32)),
        ("step".into(), Attribute::I32(step as i32)),
        ("seed".into(), Attribute::Text(run.seed.to_string())),
        ("method".into(), Attribute::Text(run.method.name())),
        ("maxDepth".into(), Attribute::I32(run.path.max_depth)),
        (
            "renderedFraction".into(),
            Attribute::F32(composite.rendered_fraction() as f32),
        ),
    ];
    (img, rgb)
}
