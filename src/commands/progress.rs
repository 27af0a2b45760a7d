//! The progress bar of `glimpse render`, `glimpse reference` and `glimpse estimate` on stderr.
//!
//! The pipeline tells a [`ProgressSink`] what it does ([`ProgressEvent`]); [`RunProgress`]
//! books that in a [`State`] and draws one line from it at every tick of indicatif's steady
//! tick (its own thread), so the spinner, the clock, a bar in seconds and the ETA move while a
//! stage or a component runs for many seconds. Nothing is drawn on the render's threads: the
//! sink only books. The line ([`line`]) and the ETAs ([`eta`], [`pt_eta`]) are pure functions.
//!
//! * `--time` / `--budget` (`pt` and incremental): a bar in seconds, `12.3/30 s`.
//! * `pt` without: a bar in samples per pixel, `37/64 spp`.
//! * incremental without: a bar of the components rendered of those formed, `components
//!   12/57`.
//!
//! Then the component rendering (incremental), the elapsed time and the ETA. Before the
//! components exist the line names the stage of the analysis the run is in.

use std::{
    collections::{BTreeMap, HashSet},
    fmt::Write as _,
    sync::{Arc, Mutex},
    time::{Duration, Instant},
};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

use crate::model::progress::{ComponentInfo, ProgressEvent, ProgressSink};

/// The steady tick's interval: how often the line is redrawn.
const TICK: Duration = Duration::from_millis(100);
/// Cells of the bar.
pub const BAR_WIDTH: usize = 24;
/// How many pixels' worth of evidence the run's path-tracing rate counts for in a light path
/// type's rate ([`eta`]).
pub const PRIOR_PIXELS: f64 = 256.0;

/// What the run is asked to do, which decides the bar.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// An incremental method (or the analysis alone): its stages, then its components.
    pub incremental: bool,
    /// The run's time limit in seconds (`--time`, or `--budget`): the bar is in seconds.
    pub time_limit: Option<f64>,
    /// The flag that set `time_limit`, as the ETA names it.
    pub limit_flag: &'static str,
    /// `pt`: the samples per pixel to stop at (`None`: until the time limit).
    pub spp: Option<u32>,
    /// The end of the run light traces (a reference): said while it does.
    pub light_trace: bool,
}

impl Plan {
    /// The analysis alone (`glimpse estimate`): the stage it is in and the time.
    pub fn analysis() -> Self {
        Self {
            incremental: true,
            time_limit: None,
            limit_flag: "--time",
            spp: None,
            light_trace: false,
        }
    }
}

/// A component rendered: its id, type, size, seconds and of them light tracing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Done {
    pub id: u32,
    pub lpt: usize,
    pub pixels: usize,
    pub seconds: f64,
    pub light_seconds: f64,
    pub light_traced: bool,
}

/// When the run will end, and whether its time limit decides that.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eta {
    pub seconds: f64,
    /// `Some(flag)`: the time limit (`--time`, `--budget`) comes first.
    pub limit: Option<&'static str>,
}

