//! Flags a run ignores: given on the command line to a method or mode in which they have no
//! effect (`--spp` with an incremental method, `--k` with `pt`, a mean-shift flag with
//! `--segment pyramid` …). Each is a warning that names the flag and what it is a setting of;
//! the run goes on. Every flag of `render`, `estimate`, `segment`, `reference` and `bench
//! photons` is either in a command's table here or in its list of flags that always count —
//! the tests fail on a flag in neither.

use clap::{ArgMatches, parser::ValueSource};

use super::{
    BenchCommand, Cli, Command, EstimateKind, ReferenceArgs, RenderArgs, SegmentArgs, SegmentKind,
};
use crate::model::{Method, PresetKind};

/// Where a flag has an effect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// `--method pt`.
    Pt,
    /// `--method pt` writing intermediates (not `--no-intermediates`).
    PtIntermediates,
    /// The incremental methods (`om`, `vb`, `vc`, each with or without `+ab`).
    Incremental,
    /// The `+ab` presets (the adaptive grid estimate).
    Adaptive,
    /// A photon segmentation: `vb` and `vc` in `render`; `estimate` and `segment` always.
    Segmentation,
    /// The photon segmentation by mean shift (`--segment meanshift`).
    MeanShift,
    /// `--segment pyramid`.
    Pyramid,
    /// `--segment edges` (or `--edges`).
    Edges,
    /// `--estimate adaptive` (`estimate`, `bench photons`).
    AdaptiveEstimate,
    /// A reference with its light-traced part (not `--no-light-trace`).
    LightTracing,
    /// A reference with its photon gather (not `--no-gather`).
    Gathering,
    /// A reference that renders (not `--masks-of` or `--combine`).
    Rendering,
}

/// What a run is, as far as the scopes ask.
#[derive(Clone, Copy, Debug)]
pub struct Run {
    /// `render`'s method; `None` outside `render`.
    pub method: Option<Method>,
    pub intermediates: bool,
    /// Whether the run segments the estimate (or an image), and with what.
    pub segments: bool,
    pub segmenter: SegmentKind,
    pub adaptive_estimate: bool,
    pub light_tracing: bool,
    pub gathering: bool,
    pub renders: bool,
}

impl Default for Run {
    fn default() -> Self {
        Self {
            method: None,
            intermediates: true,
            segments: false,
            segmenter: SegmentKind::Meanshift,
            adaptive_estimate: false,
            light_tracing: true,
            gathering: true,
            renders: true,
        }
    }
}

fn segmenter(s: &SegmentArgs) -> SegmentKind {
    if s.edges {
        SegmentKind::Edges
    } else {
        s.method
    }
}

fn segment_name(k: SegmentKind) -> &'static str {
    match k {
        SegmentKind::Meanshift => "meanshift",
        SegmentKind::Pyramid => "pyramid",
        SegmentKind::Edges => "edges",
    }
}

impl Run {
    pub fn render(a: &RenderArgs) -> Self {
        Self {
            method: Some(a.method),
            intermediates: !a.no_intermediates,
            segments: matches!(
                a.method,
                Method::Incremental(p) if p.kind != PresetKind::Om
            ),
            segmenter: segmenter(&a.segment),
            ..Self::default()
        }
    }

    pub fn reference(a: &ReferenceArgs) -> Self {
        Self {
            light_tracing: !a.no_light_trace,
            gathering: !a.no_gather,
            renders: a.masks_of.is_none() && a.combine.is_empty(),
            ..Self::default()
        }
    }

