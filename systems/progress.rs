//! The startup schedule's reports to the run's [`ProgressSink`]: every stage of the analysis
//! is announced as it begins (one system just before each stage's set, after the one before
//! it), and the components once formed. They read the world and call the sink, nothing else,
//! and run only with a sink.

use bevy_ecs::prelude::*;

use crate::{
    model::progress::{ComponentInfo, ProgressEvent, ProgressSink},
    model::stages::PipelineSystems,
    model::{LptTypes, PhotonSettings},
    systems::components::{IncrementalSettings, LightComponent, incremental},
};

/// The stages announced, each with whether it is part of the analysis (run when the job shoots
/// photons) or of the incremental methods' start (their components, approximation, step 0).
/// `Prepare` (spawning the pixels) is too quick to name; the startup schedule renders nothing.
const ANNOUNCED: [(PipelineSystems, bool); 14] = {
    use PipelineSystems::*;
    [
        (ShootPhotons, true),
        (Estimate, true),
        (Segment, true),
        (MeanShift, true),
        (Connect, true),
        (Merge, true),
        (Boundaries, true),
        (Round, true),
        (Refine, true),
        (Components, false),
        (Approximate, false),
        (Prioritise, false),
        (Blur, false),
        (Output, false),
    ]
};

/// Adds the announcements and the report of the formed components to `startup`.
pub fn add_startup_systems(startup: &mut Schedule) {
    let all = PipelineSystems::ALL;
    for (stage, analysis) in ANNOUNCED {
        let i = all.iter().position(|s| *s == stage).expect("a stage");
        let system = announce(stage)
            .run_if(resource_exists::<ProgressSink>)
            .after(all[i - 1])
            .before(stage);
        if analysis {
            startup.add_systems(system.run_if(resource_exists::<PhotonSettings>));
        } else {
            startup.add_systems(system.run_if(incremental));
        }
    }
    startup.add_systems(
        report_formed
            .run_if(resource_exists::<ProgressSink>)
            .run_if(incremental)
            .after(PipelineSystems::Components)
            .before(PipelineSystems::Approximate),
    );
}

/// A system that tells the sink that `stage` begins.
fn announce(stage: PipelineSystems) -> impl FnMut(Res<ProgressSink>) {
    move |sink: Res<ProgressSink>| sink.send(&ProgressEvent::Stage(stage))
}

/// Tells the sink which components the Components stage formed.
pub fn report_formed(
    sink: Res<ProgressSink>,
    lpt: Res<LptTypes>,
    settings: Res<IncrementalSettings>,
    components: Query<&LightComponent>,
) {
    let mut list: Vec<ComponentInfo> = components
        .iter()
        .map(|c| ComponentInfo {
            id: c.id,
            lpt: c.def.lpt,
            lpt_name: lpt.0.types()[c.def.lpt].name.clone(),
            pixels: c.def.pixels.len(),
        })
        .collect();
    list.sort_by_key(|c| c.id);
    sink.send(&ProgressEvent::Formed {
        components: list,
        cap_seconds: settings.convergence.max_seconds,
    });
}