impl Eta {
    /// `estimate` seconds, or what is left of the time limit when that is sooner.
    fn capped(estimate: f64, limit_left: Option<(f64, &'static str)>) -> Self {
        match limit_left {
            Some((left, flag)) if left <= estimate => Self {
                seconds: left,
                limit: Some(flag),
            },
            _ => Self {
                seconds: estimate,
                limit: None,
            },
        }
    }
}

/// The incremental methods' ETA: the components still to render, and what is left of the one
/// rendering, each expected to take
///
/// * its path tracing: the path-traced seconds per pixel of the components of its light path
///   type rendered so far, times its pixels — drawn towards the rate of all components rendered
///   by a prior worth [`PRIOR_PIXELS`] pixels, so a type's first few small components (which
///   may have needed many samples) do not decide alone;
/// * its light tracing, when its type was light traced: the mean light-tracing seconds of the
///   light-traced components after the first — the run's light tracing is shared, the first
///   traces the batches the later ones mostly reuse (0 until a second one is rendered);
///
/// at most `cap_seconds` (`--max-seconds`), plus `overhead`, the run's mean time per
/// component outside the component itself (composing, writing the step); the time limit when
/// that is sooner. What a component needs of its samples is not known before it converges, so
/// this is an estimate that improves as components are rendered. `None` before the first
/// component, unless a time limit bounds the run.
pub fn eta(
    done: &[Done],
    rendering: Option<(&ComponentInfo, f64)>,
    remaining: &[&ComponentInfo],
    (cap_seconds, overhead): (f64, f64),
    limit_left: Option<(f64, &'static str)>,
) -> Option<Eta> {
    // Per light path type: path-traced seconds, pixels, whether light traced (one pass).
    let mut types: BTreeMap<usize, (f64, f64, bool)> = BTreeMap::new();
    let (mut all_seconds, mut all_pixels) = (0.0, 0.0);
    for d in done {
        let path = (d.seconds - d.light_seconds).max(0.0);
        let t = types.entry(d.lpt).or_default();
        t.0 += path;
        t.1 += d.pixels as f64;
        t.2 |= d.light_traced;
        all_seconds += path;
        all_pixels += d.pixels as f64;
    }
    if all_pixels == 0.0 {
        return limit_left.map(|(left, flag)| Eta {
            seconds: left,
            limit: Some(flag),
        });
    }
    let overall = all_seconds / all_pixels;
    let later_light: Vec<f64> = done
        .iter()
        .filter(|d| d.light_traced)
        .skip(1)
        .map(|d| d.light_seconds)
        .collect();
    let light = if later_light.is_empty() {
        0.0
    } else {
        later_light.iter().sum::<f64>() / later_light.len() as f64
    };
    let expected = |c: &ComponentInfo| -> f64 {
        let (s, p, traced) = types.get(&c.lpt).copied().unwrap_or_default();
        // The type's own rate, drawn towards the run's by a prior worth PRIOR_PIXELS pixels.
        let rate = (s + PRIOR_PIXELS * overall) / (p + PRIOR_PIXELS);
        (rate * c.pixels as f64 + if traced { light } else { 0.0 }).min(cap_seconds)
    };
    let current = rendering.map_or(0.0, |(c, spent)| (expected(c) + overhead - spent).max(0.0));
    let rest: f64 = remaining.iter().map(|c| expected(c) + overhead).sum();
    Some(Eta::capped(current + rest, limit_left))
}

/// `pt`'s ETA: the samples per pixel still to trace at the rate so far (every sample of a
/// pass costs about the same), or the time limit when that is sooner; `None` before the first
/// pass, unless a time limit bounds the run.
pub fn pt_eta(
    spp: u32,
    target: Option<u32>,
    elapsed: f64,
    limit_left: Option<(f64, &'static str)>,
) -> Option<Eta> {
    match target {
        Some(t) if spp > 0 => {
            let estimate = f64::from(t.saturating_sub(spp)) * elapsed / f64::from(spp);
            Some(Eta::capped(estimate, limit_left))
        }
        _ => limit_left.map(|(left, flag)| Eta {
            seconds: left,
            limit: Some(flag),
        }),
    }
}

/// Seconds as the line shows them: `4.2 s` under a minute, `3m 05s`, `1h 02m`.
pub fn duration_text(seconds: f64) -> String {
    let s = seconds.max(0.0);
    if s < 60.0 {
        return format!("{s:.1} s");
    }
    let whole = s.round() as u64;
    if whole < 3600 {
        format!("{}m {:02}s", whole / 60, whole % 60)
    } else {
        format!("{}h {:02}m", whole / 3600, whole % 3600 / 60)
    }
}

/// A bar of [`BAR_WIDTH`] cells, `fraction` of them filled.
pub fn bar(fraction: f64) -> String {
    let filled = ((fraction.clamp(0.0, 1.0) * BAR_WIDTH as f64).round() as usize).min(BAR_WIDTH);
    format!("{}{}", "█".repeat(filled), "░".repeat(BAR_WIDTH - filled))
}

/// What the line shows: the state at one moment.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// The run's time, once its clock started.
    pub elapsed: Option<f64>,
    /// The stage of the analysis the run is in.
    pub stage: Option<&'static str>,
    /// Incremental: the components formed, once they are.
    pub formed: Option<usize>,
    /// Incremental: components rendered.
    pub done: usize,
    /// Incremental: the component rendering, with its step.
    pub current: Option<(u32, ComponentInfo)>,
    pub spp: u32,
    pub eta: Option<Eta>,
    /// The passes are over (light tracing, the final image): for how many seconds.
    pub finishing: Option<f64>,
}

/// The progress line (after the spinner) for `plan` in state `s`.
pub fn line(plan: &Plan, s: &Snapshot) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut head = String::new();
    let elapsed = s.elapsed.unwrap_or(0.0);
    // The bar and its count.
    match (plan.time_limit, plan.incremental, s.formed) {
        (Some(t), _, _) => {
            head = format!("{} {elapsed:.1}/{} s", bar(elapsed / t), number(t));
        }
        (None, false, _) => {
            if let Some(target) = plan.spp {
                head = format!(
                    "{} {}/{target} spp",
                    bar(f64::from(s.spp) / f64::from(target.max(1))),
                    s.spp
                );
            }
        }
        (None, true, Some(formed)) => {
            head = format!(
                "{} components {}/{formed}",
                bar(s.done as f64 / formed.max(1) as f64),
                s.done
            );
        }
        (None, true, None) => {}
    }
    if !head.is_empty() {
        parts.push(head);
    }
    // What the run is doing.
    if let Some(for_) = s.finishing {
        let what = if plan.light_trace {
            "light tracing, then the final image"
        } else {
            "the final image"
        };
        parts.push(format!("finishing: {what} ({})", duration_text(for_)));
    } else if s.elapsed.is_none() {
        parts.push("preparing the scene".into());
    } else if plan.incremental {
        match (s.formed, plan.time_limit) {
            (Some(formed), Some(_)) => parts.push(format!("components {}/{formed}", s.done)),
            (None, _) => parts.push(s.stage.unwrap_or("analysis").to_string()),
            _ => {}
        }
        if let Some((step, c)) = &s.current {
            parts.push(format!(
                "component {step}: #{} {}, {} px",
                c.id, c.lpt_name, c.pixels
            ));
        } else if s.formed.is_some() && s.done == 0 {
            parts.push(s.stage.unwrap_or("approximating").to_string());
        }
    } else if plan.time_limit.is_some() {
        parts.push(match plan.spp {
            Some(t) => format!("{}/{t} spp", s.spp),
            None => format!("{} spp", s.spp),
        });
    }
    // The clock (the seconds bar shows it already) and the ETA.
    if plan.time_limit.is_none()
        && let Some(e) = s.elapsed
    {
        parts.push(duration_text(e));
    }
    if s.finishing.is_none()
        && let Some(eta) = s.eta
    {
        let mut t = format!("ETA {}", duration_text(eta.seconds));
        if let Some(flag) = eta.limit {
            let _ = write!(t, " ({flag})");
        }
        parts.push(t);
    }
    parts.join(" · ")
}

/// `30` for 30.0, `2.5` for 2.5.
fn number(x: f64) -> String {
    if x.fract() == 0.0 {
        format!("{x:.0}")
    } else {
        format!("{x}")
    }
}

/// What the events told so far.
#[derive(Clone, Debug, Default)]
pub struct State {
    /// When the run's clock started, and the time it leaves out (last reported).
    clock: Option<(Instant, Duration)>,
    /// The elapsed time at the stop, and when it came: the run's clock is frozen once the
    /// passes are over.
    stopped_at: Option<(f64, Instant)>,
    stage: Option<&'static str>,
    /// Incremental: the components formed, and the most one may take.
    formed: Vec<ComponentInfo>,
    cap_seconds: f64,
    done: Vec<Done>,
    done_ids: HashSet<u32>,
    /// The component rendering: its step, itself and the elapsed time when it began.
    current: Option<(u32, ComponentInfo, f64)>,
    /// The elapsed time when the first component began, and when the last one was rendered.
    rendering: Option<(f64, f64)>,
    spp: u32,
}

impl State {
    /// Books `event`, which happened at `now`.
    pub fn apply(&mut self, event: &ProgressEvent, now: Instant) {
        match event {
            ProgressEvent::Clock { started } => self.clock = Some((*started, Duration::ZERO)),
            ProgressEvent::Stage(stage) => self.stage = Some(stage.doing()),
            ProgressEvent::Formed {
                components,
                cap_seconds,
            } => {
                self.formed = components.clone();
                self.cap_seconds = *cap_seconds;
            }
            ProgressEvent::Component { step, info } => {
                let at = self.elapsed(now).unwrap_or(0.0);
                self.current = Some((*step, info.clone(), at));
                self.rendering.get_or_insert((at, at));
            }
            ProgressEvent::Rendered {
                id,
                seconds,
                light_seconds,
                light_traced,
            } => {
                // `formed` is in id order.
                if let Ok(i) = self.formed.binary_search_by_key(id, |c| c.id)
                    && self.done_ids.insert(*id)
                {
                    let c = &self.formed[i];
                    self.done.push(Done {
                        id: *id,
                        lpt: c.lpt,
                        pixels: c.pixels,
                        seconds: *seconds,
                        light_seconds: *light_seconds,
                        light_traced: *light_traced,
                    });
                }
                self.current = None;
                let at = self.elapsed(now);
                if let (Some(r), Some(at)) = (self.rendering.as_mut(), at) {
                    r.1 = at;
                }
            }
            ProgressEvent::Pass(p) => {
                if let Some((started, _)) = self.clock {
                    self.clock = Some((started, p.excluded));
                }
                self.spp = p.spp;
                self.current = None;
                if p.stop.is_some() {
                    self.stopped_at = Some((p.elapsed.as_secs_f64(), now));
                }
            }
        }
    }

