//! The Render stage of the incremental methods (docs/method.md, Components–§7): every pass renders the unrendered
//! component of highest priority ([`render_next_component`]) to its convergence test or a cap
//! — path traced, light traced where the path tracer cannot reach its paths, or both — and
//! gives its entity what it adds to the image ([`ComponentSamples`]), which the Blur stage
//! sums into the composite.

use bevy_ecs::prelude::*;
use glam::Vec3;

use crate::{
    method::component::ComponentDef,
    method::incremental::{
        Blend, CapHits, ComponentRender, ComponentSamples, ComponentStatus, ConvergenceParams,
        render_component,
    },
    model::stages::PipelineSystems,
    model::{Film, Interrupt, LptTypes, Progress, RenderSettings, SceneData, StopReason},
    render::integrator::{PathParams, RenderContext},
    render::lighttrace::{LightBank, LightTracer, Paths},
    systems::components::{
        CausticsKind, CompositeImage, Costs, EstimateLayers, IncrementalSettings, LastStep,
        LightComponent, PartlyOutOfReach, PhotonOnly, Priority, Rendered, Renderer, incremental,
    },
};

pub fn add_systems(pass: &mut Schedule) {
    pass.add_systems(
        render_next_component
            .run_if(incremental)
            .in_set(PipelineSystems::Render),
    );
}

/// The run's shared light tracing ([`LightBank`]), made at the first component that needs it
/// for every component still to render that will be light traced.
#[derive(Resource, Default)]
pub struct SharedLightTracing(pub Option<LightBank>);

/// The run's photon gather ([`crate::render::gather`]), made at the first component rendered
/// (`Some(None)`: the run has none, or the scene gives it nothing to gather).
#[derive(Resource, Default)]
pub struct SharedGather(pub Option<Option<crate::render::gather::Gathered>>);

/// What the render system reads of the run.
#[derive(bevy_ecs::system::SystemParam)]
pub struct RenderInputs<'w> {
    data: Res<'w, SceneData>,
    film: Res<'w, Film>,
    lpt: Res<'w, LptTypes>,
    run: Res<'w, RenderSettings>,
    settings: Res<'w, IncrementalSettings>,
    interrupt: Res<'w, Interrupt>,
    photon_only: Res<'w, PhotonOnly>,
    partly: Res<'w, PartlyOutOfReach>,
    estimate: Res<'w, EstimateLayers>,
    progress: Option<Res<'w, crate::model::progress::ProgressSink>>,
}

type Unrendered<'w, 's> =
    Query<'w, 's, (Entity, &'static LightComponent, &'static Priority), Without<Rendered>>;

