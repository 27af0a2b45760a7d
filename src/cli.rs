//! Command-line interface: argument types, parsed in one place.
//!
//! The doc comments of the arguments are their `--help` text, which clap prints as written:
//! placeholders such as `<scene>` stay plain text there, so rustdoc's HTML check is off here.
#![allow(rustdoc::invalid_html_tags, rustdoc::broken_intra_doc_links)]

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::model::Method;

pub mod ignored;

/// glimpse — an incremental physically based renderer.
///
/// After a short analysis glimpse shows a complete, noise-free approximation of the image, then
/// renders its components in priority order. `--method pt` is the reference progressive path
/// tracer every result is measured against.
#[derive(Parser, Debug)]
#[command(name = "glimpse", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// More log output (repeat for more: -v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true, help_heading = "Global")]
    pub verbose: u8,
    /// No progress bar and no summary; warnings and errors only.
    #[arg(short, long, global = true, help_heading = "Global")]
    pub quiet: bool,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a scene.
    Render(RenderArgs),
    /// Render a converged path-traced reference to compare runs with (`render --reference`).
    ///
    /// A `--method pt` render without intermediates. Its header holds `referenceSpp`,
    /// `referenceSeconds`, `referenceSeed` and `referenceStdErr`: the mean over pixels of the
    /// standard error of the pixel's mean luminance relative to that luminance (floored at
    /// 0.01); it falls as 1/√spp.
    Reference(ReferenceArgs),
    /// Charts (SVG and PNG): error against time, per-system times, sweeps.
    Chart {
        #[command(subcommand)]
        what: ChartCommand,
    },
    /// One self-contained HTML page (and optionally Markdown) of the runs in DIR: per scene the
    /// error-against-time chart, the contact sheets, the accuracy and per-system preprocessing
    /// tables, the step-0 approximations and the D/k sweeps.
    ///
    /// DIR is the layout `benches/results/run.sh` writes (runs/<scene>/<method>/<method>.csv,
    /// pre/run<N>/<scene>.<method>.json, approx/<scene>/*.csv, sweep/*.csv) or a directory of
    /// `glimpse render` outputs (<stem>.csv, <stem>.sheet.png, --stats-json *.json; the scene
    /// is the directory's name, the method each log's stem).
    Report(ReportArgs),
    /// Describe a scene: objects, lights, camera, bounds; without a scene, list the bundled
    /// scenes.
    Info {
        /// A glTF file, or the name of a bundled scene (e.g. glass-egg).
        scene: Option<String>,
    },
    /// Run the analysis alone: photons, the per-pixel light path type estimate, the geometric
    /// and the per-type photon segmentations; writes estimate.exr (layers estimate.<type>.R/G/B),
    /// false-colour PNGs per type, segments.png and segments.<type>.png.
    Estimate(EstimateArgs),
    /// Error of an image against a reference: relMSE and HDR-FLIP (means over the image).
    Compare {
        /// The image to judge (EXR, RGB).
        test: PathBuf,
        /// The reference (EXR, RGB; e.g. a long `--method pt` render).
        reference: PathBuf,
        /// Also write the per-pixel HDR-FLIP error as a PNG in the magma colour map of FLIP's own
        /// error maps (black 0 → purple → orange → pale yellow 1) to see where the images differ.
        #[arg(long, value_name = "OUT.png")]
        map: Option<PathBuf>,
    },
    /// Segment an EXR image (any channels) with mean shift, the rectangular pyramid or edge
    /// detection; prints the region count and timings, writes a false-colour PNG and the labels.
    Segment(SegmentCommandArgs),
    /// Benchmarks: ray and path-tracing throughput, photon shooting and the estimate, the
    /// estimate's accuracy, the point-light reference against its sphere-light limit, and the
    /// segmentation benchmarks' synthetic images.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

/// `glimpse report`.
#[derive(Args, Debug, Clone)]
pub struct ReportArgs {
    /// Directories of runs.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// The HTML page (images, charts and styles inline) [default: DIR/report.html of the first
    /// DIR].
    #[arg(short, long, value_name = "OUT.html")]
    pub output: Option<PathBuf>,
    /// Also write the report as Markdown, its images as PNG files in --md-images. If the file
    /// exists and has the markers `<!-- BEGIN glimpse report … -->` … `<!-- END glimpse report
    /// -->`, only the text between them is replaced.
    #[arg(long, value_name = "OUT.md")]
    pub markdown: Option<PathBuf>,
    /// The Markdown's image directory, relative to the Markdown file [default: <md stem>_files].
    #[arg(long, value_name = "DIR")]
    pub md_images: Option<PathBuf>,
    /// Title of the page.
    #[arg(long, default_value = "glimpse report")]
    pub title: String,
    /// FLIP targets of the accuracy table's "time to reach FLIP ≤ x" columns.
    #[arg(long, value_delimiter = ',', default_value = "0.1")]
    pub flip: Vec<f64>,
}