    /// The run's time at `now` (frozen at the stop), once its clock started.
    pub fn elapsed(&self, now: Instant) -> Option<f64> {
        if let Some((t, _)) = self.stopped_at {
            return Some(t);
        }
        let (started, excluded) = self.clock?;
        Some(
            now.saturating_duration_since(started)
                .saturating_sub(excluded)
                .as_secs_f64(),
        )
    }

    /// The mean time per rendered component spent outside it: from the first component's
    /// start to the last one's end, less their own seconds.
    pub fn overhead(&self) -> f64 {
        match self.rendering {
            Some((first, last)) if !self.done.is_empty() => {
                let own: f64 = self.done.iter().map(|d| d.seconds).sum();
                ((last - first) - own).max(0.0) / self.done.len() as f64
            }
            _ => 0.0,
        }
    }

    /// What the line shows at `now`.
    pub fn snapshot(&self, plan: &Plan, now: Instant) -> Snapshot {
        let elapsed = self.elapsed(now);
        let limit_left = plan
            .time_limit
            .zip(elapsed)
            .map(|(t, e)| ((t - e).max(0.0), plan.limit_flag));
        let eta = match elapsed {
            _ if self.stopped_at.is_some() => None,
            None => None,
            Some(_) if plan.incremental && self.formed.is_empty() => {
                limit_left.map(|(left, flag)| Eta {
                    seconds: left,
                    limit: Some(flag),
                })
            }
            Some(e) if plan.incremental => {
                let rendering = self
                    .current
                    .as_ref()
                    .map(|(_, c, at)| (c, (e - at).max(0.0)));
                let remaining: Vec<&ComponentInfo> = self
                    .formed
                    .iter()
                    .filter(|c| {
                        !self.done_ids.contains(&c.id)
                            && self.current.as_ref().is_none_or(|cur| cur.1.id != c.id)
                    })
                    .collect();
                eta(
                    &self.done,
                    rendering,
                    &remaining,
                    (self.cap_seconds, self.overhead()),
                    limit_left,
                )
            }
            Some(e) => pt_eta(self.spp, plan.spp, e, limit_left),
        };
        Snapshot {
            elapsed,
            stage: self.stage,
            formed: (!self.formed.is_empty()).then_some(self.formed.len()),
            done: self.done.len(),
            current: self.current.as_ref().map(|(s, c, _)| (*s, c.clone())),
            spp: self.spp,
            eta,
            finishing: self
                .stopped_at
                .map(|(_, at)| now.saturating_duration_since(at).as_secs_f64()),
        }
    }
}

/// The bar of one run: hidden when quiet or when stderr is not a terminal (then the run gets
/// no sink at all).
pub struct RunProgress {
    bar: ProgressBar,
    state: Arc<Mutex<State>>,
}

impl RunProgress {
    pub fn new(quiet: bool, plan: Plan) -> Self {
        use std::io::IsTerminal;
        let state = Arc::new(Mutex::new(State::default()));
        if quiet || !std::io::stderr().is_terminal() {
            return Self {
                bar: ProgressBar::hidden(),
                state,
            };
        }
        let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
        let shared = state.clone();
        let style = ProgressStyle::with_template("{spinner} {line}")
            .expect("a valid template")
            .with_key(
                "line",
                move |_: &ProgressState, w: &mut dyn std::fmt::Write| {
                    let s = shared.lock().unwrap_or_else(|e| e.into_inner());
                    let snapshot = s.snapshot(&plan, Instant::now());
                    drop(s);
                    let _ = w.write_str(&line(&plan, &snapshot));
                },
            );
        bar.set_style(style);
        bar.enable_steady_tick(TICK);
        Self { bar, state }
    }

