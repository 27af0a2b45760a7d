//! `glimpse chart`: error against time, per-system timings and sweeps, drawn by
//! [`crate::evaluation::chart`].

use anyhow::{Result, bail};

use crate::{
    cli::{self, ChartCommand},
    evaluation::chart::{
        Chart, ChartOutput, Csv, SweepSpec, error_chart, sweep_panels, timing_chart, write_chart,
    },
};

impl From<&cli::ChartOutput> for ChartOutput {
    fn from(o: &cli::ChartOutput) -> Self {
        Self {
            output: o.output.clone(),
            size: o.size,
            title: o.title.clone(),
        }
    }
}

/// Runs a `glimpse chart` command.
pub fn run(cmd: &ChartCommand, quiet: bool) -> Result<()> {
    let (out, chart): (&cli::ChartOutput, Box<dyn Chart>) = match cmd {
        ChartCommand::Error { runs, out } => {
            let logs = runs
                .iter()
                .map(|p| {
                    let csv = Csv::read(p)?;
                    let name = match csv.header.iter().position(|h| h == "method") {
                        Some(m) => csv
                            .rows
                            .first()
                            .map(|r| r.1[m].clone())
                            .unwrap_or_else(|| csv.stem()),
                        None => csv.stem(),
                    };
                    Ok((name, csv))
                })
                .collect::<Result<Vec<_>>>()?;
            (out, Box::new(error_chart(&logs, out.title.clone())?))
        }
        ChartCommand::Timing {
            stats,
            min_fraction,
            out,
        } => {
            if !(*min_fraction >= 0.0 && *min_fraction < 1.0) {
                bail!("--min-fraction must be in [0, 1) (got {min_fraction})");
            }
            (
                out,
                Box::new(timing_chart(stats, *min_fraction, &out.into())?),
            )
        }
        ChartCommand::Sweep {
            csv,
            x,
            y,
            series,
            label,
            log_x,
            log_y,
            x_title,
            y_title,
            out,
        } => {
            if y_title.len() > y.len() {
                bail!(
                    "{} --y-title for {} --y column(s) ({})",
                    y_title.len(),
                    y.len(),
                    y.join(",")
                );
            }
            let csvs = csv
                .iter()
                .map(|p| Csv::read(p))
                .collect::<Result<Vec<_>>>()?;
            let panels = sweep_panels(
                &csvs,
                &SweepSpec {
                    x,
                    ys: y,
                    series: series.as_deref(),
                    label: label.as_deref(),
                    log_x: *log_x,
                    log_y: *log_y,
                    x_title: x_title.as_deref(),
                    y_titles: y_title,
                    title: out.title.clone(),
                },
            )?;
            (out, Box::new(panels))
        }
    };
    let (svg, png) = write_chart(&out.into(), chart.as_ref())?;
    if !quiet {
        eprintln!("wrote {} and {}", svg.display(), png.display());
    }
    Ok(())
}
