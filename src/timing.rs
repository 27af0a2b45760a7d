//! Per-system wall-time accounting from tracing spans.
//!
//! bevy_ecs (features `trace` + `debug`) wraps every system run in a span named `system` with
//! the system's name as a field; glimpse's own coarse steps (BVH build, scene load) are spans
//! with a `stage` field. [`TimingLayer`] sums the time spent inside each, and
//! [`Timings::table`] prints them per system and per stage (`--stats`).

use std::{
    collections::BTreeMap,
    fmt::Write,
    sync::{Arc, Mutex},
    time::{Duration, Instant},
};

use tracing::{
    Subscriber,
    field::{Field, Visit},
    span,
};
use tracing_subscriber::{Layer, layer::Context, registry::LookupSpan};

/// Accumulated time of one span key.
#[derive(Clone, Debug, Default)]
pub struct SpanTotal {
    pub calls: u64,
    pub total: Duration,
    /// Stage given by the span itself (`stage` field), if any.
    pub stage: Option<String>,
}

/// Shared accumulator, readable while the layer is installed.
#[derive(Clone, Default)]
pub struct Timings(pub Arc<Mutex<BTreeMap<String, SpanTotal>>>);

struct SpanInfo {
    key: String,
    /// bevy's `system_commands` span: its time is the system's, but it is not another call.
    commands: bool,
    stage: Option<String>,
    entered: Option<Instant>,
}

#[derive(Default)]
struct FieldVisitor {
    name: Option<String>,
    stage: Option<String>,
}

impl Visit for FieldVisitor {
    fn record_str(&mut self, field: &Field, value: &str) {
        match field.name() {
            "name" => self.name = Some(value.to_string()),
            "stage" => self.stage = Some(value.to_string()),
            _ => {}
        }
    }
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        let v = format!("{value:?}");
        let v = v.trim_matches('"').to_string();
        match field.name() {
            "name" => self.name = Some(v),
            "stage" => self.stage = Some(v),
            _ => {}
        }
    }
}

/// The tracing layer that fills a [`Timings`].
pub struct TimingLayer {
    timings: Timings,
}

impl TimingLayer {
    pub fn new(timings: Timings) -> Self {
        Self { timings }
    }
}

impl<S: Subscriber + for<'a> LookupSpan<'a>> Layer<S> for TimingLayer {
    fn on_new_span(&self, attrs: &span::Attributes<'_>, id: &span::Id, ctx: Context<'_, S>) {
        let meta = attrs.metadata();
        let mut v = FieldVisitor::default();
        attrs.record(&mut v);
        let commands = meta.name() == "system_commands";
        let key = match meta.name() {
            // bevy's per-system span; the commands span is folded into the system's time.
            "system" | "system_commands" => match v.name {
                Some(n) => n,
                None => return,
            },
            // glimpse's own coarse steps carry a stage.
            other if v.stage.is_some() => other.to_string(),
            _ => return,
        };
        if let Some(span) = ctx.span(id) {
            span.extensions_mut().insert(SpanInfo {
                key,
                commands,
                stage: v.stage,
                entered: None,
            });
        }
    }

    fn on_enter(&self, id: &span::Id, ctx: Context<'_, S>) {
        if let Some(span) = ctx.span(id)
            && let Some(info) = span.extensions_mut().get_mut::<SpanInfo>()
        {
            info.entered = Some(Instant::now());
        }
    }

    fn on_exit(&self, id: &span::Id, ctx: Context<'_, S>) {
        if let Some(span) = ctx.span(id)
            && let Some(info) = span.extensions_mut().get_mut::<SpanInfo>()
            && let Some(t0) = info.entered.take()
        {
            let mut map = self.timings.0.lock().unwrap();
            let e = map.entry(info.key.clone()).or_default();
            e.calls += u64::from(!info.commands);
            e.total += t0.elapsed();
            if e.stage.is_none() {
                e.stage = info.stage.clone();
            }
        }
    }
}

/// Short form of a system path: `glimpse::systems::path_tracing::trace_pass` → `path_tracing::trace_pass`.
/// A system's name without the crate's and bevy's module paths (`mean_shift::merge_regions`,
/// `resource_exists<CompositeImage>`).
fn short_name(name: &str) -> String {
    let name = name.strip_prefix("glimpse::systems::").unwrap_or(name);
    let name = name
        .strip_prefix("bevy_ecs::schedule::condition::common_conditions::")
        .unwrap_or(name);
    // Inside generics, keep only each path's last segment.
    let mut out = String::with_capacity(name.len());
    let mut word = String::new();
    for ch in name.chars().chain(std::iter::once('\0')) {
        if ch.is_alphanumeric() || ch == '_' || ch == ':' {
            word.push(ch);
            continue;
        }
        let keep = if out.contains('<') {
            word.rsplit("::").next().unwrap_or(&word)
        } else {
            &word
        };
        out.push_str(keep);
        word.clear();
        if ch != '\0' {
            out.push(ch);
        }
    }
    out
}