    /// The sink of the run's job (`None` when the bar is hidden).
    pub fn sink(&self) -> Option<ProgressSink> {
        if self.bar.is_hidden() {
            return None;
        }
        let state = self.state.clone();
        Some(ProgressSink::new(move |event| {
            let now = Instant::now();
            state
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .apply(event, now);
        }))
    }

    /// Clears the bar (before the run's summary).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{StopReason, progress::PassReport, stages::PipelineSystems};

    fn info(id: u32, lpt: usize, pixels: usize) -> ComponentInfo {
        ComponentInfo {
            id,
            lpt,
            lpt_name: ["direct", "caustic"][lpt].into(),
            pixels,
        }
    }

    fn plan(incremental: bool, time_limit: Option<f64>, spp: Option<u32>) -> Plan {
        Plan {
            incremental,
            time_limit,
            limit_flag: "--time",
            spp,
            light_trace: false,
        }
    }

    fn at(t0: Instant, seconds: f64) -> Instant {
        t0 + Duration::from_secs_f64(seconds)
    }

    fn pass(pass: u32, spp: u32, elapsed: f64) -> ProgressEvent {
        ProgressEvent::Pass(PassReport {
            pass,
            spp,
            elapsed: Duration::from_secs_f64(elapsed),
            excluded: Duration::ZERO,
            stop: None,
        })
    }

