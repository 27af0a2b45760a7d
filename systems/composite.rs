//! The Blur stage: composing the image (docs/method.md, Components, §8.2.1).
//!
//! After every change to the incremental composite, [`compose_composite`] blurs the
//! approximated pixels of each changed layer (masked partitioned or seam-free), so every reader
//! after it — the next component's threshold map, the written intermediates, the final image —
//! sees the composed image. At the end of a run, [`measure_seams`] measures the seam between
//! rendered and approximated parts with the run's blur and with the others, and
//! [`compose_final`] assembles the final image of any method: the composite or the pixels'
//! sample means, with the light-traced part added.

use bevy_ecs::prelude::*;
use glam::Vec3;

use crate::{
    method::incremental::{BlurMode, ComponentSamples, SeamStep},
    model::stages::PipelineSystems,
    model::{CompositeLptOutput, Film, LptOutput, LptTypes, PixelLayers},
    systems::{
        blurs::blur_fn,
        components::{CompositeImage, LightComponent, Rendered},
        light_tracing::{Gathered, LightTraced},
        pixels::{PixelEntities, PixelSamples, sample_means, type_means},
    },
};

/// Composes the incremental composite before the outputs of `schedule` (startup: step 0;
/// every pass: after the component it rendered).
pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        (sum_rendered_components, compose_composite)
            .chain()
            .run_if(resource_exists::<CompositeImage>)
            .in_set(PipelineSystems::Blur),
    );
}

/// The finish schedule's part: the seam and the final image.
pub fn add_finish_systems(finish: &mut Schedule) {
    finish.add_systems(
        (
            measure_seams.run_if(resource_exists::<CompositeImage>),
            compose_final,
        )
            .in_set(PipelineSystems::Blur),
    );
}

/// Sums every changed type's rendered components ([`ComponentSamples`] on their entities, in
/// render order) into the pixels they cover ([`PixelLayers`]).
pub fn sum_rendered_components(
    composite: Res<CompositeImage>,
    index: Res<PixelEntities>,
    rendered: Query<(&LightComponent, &Rendered, &ComponentSamples)>,
    mut pixels: Query<&mut PixelLayers>,
) {
    for t in (0..composite.0.approx.len()).filter(|&t| composite.0.is_stale(t)) {
        for mut p in &mut pixels {
            p.reset(t);
        }
        let mut of_type: Vec<_> = rendered.iter().filter(|(c, _, _)| c.def.lpt == t).collect();
        of_type.sort_by_key(|(_, r, _)| r.step);
        for (c, _, s) in of_type {
            for ((&v, &var), &i) in s.values.iter().zip(&s.variance).zip(&c.def.pixels) {
                let mut p = pixels
                    .get_mut(index.0[i as usize])
                    .expect("every pixel entity carries PixelLayers");
                p.add(t, v, var);
            }
        }
    }
}

/// Gathers every changed type's per-pixel sums into the composite, then blurs the
/// approximated pixels of every layer that changed.
pub fn compose_composite(
    mut composite: ResMut<CompositeImage>,
    index: Res<PixelEntities>,
    pixels: Query<&PixelLayers>,
) {
    let composite = &mut composite.0;
    for t in 0..composite.approx.len() {
        if !composite.is_stale(t) {
            continue;
        }
        composite.load(
            t,
            index.0.iter().map(|&e| {
                let p = pixels
                    .get(e)
                    .expect("every pixel entity carries PixelLayers");
                (p.rendered[t], p.variance[t], p.covered[t])
            }),
        );
    }
    composite.compose(blur_fn(composite.blur));
}

/// The seam between rendered and approximated parts of the final composite
/// ([`Composite::seam_step`](crate::method::incremental::Composite::seam_step)) with the run's blur,
/// then with each other blur on the same rendered parts (empty without such a border).
#[derive(Resource, Clone, Debug, Default)]
pub struct Seams(pub Vec<SeamStep>);

pub fn measure_seams(mut commands: Commands, composite: Res<CompositeImage>) {
    let mut seams = Vec::new();
    if let Some(s) = composite.0.seam_step() {
        seams.push(s);
        let others = [BlurMode::None, BlurMode::Masked, BlurMode::SeamFree];
        for other in others.into_iter().filter(|&b| b != s.blur) {
            let mut alt = composite.0.clone();
            alt.set_blur(other);
            alt.compose(blur_fn(other));
            seams.extend(alt.seam_step());
        }
    }
    commands.insert_resource(Seams(seams));
}

/// The final image of a run, whatever its method.
#[derive(Resource, Clone, Debug)]
pub struct FinalImage {
    pub image: Vec<Vec3>,
    /// Variance of each pixel's mean (of its rendered parts, for the incremental methods).
    pub variance: Vec<f32>,
    /// Per-type mean images `(type name, pixels)` when the run classified by light path type.
    pub lpt_layers: Vec<(String, Vec<Vec3>)>,
}

/// Assembles [`FinalImage`]: the composite (incremental methods) or every pixel's sample
/// mean and per-type layers (`pt`), with the light-traced and gathered parts added when the
/// run has them.
pub fn compose_final(
    mut commands: Commands,
    film: Res<Film>,
    composite: Option<Res<CompositeImage>>,
    lpt: Option<Res<LptTypes>>,
    (lpt_output, composite_lpt): (Option<Res<LptOutput>>, Option<Res<CompositeLptOutput>>),
    (light, gathered): (Option<Res<LightTraced>>, Option<Res<Gathered>>),
    pixels: PixelSamples,
) {
    let mut lpt_layers = match (&lpt, &composite) {
        // The layers `Composite::image` sums.
        (Some(lpt), Some(c)) if composite_lpt.is_some() => (0..lpt.0.len())
            .map(|t| (lpt.0.types()[t].name.clone(), c.0.composed(t).to_vec()))
            .collect(),
        (Some(lpt), None) if lpt_output.is_some() => type_means(&film, lpt, &pixels),
        _ => Vec::new(),
    };
    let (mut image, mut variance) = match &composite {
        Some(c) => c.0.image(),
        None => sample_means(&film, &pixels),
    };
    let parts = [
        light.as_ref().and_then(|l| l.0.as_ref()),
        gathered.as_ref().and_then(|g| g.0.as_ref()),
    ];
    for l in parts.into_iter().flatten() {
        for (i, v) in image.iter_mut().enumerate() {
            *v += l.rgb[i];
            variance[i] += l.variance[i];
        }
        for ((_, layer), add) in lpt_layers.iter_mut().zip(&l.per_type) {
            for (v, a) in layer.iter_mut().zip(add) {
                *v += *a;
            }
        }
    }
    commands.insert_resource(FinalImage {
        image,
        variance,
        lpt_layers,
    });
}