/// Renders the unrendered component of highest priority (ties: lower id) to convergence or a
/// cap, adds it to the composite, and stops the run when none is left (or on Ctrl-C, or at
/// `--time`). With a budget, the component's time cap is its share of what is left,
/// proportional to size × priority, and a component out of time is blended with its
/// approximation.
#[allow(clippy::too_many_arguments)] // one typed parameter per resource the system writes
pub fn render_next_component(
    mut commands: Commands,
    inputs: RenderInputs,
    mut progress: ResMut<Progress>,
    mut composite: ResMut<CompositeImage>,
    mut costs: ResMut<Costs>,
    mut last: ResMut<LastStep>,
    (mut bank, mut gather): (ResMut<SharedLightTracing>, ResMut<SharedGather>),
    components: Unrendered,
) {
    let next = components
        .iter()
        .max_by(|a, b| a.2.0.total_cmp(&b.2.0).then(b.1.id.cmp(&a.1.id)));
    let Some((entity, c, &Priority(priority))) = next else {
        progress.stop = Some(StopReason::AllComponents);
        last.0 = None;
        return;
    };
    progress.pass += 1;
    if let Some(sink) = &inputs.progress {
        sink.send(&crate::model::progress::ProgressEvent::Component {
            step: progress.pass,
            info: crate::model::progress::ComponentInfo {
                id: c.id,
                lpt: c.def.lpt,
                lpt_name: inputs.lpt.0.types()[c.def.lpt].name.clone(),
                pixels: c.def.pixels.len(),
            },
        });
    }
    let settings = &inputs.settings;
    let photon_only = inputs.photon_only.0[c.def.lpt];
    let mut light_seconds = 0.0;
    let (rendered, samples) = if photon_only && settings.caustics == CausticsKind::Photon {
        from_photon_map(&inputs, c, progress.pass, &composite, &mut last)
    } else {
        let renderer = if photon_only {
            Renderer::LightTracing
        } else if inputs.partly.0[c.def.lpt] && settings.caustics == CausticsKind::Light {
            Renderer::Both
        } else {
            Renderer::PathTracing
        };
        let threshold = component_threshold(&inputs, &composite);
        let caps = caps_for(&inputs, &progress, &components, c, priority);
        if renderer != Renderer::PathTracing && bank.0.is_none() {
            bank.0 = Some(light_bank(&inputs, &components));
        }
        let gathered = gather.0.get_or_insert_with(|| gather_once(&inputs));
        let mut r = trace(&inputs, c, renderer, &threshold, &caps.params, &mut bank.0);
        if let Some(g) = gathered {
            let values: Vec<Vec3> = c
                .def
                .pixels
                .iter()
                .map(|&i| g.value(i as usize, c.def.lpt, c.def.object))
                .collect();
            if values.iter().any(|v| *v != Vec3::ZERO) {
                r.gathered = Some(values);
            }
        }
        light_seconds = match renderer {
            Renderer::LightTracing => r.seconds,
            _ => r.light_part.as_ref().map_or(0.0, |l| l.seconds),
        };
        let blend = ((caps.budgeted || caps.limited) && r.caps.time).then_some(Blend {
            threshold: &threshold,
            pooled_variance: caps.params.pooled_variance,
        });
        let samples = composite.0.samples(&c.def, &r, blend);
        costs.0.observe(c.def.lpt, r.seconds, r.pixel_samples());
        progress.spp_done = progress.spp_done.max(r.spp);
        let rendered = Rendered {
            step: progress.pass,
            spp: r.spp,
            seconds: r.seconds,
            converged: r.converged,
            fraction_converged: r.fraction_converged,
            caps: r.caps,
            status: r.status(),
            renderer,
            blended: blend.is_some(),
        };
        last.0 = Some(describe(&inputs, c, &r, &rendered, &caps));
        (rendered, samples)
    };
    if let Some(sink) = &inputs.progress {
        sink.send(&crate::model::progress::ProgressEvent::Rendered {
            id: c.id,
            seconds: rendered.seconds,
            light_seconds,
            light_traced: matches!(rendered.renderer, Renderer::LightTracing | Renderer::Both),
        });
    }
    // The component carries what it adds; the Blur stage sums its type's components anew.
    composite.0.mark_changed(c.def.lpt);
    commands.entity(entity).insert((rendered, samples));
    if inputs.interrupt.is_set() {
        progress.stop = Some(StopReason::Interrupted);
    } else if inputs
        .run
        .time_limit
        .is_some_and(|t| progress.elapsed() >= t)
    {
        progress.stop = Some(StopReason::TimeLimit);
    }
}

/// The run's photon gather of the point-light paths seen through a specular surface, for the
/// whole image (`None` when the run has none or nothing can be gathered); its time counts
/// against the run like any component's.
fn gather_once(inputs: &RenderInputs) -> Option<crate::render::gather::Gathered> {
    let gp = inputs.settings.gather?;
    let (data, film) = (&inputs.data, &inputs.film);
    let gather = crate::render::gather::CausticGather::new(
        &data.scene,
        &data.accel,
        &data.lights,
        &film.camera,
        &inputs.lpt.0,
        inputs.run.path,
    );
    if !gather.can_contribute() {
        return None;
    }
    let g = gather.render_image(&gp, inputs.run.seed, &|| inputs.interrupt.is_set());
    tracing::info!(
        "photon gather (point-light paths L S … [DG] S+ E): {} photons in {} iterations, {:.2} s",
        g.image.particles,
        g.image.batches,
        g.image.seconds
    );
    Some(g)
}