    /// Component `info` starts as step `step`.
    fn starts(step: u32, info: ComponentInfo) -> ProgressEvent {
        ProgressEvent::Component { step, info }
    }

    fn path_traced(id: u32, seconds: f64) -> ProgressEvent {
        ProgressEvent::Rendered {
            id,
            seconds,
            light_seconds: 0.0,
            light_traced: false,
        }
    }

    fn done(id: u32, lpt: usize, pixels: usize, seconds: f64, light: Option<f64>) -> Done {
        Done {
            id,
            lpt,
            pixels,
            seconds,
            light_seconds: light.unwrap_or(0.0),
            light_traced: light.is_some(),
        }
    }

    #[test]
    fn durations_and_bars() {
        assert_eq!(duration_text(4.25), "4.2 s");
        assert_eq!(duration_text(-1.0), "0.0 s");
        assert_eq!(duration_text(185.4), "3m 05s");
        assert_eq!(duration_text(3725.0), "1h 02m");
        assert_eq!(bar(0.0), "░".repeat(BAR_WIDTH));
        assert_eq!(bar(0.5), format!("{}{}", "█".repeat(12), "░".repeat(12)));
        assert_eq!(bar(7.0), "█".repeat(BAR_WIDTH));
    }

    /// Both types rendered at 0.01 s/px (so the prior changes nothing): 100 px take 1 s, 50 px
    /// 0.5 s; what the one rendering spent is taken off its estimate; the cap bounds each
    /// component, the overhead adds to each, the limit bounds the whole.
    #[test]
    fn the_eta_is_the_remaining_components_at_their_types_rate() {
        let done = [done(0, 0, 100, 1.0, None), done(1, 1, 10, 0.1, None)];
        let (a, b) = (info(2, 0, 100), info(3, 1, 50));
        let close = |e: Option<Eta>, want: f64| {
            let e = e.unwrap();
            assert!((e.seconds - want).abs() < 1e-9, "{e:?} vs {want}");
            assert_eq!(e.limit, None);
        };
        close(eta(&done, None, &[&a, &b], (30.0, 0.0), None), 1.5);
        // The one rendering, 0.4 s into its expected 1 s.
        close(eta(&done, Some((&a, 0.4)), &[&b], (30.0, 0.0), None), 1.1);
        // Overrunning its estimate adds nothing more.
        close(eta(&done, Some((&a, 9.0)), &[&b], (30.0, 0.0), None), 0.5);
        // At most the cap each; the overhead on top of each.
        close(eta(&done, None, &[&a, &b], (0.3, 0.0), None), 0.6);
        close(eta(&done, None, &[&a, &b], (30.0, 0.5), None), 2.5);
        // The limit first.
        assert_eq!(
            eta(&done, None, &[&a, &b], (30.0, 0.0), Some((1.2, "--time"))),
            Some(Eta {
                seconds: 1.2,
                limit: Some("--time")
            })
        );
        // Nothing rendered yet: nothing known, unless a limit.
        assert_eq!(eta(&[], None, &[&a], (30.0, 0.0), None), None);
        assert_eq!(eta(&[], Some((&a, 1.0)), &[], (30.0, 0.0), None), None);
        assert_eq!(
            eta(&[], None, &[&a], (30.0, 0.0), Some((9.0, "--budget"))),
            Some(Eta {
                seconds: 9.0,
                limit: Some("--budget")
            })
        );
    }

