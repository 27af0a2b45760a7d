//! Measuring and charts end to end: `glimpse reference`, `render --reference` (the log's
//! `relmse,flip`), `--stats-json`, `bench estimate --csv` and `glimpse chart`.

mod common;

use std::{
    path::{Path, PathBuf},
    process::{Command, Output},
};

use glimpse::image::{Attribute, read_exr};

fn glimpse() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_glimpse"));
    c.env_remove("GLIMPSE_LOG");
    c
}

fn test_scene(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn run(args: &[&str]) -> Output {
    glimpse().args(args).output().expect("run glimpse")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn run_ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs glimpse expecting failure; returns stderr (asserting it is no panic).
fn run_err(args: &[&str]) -> String {
    let o = run(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `glimpse reference` of `scene` at 16×16 with `spp`, returning its path.
fn reference(dir: &Path, scene: &str, spp: u32, extra: &[&str]) -> PathBuf {
    let out = dir.join(format!("ref{spp}.exr"));
    let spp = spp.to_string();
    let mut args = vec![
        "reference",
        scene,
        "--resolution",
        "16x16",
        "--spp",
        &spp,
        "-o",
        s(&out),
        "--quiet",
    ];
    args.extend(extra);
    run_ok(&args);
    out
}

/// Two [`reference`]s of `scene` with `spp` and the two `seeds`: (`seeds[0]`'s, `seeds[1]`'s,
/// the latter renamed to `b.exr`).
fn two_references(dir: &Path, scene: &str, spp: u32, seeds: [&str; 2]) -> (PathBuf, PathBuf) {
    let b = dir.join("b.exr");
    std::fs::rename(reference(dir, scene, spp, &["--seed", seeds[1]]), &b).unwrap();
    (reference(dir, scene, spp, &["--seed", seeds[0]]), b)
}

fn std_error(path: &Path) -> f64 {
    match read_exr(path).unwrap().attribute("referenceStdErr") {
        Some(Attribute::F32(e)) => f64::from(*e),
        other => panic!("{}: referenceStdErr is {other:?}", path.display()),
    }
}

/// A log row: (step, spp, seconds, relmse, flip).
type Row = (String, u32, f64, Option<f64>, Option<f64>);

/// The log's rows (read as `glimpse report` reads them).
fn log_rows(csv: &Path) -> Vec<Row> {
    let log = glimpse::evaluation::chart::Csv::read(csv).unwrap();
    assert_eq!(
        log.header,
        glimpse::systems::csv_log::LOG_COLUMNS,
        "{}",
        csv.display()
    );
    log.rows
        .iter()
        .map(|(_, f)| {
            let num = |s: &str| (!s.is_empty()).then(|| s.parse::<f64>().unwrap());
            (
                f[0].to_string(),
                f[2].parse().unwrap(),
                f[3].parse().unwrap(),
                num(&f[6]),
                num(&f[7]),
            )
        })
        .collect()
}

/// The header attributes are there, and the standard error falls as 1/√spp: 4× the samples
/// halve it.
#[test]
fn reference_header_and_std_error_falls_as_one_over_sqrt_spp() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("quad-area.gltf");
    let r16 = reference(dir.path(), &scene, 16, &[]);
    let stdout = run_ok(&[
        "reference",
        &scene,
        "--resolution",
        "16x16",
        "--spp",
        "64",
        "-o",
        s(&dir.path().join("ref64.exr")),
        "--seed",
        "7",
        "--quiet",
    ]);
    assert!(
        stdout.contains("64 spp") && stdout.contains("mean relative standard error"),
        "{stdout}"
    );
    let r64 = dir.path().join("ref64.exr");
    let img = read_exr(&r64).unwrap();
    assert_eq!(img.attribute("referenceSpp"), Some(&Attribute::I32(64)));
    assert_eq!(
        img.attribute("referenceSeed"),
        Some(&Attribute::Text("7".into()))
    );
    assert!(matches!(img.attribute("referenceSeconds"), Some(Attribute::F32(t)) if *t > 0.0));
    assert!(matches!(
        img.attribute("referenceStdErrDefinition"),
        Some(Attribute::Text(t)) if t.contains("sqrt")
    ));
    assert_eq!(img.attribute("method"), Some(&Attribute::Text("pt".into())));
    // No intermediates.
    assert!(!dir.path().join("ref64.0001.exr").exists());
    let (e16, e64) = (std_error(&r16), std_error(&r64));
    assert!(e64 > 0.0, "{e64}");
    let ratio = e16 / e64;
    assert!((1.7..2.3).contains(&ratio), "{e16} / {e64} = {ratio}");
}

/// A render measured against its own (deterministic) image: zero error on the final row; pt
/// and an incremental method log relmse and flip on every row.
#[test]
fn own_output_as_reference_gives_zero_error() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("quad-area.gltf");
    for method in ["pt", "vc"] {
        let first = dir.path().join(format!("{method}-a.exr"));
        let second = dir.path().join(format!("{method}-b.exr"));
        let common = [
            "render",
            &scene,
            "--method",
            method,
            "--resolution",
            "16x16",
            "--spp",
            "8",
            "--photons",
            "2000",
            "--quiet",
        ];
        let mut a = common.to_vec();
        a.extend(["-o", s(&first)]);
        run_ok(&a);
        let mut b = common.to_vec();
        b.extend(["-o", s(&second), "--reference", s(&first)]);
        run_ok(&b);
        let rows = log_rows(&dir.path().join(format!("{method}-b.csv")));
        assert!(rows.len() >= 2, "{method}: {rows:?}");
        for r in &rows {
            let (rel, flip) = (r.3.unwrap(), r.4.unwrap());
            assert!(rel.is_finite() && rel >= 0.0 && flip.is_finite() && flip >= 0.0);
        }
        let last = rows.last().unwrap();
        assert_eq!(last.0, "final");
        assert_eq!((last.3, last.4), (Some(0.0), Some(0.0)), "{method}");
        // Without a reference the columns are there but empty.
        let rows = log_rows(&dir.path().join(format!("{method}-a.csv")));
        assert!(rows.iter().all(|r| r.3.is_none() && r.4.is_none()));
    }
}

/// Progressive path tracing converges to the reference: relMSE falls about as 1/spp and
/// HDR-FLIP falls too.
#[test]
fn progressive_error_falls_with_samples() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("quad-area.gltf");
    let r = reference(dir.path(), &scene, 1024, &[]);
    let out = dir.path().join("pt.exr");
    run_ok(&[
        "render",
        &scene,
        "--method",
        "pt",
        "--resolution",
        "16x16",
        "--spp",
        "64",
        "--reference",
        s(&r),
        "-o",
        s(&out),
        "--quiet",
    ]);
    let rows = log_rows(&dir.path().join("pt.csv"));
    let spp: Vec<u32> = rows.iter().map(|r| r.1).collect();
    assert_eq!(spp, [1, 2, 4, 8, 16, 32, 64, 64]);
    let rel: Vec<f64> = rows.iter().map(|r| r.3.unwrap()).collect();
    let flip: Vec<f64> = rows.iter().map(|r| r.4.unwrap()).collect();
    // Every 4× the samples the error falls (steps of 2 rows), overall by far more than 8×.
    for k in 0..rows.len() - 3 {
        assert!(rel[k + 2] < rel[k], "relMSE {rel:?}");
        assert!(flip[k + 2] < flip[k], "FLIP {flip:?}");
    }
    assert!(rel[6] < rel[0] / 8.0, "relMSE {rel:?}");
    // Times are cumulative.
    assert!(rows.windows(2).all(|w| w[1].2 >= w[0].2), "{rows:?}");
}

/// A missing, unreadable, channel-less or wrongly sized reference fails before rendering, with
/// the file and what to do.
#[test]
fn bad_reference_fails_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("lit-quad.gltf");
    let out = dir.path().join("x.exr");
    let not_exr = dir.path().join("notes.exr");
    std::fs::write(&not_exr, "not an image").unwrap();
    let labels = dir.path().join("labels.exr");
    let mut img = glimpse::image::ChannelImage::new(16, 16);
    img.push_channel("label", vec![0.0; 256]);
    glimpse::image::write_exr(&labels, &img).unwrap();
    let small = reference(dir.path(), &scene, 2, &[]);
    let missing = dir.path().join("missing.exr");
    let cases: [(&Path, &[&str]); 4] = [
        (
            &missing,
            &["missing.exr", "no such file", "glimpse reference"],
        ),
        (&not_exr, &["notes.exr", "cannot read"]),
        (&labels, &["labels.exr", "no R, G, B"]),
        (&small, &["ref2.exr", "16×16", "--resolution 16x16"]),
    ];
    for (reference, needles) in cases {
        let err = run_err(&[
            "render",
            &scene,
            "--method",
            "pt",
            "--resolution",
            "8x8",
            "--spp",
            "2",
            "--reference",
            s(reference),
            "-o",
            s(&out),
            "--quiet",
        ]);
        for n in needles {
            assert!(
                err.contains(n),
                "{}: no '{n}' in {err}",
                reference.display()
            );
        }
        assert!(!out.exists(), "{} rendered", reference.display());
    }
    // The incremental methods check it as early.
    let err = run_err(&[
        "render",
        &scene,
        "--method",
        "vc",
        "--resolution",
        "8x8",
        "--reference",
        s(&missing),
        "-o",
        s(&out),
        "--quiet",
    ]);
    assert!(err.contains("missing.exr"), "{err}");
    assert!(!out.exists());
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is no PNG",
        path.display()
    );
    let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