#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// A glTF 2.0 file, or the name of a bundled scene (glass-egg, cornell-bunny, metal-ring,
    /// two-rooms). Default: the embedded glass-egg.
    pub scene: Option<String>,
    /// Image size WIDTHxHEIGHT [default: the scene's extras.width/height, else 512x512].
    #[arg(long, value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Worker threads [default: all cores].
    #[arg(short, long)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// Rendering method: `pt` (progressive path tracing), or incremental `om` (DD05: geometric
    /// components), `vb` (geometric components, photon-segment approximation), `vc` (photon
    /// segment components), each optionally `+ab` (adaptive grid estimate).
    #[arg(long, default_value_t = Method::DEFAULT, value_name = "METHOD", help_heading = "Method")]
    pub method: Method,
    /// Stop after this many seconds (checked after every pass, and within a component),
    /// whichever comes first.
    #[arg(
        long,
        value_name = "SECONDS",
        allow_hyphen_values = true,
        help_heading = "Method"
    )]
    pub time: Option<f64>,
    /// Seed of the sample hash; same seed, scene and parameters give bit-identical images.
    #[arg(long, default_value_t = 0, help_heading = "Method")]
    pub seed: u64,
    #[command(flatten, next_help_heading = "Scene")]
    pub scene: SceneArgs,
    /// `pt`: stop at this many samples per pixel.
    #[arg(long, default_value_t = 256, help_heading = "Path tracing")]
    pub spp: u32,
    /// Longest path in segments (Mitsuba's max_depth: 1 = emitters only, 2 = direct light); -1 = unbounded.
    #[arg(
        long,
        default_value_t = 64,
        allow_hyphen_values = true,
        help_heading = "Path tracing"
    )]
    pub max_depth: i32,
    #[command(flatten, next_help_heading = "Incremental")]
    pub incremental: IncrementalArgs,
    #[command(flatten, next_help_heading = "Photons and estimate")]
    pub photons: PhotonArgs,
    /// The photon segmentation of the incremental methods (`vc` components, `vb`
    /// approximation).
    #[command(flatten, next_help_heading = "Segmentation")]
    pub segment: SegmentArgs,
    #[command(flatten, next_help_heading = "Light path types")]
    pub lpt: LptArgs,
    /// `pt`: write an intermediate image every SECONDS instead of at 1, 2, 4, … spp.
    #[arg(long, value_name = "SECONDS", help_heading = "Output")]
    pub every: Option<f64>,
    /// Write no intermediate images (only the final image and the log).
    #[arg(long, help_heading = "Output")]
    pub no_intermediates: bool,
    /// Final image (EXR; a PNG, the CSV log and the intermediates `<stem>.<step:04>.exr` go beside
    /// it) [default: out/<scene>/<method>.exr].
    #[arg(short, long, help_heading = "Output")]
    pub output: Option<PathBuf>,
    #[command(flatten, next_help_heading = "Output")]
    pub display: DisplayArgs,
    /// Print wall time per system and per stage at exit.
    #[arg(long, help_heading = "Output")]
    pub stats: bool,
    /// Write the wall time per system and per stage (what `--stats` prints) as JSON to FILE
    /// (input of `glimpse chart timing`).
    #[arg(long, value_name = "FILE", help_heading = "Output")]
    pub stats_json: Option<PathBuf>,
    /// Write a Chrome/Perfetto trace of every system run to FILE.
    #[arg(long, value_name = "FILE", help_heading = "Output")]
    pub trace_chrome: Option<PathBuf>,
    /// Stream every intermediate image to the tev HDR viewer listening at HOST:PORT (the
    /// composite after every step with the region just rendered, or pt's mean image up to 10
    /// times a second); without a value 127.0.0.1:14158, tev's default. Put it after the scene
    /// or write --tev=HOST:PORT.
    #[arg(
        long,
        value_name = "HOST:PORT",
        num_args = 0..=1,
        default_missing_value = crate::systems::live_view::DEFAULT_ADDRESS,
        help_heading = "Output"
    )]
    pub tev: Option<String>,
    /// Measure every written image (intermediates and final) against this reference EXR (same
    /// resolution, e.g. from `glimpse reference`): relMSE and HDR-FLIP in the CSV log's
    /// `relmse,flip` columns. Measuring time is left out of the logged times.
    #[arg(long, value_name = "REF.exr", help_heading = "Output")]
    pub reference: Option<PathBuf>,
    /// Extra layers in the final EXR: `lpt` = one `lpt.<name>.R/G/B` layer per light path
    /// type, summing to the beauty image (implied by `--lpt` and `--lpt-file`). `pt` classifies
    /// each contribution by its full path; the incremental methods write each type's layer of
    /// the composite: its rendered components where they are rendered, its blurred
    /// approximation elsewhere.
    #[arg(long, value_enum, value_name = "AOV", help_heading = "Output")]
    pub aov: Vec<Aov>,
}

/// Settings of the incremental methods (every choice of a preset can be overridden).
#[derive(Args, Debug, Clone)]
pub struct IncrementalArgs {
    /// Priority of components [default: dd05 for om and vb, luminance for vc].
    #[arg(long, value_enum)]
    pub priority: Option<crate::systems::priorities::PriorityKind>,
    /// A component is converged when this fraction of its pixels is under the threshold map.
    #[arg(long, default_value_t = 0.99)]
    pub fraction: f32,
    /// No convergence test before this many samples per pixel.
    #[arg(long, default_value_t = 8)]
    pub min_spp: u32,
    /// Cap on samples per pixel of one component.
    #[arg(long, default_value_t = 1024)]
    pub max_spp: u32,
    /// Cap on seconds per component.
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0)]
    pub max_seconds: f64,
    /// cd/m² of radiance 1 on the display the threshold map judges noise for (100: an office
    /// monitor's white). Dark pixels' thresholds are relatively higher (the eye sees a smaller
    /// fraction of the luminance above ≈ 80 cd/m²), so a dark scene that will be viewed
    /// brighter — or judged brighter, as HDR-FLIP does — needs more: 800 judges it 3 stops up.
    #[arg(long, value_name = "NITS", default_value_t = 100.0)]
    pub display_nits: f32,
    /// Judge each pixel by its own sample variance only, not at least by its component's
    /// pooled one (lets components of rare bright paths pass with most pixels still zero).
    #[arg(long)]
    pub per_pixel_variance: bool,
    /// How approximated pixels are blurred.
    #[arg(long, value_enum, default_value_t = crate::method::incremental::BlurMode::Masked)]
    pub blur: crate::method::incremental::BlurMode,
    /// Time-constrained strategy: seconds for all components, split by size × priority.
    #[arg(long, value_name = "SECONDS")]
    pub budget: Option<f64>,
    /// `+ab`: the adaptive grid's overlap threshold D.
    #[arg(
        long,
        value_name = "D",
        default_value_t = 0.75,
        help_heading = "Photons and estimate"
    )]
    pub overlap: f32,
    /// The approximation the run starts from: each region's mean (uniform), or the photon
    /// approximation of thesis §6.3.3 with per-pixel photon references (photon, memory-hungry)
    /// or with radii projected from the gather radius (lean).
    #[arg(long, value_enum, default_value_t = crate::method::approx::ApproxKind::Uniform)]
    pub approximation: crate::method::approx::ApproxKind,
    /// Components whose light path type the path tracer cannot sample (point-light caustics):
    /// light traced to the convergence test (light) or the photon map's estimate (photon).
    /// With `light`, paths of area lights whose first hit is specular (caustics through
    /// glass) are light traced too, instead of path traced.
    #[arg(long, value_enum, default_value_t = crate::systems::components::CausticsKind::Light)]
    pub caustics: crate::systems::components::CausticsKind,
    /// Particles per batch of a light-traced component (one batch is one "sample" of each of
    /// its pixels for the convergence test and `--min-spp`/`--max-spp`).
    #[arg(long, value_name = "N", default_value_t = crate::render::lighttrace::DEFAULT_BATCH)]
    pub light_batch: u64,
}

impl IncrementalArgs {
    /// The settings of preset `kind` with these overrides; bad values are errors.
    pub fn settings(
        &self,
        kind: crate::model::PresetKind,
    ) -> Result<crate::systems::components::IncrementalSettings, String> {
        if !(self.fraction > 0.0 && self.fraction <= 1.0) {
            return Err(format!(
                "--fraction must be in (0, 1] (got {})",
                self.fraction
            ));
        }
        if self.max_spp == 0 || self.min_spp > self.max_spp {
            return Err(format!(
                "--max-spp must be at least 1 and at least --min-spp (got {} and {})",
                self.max_spp, self.min_spp
            ));
        }
        if self.max_seconds.is_nan() || self.max_seconds <= 0.0 {
            return Err(format!(
                "--max-seconds must be positive (got {})",
                self.max_seconds
            ));
        }
        if let Some(b) = self.budget
            && !(b > 0.0 && b.is_finite())
        {
            return Err(format!(
                "--budget must be a positive number of seconds (got {b})"
            ));
        }
        if !(self.overlap > 0.0 && self.overlap <= 1.0) {
            return Err(format!(
                "--overlap must be in (0, 1] (got {})",
                self.overlap
            ));
        }
        if !(self.display_nits > 0.0 && self.display_nits.is_finite()) {
            return Err(format!(
                "--display-nits must be a positive luminance in cd/m² (got {})",
                self.display_nits
            ));
        }
        let mut s = crate::systems::components::IncrementalSettings::for_preset(kind);
        s.threshold.nits_per_unit = self.display_nits;
        if let Some(p) = self.priority {
            s.priority = p;
        }
        s.convergence.fraction = self.fraction;
        s.convergence.min_spp = self.min_spp;
        s.convergence.max_spp = self.max_spp;
        s.convergence.max_seconds = self.max_seconds;
        s.convergence.pooled_variance = !self.per_pixel_variance;
        s.blur = self.blur;
        s.budget = self.budget;
        s.approximation = self.approximation;
        if self.light_batch == 0 {
            return Err("--light-batch must be at least 1".into());
        }
        s.caustics = self.caustics;
        s.light_batch = self.light_batch;
        Ok(s)
    }
}

