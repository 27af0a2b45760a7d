//! The Prioritise stage (docs/method.md, Components, thesis §3.6.2, §6.4.1, §8.2.3): every component gets a
//! [`Priority`]; the render stage takes the unrendered one of highest priority.
//!
//! One heuristic is one file here plus one line in [`heuristics`]: its `--priority` value, its
//! system, and whether it runs once after the components are formed or again before every
//! step. A test checks that every [`PriorityKind`] has exactly one heuristic, so a variant
//! nobody registers cannot silently leave every priority at 0.

mod dd05;
mod luminance;
mod per_second;

use bevy_ecs::{prelude::*, schedule::ScheduleConfigs, system::ScheduleSystem};

use crate::{
    model::stages::PipelineSystems,
    systems::components::{IncrementalSettings, incremental},
};

pub use super::components::{Priority, PriorityKind};
pub use dd05::prioritise_dd05;
pub use luminance::prioritise_luminance;
pub use per_second::prioritise_per_second;

/// When a heuristic runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Runs {
    /// Once, after the components are formed (startup).
    Once,
    /// After the components are formed and again before every step (it learns as the run goes).
    EveryStep,
}

/// A priority heuristic: its `--priority` value, when it runs, and how to add its system.
pub struct Heuristic {
    pub kind: PriorityKind,
    pub runs: Runs,
    system: Box<dyn Fn() -> ScheduleConfigs<ScheduleSystem> + Send + Sync>,
}

impl Heuristic {
    pub fn new<M>(
        kind: PriorityKind,
        runs: Runs,
        system: impl IntoScheduleConfigs<ScheduleSystem, M> + Copy + Send + Sync + 'static,
    ) -> Self {
        Self {
            kind,
            runs,
            system: Box::new(move || system.into_configs()),
        }
    }
}

/// Every heuristic, one line each.
pub fn heuristics() -> Vec<Heuristic> {
    vec![
        Heuristic::new(PriorityKind::Dd05, Runs::Once, prioritise_dd05),
        Heuristic::new(PriorityKind::Luminance, Runs::Once, prioritise_luminance),
        Heuristic::new(
            PriorityKind::PerSecond,
            Runs::EveryStep,
            prioritise_per_second,
        ),
    ]
}

fn priority_is(kind: PriorityKind) -> impl Fn(Option<Res<IncrementalSettings>>) -> bool + Clone {
    move |s: Option<Res<IncrementalSettings>>| s.is_some_and(|s| s.priority == kind)
}

/// Adds every heuristic to the startup schedule and the every-step ones to the pass schedule,
/// each running only when the run's `--priority` names it.
pub fn add_systems(startup: &mut Schedule, pass: &mut Schedule) {
    for h in heuristics() {
        let schedules: &mut [&mut Schedule] = match h.runs {
            Runs::Once => &mut [&mut *startup],
            Runs::EveryStep => &mut [&mut *startup, &mut *pass],
        };
        for s in schedules.iter_mut() {
            s.add_systems(
                (h.system)()
                    .run_if(priority_is(h.kind))
                    .run_if(incremental)
                    .in_set(PipelineSystems::Prioritise),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    /// Every `--priority` value has exactly one heuristic.
    #[test]
    fn every_priority_kind_has_one_heuristic() {
        let registered: Vec<PriorityKind> = heuristics().iter().map(|h| h.kind).collect();
        for kind in PriorityKind::value_variants() {
            assert_eq!(
                registered.iter().filter(|k| *k == kind).count(),
                1,
                "{kind:?} needs exactly one line in priorities::heuristics()"
            );
        }
    }
}
