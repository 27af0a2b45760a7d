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
fn short_name(name: &str) -> &str {
    name.strip_prefix("glimpse::systems::").unwrap_or(name)
}

impl Timings {
    /// The per-system and per-stage table. `stages` maps system names to their pipeline set.
    pub fn table(&self, stages: &[(String, String)], wall: Duration) -> String {
        let map = self.0.lock().unwrap();
        let stage_of = |key: &str, total: &SpanTotal| -> String {
            total
                .stage
                .clone()
                .or_else(|| {
                    stages
                        .iter()
                        .find(|(n, _)| n == key)
                        .map(|(_, s)| s.clone())
                })
                .unwrap_or_else(|| "-".into())
        };
        let mut rows: Vec<(String, String, u64, Duration)> = map
            .iter()
            .map(|(k, t)| (stage_of(k, t), short_name(k).to_string(), t.calls, t.total))
            .collect();
        rows.sort_by(|a, b| a.0.cmp(&b.0).then(b.3.cmp(&a.3)));
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<10} {:<40} {:>8} {:>11} {:>10}",
            "stage", "system", "calls", "total [s]", "mean [ms]"
        );
        let mut per_stage: BTreeMap<String, Duration> = BTreeMap::new();
        for (stage, name, calls, total) in &rows {
            let mean = total.as_secs_f64() * 1e3 / (*calls).max(1) as f64;
            let _ = writeln!(
                out,
                "{stage:<10} {name:<40} {calls:>8} {:>11.3} {mean:>10.3}",
                total.as_secs_f64()
            );
            *per_stage.entry(stage.clone()).or_default() += *total;
        }
        let _ = writeln!(out, "{:-<83}", "");
        for (stage, total) in &per_stage {
            let _ = writeln!(
                out,
                "{stage:<10} {:<40} {:>8} {:>11.3}",
                "(stage total)",
                "",
                total.as_secs_f64()
            );
        }
        let _ = writeln!(
            out,
            "{:<10} {:<40} {:>8} {:>11.3}",
            "all",
            "(wall clock)",
            "",
            wall.as_secs_f64()
        );
        out
    }
}