/// `--aov`: optional output layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Aov {
    /// Per light path type radiance layers.
    Lpt,
}

impl RenderArgs {
    /// Whether the render classifies contributions by light path type.
    pub fn lpt_layers(&self) -> bool {
        self.aov.contains(&Aov::Lpt) || !self.lpt.lpt.is_empty() || self.lpt.lpt_file.is_some()
    }
}

/// How the PNGs show the radiance (`render`, `reference`); the EXRs stay linear.
#[derive(Args, Debug, Clone, Copy)]
pub struct DisplayArgs {
    /// Exposure of every PNG of the image (final, intermediates, region pictures, contact
    /// sheets, feature overlay) in stops: radiance × 2^EV before the tone map. The EXRs stay
    /// linear.
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_exposure)]
    pub exposure: f32,
    /// How the exposed radiance becomes the PNGs' [0, 1] (then sRGB). `aces` keeps the bright
    /// wall by the default scene's light, and its caustic, off white; `clamp` is the clipped PNG
    /// of earlier versions.
    #[arg(long, value_enum, value_name = "MAP", default_value_t = crate::image::ToneMap::Aces)]
    pub tone_map: crate::image::ToneMap,
}

impl DisplayArgs {
    pub fn display(&self) -> crate::image::Display {
        crate::image::Display {
            exposure: self.exposure,
            tone_map: self.tone_map,
        }
    }
}

/// `--exposure`: a finite number of stops within ±[`crate::image::Display::MAX_EXPOSURE`].
pub fn parse_exposure(s: &str) -> Result<f32, String> {
    let ev: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number of stops"))?;
    crate::image::Display::new(ev, crate::image::ToneMap::Clamp)
        .map(|d| d.exposure)
        .map_err(|e| e.to_string())
}

/// The light path types of a run (thesis §3.4, Table 3.3).
#[derive(Args, Debug, Clone, Default)]
pub struct LptArgs {
    /// A light path type NAME=EXPR in Heckbert notation (e.g. caustic=LS+DE); repeat for more.
    /// Replaces the default set (emitter, direct, caustic, indirect, multi-diffuse,
    /// diffuse-caustic); paths no type matches go to an added type `rest`.
    #[arg(long, value_name = "NAME=EXPR")]
    pub lpt: Vec<String>,
    /// Read the light path types from FILE: one NAME = EXPR per line, # comments.
    #[arg(long, value_name = "FILE", conflicts_with = "lpt")]
    pub lpt_file: Option<PathBuf>,
}

impl LptArgs {
    /// The set these arguments name (the thesis's default set without any).
    pub fn to_set(&self) -> Result<crate::analysis::lpt::LptSet, crate::analysis::lpt::LptError> {
        use crate::analysis::lpt::LptSet;
        if let Some(file) = &self.lpt_file {
            return LptSet::from_file(file);
        }
        if self.lpt.is_empty() {
            return Ok(LptSet::thesis_default());
        }
        let types = self
            .lpt
            .iter()
            .map(|a| LptSet::parse_arg(a))
            .collect::<Result<Vec<_>, _>>()?;
        LptSet::new(types)
    }
}

#[derive(Args, Debug, Clone)]
pub struct EstimateArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub photons: PhotonArgs,
    #[command(flatten)]
    pub lpt: LptArgs,
    /// Estimate every pixel (full) or only the adaptive grid's corners (adaptive).
    #[arg(long, value_enum, default_value_t = EstimateKind::Full)]
    pub estimate: EstimateKind,
    /// Adaptive grid: split a rectangle when its corners' photon disks overlap less than D.
    #[arg(long, value_name = "D", default_value_t = 0.75)]
    pub overlap: f32,
    /// Adaptive grid: the overlap formula.
    #[arg(long, value_enum, default_value_t = crate::analysis::adaptive::OverlapForm::Linear)]
    pub overlap_form: crate::analysis::adaptive::OverlapForm,
    /// Adaptive grid: straight distances between gather points, not measured across creases.
    #[arg(long)]
    pub euclidean: bool,
    /// Seed of the photon hash.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory [default: out/<scene>].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print wall time per system and per stage at exit.
    #[arg(long)]
    pub stats: bool,
    /// Write the wall time per system and per stage as JSON to FILE (`glimpse chart timing`).
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
    #[command(flatten)]
    pub segment: SegmentArgs,
}

