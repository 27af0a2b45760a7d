//! The `glimpse` command: parses the command line, installs logging and runs the command
//! (the work is in [`glimpse::commands`]).

use std::{path::PathBuf, process::ExitCode};

use anyhow::{Context, Result};
use clap::{CommandFactory, FromArgMatches};
use glimpse::{
    cli::{Cli, Command},
    commands,
    timing::{TimingLayer, Timings},
};
use tracing_subscriber::{EnvFilter, Layer, layer::SubscriberExt, util::SubscriberInitExt};

fn main() -> ExitCode {
    restore_sigpipe();
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let ignored = glimpse::cli::ignored::warnings(&cli, &matches);
    match run(cli, &ignored) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A closed stdout (`glimpse compare … | head -1`) ends the process quietly, as it does any
/// Unix filter, instead of panicking in `println!`: Rust ignores SIGPIPE, so restore its
/// default action. Outputs are written to a temporary name and renamed, so nothing is left
/// half-written.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any thread exists; SIG_DFL is a valid action
    // for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Installs logging (stderr), the timing layer and, if asked, the Chrome trace writer.
fn init_tracing(
    verbose: u8,
    quiet: bool,
    chrome: Option<&PathBuf>,
    timings: &Timings,
) -> Result<Option<tracing_chrome::FlushGuard>> {
    let level = match (quiet, verbose) {
        (true, _) => "warn",
        (false, 0) => "warn",
        (false, 1) => "info",
        (false, 2) => "debug",
        _ => "trace",
    };
    let filter = EnvFilter::try_from_env("GLIMPSE_LOG")
        .unwrap_or_else(|_| EnvFilter::new(format!("glimpse={level},warn")));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .with_filter(filter);
    let (chrome_layer, guard) = match chrome {
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            let (layer, guard) = tracing_chrome::ChromeLayerBuilder::new()
                .file(path)
                .include_args(true)
                .build();
            (Some(layer), Some(guard))
        }
        None => (None, None),
    };
    tracing_subscriber::registry()
        .with(fmt)
        .with(TimingLayer::new(timings.clone()))
        .with(chrome_layer)
        .try_init()
        .ok();
    Ok(guard)
}

/// Runs the command; `ignored`: the warnings of flags the run ignores, logged first.
fn run(cli: Cli, ignored: &[String]) -> Result<()> {
    let timings = Timings::default();
    let chrome = match &cli.command {
        Command::Render(r) => r.trace_chrome.clone(),
        _ => None,
    };
    let guard = init_tracing(cli.verbose, cli.quiet, chrome.as_ref(), &timings)?;
    for w in ignored {
        tracing::warn!("{w}");
    }
    let quiet = cli.quiet;
    let result = match cli.command {
        Command::Render(args) => commands::render::run(args, quiet, &timings),
        Command::Reference(args) => commands::reference::run(args, quiet, &timings),
        Command::Chart { what } => glimpse::commands::chart::run(&what, quiet),
        Command::Report(args) => commands::report::run(args, quiet),
        Command::Info { scene } => commands::info::run(scene.as_deref()),
        Command::Estimate(args) => commands::estimate::run(args, quiet, &timings),
        Command::Segment(args) => commands::segment::run(args, quiet),
        Command::Bench { what } => commands::bench::run(what),
        Command::Compare {
            test,
            reference,
            map,
        } => commands::compare::run(&test, &reference, map.as_deref()),
    };
    drop(guard);
    result
}
