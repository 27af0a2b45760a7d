//! The Approximate stage (docs/method.md, Components, thesis §3.5 and §6.3.3): every type's approximation over
//! its component cells — uniform (each cell's mean estimate) or the photon approximation with
//! per-pixel radii — and the [`Composite`] image that starts from it (step 0).

use bevy_ecs::prelude::*;
use glam::Vec3;
use rayon::prelude::*;

use crate::{
    analysis::estimate::LptEstimate,
    analysis::photon::PhotonMap,
    method::approx::{
        ApproxKind, RadiusSource, lean_r_max, photon_approximation, radii, reference_bytes,
        thesis_r_max,
    },
    method::component::uniform_approximation,
    method::incremental::Composite,
    model::stages::PipelineSystems,
    model::{Film, LptTypes, PhotonSettings, Pixel, PixelLayers, PrimaryObject, SceneData},
    systems::components::{
        ComponentCells, CompositeImage, EstimateLayers, IncrementalSettings, LightComponent,
        component_defs, incremental,
    },
    systems::pixels::PixelEntities,
};

pub fn add_systems(startup: &mut Schedule) {
    startup.add_systems(
        approximate
            .run_if(incremental)
            .in_set(PipelineSystems::Approximate),
    );
}

/// Computes the approximation of every type over its cells and builds the composite image
/// from it (its layers are blurred by the Blur stage).
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn approximate(
    mut commands: Commands,
    data: Res<SceneData>,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    settings: Res<IncrementalSettings>,
    layers: Res<EstimateLayers>,
    cells: Res<ComponentCells>,
    pixels: Query<(&Pixel, &LptEstimate, &PrimaryObject)>,
    components: Query<&LightComponent>,
    entities: Query<(Entity, &Pixel)>,
    analysis: Option<Analysis>,
) {
    let approx = approximations(
        settings.approximation,
        &layers.0,
        &cells.0,
        &pixels,
        &film,
        analysis.as_ref().map(|a| a.context(&data, &film, &lpt)),
    );
    let composite = Composite::new(
        film.width as usize,
        film.height as usize,
        approx,
        cells.0.clone(),
        &component_defs(&components),
        settings.blur,
        settings.blur_passes,
    );
    commands.insert_resource(CompositeImage(composite));
    // Every pixel carries its sums over the rendered components, per type (none yet).
    let index = PixelEntities::of(&film, entities.iter().map(|(e, p)| (e, *p)));
    let types = lpt.0.len();
    commands.insert_batch(
        index
            .0
            .iter()
            .map(|&e| (e, PixelLayers::new(types)))
            .collect::<Vec<_>>(),
    );
    commands.insert_resource(index);
}

/// The photon map and its settings, when the run has an analysis.
#[derive(bevy_ecs::system::SystemParam)]
pub struct Analysis<'w> {
    map: Res<'w, PhotonMap>,
    settings: Res<'w, PhotonSettings>,
}

impl Analysis<'_> {
    fn context<'a>(
        &'a self,
        data: &'a SceneData,
        film: &'a Film,
        lpt: &'a LptTypes,
    ) -> crate::analysis::estimate::EstimateContext<'a> {
        crate::systems::estimation::context(data, film, lpt, &self.settings, &self.map)
    }
}

/// Per type, the approximation `kind` of its estimate `layers[t]` over its cells.
fn approximations(
    kind: ApproxKind,
    layers: &[Vec<Vec3>],
    cells: &[Vec<u32>],
    pixels: &Query<(&Pixel, &LptEstimate, &PrimaryObject)>,
    film: &Film,
    ctx: Option<crate::analysis::estimate::EstimateContext>,
) -> Vec<Vec<Vec3>> {
    let (w, h) = (film.width as usize, film.height as usize);
    let types = layers.len();
    let uniform = || {
        layers
            .iter()
            .zip(cells)
            .map(|(l, c)| uniform_approximation(l, c))
            .collect()
    };
    let started = std::time::Instant::now();
    let radii = match (kind, ctx) {
        (ApproxKind::Uniform, _) => return uniform(),
        (_, None) => {
            tracing::warn!("no photon map in this run: the uniform approximation is used");
            return uniform();
        }
        (ApproxKind::Lean, Some(_)) => {
            let mut gathers = vec![None; w * h];
            for (p, e, _) in pixels.iter() {
                gathers[(p.y * film.width + p.x) as usize] = e.hit.filter(|_| e.estimated);
            }
            let source = RadiusSource::Projected {
                gathers: &gathers,
                pixel_angle: 2.0 * film.camera.up.length() / film.height as f32,
                eye: film.camera.origin,
            };
            let r = radii(&source, w, h, types);
            tracing::info!(
                "photon approximation (lean): radii {:.1} MB in {:.3} s",
                (r.len() * w * h * 4) as f64 / 1e6,
                started.elapsed().as_secs_f64()
            );
            r
        }
        (ApproxKind::Photon, Some(ctx)) => {
            if types > usize::from(u8::MAX) {
                tracing::warn!("more than 255 types: the uniform approximation is used");
                return uniform();
            }
            let mut estimated = vec![false; w * h];
            for (p, e, _) in pixels.iter() {
                estimated[(p.y * film.width + p.x) as usize] = e.estimated && e.hit.is_some();
            }
            // The thesis's references: every estimated pixel's gather again, recording what
            // it added to which type (the estimate itself keeps nothing per photon).
            let refs: Vec<Vec<(u32, u8)>> = (0..h)
                .into_par_iter()
                .flat_map_iter(|y| {
                    let mut scratch = crate::analysis::estimate::Scratch {
                        refs: Some(Vec::new()),
                        ..Default::default()
                    };
                    let estimated = &estimated;
                    (0..w)
                        .map(move |x| {
                            if !estimated[y * w + x] {
                                return Vec::new();
                            }
                            scratch.refs.as_mut().expect("recording").clear();
                            ctx.estimate_pixel(x as u32, y as u32, &mut scratch);
                            scratch.refs.as_ref().expect("recording").clone()
                        })
                        .collect::<Vec<_>>()
                })
                .collect();
            let slots = ctx.map.searchable.len();
            let source = RadiusSource::References { refs: &refs, slots };
            let r = radii(&source, w, h, types);
            tracing::info!(
                "photon approximation (thesis references): {:.1} MB of references in {:.3} s",
                reference_bytes(&refs, slots, types) as f64 / 1e6,
                started.elapsed().as_secs_f64()
            );
            r
        }
    };
    let r_max = match kind {
        ApproxKind::Lean => lean_r_max(&radii),
        _ => thesis_r_max(&radii),
    };
    (0..types)
        .into_par_iter()
        .map(|t| {
            let r = &radii[t.min(radii.len() - 1)];
            photon_approximation(&layers[t], &cells[t], r, r_max, w, h)
        })
        .collect()
}