    /// Type 0: 768 px in 0.768 s; type 1: 256 px in 2.816 s; the run: 3.584 s / 1024 px =
    /// 0.0035 s/px, worth 256 px in each type's rate: type 1 (2.816 + 0.896) / 512 = 0.00725
    /// s/px, type 0 (0.768 + 0.896) / 1024 = 0.001625, an unseen type the run's 0.0035.
    #[test]
    fn a_types_rate_is_drawn_towards_the_runs() {
        assert_eq!(PRIOR_PIXELS, 256.0);
        let done = [done(0, 0, 768, 0.768, None), done(1, 1, 256, 2.816, None)];
        let one = |c: ComponentInfo| eta(&done, None, &[&c], (30.0, 0.0), None).unwrap().seconds;
        let mut unseen = info(4, 0, 1000);
        unseen.lpt = 7;
        for (c, want) in [
            (info(2, 1, 1000), 7.25),
            (info(3, 0, 1000), 1.625),
            (unseen, 3.5),
        ] {
            let got = one(c.clone());
            assert!((got - want).abs() < 1e-9, "{c:?}: {got} vs {want}");
        }
    }

    /// The first light-traced component traces the batches the later ones share: its light
    /// seconds are not expected again; the later ones' mean is, for the light-traced types.
    #[test]
    fn shared_light_tracing_is_expected_once() {
        // Path tracing at 0.01 s/px everywhere; type 1 light traced, the first in 8 s.
        let mut d = vec![done(0, 0, 100, 1.0, None), done(1, 1, 1, 8.01, Some(8.0))];
        let (a, b) = (info(2, 0, 100), info(3, 1, 500));
        let total = |d: &[Done]| eta(d, None, &[&a, &b], (30.0, 0.0), None).unwrap().seconds;
        // No later light-traced component yet: its light part 0.
        assert!((total(&d) - 6.0).abs() < 1e-9, "{}", total(&d));
        // Two more, of 0.2 and 0.4 s light tracing: b's light part is 0.3 s.
        d.push(done(4, 1, 10, 0.3, Some(0.2)));
        d.push(done(5, 1, 10, 0.5, Some(0.4)));
        assert!((total(&d) - 6.3).abs() < 1e-9, "{}", total(&d));
    }