/// `glimpse reference`.
#[derive(Args, Debug, Clone)]
pub struct ReferenceArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Samples per pixel [default: 1024, or unlimited with --time].
    #[arg(long)]
    pub spp: Option<u32>,
    /// Stop after this many seconds (checked after every pass), whichever comes first.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub time: Option<f64>,
    /// Longest path in segments (as for `render`); -1 = unbounded.
    #[arg(long, default_value_t = 64, allow_hyphen_values = true)]
    pub max_depth: i32,
    /// Seed of the sample hash. A reference should not share the seed of the runs it judges.
    #[arg(long, default_value_t = 1_000_003)]
    pub seed: u64,
    /// The reference EXR (a PNG and a one-row CSV log go beside it)
    /// [default: out/<scene>/reference.exr].
    #[arg(short, long, value_name = "REF.exr")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub display: DisplayArgs,
    /// Extra layers: `lpt` = one `lpt.<name>.R/G/B` layer per light path type (for
    /// `bench estimate --reference`).
    #[arg(long, value_enum, value_name = "AOV")]
    pub aov: Vec<Aov>,
    #[command(flatten)]
    pub lpt: LptArgs,
    /// Particles light traced for the paths whose first hit after a light is specular
    /// (caustics: out of the path tracer's reach for point lights, left to the light tracer
    /// for area lights) [default: spp × pixels].
    #[arg(long, value_name = "N")]
    pub light_particles: Option<u64>,
    /// Batches the particles are split into (the light-traced part's variance comes from the
    /// batch means).
    #[arg(long, value_name = "B", default_value_t = 64)]
    pub light_batches: u32,
    /// Path tracing only: no light tracing and no photon gather (the reference then lacks
    /// point-light caustics and path traces the area-light ones).
    #[arg(long)]
    pub no_light_trace: bool,
    /// Photons per iteration of the progressive photon gather of the point-light caustics seen
    /// through a specular surface (`L S … [DG] S+ E`: the caustic seen in a mirror or through
    /// glass, out of both tracers' reach).
    /// [default: 256 × spp, 2¹⁸ at 1024 spp]
    #[arg(long, value_name = "N")]
    pub gather_photons: Option<u64>,
    /// Iterations of the photon gather (its radius shrinks with them, and its bias).
    #[arg(long, value_name = "I", default_value_t = 64)]
    pub gather_iterations: u32,
    /// No photon gather: the reference then lacks the point-light caustics seen through a
    /// specular surface.
    #[arg(long)]
    pub no_gather: bool,
    /// Render nothing: recompute the feature masks (`feature.shadow`, `feature.caustic`) of
    /// this existing reference of SCENE in place, and its `<stem>.features.png` (an older
    /// reference's `mask.shadow`, `mask.caustic` are replaced by them).
    #[arg(long, value_name = "REF.exr", conflicts_with_all = ["spp", "time", "output"])]
    pub masks_of: Option<PathBuf>,
    /// Render nothing: combine these references of SCENE — made with different --seed and
    /// otherwise the same parameters — into one of their summed samples at -o (the mean of
    /// each channel, the variance divided by N², the masks recomputed). Also prints how far
    /// the parts differ (relMSE and HDR-FLIP of the first against the second): the floor any
    /// image reaches measured against one of them.
    #[arg(
        long,
        value_name = "REF.exr",
        num_args = 2..,
        requires = "output",
        conflicts_with_all = ["spp", "time", "masks_of"]
    )]
    pub combine: Vec<PathBuf>,
}

/// `glimpse chart`.
#[derive(Subcommand, Debug)]
pub enum ChartCommand {
    /// Error against time: HDR-FLIP and relMSE (two panels) of each run's CSV log (from
    /// `render --reference`) against its log-scaled seconds; one line per run, named by the
    /// log's `method` column or else its file stem. Writes OUT.svg and OUT.png.
    Error {
        /// CSV logs (`<stem>.csv` of `glimpse render --reference`).
        #[arg(required = true, value_name = "RUN.csv")]
        runs: Vec<PathBuf>,
        #[command(flatten)]
        out: ChartOutput,
    },
    /// Per-system time bars of `--stats-json` files (one bar per run and system, grouped by
    /// system, in pipeline order; the shape of the thesis's Tables 7.1–7.5).
    Timing {
        #[arg(required = true, value_name = "STATS.json")]
        stats: Vec<PathBuf>,
        /// Leave out systems that take less than this fraction of every run's wall time.
        #[arg(long, default_value_t = 0.001)]
        min_fraction: f64,
        #[command(flatten)]
        out: ChartOutput,
    },
    /// A generic x/y line chart of CSV files with a header, e.g. preprocessing time against
    /// estimate error from `glimpse bench estimate --csv` (one line per value of `--series`).
    Sweep {
        #[arg(required = true, value_name = "SWEEP.csv")]
        csv: Vec<PathBuf>,
        /// Column of the x axis.
        #[arg(long, default_value = "seconds")]
        x: String,
        /// Column of the y axis; several (comma-separated, e.g. `rel_l1,ref_l1`) draw one panel
        /// each, stacked.
        #[arg(long, value_delimiter = ',', default_value = "rel_l1")]
        y: Vec<String>,
        /// Column naming each line [default: one line per file, named by its stem].
        #[arg(long)]
        series: Option<String>,
        /// Column whose value labels each point (e.g. overlap; drawn as the value alone).
        #[arg(long)]
        label: Option<String>,
        /// Logarithmic x axis.
        #[arg(long)]
        log_x: bool,
        /// Logarithmic y axis.
        #[arg(long)]
        log_y: bool,
        /// Axis titles [default: the column names]; `--y-title` once per `--y` column.
        #[arg(long)]
        x_title: Option<String>,
        #[arg(long)]
        y_title: Vec<String>,
        #[command(flatten)]
        out: ChartOutput,
    },
}

/// Where and how large a chart is written.
#[derive(Args, Debug, Clone)]
pub struct ChartOutput {
    /// Output path without extension: writes OUT.svg and OUT.png (a given .svg/.png extension
    /// is dropped).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Size in pixels WIDTHxHEIGHT.
    #[arg(long, value_parser = parse_resolution, default_value = "1000x750")]
    pub size: (u32, u32),
    /// Title above the chart.
    #[arg(long)]
    pub title: Option<String>,
}

/// `--estimate`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EstimateKind {
    Full,
    Adaptive,
}

