//! What a run tells as it goes: the CSV log, valid after every image while the run is still
//! going (a pipeline stepped pass by pass, and a `glimpse render` killed half-way), and the
//! progress events of the pipeline (the stages of the analysis, the components formed, each
//! component and pass) — which leave the images unchanged.

mod common;

use std::{
    path::Path,
    process::Command,
    sync::{Arc, Mutex},
    time::{Duration, Instant},
};

use glimpse::{
    evaluation::{chart::Csv, report::RunLog},
    model::{
        PresetKind,
        progress::{ProgressEvent, ProgressSink},
        stages::PipelineSystems,
    },
    pipeline::{Pipeline, render},
    systems::csv_log::LOG_COLUMNS,
};

/// The log at `path`, checked: the header, whole rows only, each naming an image on disk.
fn checked_log(path: &Path) -> Csv {
    let csv = Csv::read(path).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(csv.header, LOG_COLUMNS);
    let dir = path.parent().unwrap();
    for (line, fields) in &csv.rows {
        let file = dir.join(&fields[4]);
        assert!(
            file.exists() && file.with_extension("png").exists(),
            "{}:{line} names {}, not (yet) written",
            path.display(),
            file.display()
        );
    }
    csv
}

/// A tiny incremental run stepped pass by pass: after every pass the log holds the header
/// and one whole row per image already written (the writer thread appends a row once its
/// image is on disk), never more than the images queued; at the end one per image and the
/// final row, which `glimpse report`'s reader takes.
#[test]
fn the_log_is_valid_after_every_image_of_a_running_render() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.exr");
    let mut job = common::tiny_incremental_job(PresetKind::Vb, false);
    job.output = Some(out.clone());
    job.intermediates = true;
    let mut p = Pipeline::new(job).unwrap();
    let log = dir.path().join("run.csv");
    // The header is there before anything ran.
    assert!(checked_log(&log).rows.is_empty());
    p.run_startup().unwrap();
    let mut rows = checked_log(&log).rows.len();
    assert!(rows <= 1, "step 0 only: {rows}");
    let mut steps = 0;
    loop {
        let stop = p.run_pass().unwrap();
        if !stop {
            steps += 1;
        }
        let now = checked_log(&log).rows.len();
        assert!(now >= rows, "rows went from {rows} to {now}");
        assert!(now <= steps + 1, "{now} rows after {steps} steps");
        rows = now;
        if stop {
            break;
        }
    }
    assert!(steps > 3, "a run of a few steps: {steps}");
    p.run_finish().unwrap();
    let csv = checked_log(&log);
    assert_eq!(
        csv.rows.len(),
        steps + 2,
        "step 0, every step, the final image"
    );
    let first: Vec<&str> = csv.rows.iter().map(|r| r.1[0].as_str()).collect();
    let want: Vec<String> = (0..=steps)
        .map(|s| s.to_string())
        .chain(["final".into()])
        .collect();
    assert_eq!(first, want);
    let run = RunLog::read(&log).unwrap();
    assert!(run.incremental());
    assert_eq!(run.formed(), Some(p.outcome().components.len()));
}