/// Out of the path tracer's reach with `--caustics photon`: the photon map's per-pixel
/// estimate, added without noise.
fn from_photon_map(
    inputs: &RenderInputs,
    c: &LightComponent,
    step: u32,
    composite: &CompositeImage,
    last: &mut LastStep,
) -> (Rendered, ComponentSamples) {
    let layer = &inputs.estimate.0[c.def.lpt];
    let values: Vec<Vec3> = c.def.pixels.iter().map(|&i| layer[i as usize]).collect();
    let samples = composite.0.photon_samples(&c.def, &values);
    last.0 = Some(format!(
        "{} {} {} px {}",
        c.id,
        inputs.lpt.0.types()[c.def.lpt].name,
        c.def.pixels.len(),
        ComponentStatus::PhotonMap
    ));
    let rendered = Rendered {
        step,
        spp: 0,
        seconds: 0.0,
        converged: true,
        fraction_converged: 1.0,
        caps: CapHits::default(),
        status: ComponentStatus::PhotonMap,
        renderer: Renderer::PhotonMap,
        blended: false,
    };
    (rendered, samples)
}

/// The perceptual threshold of every pixel for this component: the threshold map of the
/// current composite, divided by √(components covering the pixel) — a pixel's error is the
/// sum of its components' independent errors.
fn component_threshold(inputs: &RenderInputs, composite: &CompositeImage) -> Vec<f32> {
    let (image, _) = composite.0.image();
    let lum: Vec<f32> = image.iter().map(|&c| crate::image::luminance(c)).collect();
    let film = &inputs.film;
    crate::method::perception::threshold_map(
        &lum,
        film.width as usize,
        film.height as usize,
        &inputs.settings.threshold,
    )
    .into_iter()
    .enumerate()
    .map(|(i, t)| t / (composite.0.components_at(i).max(1) as f32).sqrt())
    .collect()
}

/// A component's convergence parameters with its time cap, and what set that cap.
struct Caps {
    params: ConvergenceParams,
    /// `--budget`: the cap is the component's share of what is left.
    budgeted: bool,
    /// `--time`: the cap is what is left of the run.
    limited: bool,
}