impl EstimateArgs {
    /// The estimate method these arguments select.
    pub fn method(&self) -> Result<crate::model::EstimateMethod, String> {
        use crate::model::EstimateMethod;
        if !(self.overlap > 0.0 && self.overlap <= 1.0) {
            return Err(format!(
                "--overlap must be in (0, 1] (got {})",
                self.overlap
            ));
        }
        Ok(match self.estimate {
            EstimateKind::Full => EstimateMethod::Full,
            EstimateKind::Adaptive => {
                EstimateMethod::Adaptive(crate::analysis::adaptive::GridParams {
                    threshold: self.overlap,
                    form: self.overlap_form,
                    normals: !self.euclidean,
                })
            }
        })
    }
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Rays per second: coherent primary rays and incoherent diffuse-bounce rays (closest hit).
    Rays {
        #[command(flatten)]
        scene: SceneArgs,
        /// Timed repetitions; the median is reported.
        #[arg(long, default_value_t = 7)]
        repeats: usize,
    },
    /// The point-light reference against its limit, sphere lights of shrinking radius.
    ///
    /// Every point light is replaced by emissive spheres of shrinking radius, which plain path
    /// tracing samples (every path). Per light path
    /// type, the image mean of the point reference (path + light + photon-gathered parts) and
    /// of each sphere render over --seeds seeds, with z-scores; then the photon gather's error
    /// as its iterations grow. Slow: try --resolution 64x64 first.
    Limit {
        #[command(flatten)]
        scene: SceneArgs,
        /// Sphere radii as fractions of the scene's bounding-box diagonal.
        #[arg(long, value_delimiter = ',', default_value = "0.02,0.01,0.005")]
        radii: Vec<f32>,
        /// Samples per pixel of the point reference's path tracer and of each sphere render.
        #[arg(long, default_value_t = 256)]
        spp: u32,
        /// Independent runs (seeds) of each, for the error bars.
        #[arg(long, default_value_t = 4)]
        seeds: u32,
        /// Longest path in segments (as for `render`).
        #[arg(long, default_value_t = 16, allow_hyphen_values = true)]
        max_depth: i32,
    },
    /// Path-tracing samples per second.
    Pt {
        #[command(flatten)]
        scene: SceneArgs,
        /// Samples per pixel of each timed render.
        #[arg(long, default_value_t = 16)]
        spp: u32,
        /// Longest path in segments (as for `render`).
        #[arg(long, default_value_t = 64, allow_hyphen_values = true)]
        max_depth: i32,
        /// Timed repetitions; the median is reported.
        #[arg(long, default_value_t = 5)]
        repeats: usize,
    },
    /// Accuracy of the estimate: per light path type, its image mean against a converged
    /// reference's `lpt.<name>` layers (from `glimpse render --aov lpt`), and the adaptive
    /// grid's error against the full estimate for several overlap thresholds.
    Estimate {
        #[command(flatten)]
        scene: SceneArgs,
        #[command(flatten)]
        photons: PhotonArgs,
        /// The reference EXR (same scene and resolution, rendered with `--aov lpt`).
        #[arg(long)]
        reference: PathBuf,
        /// Overlap thresholds D of the adaptive grid to compare with the full estimate.
        #[arg(long, value_delimiter = ',', default_values_t = [0.85, 0.75, 0.60])]
        overlaps: Vec<f32>,
        /// Also write the rows as CSV (`scene,photons,k,estimate,overlap,seconds,fraction,
        /// rel_l1,ref_l1`: analysis seconds, the fraction of pixels estimated, the relative L1
        /// error of the estimate against the full estimate and against the reference's
        /// `lpt.<type>` layers summed; the full estimate is the row with an empty overlap) for
        /// `glimpse chart sweep`.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
    },
    /// Photon shooting (with the kd-tree build) and the per-pixel estimate (full or adaptive).
    Photons {
        #[command(flatten)]
        scene: SceneArgs,
        #[command(flatten)]
        photons: PhotonArgs,
        /// Which estimate to time.
        #[arg(long, value_enum, default_value_t = EstimateKind::Full)]
        estimate: EstimateKind,
        /// Adaptive grid: the overlap threshold D.
        #[arg(long, value_name = "D", default_value_t = 0.75)]
        overlap: f32,
        /// Timed repetitions; the median is reported.
        #[arg(long, default_value_t = 5)]
        repeats: usize,
    },
    /// Write the synthetic test images of the segmentation benchmarks: per image `<name>.exr`
    /// (channel `Y`), `<name>.truth.exr` (UINT channel `label`), `<name>.resolvable.exr` (the truth
    /// split where its parts meet only through passages narrower than the blur, which the image
    /// cannot show), the same as NumPy `.npy` files, and `index.json` (names, sizes, the range
    /// bandwidth each set is scored with).
    Synthetic {
        /// Output directory.
        #[arg(short, long, value_name = "DIR")]
        output: PathBuf,
        /// Images per set (seeds 1 … N).
        #[arg(long, default_value_t = 4)]
        per_set: u64,
    },
}

/// Photon map parameters (thesis §2.5.3, §5.1).
#[derive(Args, Debug, Clone)]
pub struct PhotonArgs {
    /// Stored D/G photons.
    #[arg(long, default_value_t = crate::model::PhotonSettings::DEFAULT_PHOTONS)]
    pub photons: usize,
    /// Photons gathered per estimate.
    #[arg(long, default_value_t = crate::model::PhotonSettings::DEFAULT_K)]
    pub k: usize,
    /// Maximum gather radius in scene units [default: 0.05 × the scene's bounding-box diagonal].
    #[arg(long)]
    pub radius: Option<f32>,
}

impl PhotonArgs {
    /// The settings for `scene`; bad values are errors.
    pub fn settings(
        &self,
        scene: &crate::scene::Scene,
        seed: u64,
    ) -> Result<crate::model::PhotonSettings, String> {
        if self.photons == 0 {
            return Err("--photons must be at least 1".into());
        }
        if self.k == 0 {
            return Err("--k must be at least 1".into());
        }
        if let Some(r) = self.radius
            && !(r > 0.0 && r.is_finite())
        {
            return Err(format!("--radius must be a positive length (got {r})"));
        }
        let mut s = crate::model::PhotonSettings::for_scene(scene, seed);
        s.photons = self.photons;
        s.k = self.k;
        if let Some(r) = self.radius {
            s.radius = r;
        }
        Ok(s)
    }
}

/// Parses `WIDTHxHEIGHT`.
pub fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X', '×'])
        .ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT (e.g. 512x512)"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("'{w}' is not a positive integer width"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("'{h}' is not a positive integer height"))?;
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(format!(
            "resolution {w}x{h} is out of range (1..=16384 per side)"
        ));
    }
    Ok((w, h))
}

/// `--segment`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SegmentKind {
    /// Mean shift (Comaniciu & Meer) with the thesis's refinements.
    Meanshift,
    /// DD05's rectangular pyramid (quadtree).
    Pyramid,
    /// Laplacian zero crossings and a flood fill (the thesis's abandoned §5.4).
    Edges,
}

/// `--preset`: the mean-shift parameter sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MeanShiftPreset {
    /// Every refinement, EDISON's merge radii, order-independent rounding.
    Glimpse,
    /// The thesis's photon segmentation, §5.6–§5.7 (merge within hr, sequential rounding).
    Thesis,
    /// Comaniciu & Meer's pipeline as EDISON runs it: no refinements, pruning below 20 pixels.
    Edison,
    /// EDISON's filter (its range bandwidth at least the image's noise σ̂, its window
    /// reflected at the image border) and pruning, with soft-edge strips dissolved before
    /// fusion by region means, boundary refinement by the regions' levels off soft edges, at
    /// high noise unexplained blobs split off, a soft edge's pixels given back to its sides,
    /// regions of one level rejoined and necks between cores split (at hr = contrast / 2, ARI ≥
    /// 0.9 on synthetic seeds 1–24 with noise up to half the contrast, on seeds 1–12 up to 0.75
    /// of it; BENCHMARKS), no thesis refinements.
    Robust,
}

/// `--bandwidth`: how mean shift chooses its range bandwidth (thesis §5.6.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BandwidthKind {
    /// One range bandwidth, --hr, for every pixel and channel.
    Fixed,
    /// Silverman's rule per range channel, from the channel's standard deviation over the
    /// image (no --hr).
    Silverman,
    /// Variable-bandwidth mean shift (Comaniciu, Ramesh & Meer 2001): a pilot density at --hr,
    /// then each pixel's own range bandwidth.
    Variable,
}