/// `glimpse render` killed (SIGKILL) while it writes intermediates leaves a log that parses,
/// whole rows only, each naming an image on disk, one per intermediate written (the one being
/// written at the kill may lack its row).
#[test]
fn a_killed_render_leaves_a_valid_log_of_its_images() {
    let runs: [(&str, &[&str]); 2] = [
        (
            "pt",
            &[
                "--method",
                "pt",
                "--resolution",
                "24x24",
                "--spp",
                "100000000",
                "--every",
                "0.05",
            ],
        ),
        (
            "vc",
            &[
                "--method",
                "vc",
                "--resolution",
                "48x48",
                "--photons",
                "4000",
            ],
        ),
    ];
    for (name, flags) in runs {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join(format!("{name}.exr"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_glimpse"))
            .env_remove("GLIMPSE_LOG")
            .args(["render", "glass-egg", "--time", "60", "--quiet"])
            .args(flags)
            .arg("-o")
            .arg(&out)
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("run glimpse");
        let third = out.with_extension("0003.png");
        let t0 = Instant::now();
        while !third.exists() {
            assert!(
                t0.elapsed() < Duration::from_secs(120),
                "{name}: no third intermediate"
            );
            if let Some(status) = child.try_wait().unwrap() {
                panic!("{name}: ended early ({status})");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        child.kill().unwrap();
        child.wait().unwrap();
        let log = out.with_extension("csv");
        let csv = checked_log(&log);
        let images = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|f| {
                f.starts_with(&format!("{name}.0")) && f.ends_with(".exr") && !f.contains(".tmp-")
            })
            .count();
        let rows = csv.rows.len();
        assert!(
            rows == images || rows + 1 == images,
            "{name}: {rows} rows, {images} intermediates"
        );
        assert!(rows >= 2, "{name}: {rows} rows");
        assert!(csv.rows.iter().all(|r| r.1[0] != "final"), "{name}");
    }
}

/// The events of a tiny incremental run: the clock first, the analysis stages in pipeline
/// order, the components formed (as many as the run has), each component announced before
/// it is rendered, one pass per step and the stop last. The images are those of the run
/// without a sink.
#[test]
fn a_run_reports_its_stages_components_and_passes() {
    let events: Arc<Mutex<Vec<ProgressEvent>>> = Default::default();
    let mut job = common::tiny_incremental_job(PresetKind::Vc, true);
    let seen = events.clone();
    job.progress = Some(ProgressSink::new(move |e| {
        seen.lock().unwrap().push(e.clone())
    }));
    let with = render(job).unwrap();
    let without = render(common::tiny_incremental_job(PresetKind::Vc, true)).unwrap();
    assert_eq!(with.image, without.image, "the sink changes the image");
    assert_eq!(with.variance, without.variance);

    let events = events.lock().unwrap();
    assert!(
        matches!(events[0], ProgressEvent::Clock { .. }),
        "{:?}",
        events[0]
    );
    let stages: Vec<PipelineSystems> = events
        .iter()
        .filter_map(|e| match e {
            ProgressEvent::Stage(s) => Some(*s),
            _ => None,
        })
        .collect();
    let rank = |s: &PipelineSystems| PipelineSystems::ALL.iter().position(|a| a == s);
    assert!(
        stages.windows(2).all(|w| rank(&w[0]) < rank(&w[1])),
        "{stages:?}"
    );
    for s in [
        PipelineSystems::ShootPhotons,
        PipelineSystems::Estimate,
        PipelineSystems::Segment,
        PipelineSystems::Components,
        PipelineSystems::Approximate,
    ] {
        assert!(stages.contains(&s), "{s:?} not announced: {stages:?}");
    }
    assert!(!stages.contains(&PipelineSystems::Render), "{stages:?}");
    let formed = events
        .iter()
        .find_map(|e| match e {
            ProgressEvent::Formed { components, .. } => Some(components.clone()),
            _ => None,
        })
        .expect("the components formed");
    assert_eq!(formed.len(), with.components.len());
    assert!(
        formed
            .iter()
            .zip(&with.components)
            .all(|(f, c)| f.id == c.0 && f.pixels == c.2)
    );
    // Per step: its component, then rendered, then the pass.
    let after_formed: Vec<&ProgressEvent> = events
        .iter()
        .skip_while(|e| !matches!(e, ProgressEvent::Formed { .. }))
        .filter(|e| !matches!(e, ProgressEvent::Stage(_) | ProgressEvent::Formed { .. }))
        .collect();
    let steps = with.passes as usize;
    assert_eq!(steps, with.components.len(), "every component rendered");
    for (k, chunk) in after_formed[..3 * steps].chunks(3).enumerate() {
        match chunk {
            [
                ProgressEvent::Component { step, info },
                ProgressEvent::Rendered { id, .. },
                ProgressEvent::Pass(p),
            ] => {
                assert_eq!(*step as usize, k + 1);
                assert_eq!(info.id, *id);
                assert_eq!(p.pass as usize, k + 1);
                assert!(p.stop.is_none());
            }
            other => panic!("step {}: {other:?}", k + 1),
        }
    }
    // The pass that finds nothing left to render stops the run.
    match &after_formed[3 * steps..] {
        [ProgressEvent::Pass(p)] => assert!(p.stop.is_some(), "{p:?}"),
        other => panic!("{other:?}"),
    }
}
