//! README's "Adding a system", compiled and run: a priority heuristic of one's own joins the
//! Prioritise stage of a real run, and the run renders in its order. The code between the
//! `README:begin` and `README:end` lines is the README's example, character for character
//! (checked below).

mod common;

use std::path::Path;

use glimpse::model::PresetKind;

// README:begin
use bevy_ecs::prelude::*;
use glimpse::systems::components::{LightComponent, Priority};
use glimpse::systems::priorities::prioritise_luminance;
use glimpse::{
    model::stages::PipelineSystems,
    pipeline::{Pipeline, RenderJob, RenderOutcome},
};

/// Largest components first: a component's priority is its pixel count.
fn prioritise_by_area(mut components: Query<(&LightComponent, &mut Priority)>) {
    for (c, mut p) in &mut components {
        p.0 = c.def.pixels.len() as f32;
    }
}

fn render_largest_first(job: RenderJob) -> anyhow::Result<RenderOutcome> {
    let mut pipeline = Pipeline::new(job)?;
    // In the Prioritise stage, after the run's own heuristic, so this one has the last word.
    pipeline.schedules.startup.add_systems(
        prioritise_by_area
            .in_set(PipelineSystems::Prioritise)
            .after(prioritise_luminance),
    );
    pipeline.run()
}
// README:end

#[test]
fn a_priority_of_ones_own_orders_the_run() {
    let job = common::tiny_incremental_job(PresetKind::Vc, true);
    let outcome = render_largest_first(job).unwrap();
    // Components by render step: pixel counts never grow; ties in id order.
    let mut by_step: Vec<(u32, u32, usize)> = outcome
        .components
        .iter()
        .map(|(id, _, n, r)| (r.expect("every component rendered").step, *id, *n))
        .collect();
    by_step.sort();
    assert!(by_step.len() > 10);
    for w in by_step.windows(2) {
        assert!(
            w[0].2 > w[1].2 || (w[0].2 == w[1].2 && w[0].1 < w[1].1),
            "{w:?}"
        );
    }
}

/// The README shows this file's example verbatim.
#[test]
fn the_readme_shows_this_example() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let this = std::fs::read_to_string(root.join("tests/adding_a_system.rs")).unwrap();
    let example = this
        .split("// README:begin\n")
        .nth(1)
        .and_then(|s| s.split("// README:end").next())
        .unwrap();
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    assert!(
        readme.contains(&format!("```rust\n{example}```")),
        "README.md's \"Adding a system\" must show tests/adding_a_system.rs's example verbatim"
    );
}