/// The segmenter and its parameters (thesis §5), shared by `render`, `estimate` and `segment`.
#[derive(Args, Debug, Clone)]
pub struct SegmentArgs {
    /// Segmentation method.
    #[arg(id = "segment", long = "segment", value_name = "METHOD", value_enum, default_value_t = SegmentKind::Meanshift)]
    pub method: SegmentKind,
    /// Shorthand for `--segment edges`.
    #[arg(long, conflicts_with = "segment")]
    pub edges: bool,
    /// Mean shift: parameter preset the other flags modify.
    #[arg(long, value_enum, default_value_t = MeanShiftPreset::Glimpse)]
    pub preset: MeanShiftPreset,
    /// Mean shift: how the range bandwidth is chosen [default: the preset's, fixed in every
    /// preset].
    #[arg(long, value_enum, value_name = "MODE")]
    pub bandwidth: Option<BandwidthKind>,
    /// Mean shift: spatial bandwidth in pixels [default: the preset's, 5].
    #[arg(long, value_name = "PIXELS", allow_hyphen_values = true)]
    pub hs: Option<f32>,
    /// Mean shift: range bandwidth (relative contributions lie in [0, 1]); with `--bandwidth
    /// variable` the pilot's [default: the preset's, 0.02].
    #[arg(long, value_name = "RANGE", allow_hyphen_values = true)]
    pub hr: Option<f32>,
    /// Mean shift: let near-zero modes fuse with others (switches off §5.6.2).
    #[arg(long, conflicts_with = "near_zero")]
    pub no_near_zero: bool,
    /// Mean shift: never fuse a near-zero mode with one that is not (§5.6.2), also in the
    /// presets without it (`edison`, `robust`).
    #[arg(long)]
    pub near_zero: bool,
    /// Mean shift: prune below EDISON's fixed 20 pixels instead of the adaptive minimum region
    /// size (switches off §5.6.3).
    #[arg(long)]
    pub no_adaptive_size: bool,
    /// Mean shift: prune as the thesis states §5.6.3 — every small region of a pass at once,
    /// importance from the region's own mean — instead of smallest first with the importance
    /// of the region's core (which keeps caustic spots whose brightness ramps down to 0).
    #[arg(long)]
    pub thesis_pruning: bool,
    /// Mean shift: fuse neighbouring regions by their means with standard errors (closest
    /// pair first, one merge at a time) instead of EDISON's transitive fusion of mean modes
    /// (on in `--preset robust`).
    #[arg(long)]
    pub means_fusion: bool,
    /// Mean shift: after pruning, move border pixels to the neighbouring region whose mean is
    /// closest to their 5×5 local mean (7×7 when the image's noise exceeds hr; on in
    /// `--preset robust`).
    #[arg(long)]
    pub boundary_refinement: bool,
    /// Mean shift: keep the strips a soft edge leaves at its intermediate levels instead of
    /// dissolving them into their sides before fusion (on in `--preset robust`).
    #[arg(long)]
    pub no_strip_dissolve: bool,
    /// Mean shift: do not split regions that are cores joined by thin necks after boundary
    /// refinement (on in `--preset robust` and with `--boundary-refinement`).
    #[arg(long)]
    pub no_neck_split: bool,
    /// Mean shift: let boundary refinement compare pixels with each region's mean instead of
    /// its level off soft-edge ramps (on in `--preset robust` and with
    /// `--boundary-refinement`).
    #[arg(long)]
    pub no_flat_levels: bool,
    /// Mean shift: leave a region's pixels on the soft edge between two other regions where
    /// fusion put them instead of giving them to the nearer side after boundary refinement
    /// (on in `--preset robust` and with `--boundary-refinement`).
    #[arg(long)]
    pub no_strip_sides: bool,
    /// Mean shift: no rounding of region borders (switches off §5.7).
    #[arg(long)]
    pub no_rounding: bool,
    /// Mean shift: rounding radius n in pixels.
    #[arg(long, value_name = "PIXELS", allow_hyphen_values = true)]
    pub rounding_radius: Option<f32>,
    /// Mean shift: do not split regions at the borders of the geometric segmentation.
    #[arg(long)]
    pub no_geometry: bool,
    /// Pyramid: accept a rectangle when the relative standard error of its mean is at most T.
    #[arg(
        long,
        value_name = "T",
        default_value_t = 0.01,
        allow_hyphen_values = true
    )]
    pub threshold: f64,
    /// Edges: zero-crossing sensitivity (a step must exceed about 0.8 × this).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.1,
        allow_hyphen_values = true
    )]
    pub sensitivity: f32,
}

impl SegmentArgs {
    /// Mean shift's bandwidth: the preset's, its kind replaced by `--bandwidth` and its
    /// numbers by `--hs`/`--hr` where given; bad values are errors naming the flag.
    pub fn bandwidth(
        &self,
        preset: crate::segment::Bandwidth,
    ) -> Result<crate::segment::Bandwidth, String> {
        use crate::segment::Bandwidth;
        let (preset_hs, preset_hr) = match preset {
            Bandwidth::Fixed { hs, hr } | Bandwidth::Variable { hs, hr } => (hs, Some(hr)),
            Bandwidth::Silverman { hs } => (hs, None),
        };
        let kind = self.bandwidth.unwrap_or(match preset {
            Bandwidth::Fixed { .. } => BandwidthKind::Fixed,
            Bandwidth::Silverman { .. } => BandwidthKind::Silverman,
            Bandwidth::Variable { .. } => BandwidthKind::Variable,
        });
        // As f64, so the error text is the one `segmenter` always gave.
        let positive = |name: &str, v: f32| {
            let v = f64::from(v);
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(format!("--{name} must be a positive number (got {v})"))
            }
        };
        let hs = self.hs.unwrap_or(preset_hs);
        positive("hs", hs)?;
        if let Some(hr) = self.hr {
            positive("hr", hr)?;
        }
        if hs > 100.0 {
            return Err(format!(
                "--hs must be at most 100 pixels (got {hs}); the window is (2·hs + 1)² pixels"
            ));
        }
        // The thesis's empirical range bandwidth, for a fixed or pilot one after Silverman's.
        let hr = self.hr.or(preset_hr).unwrap_or(0.02);
        Ok(match kind {
            BandwidthKind::Fixed => Bandwidth::Fixed { hs, hr },
            BandwidthKind::Variable => Bandwidth::Variable { hs, hr },
            BandwidthKind::Silverman if self.hr.is_some() => {
                return Err(
                    "--hr has no effect with --bandwidth silverman: Silverman's rule chooses each channel's range bandwidth"
                        .into(),
                );
            }
            BandwidthKind::Silverman => Bandwidth::Silverman { hs },
        })
    }

    /// The segmenter these arguments select; bad values are errors naming the flag.
    pub fn segmenter(&self) -> Result<crate::segment::Segmenter, String> {
        use crate::segment::{
            BoundaryRefinement, EdgeParams, Fusion, MeanFusion, MeanShiftParams, MinRegion,
            PruneOrder, PyramidParams, Segmenter,
        };
        let positive = |name: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(format!("--{name} must be a positive number (got {v})"))
            }
        };
        let method = if self.edges {
            SegmentKind::Edges
        } else {
            self.method
        };
        Ok(match method {
            SegmentKind::Meanshift => {
                let mut p = match self.preset {
                    MeanShiftPreset::Glimpse => MeanShiftParams::glimpse(),
                    MeanShiftPreset::Thesis => MeanShiftParams::thesis(),
                    MeanShiftPreset::Edison => MeanShiftParams::edison(),
                    MeanShiftPreset::Robust => MeanShiftParams::robust(),
                };
                p.bandwidth = self.bandwidth(p.bandwidth)?;
                if self.no_near_zero {
                    p.near_zero = None;
                }
                if self.near_zero {
                    p.near_zero = Some(crate::segment::NEAR_ZERO_EPSILON);
                }
                if self.means_fusion {
                    p.fusion = Fusion::Means(MeanFusion::DEFAULT);
                }
                if self.boundary_refinement {
                    p.boundaries = Some(BoundaryRefinement::DEFAULT);
                }
                if self.no_strip_dissolve {
                    p.ramps = None;
                }
                if self.no_neck_split
                    && let Some(b) = p.boundaries.as_mut()
                {
                    b.necks = None;
                }
                if let Some(b) = p.boundaries.as_mut() {
                    b.flat_levels &= !self.no_flat_levels;
                    b.strip_sides &= !self.no_strip_sides;
                }
                if self.thesis_pruning {
                    p.prune_order = PruneOrder::Passes;
                    if let MinRegion::Adaptive(a) = &mut p.min_region {
                        a.inherit_core = false;
                    }
                }
                if self.no_adaptive_size && matches!(p.min_region, MinRegion::Adaptive(_)) {
                    p.min_region = MinRegion::Fixed(20);
                }
                if let Some(r) = self.rounding_radius {
                    if !(r >= 0.0 && r.is_finite() && r <= 1000.0) {
                        return Err(format!(
                            "--rounding-radius must be between 0 and 1000 pixels (got {r})"
                        ));
                    }
                    if let Some(rounding) = p.rounding.as_mut() {
                        rounding.radius = r;
                    }
                }
                if self.no_rounding {
                    p.rounding = None;
                }
                if self.no_geometry {
                    p.refine_with_geometry = false;
                }
                Segmenter::MeanShift(p)
            }
            SegmentKind::Pyramid => {
                positive("threshold", self.threshold)?;
                Segmenter::Pyramid(PyramidParams {
                    threshold: self.threshold,
                    ..PyramidParams::default()
                })
            }
            SegmentKind::Edges => {
                positive("sensitivity", f64::from(self.sensitivity))?;
                Segmenter::Edges(EdgeParams {
                    sensitivity: self.sensitivity,
                    ..EdgeParams::default()
                })
            }
        })
    }
}

