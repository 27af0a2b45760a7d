//! `glimpse report`: the options of the HTML (and Markdown) report, checked; the report itself
//! is [`crate::evaluation::report`].

use std::path::PathBuf;

use anyhow::{Result, bail};

use crate::{cli::ReportArgs, evaluation::report::ReportOptions};

/// `glimpse report`.
pub fn run(args: ReportArgs, quiet: bool) -> Result<()> {
    crate::evaluation::report::run(&options(args)?, quiet)
}

/// The report's options: the HTML page defaults to `DIR/report.html` of the first directory,
/// the Markdown's images to `<md stem>_files` (relative to the Markdown file); FLIP targets
/// must be positive.
pub fn options(args: ReportArgs) -> Result<ReportOptions> {
    if let Some(t) = args.flip.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
        bail!("--flip: every target must be a positive number (got {t})");
    }
    let html = args
        .output
        .clone()
        .unwrap_or_else(|| args.dirs[0].join("report.html"));
    let md_images = match (&args.md_images, &args.markdown) {
        (Some(d), _) => d.clone(),
        (None, Some(md)) => PathBuf::from(format!(
            "{}_files",
            md.file_stem().unwrap_or_default().to_string_lossy()
        )),
        (None, None) => PathBuf::new(),
    };
    if md_images.is_absolute() {
        bail!(
            "--md-images must be relative to the Markdown file (got {})",
            md_images.display()
        );
    }
    Ok(ReportOptions {
        dirs: args.dirs,
        html,
        markdown: args.markdown,
        md_images,
        title: args.title,
        flip_targets: args.flip,
    })
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;
    use crate::cli::{Cli, Command};

    fn options_of(flags: &[&str]) -> Result<ReportOptions> {
        let mut argv = vec!["glimpse", "report"];
        argv.extend(flags);
        match Cli::try_parse_from(argv).unwrap().command {
            Command::Report(a) => options(a),
            _ => unreachable!(),
        }
    }

    #[test]
    fn defaults_follow_the_first_directory_and_the_markdown_stem() {
        let o = options_of(&["runs", "more"]).unwrap();
        assert_eq!(o.html, PathBuf::from("runs/report.html"));
        assert_eq!(o.md_images, PathBuf::new());
        assert_eq!(o.flip_targets, [0.1]);
        assert_eq!(o.title, "glimpse report");
        let o =
            options_of(&["runs", "--markdown", "doc/RESULTS.md", "--flip", "0.05,0.2"]).unwrap();
        assert_eq!(o.md_images, PathBuf::from("RESULTS_files"));
        assert_eq!(o.flip_targets, [0.05, 0.2]);
        let o = options_of(&[
            "runs",
            "-o",
            "r.html",
            "--markdown",
            "a.md",
            "--md-images",
            "img",
        ])
        .unwrap();
        assert_eq!((o.html, o.md_images), ("r.html".into(), "img".into()));
    }

    #[test]
    fn bad_flip_targets_and_absolute_image_dirs_are_refused() {
        for bad in ["0", "-1", "inf"] {
            let e = options_of(&["runs", &format!("--flip={bad}")])
                .err()
                .unwrap();
            assert_eq!(
                e.to_string(),
                format!("--flip: every target must be a positive number (got {bad})")
            );
        }
        let e = options_of(&["runs", "--markdown", "a.md", "--md-images", "/tmp/x"])
            .err()
            .unwrap();
        assert_eq!(
            e.to_string(),
            "--md-images must be relative to the Markdown file (got /tmp/x)"
        );
    }
}
