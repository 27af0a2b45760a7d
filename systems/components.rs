//! Incremental rendering's data model and the Components stage (docs/method.md, Components): the settings of an
//! incremental run, component entities and what is known of them, which light path types the
//! path tracer can reach, and [`form_components`], which spawns one [`LightComponent`] per
//! (region, light path type) with energy.
//!
//! The stages after it, one family per file: [`approximation`](super::approximation) (the
//! approximations and the composite), [`priorities`](super::priorities),
//! [`component_render`](super::component_render) (one component per pass),
//! [`composite`](super::composite) (the Blur stage) and [`step_output`](super::step_output).

use bevy_ecs::prelude::*;
use glam::Vec3;
use rayon::prelude::*;

use crate::{
    analysis::estimate::LptEstimate,
    image::luminance,
    method::approx::ApproxKind,
    method::component::{
        ComponentDef, CostModel, cell_components, geometric_components, object_labels,
    },
    method::incremental::{BlurMode, CapHits, ComponentStatus, Composite, ConvergenceParams},
    method::perception::ThresholdParams,
    model::stages::PipelineSystems,
    model::{
        Film, LptSegment, LptTypes, Pixel, PresetKind, PrimaryObject, RenderSettings, SceneData,
        Segment,
    },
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
    /// Time-constrained strategy: total seconds for all components (docs/method.md, Render).
    pub budget: Option<f64>,
    /// The approximation the run starts from (§3.5, §6.3.3).
    pub approximation: ApproxKind,
    /// How components out of the path tracer's reach are rendered (`--caustics`).
    pub caustics: CausticsKind,
    /// Particles per batch of a light-traced component (`--light-batch`).
    pub light_batch: u64,
    /// The photon gather of the point-light paths seen through a specular surface, which
    /// neither the path tracer nor the light tracer reaches: done once for the whole image at
    /// the first component rendered, and each component's share added to it
    /// ([`crate::render::gather`]). `None`: those paths stay missing.
    pub gather: Option<crate::render::gather::GatherParams>,
}

/// The incremental methods' gather: 16 iterations of 2¹⁶ photons in one chain (its values
/// are added without noise; a 1024-spp reference gathers 64 × 2¹⁸ in four chains).
pub const COMPONENT_GATHER: crate::render::gather::GatherParams =
    crate::render::gather::GatherParams {
        photons: 1 << 16,
        iterations: 16,
        chains: 1,
        radius: 2e-3,
        alpha: 2.0 / 3.0,
    };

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
    /// The preset's defaults (docs/method.md, Components table).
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
            blur_passes: crate::method::blur::DEFAULT_PASSES,
            budget: None,
            approximation: ApproxKind::Uniform,
            caustics: CausticsKind::Light,
            light_batch: crate::render::lighttrace::DEFAULT_BATCH,
            gather: Some(COMPONENT_GATHER),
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
/// [`crate::render::lighttrace`] (a light, then a specular hit: e.g. `L S D D E` of `multi-diffuse`, or
/// every `L S+ D E` of `caustic` under an area light, whose `L S+ D S+ E` stay path traced).
/// With `--caustics light` its components are path traced and light traced, the two parts
/// added.
#[derive(Resource, Clone, Debug)]
pub struct PartlyOutOfReach(pub Vec<bool>);