/// `glimpse segment`.
#[derive(Args, Debug, Clone)]
pub struct SegmentCommandArgs {
    /// The EXR image to segment.
    pub image: PathBuf,
    /// Channels forming each pixel's range vector, comma-separated [default: all, in the
    /// file's (alphabetical) order].
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub channels: Vec<String>,
    /// A channel of object ids (e.g. `object` of estimate.exr): rounding holds its borders and
    /// mean shift splits regions at them. It is not part of the range vector.
    #[arg(long, value_name = "NAME")]
    pub geometry: Option<String>,
    /// Ground-truth labels: an EXR with a `label` channel (UINT, or float as older versions
    /// wrote it; e.g. from `bench synthetic`); prints the adjusted Rand index.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    #[command(flatten)]
    pub segment: SegmentArgs,
    /// Write the regions as a false-colour PNG, and the labels losslessly beside it as
    /// `<stem>.labels.exr` (one 32-bit unsigned integer channel `label`, EXR UINT: ids 0 …
    /// count − 1).
    #[arg(short, long, value_name = "OUT.png")]
    pub output: Option<PathBuf>,
    /// Worker threads [default: all cores].
    #[arg(short, long)]
    pub threads: Option<usize>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::{
        AdaptiveMinRegion, BoundaryRefinement, Fusion, MeanFusion, MeanShiftParams, MinRegion,
        PruneOrder, RoundingMode, Segmenter,
    };

    fn segmenter(args: &[&str]) -> Result<Segmenter, String> {
        let mut argv = vec!["glimpse", "segment", "in.exr"];
        argv.extend(args);
        match Cli::try_parse_from(argv)
            .map_err(|e| e.to_string())?
            .command
        {
            Command::Segment(a) => a.segment.segmenter(),
            _ => unreachable!(),
        }
    }

    fn incremental(
        args: &[&str],
    ) -> Result<crate::systems::components::IncrementalSettings, String> {
        let mut argv = vec!["glimpse", "render"];
        argv.extend(args);
        match Cli::try_parse_from(argv)
            .map_err(|e| e.to_string())?
            .command
        {
            Command::Render(a) => a.incremental.settings(crate::model::PresetKind::Vc),
            _ => unreachable!(),
        }
    }

    /// `--display-nits` sets the threshold map's luminance scale (default 100 cd/m²); zero,
    /// negative or non-finite values are refused naming the flag.
    #[test]
    fn display_nits_reach_the_threshold_map() {
        assert_eq!(incremental(&[]).unwrap().threshold.nits_per_unit, 100.0);
        let s = incremental(&["--display-nits", "800"]).unwrap();
        assert_eq!(s.threshold.nits_per_unit, 800.0);
        for bad in ["0", "-5", "inf", "NaN"] {
            let e = incremental(&[&format!("--display-nits={bad}")]).unwrap_err();
            assert!(
                e.contains("--display-nits must be a positive"),
                "{bad}: {e}"
            );
        }
    }

    /// Defaults are the `glimpse()` preset; each switch turns off exactly its refinement.
    #[test]
    fn segment_flags_select_the_refinements() {
        assert_eq!(segmenter(&[]), Ok(Segmenter::default()));
        let ms = |args: &[&str]| match segmenter(args).unwrap() {
            Segmenter::MeanShift(p) => p,
            other => panic!("{other:?}"),
        };
        let base = MeanShiftParams::glimpse();
        assert_eq!(
            ms(&["--no-near-zero"]),
            MeanShiftParams {
                near_zero: None,
                ..base
            }
        );
        assert_eq!(
            ms(&["--no-adaptive-size"]),
            MeanShiftParams {
                min_region: MinRegion::Fixed(20),
                ..base
            }
        );
        assert_eq!(
            ms(&["--thesis-pruning"]),
            MeanShiftParams {
                min_region: MinRegion::Adaptive(AdaptiveMinRegion::THESIS),
                prune_order: PruneOrder::Passes,
                ..base
            }
        );
        assert_eq!(
            ms(&["--means-fusion"]),
            MeanShiftParams {
                fusion: Fusion::Means(MeanFusion::DEFAULT),
                ..base
            }
        );
        assert_eq!(
            ms(&["--boundary-refinement"]),
            MeanShiftParams {
                boundaries: Some(BoundaryRefinement::DEFAULT),
                ..base
            }
        );
        assert_eq!(ms(&["--preset", "robust"]), MeanShiftParams::robust());
        let robust = MeanShiftParams::robust();
        assert_eq!(
            ms(&[
                "--preset",
                "robust",
                "--no-strip-dissolve",
                "--no-neck-split",
                "--no-flat-levels",
                "--no-strip-sides"
            ]),
            MeanShiftParams {
                ramps: None,
                boundaries: Some(BoundaryRefinement {
                    necks: None,
                    flat_levels: false,
                    strip_sides: false,
                    ..BoundaryRefinement::DEFAULT
                }),
                bandwidth: base.bandwidth,
                ..robust
            }
        );
        assert_eq!(
            ms(&["--preset", "robust", "--near-zero"]),
            MeanShiftParams {
                near_zero: Some(crate::segment::NEAR_ZERO_EPSILON),
                bandwidth: base.bandwidth,
                ..robust
            }
        );
        assert!(segmenter(&["--near-zero", "--no-near-zero"]).is_err());
        // No boundary refinement, no neck split to switch off.
        assert_eq!(ms(&["--no-neck-split"]), base);
        assert_eq!(
            ms(&["--no-rounding"]),
            MeanShiftParams {
                rounding: None,
                ..base
            }
        );
        assert_eq!(
            ms(&["--no-geometry"]),
            MeanShiftParams {
                refine_with_geometry: false,
                ..base
            }
        );
        let p = ms(&["--hs", "7", "--hr", "0.05", "--rounding-radius", "4"]);
        assert_eq!(p.bandwidth.hs(), 7.0);
        assert_eq!(p.rounding.unwrap().radius, 4.0);
        assert_eq!(
            ms(&["--preset", "thesis"]).rounding.unwrap().mode,
            RoundingMode::Sequential
        );
        assert_eq!(ms(&["--preset", "edison"]).rounding, None);
        assert!(matches!(
            segmenter(&["--segment", "pyramid"]),
            Ok(Segmenter::Pyramid(_))
        ));
        assert!(matches!(segmenter(&["--edges"]), Ok(Segmenter::Edges(_))));
        assert!(segmenter(&["--edges", "--segment", "pyramid"]).is_err());
        assert!(segmenter(&["--hr", "-1"]).unwrap_err().contains("--hr"));
        assert!(segmenter(&["--hs", "1000"]).unwrap_err().contains("--hs"));
    }

