//! `glimpse report DIR...`: one self-contained HTML page (and optionally Markdown) of the runs
//! in one or more directories — per scene the error-against-time chart, each method's contact
//! sheet, the accuracy table (first and final image, time to a FLIP target, components) and the
//! per-system preprocessing table (thesis Tables 7.1–7.5: systems × methods, medians over the
//! runs present); then the step-0 approximations and the D/k sweeps when the directory has them.
//!
//! A directory is either the layout `benches/results/run.sh` writes
//! (`runs/<scene>/<method>/<method>.csv` + contact sheets, `pre/run<N>/<scene>.<method>.json`
//! from `--stats-json`, `approx/<scene>/<approximation>.csv`, `sweep/<scene>.k<K>.csv` from
//! `bench estimate --csv`), or a plain directory of `glimpse render` outputs (`<stem>.csv`,
//! `<stem>.sheet.png`, any `--stats-json` reports `*.json`), whose scene is the directory's
//! name and whose methods are the stems (render's default `out/<scene>/<method>.exr`).

use std::{
    collections::BTreeMap,
    fmt::Write as _,
    path::{Path, PathBuf},
};

use anyhow::{Context, Result, bail};

use crate::{
    evaluation::chart::{self, Csv},
    evaluation::features::{Feature, Visible},
    image::write_atomically,
    timing::TimingReport,
};

/// Options of `glimpse report`.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    pub dirs: Vec<PathBuf>,
    pub html: PathBuf,
    pub markdown: Option<PathBuf>,
    /// Directory of the Markdown's images, relative to the Markdown file's directory.
    pub md_images: PathBuf,
    pub title: String,
    /// FLIP targets of the accuracy table ("time to reach FLIP ≤ x").
    pub flip_targets: Vec<f64>,
}

/// Where the generated part of an existing Markdown file starts and ends; text outside the
/// markers is kept.
pub const BEGIN_MARKER: &str =
    "<!-- BEGIN glimpse report (generated; edit outside the markers) -->";
pub const END_MARKER: &str = "<!-- END glimpse report -->";

/// Order of the known methods in tables and charts (others after them, alphabetically).
const METHOD_ORDER: [&str; 9] = [
    "pt",
    "pt+oidn",
    "om",
    "om+ab",
    "vb",
    "vb+ab",
    "vc",
    "vc+ab",
    "reference",
];
const SCENE_ORDER: [&str; 4] = ["glass-egg", "cornell-bunny", "metal-ring", "two-rooms"];
/// Stages whose systems are preprocessing (before the first component is rendered).
const PRE_STAGES: [&str; 6] = [
    "Prepare",
    "ShootPhotons",
    "Estimate",
    "Segment",
    "Components",
    "Prioritise",
];

fn rank(order: &[&str], name: &str) -> (usize, String) {
    (
        order.iter().position(|m| *m == name).unwrap_or(order.len()),
        name.to_string(),
    )
}

// ---------------------------------------------------------------------------------------------
// Reading

/// One row of a render's CSV log.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRow {
    pub line: usize,
    pub step: String,
    pub spp: Option<f64>,
    pub seconds: f64,
    pub file: String,
    pub component: String,
    pub relmse: Option<f64>,
    pub flip: Option<f64>,
    /// `shadow_error,caustic_error`: the feature error over the reference's masks.
    pub features: [Option<f64>; 2],
}

/// A render's CSV log (`step,pass,spp,seconds,file,component,relmse,flip,shadow_error,caustic_error`;
/// the error columns may be missing).
#[derive(Clone, Debug)]
pub struct RunLog {
    pub csv: Csv,
    pub rows: Vec<LogRow>,
}

/// The columns every render log has.
const LOG_COLUMNS: [&str; 6] = ["step", "pass", "spp", "seconds", "file", "component"];

/// Whether `path` is a render log (by its header).
fn is_render_log(path: &Path) -> bool {
    csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .and_then(|mut r| r.headers().cloned())
        .is_ok_and(|h| h.iter().take(LOG_COLUMNS.len()).eq(LOG_COLUMNS))
}

impl RunLog {
    /// Reads a render log; a bad field is an error naming the file, line and column.
    pub fn read(path: &Path) -> Result<Self> {
        let csv = Csv::read(path)?;
        let hint = "; expected the CSV log of `glimpse render`";
        let col = |n: &str| csv.column(n, hint);
        let (st, sp, se, fi, co) = (
            col("step")?,
            col("spp")?,
            col("seconds")?,
            col("file")?,
            col("component")?,
        );
        let rel = csv.header.iter().position(|h| h == "relmse");
        let fl = csv.header.iter().position(|h| h == "flip");
        let fe = Feature::ALL.map(|f| csv.header.iter().position(|h| h == f.column()));
        let mut rows = Vec::new();
        for row in &csv.rows {
            let seconds = csv.number(row, se)?.with_context(|| {
                format!("{}:{}: column 'seconds' is empty", path.display(), row.0)
            })?;
            let step = row.1[st].clone();
            if step != "final" && step.parse::<u64>().is_err() {
                bail!(
                    "{}:{}: column 'step' is '{step}', not a step number or 'final'",
                    path.display(),
                    row.0
                );
            }
            rows.push(LogRow {
                line: row.0,
                step,
                spp: csv.number(row, sp)?,
                seconds,
                file: row.1[fi].clone(),
                component: row.1[co].clone(),
                relmse: rel.map(|c| csv.number(row, c)).transpose()?.flatten(),
                flip: fl.map(|c| csv.number(row, c)).transpose()?.flatten(),
                features: [
                    fe[0].map(|c| csv.number(row, c)).transpose()?.flatten(),
                    fe[1].map(|c| csv.number(row, c)).transpose()?.flatten(),
                ],
            });
        }
        if rows.is_empty() {
            bail!("{}: a header but no rows", path.display());
        }
        Ok(Self { csv, rows })
    }

