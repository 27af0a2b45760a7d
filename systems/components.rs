//! Incremental rendering (SPEC §6–§7): component entities, their priorities, rendering them one
//! by one in priority order, and the intermediate image after each.
//!
//! Startup (after the analysis): [`form_components`] spawns one [`LightComponent`] entity per
//! (region, light path type) with energy and the [`Composite`] image; the priority systems of
//! [`PipelineSystems::Prioritise`] give each a [`Priority`]; step 0 (the full approximation)
//! is written. Every pass then renders the unrendered component of highest priority
//! ([`render_next_component`]) and writes the intermediate image with its step number.

use bevy_ecs::prelude::*;
use glam::Vec3;
use rayon::prelude::*;

use crate::{
    approx::{
        ApproxKind, RadiusSource, lean_r_max, photon_approximation, radii, reference_bytes,
        thesis_r_max,
    },
    component::{
        ComponentDef, CostModel, cell_components, geometric_components, object_labels,
        priority_dd05, priority_mean_luminance, uniform_approximation,
    },
    components::{
        Film, Interrupt, LogRow, LptEstimate, LptSegment, LptTypes, OutputPlan, PhotonSettings,
        Pixel, PresetKind, PrimaryObject, Progress, RenderSettings, SceneData, Segment, StopReason,
        luminance,
    },
    incremental::{
        Blend, BlurMode, CapHits, ComponentStatus, Composite, ConvergenceParams, render_component,
    },
    integrator::{PathParams, RenderContext},
    perception::ThresholdParams,
    photon::PhotonMap,
    pipeline::{OutputErrors, PipelineSystems},
    segment::{Image, PyramidParams, pyramid_segment},
};

/// How priorities are computed (`--priority`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PriorityKind {
    /// DD05 (§3.6.2): variance of the component's mean against a finer segmentation.
    Dd05,
    /// Mean luminance of the approximation (§6.4.1).
    Luminance,
    /// Energy per predicted second, the cost learned from the components rendered (§8.2.3).
    PerSecond,
}

/// The settings of an incremental render.
#[derive(Resource, Clone, Debug)]
pub struct IncrementalSettings {
    pub kind: PresetKind,
    pub priority: PriorityKind,
    pub convergence: ConvergenceParams,
    pub threshold: ThresholdParams,
    pub blur: BlurMode,
    pub blur_passes: usize,
    /// Time-constrained strategy: total seconds for all components (SPEC §7).
    pub budget: Option<f64>,
    /// The approximation the run starts from (§3.5, §6.3.3).
    pub approximation: ApproxKind,
    /// How components out of the path tracer's reach are rendered (`--caustics`).
    pub caustics: CausticsKind,
    /// Particles per batch of a light-traced component (`--light-batch`).
    pub light_batch: u64,
}

/// How a component whose light path type is out of the path tracer's reach is rendered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CausticsKind {
    /// Light tracing restricted to the component's type and pixels, in batches, to the same
    /// convergence test and caps as path-traced components (unbiased).
    Light,
    /// The photon map's per-pixel estimate (no rendering; biased, few photons).
    Photon,
}

/// Which renderer made a component's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Renderer {
    PathTracing,
    LightTracing,
    /// Path traced, plus light tracing of the type's out-of-reach paths.
    Both,
    PhotonMap,
}

impl Renderer {
    /// The suffix the log and the summary add to a component's status (none for the path
    /// tracer; `photon-map` is a status of its own).
    pub fn tag(self) -> &'static str {
        match self {
            Self::PathTracing | Self::PhotonMap => "",
            Self::LightTracing => " light-traced",
            Self::Both => " +light-traced",
        }
    }
}

impl IncrementalSettings {
    /// The preset's defaults (SPEC §6 table).
    pub fn for_preset(kind: PresetKind) -> Self {
        Self {
            kind,
            priority: match kind {
                PresetKind::Om | PresetKind::Vb => PriorityKind::Dd05,
                PresetKind::Vc => PriorityKind::Luminance,
            },
            convergence: ConvergenceParams::default(),
            threshold: ThresholdParams::default(),
            blur: BlurMode::Masked,
            blur_passes: crate::blur::DEFAULT_PASSES,
            budget: None,
            approximation: ApproxKind::Uniform,
            caustics: CausticsKind::Light,
            light_batch: crate::lighttrace::DEFAULT_BATCH,
        }
    }
}