    fn segment_args(args: &[&str]) -> SegmentArgs {
        let mut argv = vec!["glimpse", "segment", "in.exr"];
        argv.extend(args);
        match Cli::try_parse_from(argv).unwrap().command {
            Command::Segment(a) => a.segment,
            _ => unreachable!(),
        }
    }

    /// `--bandwidth` picks the kind, `--hs`/`--hr` the numbers; what is not given stays the
    /// preset's (every preset's is fixed 5 / 0.02, so no flag gives the old default).
    #[test]
    fn bandwidth_flags_reach_the_segmenter() {
        use crate::segment::Bandwidth;
        let bandwidth = |args: &[&str]| match segmenter(args) {
            Ok(Segmenter::MeanShift(p)) => Ok(p.bandwidth),
            Ok(other) => panic!("{other:?}"),
            Err(e) => Err(e),
        };
        let fixed = Bandwidth::Fixed { hs: 5.0, hr: 0.02 };
        assert_eq!(bandwidth(&[]), Ok(fixed));
        assert_eq!(bandwidth(&["--bandwidth", "fixed"]), Ok(fixed));
        assert_eq!(
            bandwidth(&["--bandwidth", "silverman"]),
            Ok(Bandwidth::Silverman { hs: 5.0 })
        );
        assert_eq!(
            bandwidth(&["--bandwidth", "silverman", "--hs", "3"]),
            Ok(Bandwidth::Silverman { hs: 3.0 })
        );
        assert_eq!(
            bandwidth(&["--bandwidth", "variable", "--hr", "0.05"]),
            Ok(Bandwidth::Variable { hs: 5.0, hr: 0.05 })
        );
        assert_eq!(
            bandwidth(&["--preset", "robust", "--bandwidth", "variable"]),
            Ok(Bandwidth::Variable { hs: 5.0, hr: 0.02 })
        );
        let e = bandwidth(&["--bandwidth", "silverman", "--hr", "0.1"]).unwrap_err();
        assert!(
            e.starts_with("--hr has no effect with --bandwidth silverman"),
            "{e}"
        );
        let e = bandwidth(&["--bandwidth", "variable", "--hs", "0"]).unwrap_err();
        assert_eq!(e, "--hs must be a positive number (got 0)");
        let e = segmenter(&["--bandwidth", "adaptive"]).unwrap_err();
        assert!(
            e.contains("invalid value 'adaptive' for '--bandwidth <MODE>'"),
            "{e}"
        );
        // A preset of another kind keeps it unless --bandwidth says otherwise; --hs and --hr
        // replace only its numbers.
        let silverman = Bandwidth::Silverman { hs: 4.0 };
        let variable = Bandwidth::Variable { hs: 6.0, hr: 0.1 };
        assert_eq!(segment_args(&[]).bandwidth(silverman), Ok(silverman));
        assert_eq!(segment_args(&[]).bandwidth(variable), Ok(variable));
        assert_eq!(
            segment_args(&["--hs", "3"]).bandwidth(variable),
            Ok(Bandwidth::Variable { hs: 3.0, hr: 0.1 })
        );
        assert_eq!(
            segment_args(&["--bandwidth", "fixed"]).bandwidth(variable),
            Ok(Bandwidth::Fixed { hs: 6.0, hr: 0.1 })
        );
        assert_eq!(
            segment_args(&["--bandwidth", "fixed"]).bandwidth(silverman),
            Ok(Bandwidth::Fixed { hs: 4.0, hr: 0.02 })
        );
        assert!(
            segment_args(&["--hr", "0.03"])
                .bandwidth(silverman)
                .is_err()
        );
    }

    /// `render` takes the segmenter flags; `--segment` does not clash with `--method`.
    #[test]
    fn render_takes_the_segmenter_flags() {
        let render = |args: &[&str]| {
            let mut argv = vec!["glimpse", "render"];
            argv.extend(args);
            match Cli::try_parse_from(argv)
                .map_err(|e| e.to_string())?
                .command
            {
                Command::Render(a) => Ok::<_, String>(a),
                _ => unreachable!(),
            }
        };
        assert_eq!(
            render(&[]).unwrap().segment.segmenter(),
            Ok(Segmenter::default())
        );
        let a = render(&[
            "--method",
            "vc",
            "--segment",
            "pyramid",
            "--threshold",
            "0.05",
        ])
        .unwrap();
        assert_eq!(a.method, "vc".parse::<Method>().unwrap());
        assert!(matches!(a.segment.segmenter(), Ok(Segmenter::Pyramid(p)) if p.threshold == 0.05));
        let a = render(&["--method", "vb", "--edges"]).unwrap();
        assert!(matches!(a.segment.segmenter(), Ok(Segmenter::Edges(_))));
        let e = render(&["--edges", "--segment", "pyramid"]).unwrap_err();
        assert!(e.contains("cannot be used with"), "{e}");
        let a = render(&["--preset", "thesis", "--bandwidth", "silverman"]).unwrap();
        match a.segment.segmenter() {
            Ok(Segmenter::MeanShift(p)) => {
                assert_eq!(
                    p.bandwidth,
                    crate::segment::Bandwidth::Silverman { hs: 5.0 }
                );
                assert_eq!(p.rounding, MeanShiftParams::thesis().rounding);
            }
            other => panic!("{other:?}"),
        }
    }
}