fn assert_chart(stem: &Path, labels: &[&str], size: (u32, u32)) {
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    assert!(svg.trim_start().starts_with("<svg"), "{}", &svg[..80]);
    for l in labels {
        assert!(svg.contains(l), "the SVG lacks '{l}'");
    }
    assert_eq!(png_size(&stem.with_extension("png")), size);
}

/// The chart commands on small fixture files; bad input is an error naming file and line.
#[test]
fn charts_of_logs_timings_and_sweeps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let header = "step,pass,spp,seconds,file,component,relmse,flip";
    std::fs::write(
        d.join("pt.csv"),
        format!(
            "{header}\n1,1,1,0.01,pt.0001.exr,,0.5,0.3\n2,2,2,0.02,pt.0002.exr,,0.25,0.2\nfinal,2,2,0.02,pt.exr,,0.25,0.2\n"
        ),
    )
    .unwrap();
    std::fs::write(
        d.join("vc+ab.csv"),
        format!(
            "{header}\n0,0,0,0.05,v.0000.exr,approximation,0.1,0.2\n1,1,16,0.2,v.0001.exr,3 direct 10 px 16 spp 0.1 s converged,0.05,0.1\n"
        ),
    )
    .unwrap();
    let stem = d.join("err");
    run_ok(&[
        "chart",
        "error",
        s(&d.join("pt.csv")),
        s(&d.join("vc+ab.csv")),
        "-o",
        s(&d.join("err.png")),
        "--size",
        "640x480",
        "--quiet",
    ]);
    assert_chart(
        &stem,
        &["pt", "vc+ab", "HDR-FLIP", "relMSE", "time [s]"],
        (640, 480),
    );

    let report = |method: &str, t: f64| {
        serde_json::json!({
            "command": "render", "scene": "egg", "method": method, "width": 16, "height": 16,
            "wall_seconds": t,
            "systems": [
                {"stage": "Render", "system": "path_tracing::trace_pass", "calls": 4, "seconds": t * 0.8},
                {"stage": "Prepare", "system": "build_bvh", "calls": 1, "seconds": t * 0.1},
            ],
            "stages": [["Prepare", t * 0.1], ["Render", t * 0.8]],
        })
        .to_string()
    };
    std::fs::write(d.join("a.json"), report("pt", 2.0)).unwrap();
    std::fs::write(d.join("b.json"), report("om", 1.0)).unwrap();
    run_ok(&[
        "chart",
        "timing",
        s(&d.join("a.json")),
        s(&d.join("b.json")),
        "-o",
        s(&d.join("bars")),
        "--quiet",
    ]);
    assert_chart(
        &d.join("bars"),
        &["trace_pass", "build_bvh", "pt", "om", "wall clock"],
        (1000, 750),
    );

    std::fs::write(
        d.join("sweep.csv"),
        "k,overlap,seconds,rel_l1\n40,0.6,1.0,0.05\n40,0.75,2.0,0.02\n160,0.6,3.0,0.03\n160,0.75,5.0,0.01\n",
    )
    .unwrap();
    run_ok(&[
        "chart",
        "sweep",
        s(&d.join("sweep.csv")),
        "--series",
        "k",
        "--label",
        "overlap",
        "--log-y",
        "--x-title",
        "preprocessing time [s]",
        "-o",
        s(&d.join("sweep")),
        "--size",
        "500x400",
        "--quiet",
    ]);
    assert_chart(
        &d.join("sweep"),
        &["40", "160", "0.75", "preprocessing time [s]", "rel_l1"],
        (500, 400),
    );

    // Bad input: a field that is not a number, a short row, a log without the metrics, a JSON
    // that is no report, a missing file.
    let bad = d.join("bad.csv");
    std::fs::write(
        &bad,
        format!("{header}\n1,1,1,0.01,a.exr,,0.5,0.3\n2,2,2,soon,b.exr,,0.2,0.1\n"),
    )
    .unwrap();
    let err = run_err(&["chart", "error", s(&bad), "-o", s(&d.join("x"))]);
    assert!(err.contains("bad.csv:3") && err.contains("'soon'"), "{err}");
    std::fs::write(&bad, "x,y\n1\n").unwrap();
    let err = run_err(&[
        "chart",
        "sweep",
        s(&bad),
        "--x",
        "x",
        "--y",
        "y",
        "-o",
        s(&d.join("x")),
    ]);
    assert!(err.contains("bad.csv:2"), "{err}");
    std::fs::write(
        &bad,
        "step,pass,spp,seconds,file,component\n1,1,1,0.1,a.exr,\n",
    )
    .unwrap();
    let err = run_err(&["chart", "error", s(&bad), "-o", s(&d.join("x"))]);
    assert!(
        err.contains("bad.csv:1") && err.contains("--reference"),
        "{err}"
    );
    std::fs::write(d.join("bad.json"), "{\"wall_seconds\": 1}").unwrap();
    let err = run_err(&[
        "chart",
        "timing",
        s(&d.join("bad.json")),
        "-o",
        s(&d.join("x")),
    ]);
    assert!(
        err.contains("bad.json:1") && err.contains("--stats-json"),
        "{err}"
    );
    let err = run_err(&[
        "chart",
        "error",
        s(&d.join("none.csv")),
        "-o",
        s(&d.join("x")),
    ]);
    assert!(err.contains("none.csv"), "{err}");
    assert!(!d.join("x.svg").exists() && !d.join("x.png").exists());
}