/// A component entity: (region, light path type).
#[derive(Component, Clone, Debug)]
pub struct LightComponent {
    /// Creation order; ties in priority go to the lower id.
    pub id: u32,
    pub def: ComponentDef,
}

/// Render order: higher first.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Priority(pub f32);

/// A component that has been rendered.
#[derive(Component, Clone, Copy, Debug)]
pub struct Rendered {
    pub step: u32,
    pub spp: u32,
    pub seconds: f64,
    pub converged: bool,
    pub fraction_converged: f32,
    pub caps: CapHits,
    /// How the render ended (the name the log and the summary use).
    pub status: ComponentStatus,
    pub renderer: Renderer,
    /// Out of time under `--budget` or cut by `--time`: blended with its approximation.
    pub blended: bool,
}

/// Per type, the finer segmentation DD05's priority compares against.
#[derive(Resource, Clone, Debug)]
pub struct FinerLabels(pub Vec<Vec<u32>>);

/// The run's cost model (learns from every rendered component).
#[derive(Resource, Clone, Debug)]
pub struct Costs(pub CostModel);

/// What the last step rendered, for the log.
#[derive(Resource, Clone, Debug, Default)]
pub struct LastStep(pub Option<String>);

/// Per type, the per-pixel estimate (what photon-only components are rendered from).
#[derive(Resource, Clone, Debug)]
pub struct EstimateLayers(pub Vec<Vec<Vec3>>);

/// Per type: whether no path of it can be sampled from the eye. With point lights, paths
/// whose first hit after the light is specular (`L S…`) are out of the path tracer's reach
/// (next-event estimation cannot connect through a delta vertex and rays never hit a point);
/// a type made only of such paths is rendered from the photon map instead.
#[derive(Resource, Clone, Debug)]
pub struct PhotonOnly(pub Vec<bool>);

/// Per type: whether some of its paths, but not all, are the light tracer's in the split of
/// [`crate::lighttrace`] (a light, then a specular hit: e.g. `L S D D E` of `multi-diffuse`, or
/// every `L S+ D E` of `caustic` under an area light, whose `L S+ D S+ E` stay path traced).
/// With `--caustics light` its components are path traced and light traced, the two parts
/// added.
#[derive(Resource, Clone, Debug)]
pub struct PartlyOutOfReach(pub Vec<bool>);

/// [`PartlyOutOfReach`] for `scene`: a type that is not [`photon_only_types`] and that a light
/// followed by a specular hit on some object can start.
pub fn partly_out_of_reach_types(data: &SceneData, lpt: &crate::lpt::LptSet) -> Vec<bool> {
    use crate::{lpt::Symbol, scene::SurfaceKind};
    let lights = &data.lights;
    let scene = &data.scene;
    let only = photon_only_types(data, lpt);
    (0..lpt.len())
        .map(|ty| {
            !only[ty]
                && (0..lights.entries().len()).any(|i| {
                    let s = lpt.step(lpt.start(), Symbol::light(lights.light_id(i)));
                    scene.objects.iter().enumerate().any(|(o, obj)| {
                        scene.materials[obj.material as usize].bsdf.kind() == SurfaceKind::Specular
                            && lpt.can_match(
                                lpt.step(s, Symbol::surface(SurfaceKind::Specular, o as u32)),
                                ty,
                            )
                    })
                })
        })
        .collect()
}

/// [`PhotonOnly`] for `scene`'s lights: a type is reachable by the path tracer when an area
/// light can start it, or a point light followed by a D or G hit on some object.
pub fn photon_only_types(data: &SceneData, lpt: &crate::lpt::LptSet) -> Vec<bool> {
    use crate::{lights::LightRef, lpt::Symbol, scene::SurfaceKind};
    let lights = &data.lights;
    let objects = data.scene.objects.len() as u32;
    (0..lpt.len())
        .map(|ty| {
            let reachable = lights.entries().iter().enumerate().any(|(i, l)| {
                let s = lpt.step(lpt.start(), Symbol::light(lights.light_id(i)));
                match l {
                    LightRef::Triangle(_) => lpt.can_match(s, ty),
                    LightRef::Point(_) => (0..objects).any(|o| {
                        [SurfaceKind::Diffuse, SurfaceKind::Glossy]
                            .iter()
                            .any(|&k| lpt.can_match(lpt.step(s, Symbol::surface(k, o)), ty))
                    }),
                }
            });
            !reachable
        })
        .collect()
}