    /// The time between components, less their own: from the first one's start to the last
    /// one's end.
    #[test]
    fn the_overhead_is_the_time_outside_the_components() {
        let t0 = Instant::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        let mut s = State::default();
        s.apply(&ProgressEvent::Clock { started: t0 }, t0);
        s.apply(
            &ProgressEvent::Formed {
                components: vec![info(0, 0, 10), info(1, 0, 10), info(2, 0, 10)],
                cap_seconds: 30.0,
            },
            t0,
        );
        assert_eq!(s.overhead(), 0.0);
        for (id, start, seconds) in [(0u32, 1.0, 0.5), (1, 2.0, 1.0)] {
            s.apply(&starts(id + 1, info(id, 0, 10)), at(start));
            s.apply(&path_traced(id, seconds), at(start + seconds + 0.25));
        }
        // 1 s → 3.25 s, 1.5 s of it the components': 0.375 s each.
        assert!((s.overhead() - 0.375).abs() < 1e-9, "{}", s.overhead());
        // The same component reported twice counts once.
        s.apply(&path_traced(1, 1.0), at(3.5));
        assert_eq!(s.snapshot(&plan(true, None, None), at(3.5)).done, 2);
    }

    #[test]
    fn the_pt_eta_is_the_samples_left_at_the_rate_so_far() {
        assert_eq!(pt_eta(0, Some(64), 1.0, None), None);
        let e = pt_eta(16, Some(64), 2.0, None).unwrap();
        assert_eq!(e.seconds, 6.0);
        assert_eq!(e.limit, None);
        let e = pt_eta(16, Some(64), 2.0, Some((3.0, "--time"))).unwrap();
        assert_eq!(
            e,
            Eta {
                seconds: 3.0,
                limit: Some("--time")
            }
        );
        // A reference by time: only the limit.
        assert_eq!(
            pt_eta(16, None, 2.0, Some((8.0, "--time"))),
            Some(Eta {
                seconds: 8.0,
                limit: Some("--time")
            })
        );
    }

    /// The lines of an incremental run without a time limit, from the analysis to the end.
    #[test]
    fn an_incremental_line_counts_components_and_names_the_one_rendering() {
        let p = plan(true, None, None);
        let t0 = Instant::now();
        let mut s = State::default();
        assert_eq!(line(&p, &s.snapshot(&p, t0)), "preparing the scene");
        s.apply(&ProgressEvent::Clock { started: t0 }, t0);
        s.apply(&ProgressEvent::Stage(PipelineSystems::MeanShift), t0);
        assert_eq!(
            line(&p, &s.snapshot(&p, at(t0, 1.5))),
            "analysis: segmenting (mean shift) · 1.5 s"
        );
        s.apply(
            &ProgressEvent::Formed {
                components: vec![info(0, 0, 100), info(1, 1, 10), info(2, 0, 300)],
                cap_seconds: 30.0,
            },
            t0,
        );
        s.apply(&ProgressEvent::Stage(PipelineSystems::Approximate), t0);
        assert_eq!(
            line(&p, &s.snapshot(&p, at(t0, 2.0))),
            format!(
                "{} components 0/3 · approximating the components · 2.0 s",
                bar(0.0)
            )
        );
        s.apply(&starts(1, info(1, 1, 10)), t0);
        s.apply(&path_traced(1, 1.0), t0);
        s.apply(&pass(1, 8, 3.0), t0);
        s.apply(&starts(2, info(2, 0, 300)), t0 + Duration::from_secs(3));
        // No component of type 0 rendered yet: components 0 and 2 at the mean rate, 1 s /
        // 10 px, 10 + 30 s (the cap); 2 s later, 2 s of component 2 are spent.
        let snap = s.snapshot(&p, at(t0, 3.0));
        assert_eq!(snap.done, 1);
        assert_eq!(
            line(&p, &snap),
            format!(
                "{} components 1/3 · component 2: #2 direct, 300 px · 3.0 s · ETA 40.0 s",
                bar(1.0 / 3.0)
            )
        );
        assert_eq!(
            s.snapshot(&p, at(t0, 5.0)).eta,
            Some(Eta::capped(38.0, None))
        );
    }