/// `--stats-json` holds the systems of the run; `bench estimate --csv` writes its overlap rows,
/// which `chart sweep` reads.
#[test]
fn stats_json_and_bench_estimate_csv_feed_the_charts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = test_scene("quad-area.gltf");
    let json = d.join("stats.json");
    run_ok(&[
        "render",
        &scene,
        "--method",
        "pt",
        "--resolution",
        "8x8",
        "--spp",
        "4",
        "--no-intermediates",
        "-o",
        s(&d.join("a.exr")),
        "--stats-json",
        s(&json),
        "--quiet",
    ]);
    let report: glimpse::timing::TimingReport =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!((report.method.as_str(), report.width), ("pt", 8));
    assert!(report.wall_seconds > 0.0);
    let trace = report
        .systems
        .iter()
        .find(|s| s.system == "path_tracing::trace_pass")
        .expect("trace_pass in the report");
    assert_eq!(trace.stage, "Render");
    assert!(trace.calls >= 1 && trace.seconds > 0.0);

    let r = reference(d, &scene, 4, &["--aov", "lpt"]);
    let csv = d.join("sweep.csv");
    run_ok(&[
        "bench",
        "estimate",
        &scene,
        "--resolution",
        "16x16",
        "--photons",
        "2000",
        "--reference",
        s(&r),
        "--overlaps",
        "0.9,0.6",
        "--csv",
        s(&csv),
    ]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "scene,photons,k,estimate,overlap,seconds,fraction,rel_l1,ref_l1"
    );
    assert_eq!(lines.len(), 4, "{text}");
    assert!(lines[1].contains(",full,,"), "{text}");
    assert!(lines[2].contains(",adaptive,0.9,"), "{text}");
    // The error against the 4-spp reference: positive (its noise alone guarantees it) and
    // finite; the full estimate's error against itself is 0.
    let sweep = glimpse::evaluation::chart::Csv::read(&csv).unwrap();
    for (line, f) in &sweep.rows {
        let ref_l1: f64 = f[8].parse().unwrap();
        assert!(ref_l1 > 0.0 && ref_l1.is_finite(), "line {line}: {f:?}");
    }
    assert_eq!(sweep.rows[0].1[7], "0", "{text}");
    run_ok(&[
        "chart",
        "sweep",
        s(&csv),
        "--series",
        "estimate",
        "--label",
        "overlap",
        "-o",
        s(&d.join("sweep")),
        "--quiet",
    ]);
    assert_chart(&d.join("sweep"), &["adaptive", "full"], (1000, 750));
}