/// The composite image of an incremental render.
#[derive(Resource, Clone, Debug)]
pub struct CompositeImage(pub Composite);

fn incremental(settings: Res<RenderSettings>) -> bool {
    settings.method.is_incremental()
}

fn priority_is(kind: PriorityKind) -> impl Fn(Option<Res<IncrementalSettings>>) -> bool + Clone {
    move |s: Option<Res<IncrementalSettings>>| s.is_some_and(|s| s.priority == kind)
}

/// `write_step` in the output stage (startup: step 0, the approximation; passes: each step),
/// and after it `write_step_pictures` (the region highlight, the threshold map at step 0, the
/// contact sheet's thumbnails).
fn add_write_step(schedule: &mut Schedule, write: bool) {
    if write {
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
}

/// The finish schedule's incremental outputs: the contact sheets.
pub fn add_finish_systems(schedule: &mut Schedule, write: bool) {
    if write {
        schedule.add_systems(
            write_contact_sheets
                .run_if(incremental)
                .in_set(PipelineSystems::Output),
        );
    }
}

pub fn add_startup_systems(schedule: &mut Schedule, write: bool) {
    schedule.add_systems(
        form_components
            .run_if(incremental)
            .in_set(PipelineSystems::Components),
    );
    schedule.add_systems(
        (
            prioritise_dd05.run_if(priority_is(PriorityKind::Dd05)),
            prioritise_luminance.run_if(priority_is(PriorityKind::Luminance)),
            prioritise_per_second.run_if(priority_is(PriorityKind::PerSecond)),
        )
            .run_if(incremental)
            .in_set(PipelineSystems::Prioritise),
    );
    add_write_step(schedule, write);
}

pub fn add_pass_systems(schedule: &mut Schedule, write: bool) {
    schedule.add_systems(
        prioritise_per_second
            .run_if(incremental)
            .run_if(priority_is(PriorityKind::PerSecond))
            .in_set(PipelineSystems::Prioritise),
    );
    schedule.add_systems(
        render_next_component
            .run_if(incremental)
            .in_set(PipelineSystems::Render),
    );
    add_write_step(schedule, write);
}

/// Per type, the photon segmentation (the [`LptSegment`] entities of
/// `segmentation::segment_by_light_path_type`) as a label image; pixels of a type without
/// segments (no energy) form one cell.
pub fn photon_labels(n: usize, types: usize, segments: &Query<&LptSegment>) -> Vec<Vec<u32>> {
    let mut per_type: Vec<Vec<&LptSegment>> = vec![Vec::new(); types];
    for s in segments.iter() {
        if s.lpt < types {
            per_type[s.lpt].push(s);
        }
    }
    per_type
        .into_iter()
        .map(|mut segs| {
            // Entity order is not stable: order by first pixel.
            segs.sort_by_key(|s| s.pixels.first().copied().unwrap_or(u32::MAX));
            let mut labels = vec![segs.len() as u32; n];
            for (l, s) in segs.iter().enumerate() {
                for &i in &s.pixels {
                    labels[i as usize] = l as u32;
                }
            }
            labels
        })
        .collect()
}

/// Forms the components of the preset (SPEC §6) from the estimate and the segmentations,
/// spawns them, and builds the composite image from their approximations.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn form_components(
    mut commands: Commands,
    data: Res<SceneData>,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    settings: Res<IncrementalSettings>,
    pixels: Query<(&Pixel, &LptEstimate, &PrimaryObject)>,
    segments: Query<&Segment>,
    photon_segments: Query<&LptSegment>,
    analysis: Option<Analysis>,
) {
    let (w, h) = (film.width as usize, film.height as usize);
    let n = w * h;
    let types = lpt.0.len();
    let mut layers = vec![vec![Vec3::ZERO; n]; types];
    let mut objects = vec![None; n];
    for (p, e, o) in pixels.iter() {
        let i = (p.y * film.width + p.x) as usize;
        objects[i] = o.0;
        for (t, layer) in layers.iter_mut().enumerate() {
            layer[i] = e.rgb.get(t).copied().unwrap_or_default();
        }
    }
    let geometric = object_labels(&objects);
    let photon = match settings.kind {
        PresetKind::Om => None,
        PresetKind::Vb | PresetKind::Vc => Some(photon_labels(n, types, &photon_segments)),
    };
    let cells: Vec<Vec<u32>> = match &photon {
        Some(p) => p.clone(),
        None => vec![geometric.clone(); types],
    };
    let defs = match settings.kind {
        PresetKind::Om | PresetKind::Vb => {
            let mut segs: Vec<(Option<u32>, Vec<u32>)> = segments
                .iter()
                .map(|s| (s.object, s.pixels.clone()))
                .collect();
            segs.sort_by_key(|s| s.0);
            geometric_components(&segs, &layers, &objects)
        }
        PresetKind::Vc => cell_components(cells.as_slice(), &layers),
    };
    let approx = approximations(
        settings.approximation,
        &layers,
        &cells,
        &pixels,
        &film,
        analysis.as_ref().map(|a| a.context(&data, &film, &lpt)),
    );
    let finer = match settings.kind {
        PresetKind::Om => layers
            .par_iter()
            .map(|l| {
                let img = Image::from_channel(w, h, l.iter().map(|&c| luminance(c)).collect());
                pyramid_segment(&img, &PyramidParams::default())
                    .labels
                    .labels
            })
            .collect(),
        _ => cells.clone(),
    };
    let composite = Composite::new(
        w,
        h,
        approx,
        cells,
        &defs,
        settings.blur,
        settings.blur_passes,
    );
    commands.insert_resource(CompositeImage(composite));
    commands.insert_resource(PhotonOnly(photon_only_types(&data, &lpt.0)));
    commands.insert_resource(PartlyOutOfReach(partly_out_of_reach_types(&data, &lpt.0)));
    commands.insert_resource(EstimateLayers(layers));
    commands.insert_resource(FinerLabels(finer));
    commands.insert_resource(Costs(CostModel::new(types)));
    // Step 0's log row names how many components there are to render (`glimpse report`).
    commands.insert_resource(LastStep(Some(format!(
        "approximation of {} components",
        defs.len()
    ))));
    commands.insert_resource(Thumbnails::default());
    commands.spawn_batch(
        defs.into_iter()
            .enumerate()
            .map(|(id, def)| (LightComponent { id: id as u32, def }, Priority(0.0)))
            .collect::<Vec<_>>(),
    );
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
    ) -> crate::estimate::EstimateContext<'a> {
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
    ctx: Option<crate::estimate::EstimateContext>,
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
                    let mut scratch = crate::estimate::Scratch {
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

/// DD05's priority against the finer segmentation (§3.6.2).
pub fn prioritise_dd05(
    finer: Res<FinerLabels>,
    layers: Res<EstimateLayers>,
    mut components: Query<(&LightComponent, &mut Priority)>,
) {
    for (c, mut p) in components.iter_mut() {
        p.0 = priority_dd05(&c.def, &layers.0[c.def.lpt], &finer.0[c.def.lpt]);
    }
}

/// Mean luminance of the approximation (§6.4.1).
pub fn prioritise_luminance(mut components: Query<(&LightComponent, &mut Priority)>) {
    for (c, mut p) in components.iter_mut() {
        p.0 = priority_mean_luminance(&c.def);
    }
}

/// Energy per predicted second (§8.2.3), re-run before every step as the model learns.
pub fn prioritise_per_second(
    costs: Res<Costs>,
    settings: Res<IncrementalSettings>,
    mut components: Query<(&LightComponent, &mut Priority), Without<Rendered>>,
) {
    let spp = f64::from(settings.convergence.min_spp.max(16));
    for (c, mut p) in components.iter_mut() {
        p.0 = costs.0.priority(&c.def, spp);
    }
}

/// Renders the unrendered component of highest priority (ties: lower id) to convergence or a
/// cap, adds it to the composite, and stops the run when none is left (or on Ctrl-C, or at
/// `--time`). With a budget, the component's time cap is its share of what is left,
/// proportional to size × priority, and a component out of time is blended with its
/// approximation.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn render_next_component(
    mut commands: Commands,
    data: Res<SceneData>,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    run: Res<RenderSettings>,
    settings: Res<IncrementalSettings>,
    interrupt: Res<Interrupt>,
    mut progress: ResMut<Progress>,
    mut composite: ResMut<CompositeImage>,
    mut costs: ResMut<Costs>,
    mut last: ResMut<LastStep>,
    (photon_only, partly, estimate): (Res<PhotonOnly>, Res<PartlyOutOfReach>, Res<EstimateLayers>),
    components: Query<(Entity, &LightComponent, &Priority), Without<Rendered>>,
    mut bank: Local<Option<crate::lighttrace::LightBank>>,
) {
    let next = components
        .iter()
        .max_by(|a, b| a.2.0.total_cmp(&b.2.0).then(b.1.id.cmp(&a.1.id)));
    let Some((entity, c, &Priority(priority))) = next else {
        progress.stop = Some(StopReason::AllComponents);
        last.0 = None;
        return;
    };
    let ty = &lpt.0.types()[c.def.lpt].name;
    progress.pass += 1;
    let photon_map = photon_only.0[c.def.lpt] && settings.caustics == CausticsKind::Photon;
    let light_traced = photon_only.0[c.def.lpt] && settings.caustics == CausticsKind::Light;
    let both = partly.0[c.def.lpt] && settings.caustics == CausticsKind::Light;
    let rendered = if photon_map {
        // Out of the path tracer's reach: the photon map's per-pixel estimate.
        let layer = &estimate.0[c.def.lpt];
        let values: Vec<Vec3> = c.def.pixels.iter().map(|&i| layer[i as usize]).collect();
        composite.0.add_values(&c.def, &values);
        last.0 = Some(format!(
            "{} {ty} {} px {}",
            c.id,
            c.def.pixels.len(),
            ComponentStatus::PhotonMap
        ));
        Rendered {
            step: progress.pass,
            spp: 0,
            seconds: 0.0,
            converged: true,
            fraction_converged: 1.0,
            caps: CapHits::default(),
            status: ComponentStatus::PhotonMap,
            renderer: Renderer::PhotonMap,
            blended: false,
        }
    } else {
        // With the light tracer in the run, the path tracer leaves it the split's paths.
        let path = PathParams {
            caustics_by_light: settings.caustics == CausticsKind::Light,
            ..run.path
        };
        let ctx = RenderContext {
            scene: &data.scene,
            accel: &data.accel,
            lights: &data.lights,
            camera: &film.camera,
            params: path,
        };
        // A pixel's error is the sum of its components' independent errors: each gets the
        // threshold divided by √(components covering the pixel).
        let (image, _) = composite.0.image();
        let lum: Vec<f32> = image.iter().map(|&c| luminance(c)).collect();
        let threshold: Vec<f32> = crate::perception::threshold_map(
            &lum,
            film.width as usize,
            film.height as usize,
            &settings.threshold,
        )
        .into_iter()
        .enumerate()
        .map(|(i, t)| t / (composite.0.components_at(i).max(1) as f32).sqrt())
        .collect();
        let mut params = settings.convergence;
        let budgeted = settings.budget.is_some();
        if let Some(budget) = settings.budget {
            // This component's share of what is left, by size × priority.
            let left = (budget - progress.elapsed().as_secs_f64()).max(0.0);
            let weight =
                |c: &LightComponent, p: f32| c.def.pixels.len() as f64 * f64::from(p.max(1e-12));
            let total: f64 = components.iter().map(|(_, c, p)| weight(c, p.0)).sum();
            let share = if total > 0.0 {
                left * weight(c, priority) / total
            } else {
                left
            };
            params.max_seconds = params.max_seconds.min(share);
        }
        // `--time`: no component runs on past the run's limit (checked between rounds, so the
        // last round may still overrun); one it cuts is blended with its approximation by its
        // variance, as a budgeted component out of time is.
        let mut limited = false;
        if let Some(t) = run.time_limit {
            let left = (t.as_secs_f64() - progress.elapsed().as_secs_f64()).max(0.0);
            if left < params.max_seconds {
                params.max_seconds = left;
                limited = true;
            }
        }
        let stop = || interrupt.is_set();
        let tracer = || {
            crate::lighttrace::LightTracer::new(
                &data.scene,
                &data.accel,
                &data.lights,
                &film.camera,
                &lpt.0,
                run.path,
                crate::lighttrace::Paths::Split,
            )
        };
        // The run's shared light tracing, made at the first component that needs it, for
        // every component still to render that will be light traced.
        if (light_traced || both) && bank.is_none() {
            let traced: Vec<(u32, &crate::component::ComponentDef)> = components
                .iter()
                .filter(|(_, o, _)| photon_only.0[o.def.lpt] || partly.0[o.def.lpt])
                .map(|(_, o, _)| (o.id, &o.def))
                .collect();
            *bank = Some(crate::lighttrace::LightBank::new(
                run.seed,
                settings.light_batch,
                film.pixel_count(),
                &traced,
            ));
        }
        let r = if light_traced {
            // Out of the path tracer's reach: light tracing of the type into its pixels.
            let bank = bank.as_mut().expect("made above");
            bank.render_component(
                &tracer(),
                c.id,
                &c.def,
                &threshold,
                &params,
                run.seed,
                &stop,
            )
        } else if both {
            // Partly out of reach: both renderers, each to the threshold / √2 (the two
            // independent errors add).
            let half: Vec<f32> = threshold
                .iter()
                .map(|t| t * std::f32::consts::FRAC_1_SQRT_2)
                .collect();
            let pt = render_component(&ctx, &lpt.0, &c.def, &half, &params, run.seed, &stop);
            let mut light_params = params;
            light_params.max_seconds = (params.max_seconds - pt.seconds).max(0.0);
            let bank = bank.as_mut().expect("made above");
            let lt = bank.render_component(
                &tracer(),
                c.id,
                &c.def,
                &half,
                &light_params,
                run.seed,
                &stop,
            );
            pt.with_light_part(lt)
        } else {
            render_component(&ctx, &lpt.0, &c.def, &threshold, &params, run.seed, &stop)
        };
        let renderer = if light_traced {
            Renderer::LightTracing
        } else if both {
            Renderer::Both
        } else {
            Renderer::PathTracing
        };
        let (samples, unit) = if light_traced {
            (
                format!("{} batches × {}", r.spp, settings.light_batch),
                "particles",
            )
        } else if let Some(l) = &r.light_part {
            (
                format!(
                    "{} spp + {} batches × {} particles",
                    r.spp, l.spp, settings.light_batch
                ),
                "(path + light traced)",
            )
        } else {
            (r.spp.to_string(), "spp")
        };
        let blend = ((budgeted || limited) && r.caps.time).then_some(Blend {
            threshold: &threshold,
            pooled_variance: params.pooled_variance,
        });
        composite.0.add(&c.def, &r, blend);
        costs.0.observe(c.def.lpt, r.seconds, r.pixel_samples());
        progress.spp_done = progress.spp_done.max(r.spp);
        let status = r.status();
        let blended = blend.is_some();
        // One status name (converged / capped-spp / capped-time / interrupted); a budgeted
        // component out of time is blended with its approximation.
        let state = if blended {
            format!("{status} blended{}", renderer.tag())
        } else {
            format!("{status}{}", renderer.tag())
        };
        if !r.converged && !r.caps.interrupted {
            let last_round = if r.passing_rounds > 0 {
                format!(
                    " (the last round passed, but the test needs {} consecutive passing rounds)",
                    params.stable_rounds.max(1)
                )
            } else {
                String::new()
            };
            let cap = match status {
                ComponentStatus::CappedTime if budgeted => format!(
                    "its {:.3} s share of the budget, blended with its approximation",
                    params.max_seconds
                ),
                ComponentStatus::CappedTime if limited => format!(
                    "the run's --time limit ({:.3} s were left), blended with its approximation",
                    params.max_seconds
                ),
                ComponentStatus::CappedTime => format!("the {:.3} s time cap", params.max_seconds),
                _ => format!("the {} spp cap", params.max_spp),
            };
            tracing::warn!(
                "component {} ({ty}, {} px) {status}{}: stopped by {cap} at {samples} {unit} with {:.0}% of its pixels under threshold{last_round}",
                c.id,
                c.def.pixels.len(),
                renderer.tag(),
                100.0 * r.fraction_converged
            );
        }
        last.0 = Some(format!(
            "{} {ty} {} px {samples} {unit} {:.3} s {state}",
            c.id,
            c.def.pixels.len(),
            r.seconds
        ));
        Rendered {
            step: progress.pass,
            spp: r.spp,
            seconds: r.seconds,
            converged: r.converged,
            fraction_converged: r.fraction_converged,
            caps: r.caps,
            status,
            renderer,
            blended,
        }
    };
    commands.entity(entity).insert(rendered);
    if interrupt.is_set() {
        progress.stop = Some(StopReason::Interrupted);
    } else if run.time_limit.is_some_and(|t| progress.elapsed() >= t) {
        progress.stop = Some(StopReason::TimeLimit);
    }
}

