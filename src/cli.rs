//! Command-line interface: argument types, parsed in one place.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::components::Method;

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
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// No progress bar and no summary; warnings and errors only.
    #[arg(short, long, global = true)]
    pub quiet: bool,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a scene.
    Render(RenderArgs),
    /// Describe a scene: objects, lights, camera, bounds.
    Info {
        /// A glTF file, or the name of a bundled scene (e.g. glass-egg).
        scene: String,
    },
    /// Measure ray-tracing or path-tracing throughput.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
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
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Rendering method.
    #[arg(long, value_enum, default_value_t = Method::Pt)]
    pub method: Method,
    /// Stop at this many samples per pixel.
    #[arg(long, default_value_t = 256)]
    pub spp: u32,
    /// Stop after this many seconds (checked after every pass), whichever comes first.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub time: Option<f64>,
    /// Write an intermediate image every SECONDS instead of at 1, 2, 4, … spp.
    #[arg(long, value_name = "SECONDS")]
    pub every: Option<f64>,
    /// Write no intermediate images (only the final image and the log).
    #[arg(long)]
    pub no_intermediates: bool,
    /// Longest path in segments (Mitsuba's max_depth: 1 = emitters only, 2 = direct light); -1 = unbounded.
    #[arg(long, default_value_t = 64, allow_hyphen_values = true)]
    pub max_depth: i32,
    /// Seed of the sample hash; same seed, scene and parameters give bit-identical images.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Final image (EXR; a PNG, the CSV log and the intermediates `<stem>.<step:04>.exr` go beside
    /// it) [default: out/<scene>/<method>.exr].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print wall time per system and per stage at exit.
    #[arg(long)]
    pub stats: bool,
    /// Write a Chrome/Perfetto trace of every system run to FILE.
    #[arg(long, value_name = "FILE")]
    pub trace_chrome: Option<PathBuf>,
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