/// `glimpse reference --combine`: two 16-spp references of different seeds make one of 32 spp
/// whose standard error is theirs / √2, with the masks and the parts' disagreement; the same
/// seed twice, or -o naming a part, is refused before anything is written.
#[test]
fn combined_references_have_the_summed_samples() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("quad-area.gltf");
    let (a, b) = two_references(dir.path(), &scene, 16, ["12", "11"]);
    let out = dir.path().join("combined.exr");
    let stdout = run_ok(&[
        "reference",
        &scene,
        "--combine",
        s(&a),
        s(&b),
        "-o",
        s(&out),
        "--quiet",
    ]);
    assert!(
        stdout.contains("2 parts combined, 32 spp") && stdout.contains("HDR-FLIP"),
        "{stdout}"
    );
    let img = read_exr(&out).unwrap();
    assert_eq!(img.attribute("referenceSpp"), Some(&Attribute::I32(32)));
    assert_eq!(
        img.attribute("referenceSeed"),
        Some(&Attribute::Text("12+11".into()))
    );
    assert!(img.channel("feature.shadow").is_some());
    assert!(img.channel("mask.shadow").is_none());
    let ratio = (std_error(&a) + std_error(&b)) / 2.0 / std_error(&out);
    assert!((1.25..1.6).contains(&ratio), "√2 expected, got {ratio}");
    // The combined pixel is the mean of the parts'.
    let (ia, ib) = (read_exr(&a).unwrap(), read_exr(&b).unwrap());
    let (ra, rb, rc) = (
        ia.rgb("").unwrap(),
        ib.rgb("").unwrap(),
        img.rgb("").unwrap(),
    );
    for i in 0..rc.len() {
        assert!((rc[i] - 0.5 * (ra[i] + rb[i])).abs().max_element() < 1e-5);
    }
    let twice = dir.path().join("twice.exr");
    let err = run_err(&[
        "reference",
        &scene,
        "--combine",
        s(&a),
        s(&a),
        "-o",
        s(&twice),
    ]);
    assert!(err.contains("same seed"), "{err}");
    assert!(!twice.exists());
    let err = run_err(&["reference", &scene, "--combine", s(&a), s(&b), "-o", s(&a)]);
    assert!(err.contains("-o names one of the --combine parts"), "{err}");
}