    /// Why a flag of `scope` has no effect in this run (`None`: it has).
    pub fn ignores(&self, scope: Scope) -> Option<String> {
        let method = self.method.map(Method::name).unwrap_or_default();
        let pt = matches!(self.method, Some(Method::Pt));
        let not_pt = || {
            Some(format!(
                "with --method {method}: it is a setting of --method pt"
            ))
        };
        let pt_only = || {
            Some(
                "with --method pt: it is a setting of the incremental methods (om, vb, vc)"
                    .to_string(),
            )
        };
        match scope {
            Scope::Pt if !pt => not_pt(),
            Scope::PtIntermediates if !pt => not_pt(),
            Scope::PtIntermediates if !self.intermediates => {
                Some("with --no-intermediates".to_string())
            }
            Scope::Incremental if pt => pt_only(),
            Scope::Adaptive if pt => pt_only(),
            Scope::Adaptive => match self.method {
                Some(Method::Incremental(p)) if !p.adaptive => Some(format!(
                    "with --method {method}: it sets the adaptive grid of the +ab presets"
                )),
                _ => None,
            },
            Scope::Segmentation | Scope::MeanShift | Scope::Pyramid | Scope::Edges
                if !self.segments =>
            {
                Some(if pt {
                    "with --method pt: it sets the photon segmentation of vb and vc".to_string()
                } else {
                    format!(
                        "with --method {method}: om's components and approximation are geometric, it segments no photons"
                    )
                })
            }
            Scope::MeanShift if self.segmenter != SegmentKind::Meanshift => Some(format!(
                "with --segment {}: it is a mean-shift setting",
                segment_name(self.segmenter)
            )),
            Scope::Pyramid if self.segmenter != SegmentKind::Pyramid => Some(format!(
                "with --segment {}: it is a setting of --segment pyramid",
                segment_name(self.segmenter)
            )),
            Scope::Edges if self.segmenter != SegmentKind::Edges => Some(format!(
                "with --segment {}: it is a setting of --segment edges",
                segment_name(self.segmenter)
            )),
            Scope::AdaptiveEstimate if !self.adaptive_estimate => {
                Some("with --estimate full: it is a setting of --estimate adaptive".to_string())
            }
            Scope::LightTracing if !self.light_tracing => Some("with --no-light-trace".to_string()),
            Scope::Gathering if !self.gathering => Some("with --no-gather".to_string()),
            Scope::Rendering if !self.renders => {
                Some("with --masks-of or --combine, which render nothing".to_string())
            }
            _ => None,
        }
    }
}

use Scope::*;

/// Flags (clap ids) and the scopes they count in: ignored unless every scope holds.
pub type Table = &'static [(&'static str, &'static [Scope])];

/// The segmenter's flags (`SegmentArgs`), in every command that has them.
pub const SEGMENT: Table = &[
    ("segment", &[Segmentation]),
    ("edges", &[Segmentation]),
    ("preset", &[MeanShift]),
    ("bandwidth", &[MeanShift]),
    ("hs", &[MeanShift]),
    ("hr", &[MeanShift]),
    ("no_near_zero", &[MeanShift]),
    ("near_zero", &[MeanShift]),
    ("no_adaptive_size", &[MeanShift]),
    ("thesis_pruning", &[MeanShift]),
    ("means_fusion", &[MeanShift]),
    ("boundary_refinement", &[MeanShift]),
    ("no_strip_dissolve", &[MeanShift]),
    ("no_neck_split", &[MeanShift]),
    ("no_flat_levels", &[MeanShift]),
    ("no_strip_sides", &[MeanShift]),
    ("no_rounding", &[MeanShift]),
    ("rounding_radius", &[MeanShift]),
    ("no_geometry", &[MeanShift]),
    ("threshold", &[Pyramid]),
    ("sensitivity", &[Edges]),
];

/// `render`'s flags that count in some runs only (besides [`SEGMENT`]).
pub const RENDER: Table = &[
    ("spp", &[Pt]),
    ("every", &[PtIntermediates]),
    ("priority", &[Incremental]),
    ("fraction", &[Incremental]),
    ("min_spp", &[Incremental]),
    ("max_spp", &[Incremental]),
    ("max_seconds", &[Incremental]),
    ("display_nits", &[Incremental]),
    ("per_pixel_variance", &[Incremental]),
    ("blur", &[Incremental]),
    ("budget", &[Incremental]),
    ("overlap", &[Adaptive]),
    ("approximation", &[Incremental]),
    ("caustics", &[Incremental]),
    ("light_batch", &[Incremental]),
    ("photons", &[Incremental]),
    ("k", &[Incremental]),
    ("radius", &[Incremental]),
];

/// The flags of the argument groups several commands flatten in, which count in every run of
/// them: [`super::SceneArgs`], [`super::PhotonArgs`], [`super::LptArgs`],
/// [`super::DisplayArgs`].
pub const SCENE_ARGS: &[&str] = &["scene", "resolution", "threads"];
pub const PHOTON_ARGS: &[&str] = &["photons", "k", "radius"];
pub const LPT_ARGS: &[&str] = &["lpt", "lpt_file"];
pub const DISPLAY_ARGS: &[&str] = &["exposure", "tone_map"];