/// [`PartlyOutOfReach`] for `scene`: a type that is not [`photon_only_types`] and that a light
/// followed by a specular hit on some object can start.
pub fn partly_out_of_reach_types(
    data: &SceneData,
    lpt: &crate::analysis::lpt::LptSet,
) -> Vec<bool> {
    use crate::{analysis::lpt::Symbol, scene::SurfaceKind};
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
pub fn photon_only_types(data: &SceneData, lpt: &crate::analysis::lpt::LptSet) -> Vec<bool> {
    use crate::{analysis::lpt::Symbol, render::lights::LightRef, scene::SurfaceKind};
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

/// Per type, the cells the components were formed from: the approximation's cells and the
/// blur's partition (the photon segments, or the geometric segmentation for OM).
#[derive(Resource, Clone, Debug)]
pub struct ComponentCells(pub Vec<Vec<u32>>);

/// Whether the run is incremental (a run condition).
pub fn incremental(settings: Res<RenderSettings>) -> bool {
    settings.method.is_incremental()
}

/// The Components stage (startup), and DD05's finer segmentation in the Segment stage.
pub fn add_systems(startup: &mut Schedule) {
    startup.add_systems(
        finer_pyramid
            .run_if(incremental)
            .run_if(|s: Option<Res<IncrementalSettings>>| {
                s.is_some_and(|s| s.kind == PresetKind::Om)
            })
            .in_set(PipelineSystems::Segment),
    );
    startup.add_systems(
        form_components
            .run_if(incremental)
            .in_set(PipelineSystems::Components),
    );
}

/// The per-type estimate images (row-major) and each pixel's primary object.
pub fn estimate_layers(
    film: &Film,
    types: usize,
    pixels: &Query<(&Pixel, &LptEstimate, &PrimaryObject)>,
) -> (Vec<Vec<Vec3>>, Vec<Option<u32>>) {
    let n = film.pixel_count();
    let mut layers = vec![vec![Vec3::ZERO; n]; types];
    let mut objects = vec![None; n];
    for (p, e, o) in pixels.iter() {
        let i = (p.y * film.width + p.x) as usize;
        objects[i] = o.0;
        for (t, layer) in layers.iter_mut().enumerate() {
            layer[i] = e.rgb.get(t).copied().unwrap_or_default();
        }
    }
    (layers, objects)
}

/// OM (DD05, §3.6.2): per type, the rectangular pyramid of the estimate's luminance, the finer
/// segmentation its priority compares each component against. (VB and VC compare against
/// their own cells, set by [`form_components`].)
pub fn finer_pyramid(
    mut commands: Commands,
    film: Res<Film>,
    lpt: Res<LptTypes>,
    pixels: Query<(&Pixel, &LptEstimate)>,
) {
    let (w, h) = (film.width as usize, film.height as usize);
    let finer = (0..lpt.0.len())
        .into_par_iter()
        .map(|t| {
            let mut lum = vec![0.0; w * h];
            for (p, e) in &pixels {
                lum[(p.y * film.width + p.x) as usize] =
                    luminance(e.rgb.get(t).copied().unwrap_or_default());
            }
            let img = Image::from_channel(w, h, lum);
            pyramid_segment(&img, &PyramidParams::default())
                .labels
                .labels
        })
        .collect();
    commands.insert_resource(FinerLabels(finer));
}

/// Forms the components of the preset (docs/method.md, Components) from the estimate and the segmentations and
/// spawns them: OM and VB one per (geometric segment, type), VC one per photon segment.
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
) {
    let n = film.pixel_count();
    let types = lpt.0.len();
    let (layers, objects) = estimate_layers(&film, types, &pixels);
    let cells: Vec<Vec<u32>> = match settings.kind {
        PresetKind::Om => vec![object_labels(&objects); types],
        PresetKind::Vb | PresetKind::Vc => photon_labels(n, types, &photon_segments),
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
    if settings.kind != PresetKind::Om {
        commands.insert_resource(FinerLabels(cells.clone()));
    }
    commands.insert_resource(PhotonOnly(photon_only_types(&data, &lpt.0)));
    commands.insert_resource(PartlyOutOfReach(partly_out_of_reach_types(&data, &lpt.0)));
    commands.insert_resource(EstimateLayers(layers));
    commands.insert_resource(ComponentCells(cells));
    commands.insert_resource(Costs(CostModel::new(types)));
    // Step 0's log row names how many components there are to render (`glimpse report`).
    commands.insert_resource(LastStep(Some(format!(
        "approximation of {} components",
        defs.len()
    ))));
    commands.spawn_batch(
        defs.into_iter()
            .enumerate()
            .map(|(id, def)| (LightComponent { id: id as u32, def }, Priority(0.0)))
            .collect::<Vec<_>>(),
    );
}

/// The component definitions in id order.
pub fn component_defs(components: &Query<&LightComponent>) -> Vec<ComponentDef> {
    let mut v: Vec<&LightComponent> = components.iter().collect();
    v.sort_by_key(|c| c.id);
    v.into_iter().map(|c| c.def.clone()).collect()
}

/// Per type, the photon segmentation (the [`LptSegment`] entities of
/// `segmentation::spawn_photon_segments`) as a label image; pixels of a type without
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
