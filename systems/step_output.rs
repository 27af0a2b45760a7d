//! The incremental methods' outputs (the Output stage): the composite after every step as
//! `<stem>.<step:04>.exr/.png` with its log row, the reader's pictures of each step (region
//! highlight, threshold map, thumbnails) and, at the end, the contact sheets.

use bevy_ecs::prelude::*;

use crate::{
    image::luminance,
    model::stages::OutputErrors,
    model::stages::PipelineSystems,
    model::{Film, LogRow, LptTypes, OutputPlan, Progress, RenderSettings},
    systems::components::{
        CompositeImage, IncrementalSettings, LastStep, LightComponent, Rendered, incremental,
    },
    systems::output::composite_image,
    systems::writer::{ImageOutput, ImageWriter, WriteJob, file_name, write},
};

/// `write_step` in the output stage (startup: step 0, the approximation; passes: each step),
/// and after it `write_step_pictures` (the region highlight, the threshold map at step 0, the
/// contact sheet's thumbnails).
pub fn add_step_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        write_step
            .run_if(incremental)
            .in_set(PipelineSystems::Output),
    );
    schedule.add_systems(
        write_step_pictures
            .run_if(incremental)
            .after(write_step)
            .in_set(PipelineSystems::Output),
    );
}

/// The finish schedule's incremental outputs: the contact sheets.
pub fn add_finish_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        write_contact_sheets
            .run_if(incremental)
            .in_set(PipelineSystems::Output),
    );
}

/// Writes the composite after every step as `<stem>.<step:04>.exr/.png` (step 0: the
/// approximation) and books a log row naming the component just rendered.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn write_step(
    film: Res<Film>,
    run: Res<RenderSettings>,
    mut progress: Option<ResMut<Progress>>,
    mut plan: ResMut<OutputPlan>,
    mut out: ImageOutput,
    composite: Res<CompositeImage>,
    last: Res<LastStep>,
    reference: Option<Res<crate::evaluation::measure::ReferenceImage>>,
) {
    let Some(what) = last.0.clone() else {
        return; // nothing rendered this pass (the run is ending)
    };
    if !plan.intermediates {
        return;
    }
    let step = progress.as_ref().map_or(0, |p| p.pass);
    let seconds = progress.as_ref().map_or(0.0, |p| p.elapsed().as_secs_f64());
    let path = plan.step_path(step, "exr");
    let (image, rgb) = composite_image(&film, &run, seconds, step, &composite.0);
    plan.step = plan.step.max(step);
    let error =
        crate::systems::output::measure(reference.as_deref(), progress.as_deref_mut(), &rgb);
    let row = LogRow {
        step,
        pass: step,
        spp: progress.as_ref().map_or(0, |p| p.spp_done),
        seconds,
        file: file_name(&path),
        component: what,
        error,
    };
    out.image_pair(path, image, rgb, plan.display, &row);
    plan.log.push(row);
}

/// Intermediates kept for the contact sheets: the first [`SHEET_STEPS`] steps' thumbnails and
/// labels.
#[derive(Resource, Clone, Debug, Default)]
pub struct Thumbnails(pub Vec<crate::evaluation::pictures::SheetEntry>);

/// Steps on the larger contact sheet (`<stem>.sheet40.png`); `<stem>.sheet.png` shows the first
/// [`SHEET_STEPS_SMALL`].
pub const SHEET_STEPS: usize = 40;
pub const SHEET_STEPS_SMALL: usize = 20;
/// Thumbnails per row of a contact sheet.
pub const SHEET_COLUMNS: usize = 5;