/// Writes the composite after every step as `<stem>.<step:04>.exr/.png` (step 0: the
/// approximation) and books a log row naming the component just rendered.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system reads
pub fn write_step(
    film: Res<Film>,
    run: Res<RenderSettings>,
    mut progress: Option<ResMut<Progress>>,
    mut plan: ResMut<OutputPlan>,
    mut errors: ResMut<OutputErrors>,
    mut composite: ResMut<CompositeImage>,
    last: Res<LastStep>,
    reference: Option<Res<crate::measure::ReferenceImage>>,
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
    let (img, rgb) = composite_image(&film, &run, seconds, step, &mut composite.0);
    if let Err(e) = crate::systems::output::write_image_pair(&path, &img, &rgb) {
        errors.0.push(format!("{e:#}"));
    }
    plan.step = plan.step.max(step);
    let error =
        crate::systems::output::measure(reference.as_deref(), progress.as_deref_mut(), &rgb);
    let row = LogRow {
        step,
        pass: step,
        spp: progress.as_ref().map_or(0, |p| p.spp_done),
        seconds,
        file: path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default(),
        component: what,
        error,
    };
    plan.log.push(row);
}

/// The composite as EXR channels (RGB + variance of the rendered parts) with the run's header.
pub fn composite_image(
    film: &Film,
    run: &RenderSettings,
    seconds: f64,
    step: u32,
    composite: &mut Composite,
) -> (crate::image::ChannelImage, Vec<Vec3>) {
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

/// Intermediates kept for the contact sheets: the first [`SHEET_STEPS`] steps' thumbnails and
/// labels.
#[derive(Resource, Clone, Debug, Default)]
pub struct Thumbnails(pub Vec<crate::pictures::SheetEntry>);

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
    mut errors: ResMut<OutputErrors>,
    mut composite: ResMut<CompositeImage>,
    mut thumbs: ResMut<Thumbnails>,
    last: Res<LastStep>,
    rendered: Query<(&LightComponent, &Rendered)>,
) {
    use crate::{image::write_png_rgb8, pictures};
    if last.0.is_none() || !plan.intermediates {
        return;
    }
    let (w, h) = (film.width as usize, film.height as usize);
    let step = progress.as_ref().map_or(0, |p| p.pass);
    let seconds = progress.as_ref().map_or(0.0, |p| p.elapsed().as_secs_f64());
    let (rgb, _) = composite.0.image();
    let this = rendered.iter().find(|(_, r)| r.step == step && step > 0);
    let mut write = |path: std::path::PathBuf, pic: &pictures::Picture| {
        if let Err(e) = write_png_rgb8(&path, pic.width, pic.height, &pic.bytes) {
            errors.0.push(format!("{e:#}"));
        }
    };
    if step == 0 {
        let lum: Vec<f32> = rgb.iter().map(|&c| luminance(c)).collect();
        let map = crate::perception::threshold_map(&lum, w, h, &settings.threshold);
        let bytes =
            crate::perception::threshold_picture(&map, None, crate::perception::Palette::Grey);
        let pic = pictures::Picture {
            width: w,
            height: h,
            bytes,
        };
        write(plan.sibling("threshold.png"), &pic);
    }
    if let Some((c, _)) = this {
        let pic = pictures::region_highlight(&rgb, w, h, &c.def.pixels);
        write(plan.step_path(step, "region.png"), &pic);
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
            thumb: pictures::thumbnail(&rgb, w, h, pictures::THUMB_SIZE),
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
        let pic = crate::pictures::contact_sheet(entries, SHEET_COLUMNS);
        if let Err(e) =
            crate::image::write_png_rgb8(&plan.sibling(name), pic.width, pic.height, &pic.bytes)
        {
            errors.0.push(format!("{e:#}"));
        }
    }
}