fn caps_for(
    inputs: &RenderInputs,
    progress: &Progress,
    components: &Unrendered,
    c: &LightComponent,
    priority: f32,
) -> Caps {
    let mut params = inputs.settings.convergence;
    let budgeted = inputs.settings.budget.is_some();
    if let Some(budget) = inputs.settings.budget {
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
    if let Some(t) = inputs.run.time_limit {
        let left = (t.as_secs_f64() - progress.elapsed().as_secs_f64()).max(0.0);
        if left < params.max_seconds {
            params.max_seconds = left;
            limited = true;
        }
    }
    Caps {
        params,
        budgeted,
        limited,
    }
}

/// The shared light tracing for every unrendered component that will be light traced.
fn light_bank(inputs: &RenderInputs, components: &Unrendered) -> LightBank {
    let (only, partly) = (&inputs.photon_only.0, &inputs.partly.0);
    let traced: Vec<(u32, &ComponentDef)> = components
        .iter()
        .filter(|(_, o, _)| only[o.def.lpt] || partly[o.def.lpt])
        .map(|(_, o, _)| (o.id, &o.def))
        .collect();
    LightBank::new(
        inputs.run.seed,
        inputs.settings.light_batch,
        inputs.film.pixel_count(),
        &traced,
    )
}

/// Renders `c` with `renderer` (path tracing, light tracing, or both — each to the threshold
/// / √2, as the two independent errors add).
fn trace(
    inputs: &RenderInputs,
    c: &LightComponent,
    renderer: Renderer,
    threshold: &[f32],
    params: &ConvergenceParams,
    bank: &mut Option<LightBank>,
) -> ComponentRender {
    let (data, film, run) = (&inputs.data, &inputs.film, &inputs.run);
    // With the light tracer in the run, the path tracer leaves it the split's paths.
    let path = PathParams {
        caustics_by_light: inputs.settings.caustics == CausticsKind::Light,
        ..run.path
    };
    let ctx = RenderContext {
        scene: &data.scene,
        accel: &data.accel,
        lights: &data.lights,
        camera: &film.camera,
        params: path,
    };
    let stop = || inputs.interrupt.is_set();
    let tracer = || {
        LightTracer::new(
            &data.scene,
            &data.accel,
            &data.lights,
            &film.camera,
            &inputs.lpt.0,
            run.path,
            Paths::Split,
        )
    };
    let lpt = &inputs.lpt.0;
    match renderer {
        Renderer::LightTracing => bank
            .as_mut()
            .expect("made for light tracing")
            .render_component(&tracer(), c.id, &c.def, threshold, params, run.seed, &stop),
        Renderer::Both => {
            let half: Vec<f32> = threshold
                .iter()
                .map(|t| t * std::f32::consts::FRAC_1_SQRT_2)
                .collect();
            let pt = render_component(&ctx, lpt, &c.def, &half, params, run.seed, &stop);
            let mut light_params = *params;
            light_params.max_seconds = (params.max_seconds - pt.seconds).max(0.0);
            let lt = bank
                .as_mut()
                .expect("made for light tracing")
                .render_component(
                    &tracer(),
                    c.id,
                    &c.def,
                    &half,
                    &light_params,
                    run.seed,
                    &stop,
                );
            pt.with_light_part(lt)
        }
        Renderer::PathTracing | Renderer::PhotonMap => {
            render_component(&ctx, lpt, &c.def, threshold, params, run.seed, &stop)
        }
    }
}

/// The log's text for a rendered component; warns when it stopped at a cap.
fn describe(
    inputs: &RenderInputs,
    c: &LightComponent,
    r: &ComponentRender,
    rendered: &Rendered,
    caps: &Caps,
) -> String {
    let ty = &inputs.lpt.0.types()[c.def.lpt].name;
    let light_batch = inputs.settings.light_batch;
    let renderer = rendered.renderer;
    let (samples, unit) = if renderer == Renderer::LightTracing {
        (format!("{} batches × {light_batch}", r.spp), "particles")
    } else if let Some(l) = &r.light_part {
        (
            format!(
                "{} spp + {} batches × {light_batch} particles",
                r.spp, l.spp
            ),
            "(path + light traced)",
        )
    } else {
        (r.spp.to_string(), "spp")
    };
    let status = rendered.status;
    // One status name (converged / capped-spp / capped-time / interrupted); a budgeted
    // component out of time is blended with its approximation.
    let state = if rendered.blended {
        format!("{status} blended{}", renderer.tag())
    } else {
        format!("{status}{}", renderer.tag())
    };
    if !r.converged && !r.caps.interrupted {
        let params = &caps.params;
        let last_round = if r.passing_rounds > 0 {
            format!(
                " (the last round passed, but the test needs {} consecutive passing rounds)",
                params.stable_rounds.max(1)
            )
        } else {
            String::new()
        };
        let cap = match status {
            ComponentStatus::CappedTime if caps.budgeted => format!(
                "its {:.3} s share of the budget, blended with its approximation",
                params.max_seconds
            ),
            ComponentStatus::CappedTime if caps.limited => format!(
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
    format!(
        "{} {ty} {} px {samples} {unit} {:.3} s {state}",
        c.id,
        c.def.pixels.len(),
        r.seconds
    )
}