    /// Whether the log is of an incremental run (step 0 is the approximation).
    pub fn incremental(&self) -> bool {
        self.rows
            .first()
            .is_some_and(|r| r.step == "0" && r.component.starts_with("approximation"))
    }

    /// The first measured image (not the final row).
    pub fn first(&self) -> Option<&LogRow> {
        self.rows
            .iter()
            .find(|r| r.step != "final" && (r.flip.is_some() || r.relmse.is_some()))
    }

    /// The last row (the final image).
    pub fn last(&self) -> &LogRow {
        self.rows.last().expect("a log has rows")
    }

    /// The first time an image's FLIP is at most `target`.
    pub fn reach(&self, target: f64) -> Option<f64> {
        self.rows
            .iter()
            .find(|r| r.flip.is_some_and(|f| f <= target))
            .map(|r| r.seconds)
    }

    /// When the reference's shadow and caustic became visible for good
    /// ([`crate::evaluation::features`]); `None` when the log has no feature column values.
    pub fn visible(&self) -> Option<[Visible; 3]> {
        let seconds: Vec<f64> = self.rows.iter().map(|r| r.seconds).collect();
        let column =
            |f: usize| -> Vec<Option<f64>> { self.rows.iter().map(|r| r.features[f]).collect() };
        let (shadow, caustic) = (column(0), column(1));
        let v = crate::evaluation::features::visible_times(&seconds, [&shadow, &caustic]);
        (v[2] != Visible::Absent).then_some(v)
    }

    /// The rendered components' statuses (incremental logs: every step after 0).
    pub fn statuses(&self) -> Vec<String> {
        if !self.incremental() {
            return Vec::new();
        }
        self.rows
            .iter()
            .filter(|r| r.step != "0" && r.step != "final" && !r.component.is_empty())
            .map(|r| status_of(&r.component))
            .collect()
    }

    /// "approximation of N components" in step 0 (newer logs).
    pub fn formed(&self) -> Option<usize> {
        let c = &self.rows.first()?.component;
        c.strip_prefix("approximation of ")?
            .strip_suffix(" components")?
            .parse()
            .ok()
    }

    fn measured(&self) -> bool {
        self.rows
            .iter()
            .any(|r| r.flip.is_some() || r.relmse.is_some())
    }
}

/// The status at the end of a component log entry (`26 direct 494 px 64 spp 0.006 s
/// converged`, `… s capped-time blended`, `68 caustic 28788 px photon-map`).
fn status_of(component: &str) -> String {
    match component.rfind(" s ") {
        Some(i) => component[i + 3..].to_string(),
        None => component
            .rsplit(' ')
            .next()
            .unwrap_or(component)
            .to_string(),
    }
}

/// "components: N formed" in a run's stderr summary.
fn formed_in_summary(path: &Path) -> Option<usize> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines().find_map(|l| {
        let rest = &l[l.find("components: ")? + "components: ".len()..];
        rest.split_once(" formed")?.0.parse().ok()
    })
}

/// One run of a method on a scene.
#[derive(Clone, Debug)]
pub struct Run {
    pub scene: String,
    pub method: String,
    pub log: RunLog,
    /// The contact sheet (`<stem>.sheet.png`), if the run wrote one.
    pub sheet: Option<PathBuf>,
    /// Components formed, from the log or a summary beside it.
    pub formed: Option<usize>,
}

/// An approximation's step-0 image (`approx/<scene>/<name>.csv`).
#[derive(Clone, Debug)]
pub struct Approximation {
    pub name: String,
    pub first: LogRow,
    /// "61.2 MB of references in 0.166 s" from the run's `-v` log, if there.
    pub note: Option<String>,
}

/// Everything found for one scene.
#[derive(Debug, Default)]
pub struct SceneData {
    pub name: String,
    pub runs: Vec<Run>,
    pub timings: Vec<(PathBuf, TimingReport)>,
    pub approximations: Vec<Approximation>,
    pub sweeps: Vec<Csv>,
}

/// What the directories hold, by scene.
#[derive(Debug, Default)]
pub struct Found {
    pub scenes: BTreeMap<(usize, String), SceneData>,
}

impl Found {
    fn scene(&mut self, name: &str) -> &mut SceneData {
        self.scenes
            .entry(rank(&SCENE_ORDER, name))
            .or_insert_with(|| SceneData {
                name: name.to_string(),
                ..Default::default()
            })
    }
}

fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the directory {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    Ok(v)
}

fn has_ext(p: &Path, ext: &str) -> bool {
    p.extension().is_some_and(|e| e == ext)
}

fn name_of(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn stem_of(p: &Path) -> String {
    p.file_stem()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The render log of a method directory: `<method>.csv`, else its only render log.
fn method_log(dir: &Path, method: &str) -> Result<Option<PathBuf>> {
    let own = dir.join(format!("{method}.csv"));
    if own.is_file() {
        return Ok(Some(own));
    }
    let logs: Vec<PathBuf> = sorted_entries(dir)?
        .into_iter()
        .filter(|p| has_ext(p, "csv") && is_render_log(p))
        .collect();
    match logs.len() {
        0 => Ok(None),
        1 => Ok(logs.into_iter().next()),
        _ => bail!(
            "{}: {} render logs ({}) and no {method}.csv to choose",
            dir.display(),
            logs.len(),
            logs.iter()
                .map(|p| name_of(p))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The contact sheet beside `log`: `<stem>.sheet.png`, else the directory's only `*.sheet.png`.
fn sheet_beside(log: &Path) -> Option<PathBuf> {
    let dir = log.parent()?;
    let own = dir.join(format!("{}.sheet.png", stem_of(log)));
    if own.is_file() {
        return Some(own);
    }
    let sheets: Vec<PathBuf> = sorted_entries(dir)
        .ok()?
        .into_iter()
        .filter(|p| name_of(p).ends_with(".sheet.png"))
        .collect();
    (sheets.len() == 1).then(|| sheets[0].clone())
}

fn read_run(scene: &str, method: &str, log: &Path, root: &Path) -> Result<Run> {
    let run = RunLog::read(log)?;
    let dir = log.parent().unwrap_or(Path::new("."));
    let formed = run.formed().or_else(|| {
        if !run.incremental() {
            return None;
        }
        let mut candidates = vec![
            dir.join("summary.txt"),
            dir.join(format!("{}.txt", stem_of(log))),
        ];
        candidates.push(root.join("pre/run1").join(format!("{scene}.{method}.txt")));
        candidates.push(root.join("pre").join(format!("{scene}.{method}.txt")));
        candidates.iter().find_map(|p| formed_in_summary(p))
    });
    Ok(Run {
        scene: scene.to_string(),
        method: method.to_string(),
        sheet: if run.incremental() {
            sheet_beside(log)
        } else {
            None
        },
        log: run,
        formed,
    })
}

fn add_timing(found: &mut Found, path: &Path) -> Result<()> {
    let report = chart::read_timing_report(path)?;
    found
        .scene(&report.scene.clone())
        .timings
        .push((path.to_path_buf(), report));
    Ok(())
}

/// Reads every run in `dir` into `found`.
pub fn discover(dir: &Path, found: &mut Found) -> Result<()> {
    if !dir.is_dir() {
        bail!("{}: not a directory", dir.display());
    }
    let runs = dir.join("runs");
    let layout = runs.is_dir() || dir.join("pre").is_dir() || dir.join("approx").is_dir();
    if layout {
        if runs.is_dir() {
            for scene_dir in sorted_entries(&runs)?.into_iter().filter(|p| p.is_dir()) {
                let scene = name_of(&scene_dir);
                for mdir in sorted_entries(&scene_dir)?
                    .into_iter()
                    .filter(|p| p.is_dir())
                {
                    let method = name_of(&mdir);
                    if let Some(log) = method_log(&mdir, &method)? {
                        let run = read_run(&scene, &method, &log, dir)?;
                        found.scene(&scene).runs.push(run);
                    }
                }
            }
        }
        let pre = dir.join("pre");
        if pre.is_dir() {
            let run_dirs: Vec<PathBuf> = sorted_entries(&pre)?
                .into_iter()
                .filter(|p| p.is_dir() && name_of(p).starts_with("run"))
                .collect();
            // The per-run directories when there are any (pre/*.json may be copies of one).
            let dirs = if run_dirs.is_empty() {
                vec![pre]
            } else {
                run_dirs
            };
            for d in dirs {
                for j in sorted_entries(&d)?
                    .into_iter()
                    .filter(|p| has_ext(p, "json"))
                {
                    add_timing(found, &j)?;
                }
            }
        }
        let approx = dir.join("approx");
        if approx.is_dir() {
            for scene_dir in sorted_entries(&approx)?.into_iter().filter(|p| p.is_dir()) {
                let scene = name_of(&scene_dir);
                for csv in sorted_entries(&scene_dir)?
                    .into_iter()
                    .filter(|p| has_ext(p, "csv"))
                {
                    let log = RunLog::read(&csv)?;
                    let Some(first) = log.first().cloned() else {
                        continue;
                    };
                    let note = std::fs::read_to_string(csv.with_extension("txt"))
                        .ok()
                        .and_then(|t| {
                            t.lines().find_map(|l| {
                                let i = l.find("photon approximation (")?;
                                let rest = &l[i..];
                                Some(rest[rest.find("): ")? + 3..].trim().to_string())
                            })
                        });
                    found.scene(&scene).approximations.push(Approximation {
                        name: stem_of(&csv),
                        first,
                        note,
                    });
                }
            }
        }
    } else {
        // A plain directory of render outputs: scene = its name, method = each log's stem.
        let scene = std::fs::canonicalize(dir)
            .map(|d| name_of(&d))
            .unwrap_or_else(|_| name_of(dir));
        for p in sorted_entries(dir)? {
            if has_ext(&p, "csv") && is_render_log(&p) {
                let run = read_run(&scene, &stem_of(&p), &p, dir)?;
                found.scene(&scene).runs.push(run);
            } else if has_ext(&p, "json") {
                add_timing(found, &p)?;
            }
        }
    }
    let sweep = dir.join("sweep");
    if sweep.is_dir() {
        for p in sorted_entries(&sweep)?
            .into_iter()
            .filter(|p| has_ext(p, "csv"))
        {
            let csv = Csv::read(&p)?;
            let sc = csv.column("scene", "; expected a `glimpse bench estimate --csv` file")?;
            for c in ["k", "overlap", "seconds", "rel_l1"] {
                csv.column(c, "; expected a `glimpse bench estimate --csv` file")?;
            }
            let Some(scene) = csv.rows.first().map(|r| r.1[sc].clone()) else {
                continue;
            };
            found.scene(&scene).sweeps.push(csv);
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Tables

/// A number with three significant digits (0.0210, 0.299, 6.14, 40.1); "—" for none.
pub fn sig3(v: Option<f64>) -> String {
    match v {
        None => "—".into(),
        Some(v) => {
            if v == 0.0 {
                return "0".into();
            }
            let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 8) as usize;
            format!("{v:.digits$}")
        }
    }
}

/// Seconds as in the tables: 0.47 s, 12.8 s.
fn secs(v: f64) -> String {
    if v < 10.0 {
        format!("{v:.2} s")
    } else {
        format!("{v:.1} s")
    }
}

/// A table: header and rows of cells.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

/// The accuracy table of one scene's runs.
pub fn accuracy_table(runs: &[Run], targets: &[f64]) -> Table {
    let mut header = vec!["method".to_string(), "first image: s, FLIP, relMSE".into()];
    header.extend(targets.iter().map(|t| format!("FLIP ≤ {t} at")));
    header.push("final image: s, FLIP, relMSE".into());
    header.push("components rendered".into());
    let rows = runs
        .iter()
        .map(|r| {
            let l = &r.log;
            let triple = |row: Option<&LogRow>| match row {
                Some(x) => format!("{}, {}, {}", secs(x.seconds), sig3(x.flip), sig3(x.relmse)),
                None => "—".into(),
            };
            let mut cells = vec![r.method.to_uppercase(), triple(l.first())];
            for &t in targets {
                cells.push(l.reach(t).map_or("never".into(), secs));
            }
            cells.push(triple(Some(l.last())));
            cells.push(if l.incremental() {
                let st = l.statuses();
                let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
                for s in &st {
                    *counts.entry(s.as_str()).or_default() += 1;
                }
                let detail = counts
                    .iter()
                    .map(|(s, n)| format!("{n} {s}"))
                    .collect::<Vec<_>>()
                    .join(", ");
                let total = r.formed.map_or("?".into(), |n| n.to_string());
                if detail.is_empty() {
                    format!("{} of {total}", st.len())
                } else {
                    format!("{} of {total} ({detail})", st.len())
                }
            } else {
                "—".into()
            });
            cells
        })
        .collect();
    Table {
        caption: "Error against the reference (HDR-FLIP, relMSE) of the first and the final image"
            .into(),
        header,
        rows,
    }
}

/// Table 7.3's question for one scene's runs: when the shadow and the caustic became visible
/// (the criterion of [`crate::evaluation::features`]); `None` when no run's log has feature columns.
pub fn visible_table(runs: &[Run]) -> Option<Table> {
    let rows: Vec<Vec<String>> = runs
        .iter()
        .filter_map(|r| {
            let v = r.log.visible()?;
            let mut cells = vec![r.method.to_uppercase()];
            cells.extend(v.iter().map(|v| v.text()));
            Some(cells)
        })
        .collect();
    (!rows.is_empty()).then(|| Table {
        caption: format!(
            "Time until the shadow and the caustic are visible (Table 7.3): from the first image on which the feature error (blurred luminance, relative, over the reference's shadow / caustic mask) stays ≤ {} (run time, analysis included)",
            crate::evaluation::features::VISIBLE_ERROR
        ),
        header: ["method", "shadow", "caustic", "both"].map(String::from).to_vec(),
        rows,
    })
}

/// The median of `v` (non-empty).
pub fn median(v: &[f64]) -> f64 {
    crate::evaluation::bench::median(v.to_vec())
}

/// Per-system preprocessing times (rows) per method (columns): medians over each method's
/// reports; a system a report lacks counts as 0 s in it, a system no report of a method has
/// is "—". Then the preprocessing total (median of each run's sum) and the wall time.
pub fn timing_table(reports: &[&TimingReport]) -> Table {
    let mut methods: BTreeMap<(usize, String), Vec<&TimingReport>> = BTreeMap::new();
    for r in reports {
        methods
            .entry(rank(&METHOD_ORDER, &r.method))
            .or_default()
            .push(r);
    }
    let stage_rank = |s: &str| PRE_STAGES.iter().position(|p| *p == s);
    // (stage rank, stage, system) in pipeline order, first seen first within a stage.
    let mut systems: Vec<(usize, String, String)> = Vec::new();
    for r in reports {
        for s in &r.systems {
            if let Some(k) = stage_rank(&s.stage) {
                let key = (k, s.stage.clone(), s.system.clone());
                if !systems.contains(&key) {
                    systems.push(key);
                }
            }
        }
    }
    systems.sort_by_key(|s| s.0);
    let mut header = vec!["system".to_string()];
    header.extend(methods.iter().map(|((_, m), rs)| {
        format!(
            "{} ({} run{})",
            m.to_uppercase(),
            rs.len(),
            if rs.len() == 1 { "" } else { "s" }
        )
    }));
    let cell = |rs: &[&TimingReport], f: &dyn Fn(&TimingReport) -> Option<f64>| {
        let v: Vec<Option<f64>> = rs.iter().map(|r| f(r)).collect();
        if v.iter().all(Option::is_none) {
            "—".to_string()
        } else {
            let v: Vec<f64> = v.into_iter().map(|x| x.unwrap_or(0.0)).collect();
            format!("{:.3}", median(&v))
        }
    };
    let mut rows = Vec::new();
    for (_, stage, system) in &systems {
        let mut row = vec![format!("{stage} · {system}")];
        for rs in methods.values() {
            row.push(cell(rs, &|r: &TimingReport| {
                let found: Vec<f64> = r
                    .systems
                    .iter()
                    .filter(|s| &s.stage == stage && &s.system == system)
                    .map(|s| s.seconds)
                    .collect();
                (!found.is_empty()).then(|| found.iter().sum())
            }));
        }
        rows.push(row);
    }
    let mut total = vec!["**preprocessing total**".to_string()];
    let mut wall = vec!["wall clock (whole run)".to_string()];
    for rs in methods.values() {
        total.push(format!(
            "**{}**",
            cell(rs, &|r: &TimingReport| Some(pre_total(r)))
        ));
        wall.push(cell(rs, &|r: &TimingReport| Some(r.wall_seconds)));
    }
    rows.push(total);
    rows.push(wall);
    Table {
        caption: "Preprocessing per system, seconds (median over the runs)".into(),
        header,
        rows,
    }
}

/// The sum of a report's preprocessing systems.
pub fn pre_total(r: &TimingReport) -> f64 {
    r.systems
        .iter()
        .filter(|s| PRE_STAGES.contains(&s.stage.as_str()))
        .map(|s| s.seconds)
        .sum()
}

/// Per method, a report of the per-system medians (for the timing chart).
fn median_reports(reports: &[&TimingReport]) -> Vec<TimingReport> {
    let mut methods: BTreeMap<(usize, String), Vec<&TimingReport>> = BTreeMap::new();
    for r in reports {
        methods
            .entry(rank(&METHOD_ORDER, &r.method))
            .or_default()
            .push(r);
    }
    methods
        .into_values()
        .map(|rs| {
            let mut out = rs[0].clone();
            out.wall_seconds = median(&rs.iter().map(|r| r.wall_seconds).collect::<Vec<_>>());
            let mut keys: Vec<(String, String)> = Vec::new();
            for r in &rs {
                for s in &r.systems {
                    let k = (s.stage.clone(), s.system.clone());
                    if PRE_STAGES.contains(&s.stage.as_str()) && !keys.contains(&k) {
                        keys.push(k);
                    }
                }
            }
            out.systems = keys
                .into_iter()
                .map(|(stage, system)| {
                    let v: Vec<f64> = rs
                        .iter()
                        .map(|r| {
                            r.systems
                                .iter()
                                .filter(|s| s.stage == stage && s.system == system)
                                .map(|s| s.seconds)
                                .sum()
                        })
                        .collect();
                    crate::timing::TimingRow {
                        stage,
                        system,
                        calls: 1,
                        seconds: median(&v),
                    }
                })
                .collect();
            out
        })
        .collect()
}

fn approximation_table(a: &[Approximation]) -> Table {
    Table {
        caption: "The approximation at step 0 (before any component is rendered)".into(),
        header: vec![
            "approximation".into(),
            "FLIP".into(),
            "relMSE".into(),
            "memory / time".into(),
        ],
        rows: a
            .iter()
            .map(|x| {
                vec![
                    x.name.clone(),
                    sig3(x.first.flip),
                    sig3(x.first.relmse),
                    x.note.clone().unwrap_or_default(),
                ]
            })
            .collect(),
    }
}

// ---------------------------------------------------------------------------------------------
// Output

/// A picture in the report: PNG bytes (and the SVG for charts).
struct Figure {
    /// File name when written beside the Markdown.
    file: String,
    alt: String,
    png: Vec<u8>,
    svg: Option<String>,
}

enum Block {
    Heading(u8, String),
    Text(String),
    Table(Table),
    Figures(Vec<Figure>),
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for i in 0..4 {
            if i <= c.len() {
                out.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// `**x**` → `<b>x</b>` for HTML cells.
fn cell_html(s: &str) -> String {
    match s.strip_prefix("**").and_then(|x| x.strip_suffix("**")) {
        Some(x) => format!("<b>{}</b>", esc(x)),
        None => esc(s),
    }
}

fn chart_figure(file: &str, alt: &str, size: (u32, u32), c: &dyn chart::Chart) -> Result<Figure> {
    let (svg, rgb) = chart::render_chart(size, c)?;
    let png = crate::image::encode_png_rgb8(size.0 as usize, size.1 as usize, &rgb)?;
    // The SVG goes inline into the HTML page: no XML declaration.
    let svg = match svg.find("<svg") {
        Some(i) => svg[i..].to_string(),
        None => svg,
    };
    Ok(Figure {
        file: file.into(),
        alt: alt.into(),
        png,
        svg: Some(svg),
    })
}

fn build(found: &Found, opts: &ReportOptions) -> Result<Vec<Block>> {
    let mut blocks = Vec::new();
    let targets = &opts.flip_targets;
    for scene in found.scenes.values() {
        blocks.push(Block::Heading(2, scene.name.clone()));
        let mut runs = scene.runs.clone();
        runs.sort_by_key(|r| rank(&METHOD_ORDER, &r.method));
        let measured: Vec<(String, Csv)> = runs
            .iter()
            .filter(|r| r.log.measured())
            .map(|r| (r.method.clone(), r.log.csv.clone()))
            .collect();
        if !runs.is_empty() {
            if measured.is_empty() {
                blocks.push(Block::Text(
                    "No run was measured against a reference (render with `--reference REF.exr`)."
                        .into(),
                ));
            } else {
                let c = chart::error_chart(
                    &measured,
                    Some(format!("{}: error against time", scene.name)),
                )?;
                blocks.push(Block::Figures(vec![chart_figure(
                    &format!("{}.error.png", scene.name),
                    &format!("{}: error against time", scene.name),
                    (1000, 750),
                    &c,
                )?]));
            }
            blocks.push(Block::Table(accuracy_table(&runs, targets)));
            if let Some(t) = visible_table(&runs) {
                blocks.push(Block::Table(t));
            }
            let sheets: Vec<Figure> = runs
                .iter()
                .filter_map(|r| r.sheet.as_ref().map(|s| (r, s)))
                .map(|(r, s)| {
                    let png =
                        std::fs::read(s).with_context(|| format!("cannot read {}", s.display()))?;
                    if !png.starts_with(b"\x89PNG\r\n\x1a\n") {
                        bail!("{}: not a PNG file", s.display());
                    }
                    Ok(Figure {
                        file: format!("{}.{}.sheet.png", scene.name, r.method),
                        alt: format!("{} {}: the first intermediates", scene.name, r.method),
                        png,
                        svg: None,
                    })
                })
                .collect::<Result<_>>()?;
            if !sheets.is_empty() {
                blocks.push(Block::Heading(3, "Contact sheets".into()));
                blocks.push(Block::Figures(sheets));
            }
        }
        if !scene.timings.is_empty() {
            blocks.push(Block::Heading(3, "Preprocessing per system".into()));
            let reports: Vec<&TimingReport> = scene.timings.iter().map(|t| &t.1).collect();
            let medians = median_reports(&reports);
            let bars = chart::timing_bars(
                &medians,
                0.001,
                Some(format!(
                    "{}: preprocessing per system (medians)",
                    scene.name
                )),
            )?;
            blocks.push(Block::Figures(vec![chart_figure(
                &format!("{}.timing.png", scene.name),
                &format!("{}: preprocessing per system", scene.name),
                (1000, 750),
                &bars,
            )?]));
            blocks.push(Block::Table(timing_table(&reports)));
        }
        if !scene.approximations.is_empty() {
            blocks.push(Block::Heading(3, "The approximation at step 0".into()));
            let mut a = scene.approximations.clone();
            a.sort_by_key(|x| rank(&["uniform", "photon", "lean"], &x.name));
            blocks.push(Block::Table(approximation_table(&a)));
        }
        if !scene.sweeps.is_empty() {
            blocks.push(Block::Heading(
                3,
                "Overlap D and k of the adaptive grid".into(),
            ));
            let ys = ["rel_l1".to_string(), "ref_l1".to_string()];
            let has_ref = scene
                .sweeps
                .iter()
                .all(|c| c.header.iter().any(|h| h == "ref_l1"));
            let ys = if has_ref { &ys[..] } else { &ys[..1] };
            let titles = [
                "rel. L1 vs the full estimate".to_string(),
                "rel. L1 vs the reference".to_string(),
            ];
            // Lines in increasing k (the files' order is by name: k160 before k40).
            let mut sweeps = scene.sweeps.clone();
            sweeps.sort_by(|a, b| {
                let k = |c: &Csv| {
                    let col = c.header.iter().position(|h| h == "k");
                    col.and_then(|i| c.rows.first()?.1[i].parse::<f64>().ok())
                        .unwrap_or(f64::INFINITY)
                };
                k(a).total_cmp(&k(b))
            });
            let panels = chart::sweep_panels(
                &sweeps,
                &chart::SweepSpec {
                    x: "seconds",
                    ys,
                    series: Some("k"),
                    label: Some("overlap"),
                    log_x: false,
                    log_y: false,
                    x_title: Some("analysis time [s] (points: overlap D; under load, relative)"),
                    y_titles: &titles,
                    title: Some(format!("{}: overlap D and k", scene.name)),
                },
            )?;
            blocks.push(Block::Figures(vec![chart_figure(
                &format!("{}.sweep.png", scene.name),
                &format!("{}: analysis time against estimate error", scene.name),
                (1000, 1000),
                &panels,
            )?]));
        }
    }
    Ok(blocks)
}

fn html(blocks: &[Block], title: &str, sources: &str) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n\
         <style>\nbody {{ font-family: sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }}\n\
         th, td {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }}\n\
         th {{ background: #f2f2f2; }}\ncaption {{ text-align: left; font-style: italic; padding: 0.3em 0; }}\n\
         figure {{ margin: 1em 0; }}\nfigure svg, figure img {{ max-width: 100%; height: auto; }}\n\
         </style>\n</head>\n<body>\n<h1>{t}</h1>\n<p>{s}</p>\n",
        t = esc(title),
        s = esc(sources)
    );
    for b in blocks {
        match b {
            Block::Heading(n, t) => {
                let _ = writeln!(h, "<h{n}>{}</h{n}>", esc(t));
            }
            Block::Text(t) => {
                let _ = writeln!(h, "<p>{}</p>", esc(t));
            }
            Block::Table(t) => {
                let _ = writeln!(h, "<table>\n<caption>{}</caption>", esc(&t.caption));
                h += "<tr>";
                for c in &t.header {
                    let _ = write!(h, "<th>{}</th>", esc(c));
                }
                h += "</tr>\n";
                for r in &t.rows {
                    h += "<tr>";
                    for c in r {
                        let _ = write!(h, "<td>{}</td>", cell_html(c));
                    }
                    h += "</tr>\n";
                }
                h += "</table>\n";
            }
            Block::Figures(fs) => {
                for f in fs {
                    h += "<figure>\n";
                    match &f.svg {
                        Some(svg) => h += svg,
                        None => {
                            let _ = write!(
                                h,
                                "<img alt=\"{}\" src=\"data:image/png;base64,{}\">",
                                esc(&f.alt),
                                base64(&f.png)
                            );
                        }
                    }
                    let _ = writeln!(h, "\n<figcaption>{}</figcaption>\n</figure>", esc(&f.alt));
                }
            }
        }
    }
    h += "</body>\n</html>\n";
    h
}

fn markdown(blocks: &[Block], images: &str) -> String {
    let mut m = String::new();
    for b in blocks {
        match b {
            Block::Heading(n, t) => {
                let _ = writeln!(m, "{} {t}\n", "#".repeat(usize::from(*n)));
            }
            Block::Text(t) => {
                let _ = writeln!(m, "{t}\n");
            }
            Block::Table(t) => {
                let _ = writeln!(m, "*{}*\n", t.caption);
                let _ = writeln!(m, "| {} |", t.header.join(" | "));
                let _ = writeln!(m, "|{}", "---|".repeat(t.header.len()));
                for r in &t.rows {
                    let _ = writeln!(m, "| {} |", r.join(" | "));
                }
                m += "\n";
            }
            Block::Figures(fs) => {
                for f in fs {
                    let _ = writeln!(m, "![{}]({images}/{})\n", f.alt, f.file);
                }
            }
        }
    }
    m
}

/// Runs `glimpse report`.
pub fn run(opts: &ReportOptions, quiet: bool) -> Result<()> {
    let mut found = Found::default();
    for d in &opts.dirs {
        discover(d, &mut found)?;
    }
    if found.scenes.is_empty() {
        bail!(
            "{}: no runs found (expected runs/<scene>/<method>/<method>.csv and pre/run<N>/*.json \
             as benches/results/run.sh writes them, or the <stem>.csv logs and --stats-json \
             reports of `glimpse render`)",
            opts.dirs
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let blocks = build(&found, opts)?;
    let sources = format!(
        "Runs in {}. Written by glimpse {}.",
        opts.dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        env!("CARGO_PKG_VERSION")
    );
    let page = html(&blocks, &opts.title, &sources);
    let out = &opts.html;
    write_atomically(out, |tmp| {
        std::fs::write(tmp, &page).with_context(|| format!("cannot write {}", out.display()))
    })?;
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    if let Some(md) = &opts.markdown {
        let md_dir = md
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let img_dir = md_dir.join(&opts.md_images);
        for b in &blocks {
            if let Block::Figures(fs) = b {
                for f in fs {
                    let p = img_dir.join(&f.file);
                    write_atomically(&p, |tmp| {
                        std::fs::write(tmp, &f.png)
                            .with_context(|| format!("cannot write {}", p.display()))
                    })?;
                }
            }
        }
        let images = opts.md_images.to_string_lossy().replace('\\', "/");
        let body = markdown(&blocks, &images);
        let text = match std::fs::read_to_string(md) {
            Ok(old) => splice(&old, &body).with_context(|| format!("{}", md.display()))?,
            Err(_) => format!(
                "# {}\n\n{sources}\n\n{BEGIN_MARKER}\n{body}{END_MARKER}\n",
                opts.title
            ),
        };
        write_atomically(md, |tmp| {
            std::fs::write(tmp, &text).with_context(|| format!("cannot write {}", md.display()))
        })?;
        if !quiet {
            eprintln!(
                "wrote {} and its images in {}",
                md.display(),
                img_dir.display()
            );
        }
    }
    Ok(())
}

/// `old` with the text between the markers replaced by `body`; without the markers the whole
/// file is the report (an error if it has one marker only).
pub fn splice(old: &str, body: &str) -> Result<String> {
    match (old.find(BEGIN_MARKER), old.find(END_MARKER)) {
        (Some(b), Some(e)) if b < e => {
            Ok(format!("{}{BEGIN_MARKER}\n{body}{}", &old[..b], &old[e..]))
        }
        (None, None) => Ok(format!("{BEGIN_MARKER}\n{body}{END_MARKER}\n")),
        _ => {
            bail!("has only one of the markers {BEGIN_MARKER} … {END_MARKER}, or them out of order")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
        assert_eq!(base64(&[0xff, 0xfe, 0xfd]), "//79");
    }

    #[test]
    fn three_significant_digits_and_statuses() {
        assert_eq!(sig3(Some(0.021015)), "0.0210");
        assert_eq!(sig3(Some(0.29903)), "0.299");
        assert_eq!(sig3(Some(6.1404)), "6.14");
        assert_eq!(sig3(Some(40.12)), "40.1");
        assert_eq!(sig3(Some(1234.0)), "1234");
        assert_eq!(sig3(None), "—");
        assert_eq!(
            status_of("26 direct 494 px 64 spp 0.006 s converged"),
            "converged"
        );
        assert_eq!(
            status_of("3 indirect 90 px 8 spp 1.2 s capped-time blended"),
            "capped-time blended"
        );
        assert_eq!(status_of("68 caustic 28788 px photon-map"), "photon-map");
    }

    /// A log written by the run's log writer, with a light path type whose name has a comma
    /// and quotes, reads back whole; so does a log of older runs (commas written as `;`).
    #[test]
    fn render_logs_keep_their_component_text() {
        use crate::{
            evaluation::metrics::ImageError,
            systems::csv_log::{CsvLog, record},
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vc.csv");
        let log = CsvLog::create(&path).unwrap();
        let none = ImageError::default();
        let measured = ImageError {
            relmse: Some(0.25),
            flip: Some(0.125),
            ..Default::default()
        };
        let c1 = r#"1 L(D,G)"x"E 40 px 16 spp 0.010 s converged"#;
        for fields in [
            record(
                "0",
                (0, 0, 0.5),
                "vc.0000.exr",
                "approximation of 2 components",
                &none,
            ),
            record("1", (1, 16, 0.75), "vc.0001.exr", c1, &measured),
            record("final", (2, 16, 1.0), "vc.exr", "", &measured),
        ] {
            log.append(&fields).unwrap();
        }
        assert!(is_render_log(&path));
        let run = RunLog::read(&path).unwrap();
        assert!(run.incremental());
        assert_eq!(run.formed(), Some(2));
        assert_eq!(run.rows[1].component, c1);
        assert_eq!(run.rows[1].line, 3);
        assert_eq!(run.statuses(), ["converged"]);
        assert_eq!(run.last().flip, Some(0.125));
        assert_eq!(run.reach(0.2), Some(0.75));

        let old = dir.path().join("old.csv");
        std::fs::write(
            &old,
            "step,pass,spp,seconds,file,component,relmse,flip,shadow_error,caustic_error\n\
             0,0,0,0.100000,o.0000.exr,approximation of 1 components,,,,\n\
             1,1,8,0.200000,o.0001.exr,0 a;b 4 px 8 spp 0.100 s converged,,,,\n\
             final,1,8,0.200000,o.exr,,,,,\n",
        )
        .unwrap();
        assert!(is_render_log(&old));
        let run = RunLog::read(&old).unwrap();
        assert_eq!(run.rows[1].component, "0 a;b 4 px 8 spp 0.100 s converged");
        assert_eq!(run.statuses(), ["converged"]);
        assert!(!is_render_log(&dir.path().join("missing.csv")));
    }

    #[test]
    fn splice_keeps_the_text_outside_the_markers() {
        let old = format!("intro\n{BEGIN_MARKER}\nold\n{END_MARKER}\nafter\n");
        assert_eq!(
            splice(&old, "new\n").unwrap(),
            format!("intro\n{BEGIN_MARKER}\nnew\n{END_MARKER}\nafter\n")
        );
        assert!(splice(&format!("x {END_MARKER}"), "n").is_err());
    }
}