/// A command's flags that count in every run, by group.
pub type Always = &'static [&'static [&'static str]];

/// `render`'s flags that count in every run.
pub const RENDER_ALWAYS: Always = &[
    SCENE_ARGS,
    LPT_ARGS,
    DISPLAY_ARGS,
    &[
        "method",
        "time",
        "seed",
        "max_depth",
        "no_intermediates",
        "output",
        "stats",
        "stats_json",
        "trace_chrome",
        "tev",
        "reference",
        "aov",
    ],
];

/// `estimate`'s flags that count in some runs only (besides [`SEGMENT`]).
pub const ESTIMATE: Table = &[
    ("overlap", &[AdaptiveEstimate]),
    ("overlap_form", &[AdaptiveEstimate]),
    ("euclidean", &[AdaptiveEstimate]),
];

pub const ESTIMATE_ALWAYS: Always = &[
    SCENE_ARGS,
    PHOTON_ARGS,
    LPT_ARGS,
    &["estimate", "seed", "output", "stats", "stats_json"],
];

pub const SEGMENT_COMMAND_ALWAYS: Always = &[&[
    "image", "channels", "geometry", "truth", "output", "threads",
]];

/// `reference`'s flags that count in some runs only.
pub const REFERENCE: Table = &[
    ("max_depth", &[Rendering]),
    ("seed", &[Rendering]),
    ("aov", &[Rendering]),
    ("lpt", &[Rendering]),
    ("lpt_file", &[Rendering]),
    ("no_light_trace", &[Rendering]),
    ("light_particles", &[Rendering, LightTracing]),
    ("light_batches", &[Rendering, LightTracing]),
    ("gather_photons", &[Rendering, LightTracing, Gathering]),
    ("gather_iterations", &[Rendering, LightTracing, Gathering]),
    ("no_gather", &[Rendering, LightTracing]),
];

pub const REFERENCE_ALWAYS: Always = &[
    SCENE_ARGS,
    DISPLAY_ARGS,
    &["spp", "time", "output", "masks_of", "combine"],
];

/// `bench photons`' flags that count in some runs only.
pub const BENCH_PHOTONS: Table = &[("overlap", &[AdaptiveEstimate])];

pub const BENCH_PHOTONS_ALWAYS: Always = &[SCENE_ARGS, PHOTON_ARGS, &["estimate", "repeats"]];

/// The flag's name on the command line (clap's derive spells field `min_spp` `--min-spp`).
pub fn flag(id: &str) -> String {
    format!("--{}", id.replace('_', "-"))
}

/// Whether the user gave `id` (not its default).
fn given(m: &ArgMatches, id: &str) -> bool {
    m.value_source(id) == Some(ValueSource::CommandLine)
}

/// One warning per flag of `tables` given in `m` that `run` ignores.
pub fn check(m: &ArgMatches, tables: &[Table], run: &Run) -> Vec<String> {
    tables
        .iter()
        .flat_map(|t| t.iter())
        .filter(|(id, _)| given(m, id))
        .filter_map(|(id, scopes)| {
            scopes
                .iter()
                .find_map(|&s| run.ignores(s))
                .map(|why| format!("{} has no effect {why}; it is ignored", flag(id)))
        })
        .collect()
}

/// The warnings of the command line `m` parsed into `cli`.
pub fn warnings(cli: &Cli, m: &ArgMatches) -> Vec<String> {
    let Some((_, sub)) = m.subcommand() else {
        return Vec::new();
    };
    match &cli.command {
        Command::Render(a) => check(sub, &[RENDER, SEGMENT], &Run::render(a)),
        Command::Estimate(a) => check(
            sub,
            &[ESTIMATE, SEGMENT],
            &Run {
                segments: true,
                segmenter: segmenter(&a.segment),
                adaptive_estimate: a.estimate == EstimateKind::Adaptive,
                ..Run::default()
            },
        ),
        Command::Segment(a) => check(
            sub,
            &[SEGMENT],
            &Run {
                segments: true,
                segmenter: segmenter(&a.segment),
                ..Run::default()
            },
        ),
        Command::Reference(a) => check(sub, &[REFERENCE], &Run::reference(a)),
        Command::Bench {
            what: BenchCommand::Photons { estimate, .. },
        } => match sub.subcommand() {
            Some((_, photons)) => check(
                photons,
                &[BENCH_PHOTONS],
                &Run {
                    adaptive_estimate: *estimate == EstimateKind::Adaptive,
                    ..Run::default()
                },
            ),
            None => Vec::new(),
        },
        _ => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use clap::{CommandFactory, FromArgMatches};

    use super::*;

    fn parse(args: &[&str]) -> (Cli, ArgMatches) {
        let m = Cli::command()
            .try_get_matches_from(std::iter::once("glimpse").chain(args.iter().copied()))
            .unwrap_or_else(|e| panic!("{args:?}: {e}"));
        (Cli::from_arg_matches(&m).unwrap(), m)
    }

    fn warned(args: &[&str]) -> Vec<String> {
        let (cli, m) = parse(args);
        warnings(&cli, &m)
    }

    /// The subcommand `path` of glimpse's command (e.g. `["bench", "photons"]`).
    fn subcommand(path: &[&str]) -> clap::Command {
        let mut c = Cli::command();
        for p in path {
            c = c.find_subcommand(p).unwrap().clone();
        }
        c
    }

    /// Every flag of each checked command is in its table or its always list, spelt as clap
    /// spells it, and in no more than one of them: a new flag fails here until it is
    /// classified.
    #[test]
    fn every_flag_is_classified() {
        let commands: [(&[&str], Vec<Table>, Always); 5] = [
            (&["render"], vec![RENDER, SEGMENT], RENDER_ALWAYS),
            (&["estimate"], vec![ESTIMATE, SEGMENT], ESTIMATE_ALWAYS),
            (&["segment"], vec![SEGMENT], SEGMENT_COMMAND_ALWAYS),
            (&["reference"], vec![REFERENCE], REFERENCE_ALWAYS),
            (
                &["bench", "photons"],
                vec![BENCH_PHOTONS],
                BENCH_PHOTONS_ALWAYS,
            ),
        ];
        for (path, tables, always) in commands {
            let always: Vec<&str> = always.iter().flat_map(|g| g.iter().copied()).collect();
            let cmd = subcommand(path);
            let scoped: Vec<&str> = tables.iter().flat_map(|t| t.iter().map(|e| e.0)).collect();
            let ids: Vec<String> = cmd
                .get_arguments()
                .map(|a| a.get_id().to_string())
                .filter(|id| !matches!(id.as_str(), "help" | "version" | "verbose" | "quiet"))
                .collect();
            for id in &ids {
                let n = scoped.iter().filter(|s| *s == id).count()
                    + always.iter().filter(|s| *s == id).count();
                assert_eq!(n, 1, "{path:?}: flag {id} is classified {n} times");
            }
            for id in scoped.iter().chain(&always) {
                assert!(ids.contains(&id.to_string()), "{path:?}: no flag {id}");
            }
            for id in &scoped {
                let arg = cmd.get_arguments().find(|a| a.get_id() == id).unwrap();
                assert_eq!(
                    arg.get_long().map(|l| format!("--{l}")),
                    Some(flag(id)),
                    "{path:?}: {id}"
                );
            }
        }
    }

    /// A value clap accepts for `id` (the warning check reads no values).
    fn value_of(cmd: &clap::Command, id: &str) -> Option<String> {
        let arg = cmd.get_arguments().find(|a| a.get_id() == id).unwrap();
        if !arg.get_action().takes_values() {
            return None;
        }
        Some(
            arg.get_possible_values()
                .first()
                .map_or("1".to_string(), |v| v.get_name().to_string()),
        )
    }

    /// Per flag of `render`: given where it has no effect it is warned about by name, once;
    /// given where it has one, not.
    #[test]
    fn each_render_flag_warns_exactly_where_it_is_ignored() {
        let cmd = subcommand(&["render"]);
        // (method, extra flags) runs; every scope is ignored by at least one and honoured by
        // another.
        let runs: &[&[&str]] = &[
            &["--method", "pt"],
            &["--method", "pt", "--no-intermediates"],
            &["--method", "om"],
            &["--method", "vb+ab"],
            &["--method", "vc"],
            &["--method", "vc+ab", "--segment", "pyramid"],
            &["--method", "vc+ab", "--segment", "edges"],
            &["--method", "vc+ab", "--edges"],
        ];
        for (id, scopes) in RENDER.iter().chain(SEGMENT) {
            let (mut ignored, mut honoured) = (0, 0);
            for run in runs {
                // A run's own flags are not under test: skip the flag itself and those it
                // conflicts with.
                if run.iter().any(|r| *r == flag(id))
                    || (*id == "segment" && run.contains(&"--edges"))
                    || (*id == "edges" && run.contains(&"--segment"))
                {
                    continue;
                }
                let mut args: Vec<String> = ["render"]
                    .iter()
                    .chain(*run)
                    .map(|s| s.to_string())
                    .collect();
                args.push(flag(id));
                if let Some(v) = value_of(&cmd, id) {
                    args.push(v);
                }
                let args: Vec<&str> = args.iter().map(String::as_str).collect();
                let (cli, m) = parse(&args);
                let Command::Render(a) = &cli.command else {
                    unreachable!()
                };
                let expected = scopes.iter().any(|&s| Run::render(a).ignores(s).is_some());
                let w = warnings(&cli, &m);
                let named: Vec<_> = w
                    .iter()
                    .filter(|w| w.starts_with(&format!("{} has no effect", flag(id))))
                    .collect();
                if expected {
                    ignored += 1;
                    assert_eq!(named.len(), 1, "{args:?}: {w:?}");
                    assert_eq!(w.len(), 1, "{args:?}: only the flag is warned about: {w:?}");
                } else {
                    honoured += 1;
                    assert!(w.is_empty(), "{args:?}: {w:?}");
                }
            }
            assert!(
                ignored > 0 && honoured > 0,
                "{id}: ignored {ignored}, honoured {honoured}"
            );
        }
    }

    #[test]
    fn the_warnings_say_what_the_flag_is_a_setting_of() {
        assert_eq!(
            warned(&["render", "--method", "vc+ab", "--spp", "64"]),
            [
                "--spp has no effect with --method vc+ab: it is a setting of --method pt; it is ignored"
            ]
        );
        assert_eq!(
            warned(&["render", "--method", "pt", "--k", "20", "--hr", "0.1"]),
            [
                "--k has no effect with --method pt: it is a setting of the incremental methods (om, vb, vc); it is ignored",
                "--hr has no effect with --method pt: it sets the photon segmentation of vb and vc; it is ignored",
            ]
        );
        assert_eq!(
            warned(&["render", "--method", "om", "--preset", "robust"]),
            [
                "--preset has no effect with --method om: om's components and approximation are geometric, it segments no photons; it is ignored"
            ]
        );
        // Defaults are never warned about, nor flags that count.
        assert!(warned(&["render"]).is_empty());
        assert!(warned(&["render", "--method", "pt", "--spp", "4", "--every", "1"]).is_empty());
        assert!(warned(&["render", "--hr", "0.05", "--overlap", "0.6", "--k", "30"]).is_empty());
    }

    #[test]
    fn estimate_segment_reference_and_bench_flags_warn_where_ignored() {
        assert_eq!(
            warned(&["estimate", "--overlap", "0.6"]),
            [
                "--overlap has no effect with --estimate full: it is a setting of --estimate adaptive; it is ignored"
            ]
        );
        assert!(warned(&["estimate", "--estimate", "adaptive", "--overlap", "0.6"]).is_empty());
        assert_eq!(
            warned(&[
                "segment",
                "x.exr",
                "--segment",
                "pyramid",
                "--hs",
                "3",
                "--sensitivity",
                "0.2"
            ]),
            [
                "--hs has no effect with --segment pyramid: it is a mean-shift setting; it is ignored",
                "--sensitivity has no effect with --segment pyramid: it is a setting of --segment edges; it is ignored",
            ]
        );
        assert!(
            warned(&[
                "segment",
                "x.exr",
                "--segment",
                "pyramid",
                "--threshold",
                "0.02"
            ])
            .is_empty()
        );
        assert_eq!(
            warned(&["reference", "--no-light-trace", "--light-particles", "1000"]),
            ["--light-particles has no effect with --no-light-trace; it is ignored"]
        );
        assert_eq!(
            warned(&["reference", "--masks-of", "r.exr", "--seed", "3"]),
            [
                "--seed has no effect with --masks-of or --combine, which render nothing; it is ignored"
            ]
        );
        assert!(warned(&["reference", "--light-particles", "1000", "--seed", "3"]).is_empty());
        assert_eq!(
            warned(&["bench", "photons", "--overlap", "0.5"]),
            [
                "--overlap has no effect with --estimate full: it is a setting of --estimate adaptive; it is ignored"
            ]
        );
        assert!(
            warned(&[
                "bench",
                "photons",
                "--estimate",
                "adaptive",
                "--overlap",
                "0.5"
            ])
            .is_empty()
        );
    }
}