/// `compare --map` pictures the per-pixel FLIP in magma: all "no error" black for an image against
/// itself, brighter colours where two independent renders differ; a non-PNG path is refused up
/// front.
#[test]
fn compare_map_shows_where_images_differ() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("quad-area.gltf");
    let (a, b) = two_references(dir.path(), &scene, 4, ["22", "21"]);
    let zero = glimpse::evaluation::magma::magma(0.0);
    assert_eq!(zero, [0, 0, 4], "magma's black-violet");
    let same = dir.path().join("same.png");
    let out = run_ok(&["compare", s(&a), s(&a), "--map", s(&same)]);
    assert!(out.contains("HDR-FLIP 0.0000"), "{out}");
    assert_eq!(png_size(&same), (16, 16));
    assert!(common::png_rgb(&same).chunks(3).all(|p| p == zero));
    let differ = dir.path().join("differ.png");
    let out = run_ok(&["compare", s(&a), s(&b), "--map", s(&differ)]);
    assert!(out.contains(&format!("wrote {}", s(&differ))), "{out}");
    assert!(out.contains("per-pixel maximum over"), "{out}");
    let map = common::png_rgb(&differ);
    let off = map.chunks(3).filter(|p| *p != zero).count();
    assert!(off > 16, "only {off} of 256 pixels differ at 4 spp");
    // Every pixel is a colour of the map.
    let colours: Vec<[u8; 3]> = (0..=255)
        .map(|i| glimpse::evaluation::magma::magma(i as f32 / 255.0))
        .collect();
    assert!(
        map.chunks(3).all(|p| colours.iter().any(|c| c == p)),
        "a colour outside magma"
    );
    let bad = dir.path().join("map.exr");
    let err = run_err(&["compare", s(&a), s(&b), "--map", s(&bad)]);
    assert!(err.contains("--map must be a .png path"), "{err}");
    assert!(!bad.exists());
}