    /// With `--time` the bar is in seconds, the ETA at most what is left of it.
    #[test]
    fn a_time_limited_line_has_a_bar_in_seconds() {
        let p = plan(true, Some(60.0), None);
        let t0 = Instant::now();
        let mut s = State::default();
        s.apply(&ProgressEvent::Clock { started: t0 }, t0);
        s.apply(&ProgressEvent::Stage(PipelineSystems::ShootPhotons), t0);
        assert_eq!(
            line(&p, &s.snapshot(&p, at(t0, 15.0))),
            format!(
                "{} 15.0/60 s · analysis: shooting photons · ETA 45.0 s (--time)",
                bar(0.25)
            )
        );
        s.apply(
            &ProgressEvent::Formed {
                components: vec![info(0, 0, 100), info(1, 0, 100)],
                cap_seconds: 30.0,
            },
            t0,
        );
        s.apply(&starts(1, info(0, 0, 100)), t0);
        s.apply(&path_traced(0, 2.0), t0);
        s.apply(&pass(1, 8, 20.0), t0);
        // One more component of 100 px at 0.02 s/px: 2 s, sooner than the 40 s left.
        assert_eq!(
            line(&p, &s.snapshot(&p, at(t0, 20.0))),
            format!("{} 20.0/60 s · components 1/2 · ETA 2.0 s", bar(1.0 / 3.0))
        );
        // pt by time (a reference): the spp without a target, never N/1073741824.
        let p = plan(false, Some(10.0), None);
        let mut s = State::default();
        s.apply(&ProgressEvent::Clock { started: t0 }, t0);
        s.apply(&pass(3, 12, 2.5), t0);
        assert_eq!(
            line(&p, &s.snapshot(&p, at(t0, 2.5))),
            format!("{} 2.5/10 s · 12 spp · ETA 7.5 s (--time)", bar(0.25))
        );
    }

    #[test]
    fn a_pt_line_counts_samples_per_pixel_and_freezes_at_the_stop() {
        let p = plan(false, None, Some(64));
        let t0 = Instant::now();
        let mut s = State::default();
        s.apply(&ProgressEvent::Clock { started: t0 }, t0);
        s.apply(&pass(4, 16, 2.0), t0);
        assert_eq!(
            line(&p, &s.snapshot(&p, at(t0, 2.0))),
            format!("{} 16/64 spp · 2.0 s · ETA 6.0 s", bar(0.25))
        );
        let ProgressEvent::Pass(mut last) = pass(9, 64, 8.0) else {
            unreachable!()
        };
        last.stop = Some(StopReason::SampleCount);
        s.apply(&ProgressEvent::Pass(last), t0);
        // Frozen at the stop, whatever the clock says now.
        assert_eq!(s.elapsed(t0 + Duration::from_secs(100)), Some(8.0));
        assert_eq!(
            line(&p, &s.snapshot(&p, at(t0, 1.5))),
            format!(
                "{} 64/64 spp · finishing: the final image (1.5 s) · 8.0 s",
                bar(1.0)
            )
        );
    }
}