/// The reader's pictures of a step, beside its intermediate: `<stem>.<step:04>.region.png`
/// (the image dimmed, the component just rendered at full brightness and outlined; steps ≥ 1),
/// `<stem>.threshold.png` (step 0: the threshold map of the approximation, log scale, black =
/// lowest, like thesis Fig. 3.9(b)), and the step's thumbnail for the contact sheets. Only
/// when intermediates are written. Kept apart from `write_step` (which writes the image and
/// the log row).
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn write_step_pictures(
    film: Res<Film>,
    lpt: Res<LptTypes>,
    settings: Res<IncrementalSettings>,
    progress: Option<Res<Progress>>,
    plan: Res<OutputPlan>,
    (mut errors, mut writer): (ResMut<OutputErrors>, Option<ResMut<ImageWriter>>),
    composite: Res<CompositeImage>,
    mut thumbs: ResMut<Thumbnails>,
    last: Res<LastStep>,
    rendered: Query<(&LightComponent, &Rendered)>,
) {
    use crate::evaluation::pictures;
    if last.0.is_none() || !plan.intermediates {
        return;
    }
    let (w, h) = (film.width as usize, film.height as usize);
    let step = progress.as_ref().map_or(0, |p| p.pass);
    let seconds = progress.as_ref().map_or(0.0, |p| p.elapsed().as_secs_f64());
    let (rgb, _) = composite.0.image();
    let this = rendered.iter().find(|(_, r)| r.step == step && step > 0);
    let mut queue = |path: std::path::PathBuf,
                     draw: Box<dyn FnOnce() -> pictures::Picture + Send>| {
        write(
            writer.as_deref_mut(),
            &mut errors,
            WriteJob::Picture { path, draw },
        );
    };
    if step == 0 {
        let lum: Vec<f32> = rgb.iter().map(|&c| luminance(c)).collect();
        let threshold = settings.threshold;
        queue(
            plan.sibling("threshold.png"),
            Box::new(move || {
                use crate::method::perception::{Palette, threshold_map, threshold_picture};
                let map = threshold_map(&lum, w, h, &threshold);
                pictures::Picture {
                    width: w,
                    height: h,
                    bytes: threshold_picture(&map, None, Palette::Grey),
                }
            }),
        );
    }
    if let Some((c, _)) = this {
        let (image, region, display) = (rgb.clone(), c.def.pixels.clone(), plan.display);
        queue(
            plan.step_path(step, "region.png"),
            Box::new(move || pictures::region_highlight(&image, w, h, &region, &display)),
        );
    }
    if thumbs.0.len() < SHEET_STEPS {
        let mut lines = vec![format!("{step}  {seconds:.1} s")];
        match this {
            Some((c, r)) => {
                lines.push(format!("{} #{}", lpt.0.types()[c.def.lpt].name, c.id));
                lines.push(r.status.to_string());
            }
            None => lines.push("approximation".into()),
        }
        thumbs.0.push(pictures::SheetEntry {
            thumb: pictures::thumbnail(&rgb, w, h, pictures::THUMB_SIZE, &plan.display),
            lines,
        });
    }
}

/// At the end of an incremental run with intermediates: `<stem>.sheet.png`, the first
/// [`SHEET_STEPS_SMALL`] intermediates (step 0 first) as labelled thumbnails, and
/// `<stem>.sheet40.png` with the first [`SHEET_STEPS`] when the run had more.
pub fn write_contact_sheets(
    plan: Res<OutputPlan>,
    thumbs: Option<Res<Thumbnails>>,
    mut errors: ResMut<OutputErrors>,
) {
    let Some(thumbs) = thumbs else { return };
    if !plan.intermediates || thumbs.0.is_empty() {
        return;
    }
    let mut sheets = vec![("sheet.png", SHEET_STEPS_SMALL)];
    if thumbs.0.len() > SHEET_STEPS_SMALL {
        sheets.push(("sheet40.png", SHEET_STEPS));
    }
    for (name, steps) in sheets {
        let entries = &thumbs.0[..thumbs.0.len().min(steps)];
        let pic = crate::evaluation::pictures::contact_sheet(entries, SHEET_COLUMNS);
        if let Err(e) =
            crate::image::write_png_rgb8(&plan.sibling(name), pic.width, pic.height, &pic.bytes)
        {
            errors.0.push(format!("{e:#}"));
        }
    }
}