/// One system's (or coarse step's) accumulated time.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimingRow {
    pub stage: String,
    pub system: String,
    pub calls: u64,
    pub seconds: f64,
}

/// What `--stats-json` writes: the run, its wall time, per system and per stage totals.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimingReport {
    /// `render` or `estimate`.
    pub command: String,
    pub scene: String,
    /// `pt`, `vc+ab`, …, or the estimate method for `estimate`.
    pub method: String,
    pub width: u32,
    pub height: u32,
    pub wall_seconds: f64,
    /// Sorted by stage (pipeline order), then by time, longest first.
    pub systems: Vec<TimingRow>,
    /// Per stage, the sum of its systems.
    pub stages: Vec<(String, f64)>,
}

/// Rank of a stage in the pipeline (unknown stages last).
fn stage_rank(stage: &str) -> usize {
    crate::model::stages::PipelineSystems::ALL
        .iter()
        .position(|s| format!("{s:?}") == stage)
        .unwrap_or(usize::MAX)
}

impl Timings {
    /// Every span key as a row: its stage (its own, else from `stages`), short name, calls and
    /// total; sorted by stage in pipeline order, then longest first.
    pub fn rows(&self, stages: &[(String, String)]) -> Vec<TimingRow> {
        let map = self.0.lock().unwrap();
        let mut rows: Vec<TimingRow> = map
            .iter()
            .map(|(k, t)| TimingRow {
                stage: t
                    .stage
                    .clone()
                    .or_else(|| stages.iter().find(|(n, _)| n == k).map(|(_, s)| s.clone()))
                    .unwrap_or_else(|| "-".into()),
                system: short_name(k),
                calls: t.calls,
                seconds: t.total.as_secs_f64(),
            })
            .collect();
        rows.sort_by(|a, b| {
            stage_rank(&a.stage)
                .cmp(&stage_rank(&b.stage))
                .then(a.stage.cmp(&b.stage))
                .then(b.seconds.total_cmp(&a.seconds))
        });
        rows
    }

    /// The `--stats-json` report of a run.
    pub fn report(
        &self,
        (command, scene, method): (&str, &str, &str),
        (width, height): (u32, u32),
        stages: &[(String, String)],
        wall: Duration,
    ) -> TimingReport {
        let systems = self.rows(stages);
        let mut per_stage: Vec<(String, f64)> = Vec::new();
        for r in &systems {
            match per_stage.iter_mut().find(|(s, _)| *s == r.stage) {
                Some((_, t)) => *t += r.seconds,
                None => per_stage.push((r.stage.clone(), r.seconds)),
            }
        }
        TimingReport {
            command: command.into(),
            scene: scene.into(),
            method: method.into(),
            width,
            height,
            wall_seconds: wall.as_secs_f64(),
            systems,
            stages: per_stage,
        }
    }

    /// The per-system and per-stage table. `stages` maps system names to their pipeline set.
    pub fn table(&self, stages: &[(String, String)], wall: Duration) -> String {
        let report = self.report(("", "", ""), (0, 0), stages, wall);
        let sw = report
            .systems
            .iter()
            .map(|r| r.stage.len())
            .max()
            .unwrap_or(0)
            .max(12);
        let nw = report
            .systems
            .iter()
            .map(|r| r.system.len())
            .max()
            .unwrap_or(0)
            .max(40);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<sw$} {:<nw$} {:>8} {:>11} {:>10}",
            "stage", "system", "calls", "total [s]", "mean [ms]"
        );
        for r in &report.systems {
            let mean = r.seconds * 1e3 / r.calls.max(1) as f64;
            let _ = writeln!(
                out,
                "{:<sw$} {:<nw$} {:>8} {:>11.3} {mean:>10.3}",
                r.stage, r.system, r.calls, r.seconds
            );
        }
        let _ = writeln!(out, "{:-<w$}", "", w = sw + nw + 33);
        for (stage, total) in &report.stages {
            let _ = writeln!(
                out,
                "{stage:<sw$} {:<nw$} {:>8} {:>11.3}",
                "(stage total)", "", total
            );
        }
        let _ = writeln!(
            out,
            "{:<sw$} {:<nw$} {:>8} {:>11.3}",
            "all",
            "(wall clock)",
            "",
            wall.as_secs_f64()
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::short_name;

    #[test]
    fn system_names_lose_their_module_paths() {
        assert_eq!(
            short_name("glimpse::systems::mean_shift::merge_regions"),
            "mean_shift::merge_regions"
        );
        assert_eq!(
            short_name(
                "bevy_ecs::schedule::condition::common_conditions::resource_exists<glimpse::systems::components::CompositeImage>"
            ),
            "resource_exists<CompositeImage>"
        );
        assert_eq!(short_name("load_scene"), "load_scene");
    }
}
