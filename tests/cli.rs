//! The `glimpse` binary end to end: outputs, logs, stats, errors, Ctrl-C.

mod common;

use std::{
    path::{Path, PathBuf},
    process::{Command, Output},
};

fn glimpse() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_glimpse"));
    c.env_remove("GLIMPSE_LOG");
    c
}

fn test_scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes")
        .join(name)
}

/// A render's CSV log, read as `glimpse report` reads it.
fn log(path: &Path) -> glimpse::evaluation::chart::Csv {
    glimpse::evaluation::chart::Csv::read(path).unwrap_or_else(|e| panic!("{e:#}"))
}

fn run(args: &[&str]) -> Output {
    glimpse().args(args).output().expect("run glimpse")
}

/// Runs glimpse, asserts it succeeded (showing its stderr otherwise) and returns its stdout.
fn run_ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(o.status.success(), "{}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn render_writes_final_image_log_and_doubling_intermediates() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r/quad.exr");
    let o = run(&[
        "render",
        "--method",
        "pt",
        test_scene("lit-quad.gltf").to_str().unwrap(),
        "--spp",
        "8",
        "--resolution",
        "16x12",
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "quad.exr",
        "quad.png",
        "quad.csv",
        "quad.0001.exr",
        "quad.0002.exr",
        "quad.0003.exr",
        "quad.0004.exr",
        "quad.0004.png",
    ] {
        assert!(dir.path().join("r").join(f).exists(), "{f} missing");
    }
    assert!(!dir.path().join("r/quad.0005.exr").exists());
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path().join("r"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty());
    let csv = log(&dir.path().join("r/quad.csv"));
    let spp: Vec<&str> = csv.rows.iter().map(|r| r.1[2].as_str()).collect();
    assert_eq!(spp, ["1", "2", "4", "8", "8"], "{:?}", csv.rows);
    let img = glimpse::image::read_exr(&out).unwrap();
    assert_eq!((img.width, img.height), (16, 12));
    for ch in ["R", "G", "B", "variance"] {
        assert!(img.channel(ch).is_some(), "channel {ch}");
    }
    use glimpse::image::Attribute;
    assert_eq!(img.attribute("samplesPerPixel"), Some(&Attribute::I32(8)));
    assert_eq!(img.attribute("method"), Some(&Attribute::Text("pt".into())));
    assert_eq!(img.attribute("seed"), Some(&Attribute::Text("0".into())));
    assert!(matches!(img.attribute("renderTimeSeconds"), Some(Attribute::F32(t)) if *t > 0.0));
}

/// Every PNG of the image (final and intermediates) is its EXR through `--exposure` and
/// `--tone-map` (default `aces` at 0 EV); the EXRs are the same whatever the display; bad
/// values are refused before rendering, with the flag named.
#[test]
fn pngs_are_the_exrs_through_exposure_and_tone_map() {
    use glimpse::image::{Display, ToneMap, read_exr};
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("lit-quad.gltf");
    let render = |stem: &str, extra: &[&str]| {
        let out = dir.path().join(format!("{stem}.exr"));
        let mut args = vec![
            "render",
            "--method",
            "pt",
            scene.to_str().unwrap(),
            "--spp",
            "2",
            "--resolution",
            "16x12",
            "--quiet",
            "-o",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        run_ok(&args);
        out
    };
    let check = |exr: &Path, display: Display| {
        let rgb = read_exr(exr).unwrap().rgb("").unwrap();
        assert_eq!(
            common::png_rgb(&exr.with_extension("png")),
            display.encode(&rgb),
            "{}",
            exr.display()
        );
    };
    let plain = render("plain", &[]);
    check(&plain, Display::default());
    let lit = render("lit", &["--exposure", "3", "--tone-map", "hable"]);
    let hable = Display::new(3.0, ToneMap::Hable).unwrap();
    check(&lit, hable);
    check(&dir.path().join("lit.0001.exr"), hable);
    let dark = render("dark", &["--exposure=-2.5", "--tone-map", "clamp"]);
    check(&dark, Display::new(-2.5, ToneMap::Clamp).unwrap());
    // The display changes the PNGs only.
    let (a, b) = (read_exr(&plain).unwrap(), read_exr(&lit).unwrap());
    assert_eq!(a.rgb(""), b.rgb(""));
    assert_ne!(
        common::png_rgb(&plain.with_extension("png")),
        common::png_rgb(&lit.with_extension("png"))
    );
    for (flag, value, says) in [
        ("--exposure", "nan", "finite number of stops"),
        ("--exposure", "inf", "finite number of stops"),
        ("--exposure", "100", "finite number of stops"),
        ("--exposure", "bright", "is not a number of stops"),
        (
            "--tone-map",
            "filmic",
            "possible values: clamp, aces, hable, reinhard",
        ),
    ] {
        for command in ["render", "reference"] {
            let o = run(&[command, scene.to_str().unwrap(), flag, value]);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{command} {flag} {value}: {e}");
            assert!(
                e.contains(flag) && e.contains(says),
                "{command} {flag} {value}: {e}"
            );
            assert!(!e.contains("panicked"), "{e}");
        }
    }
}

#[test]
fn stats_table_lists_systems_and_stages_and_chrome_trace_is_json() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("trace.json");
    let o = run(&[
        "render",
        "--method",
        "pt",
        test_scene("lit-quad.gltf").to_str().unwrap(),
        "--spp",
        "4",
        "--resolution",
        "8x8",
        "--no-intermediates",
        "-o",
        dir.path().join("a.exr").to_str().unwrap(),
        "--stats",
        "--trace-chrome",
        trace.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "path_tracing::trace_pass",
        "output::write_final",
        "pixels::spawn_pixels",
        "build_bvh",
        "Render",
        "Output",
        "Prepare",
        "invalid samples (NaN/Inf, dropped): 0",
    ] {
        assert!(
            out.contains(needle),
            "--stats output lacks '{needle}':\n{out}"
        );
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&trace).unwrap()).unwrap();
    let events = json.as_array().expect("chrome trace is an array of events");
    assert!(
        events.iter().any(|e| e["name"].as_str() == Some("system")),
        "no system spans in the trace"
    );
}

#[test]
fn bad_input_fails_cleanly_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.exr");
    let bad = dir.path().join("bad.gltf");
    std::fs::write(&bad, "{ not json").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["render".into(), "no/such/scene.gltf".into()],
            "not found",
        ),
        (
            vec!["render".into(), bad.to_string_lossy().into()],
            "bad.gltf",
        ),
        (
            vec![
                "render".into(),
                test_scene("lit-quad.gltf").to_string_lossy().into(),
                "--spp".into(),
                "0".into(),
            ],
            "--spp",
        ),
        (
            vec![
                "render".into(),
                test_scene("lit-quad.gltf").to_string_lossy().into(),
                "--resolution".into(),
                "0x5".into(),
            ],
            "resolution",
        ),
        (
            vec![
                "render".into(),
                test_scene("lit-quad.gltf").to_string_lossy().into(),
                "--max-depth".into(),
                "0".into(),
            ],
            "max-depth",
        ),
        (
            vec![
                "render".into(),
                test_scene("lit-quad.gltf").to_string_lossy().into(),
                "--time".into(),
                "-3".into(),
            ],
            "--time",
        ),
        (
            vec!["info".into(), bad.to_string_lossy().into()],
            "bad.gltf",
        ),
    ];
    for (args, needle) in cases {
        let mut a = args.clone();
        a.extend(["-o".into(), out.to_string_lossy().into(), "--quiet".into()]);
        if a[0] == "info" {
            a.truncate(2);
        }
        let o = glimpse().args(&a).output().unwrap();
        let err = stderr(&o);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(
            err.contains(needle),
            "{args:?}: stderr lacks '{needle}': {err}"
        );
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(!out.exists(), "{args:?} wrote an output");
    }
}

#[cfg(unix)]
#[test]
fn ctrl_c_stops_after_the_current_pass_and_writes_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.exr");
    let child = glimpse()
        .args([
            "render",
            "--method",
            "pt",
            test_scene("lit-quad.gltf").to_str().unwrap(),
            "--spp",
            "100000000",
            "--resolution",
            "64x64",
            "--no-intermediates",
            "-o",
            out.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // SIGINT, as Ctrl-C sends.
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
    let img = glimpse::image::read_exr(&out).unwrap();
    assert!(
        matches!(img.attribute("samplesPerPixel"), Some(glimpse::image::Attribute::I32(n)) if *n > 0)
    );
}

#[test]
fn every_seconds_writes_timed_intermediates() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.exr");
    let o = run(&[
        "render",
        "--method",
        "pt",
        test_scene("lit-quad.gltf").to_str().unwrap(),
        "--spp",
        "100000000",
        "--time",
        "1.2",
        "--every",
        "0.25",
        "--resolution",
        "64x64",
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = log(&dir.path().join("t.csv"));
    let secs: Vec<f64> = csv
        .rows
        .iter()
        .filter(|r| r.1[0] != "final")
        .map(|r| r.1[3].parse().unwrap())
        .collect();
    assert!(secs.len() >= 2, "{:?}", csv.rows);
    for (k, s) in secs.iter().enumerate() {
        // The k-th intermediate is written at the first pass end after (k+1)·0.25 s.
        assert!(
            *s >= 0.25 * (k + 1) as f64,
            "row {k} at {s} s: {:?}",
            csv.rows
        );
    }
    assert!(dir.path().join("t.0001.exr").exists());
}

/// `render` writes one `lpt.<name>.R/G/B` layer per light path type beside R, G, B (the
/// default set with `--aov lpt`, or the user's with `rest`); without either it writes none.
#[test]
fn render_writes_light_path_type_layers() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("lit-quad.gltf");
    let base = [
        "render",
        "--method",
        "pt",
        scene.to_str().unwrap(),
        "--spp",
        "2",
        "--resolution",
        "8x8",
        "--no-intermediates",
    ];
    let out = dir.path().join("a.exr");
    let o = glimpse()
        .args(base)
        .args(["-o", out.to_str().unwrap(), "--quiet", "--aov", "lpt"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let img = glimpse::image::read_exr(&out).unwrap();
    for name in [
        "emitter",
        "direct",
        "caustic",
        "indirect",
        "multi-diffuse",
        "diffuse-caustic",
    ] {
        for c in ["R", "G", "B"] {
            assert!(
                img.channel(&format!("lpt.{name}.{c}")).is_some(),
                "lpt.{name}.{c}"
            );
        }
    }
    let out = dir.path().join("b.exr");
    let o = glimpse()
        .args(base)
        .args(["-o", out.to_str().unwrap(), "--lpt", "direct=LDE", "-v"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("gaps, filled by 'rest'"),
        "{}",
        stderr(&o)
    );
    let img = glimpse::image::read_exr(&out).unwrap();
    assert!(img.channel("lpt.direct.R").is_some() && img.channel("lpt.rest.B").is_some());
    assert!(img.channel("lpt.caustic.R").is_none());
    let out = dir.path().join("c.exr");
    let o = glimpse()
        .args(base)
        .args(["-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let img = glimpse::image::read_exr(&out).unwrap();
    assert!(img.channel("R").is_some() && img.channel("lpt.direct.R").is_none());
}

/// A bad expression is an error exit that names the position; an overlapping set too.
#[test]
fn bad_light_path_types_are_errors_with_a_position() {
    let scene = test_scene("lit-quad.gltf");
    let o = run(&[
        "render",
        "--method",
        "pt",
        scene.to_str().unwrap(),
        "--spp",
        "1",
        "--lpt",
        "x=L[DG",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("at 6") && e.contains("expected"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    let o = run(&[
        "render",
        "--method",
        "pt",
        scene.to_str().unwrap(),
        "--spp",
        "1",
        "--lpt",
        "a=LDE",
        "--lpt",
        "b=L[DG]E",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("LDE"), "{}", stderr(&o));
}

/// `glimpse estimate` writes the per-type EXR, the false-colour pictures, the segmentation
/// and the grid; bad parameters are errors.
#[test]
fn estimate_writes_its_images() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("lit-quad.gltf");
    let o = run(&[
        "estimate",
        scene.to_str().unwrap(),
        "--resolution",
        "16x16",
        "--photons",
        "5000",
        "--estimate",
        "adaptive",
        "-o",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = glimpse::image::read_exr(&dir.path().join("estimate.exr")).unwrap();
    assert!(img.channel("estimate.direct.G").is_some());
    assert!(img.channel("object").is_some());
    for f in [
        "estimate.direct.png",
        "relative.direct.png",
        "segments.png",
        "segments.direct.png",
        "segments.emitter.png",
        "grid.png",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    // The summary names the photon segments per type.
    assert!(
        stderr(&o).contains("photon segments (meanshift: emitter"),
        "{}",
        stderr(&o)
    );
    for bad in [
        ["--photons", "0"],
        ["--k", "0"],
        ["--radius", "-1"],
        ["--overlap", "1.5"],
        ["--hr", "0"],
        ["--hs", "-2"],
        ["--segment", "watershed"],
    ] {
        let o = run(&[
            "estimate",
            scene.to_str().unwrap(),
            "--resolution",
            "4x4",
            bad[0],
            bad[1],
            "-o",
            dir.path().to_str().unwrap(),
        ]);
        assert!(!o.status.success(), "{bad:?}");
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
}

/// A 40×24 image of two channels: `a` steps from 0.2 to 0.8 at x = 20, `b` is constant; an
/// `object` channel splits it at y = 12.
fn step_exr(path: &Path) {
    let (w, h) = (40, 24);
    let mut img = glimpse::image::ChannelImage::new(w, h);
    img.push_channel(
        "a",
        (0..w * h)
            .map(|i| if i % w < 20 { 0.2 } else { 0.8 })
            .collect(),
    );
    img.push_channel("b", vec![0.5; w * h]);
    img.push_channel(
        "object",
        (0..w * h)
            .map(|i| if i / w < 12 { 0.0 } else { 1.0 })
            .collect(),
    );
    glimpse::image::write_exr(path, &img).unwrap();
}

/// The `label` channel of a labels EXR, which glimpse writes as `UINT`.
fn labels_of(path: &Path) -> Vec<u32> {
    let img = glimpse::image::read_exr(path).unwrap();
    img.uint_channel("label")
        .expect("a UINT label channel")
        .to_vec()
}

/// `glimpse segment` finds the two halves of a step, writes the false-colour PNG and the exact
/// labels beside it (atomically: no temporary files left), and splits at `--geometry` borders.
#[test]
fn segment_writes_labels_and_picture() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("step.exr");
    step_exr(&input);
    let out = dir.path().join("o/seg.png");
    let stdout = run_ok(&[
        "segment",
        input.to_str().unwrap(),
        "--channels",
        "a,b",
        "--hr",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(stdout.contains("2 regions"), "{stdout}");
    assert!(
        stdout.contains("filter") && stdout.contains(" ms"),
        "{stdout}"
    );
    assert!(out.exists());
    let labels = labels_of(&dir.path().join("o/seg.labels.exr"));
    let (left, right) = (labels[0], labels[39]);
    assert_ne!(left, right);
    for (i, &l) in labels.iter().enumerate() {
        assert_eq!(l, if i % 40 < 20 { left } else { right }, "pixel {i}");
    }
    let leftovers = std::fs::read_dir(dir.path().join("o"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .count();
    assert_eq!(leftovers, 0);
    // With the object channel as geometry: four quadrants. Without --channels the geometry
    // channel is left out of the range vector.
    let stdout = run_ok(&[
        "segment",
        input.to_str().unwrap(),
        "--geometry",
        "object",
        "--hr",
        "0.1",
        "--no-rounding",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        stdout.contains("[a, b]") && stdout.contains("4 regions"),
        "{stdout}"
    );
    let mut seen = labels_of(&dir.path().join("o/seg.labels.exr"));
    seen.sort_unstable();
    seen.dedup();
    assert_eq!(seen, [0, 1, 2, 3]);
}

/// The other segmenters run through the same command; `--truth` scores against ground truth.
#[test]
fn segment_methods_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("step.exr");
    step_exr(&input);
    let mut truth = glimpse::image::ChannelImage::new(40, 24);
    truth.push_channel(
        "label",
        (0..40 * 24)
            .map(|i| if i % 40 < 20 { 0.0 } else { 1.0 })
            .collect(),
    );
    let truth_path = dir.path().join("truth.exr");
    glimpse::image::write_exr(&truth_path, &truth).unwrap();
    for method in [
        &["--segment", "meanshift", "--hr", "0.1"][..],
        &["--segment", "pyramid"],
        &["--edges"],
    ] {
        let mut args = vec![
            "segment",
            input.to_str().unwrap(),
            "--channels",
            "a",
            "--truth",
            truth_path.to_str().unwrap(),
        ];
        args.extend(method);
        let o = run(&args);
        assert!(o.status.success(), "{method:?}: {}", stderr(&o));
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(stdout.contains("adjusted Rand index"), "{stdout}");
        if method[0] == "--segment" && method[1] == "meanshift" {
            assert!(stdout.contains(": 1.0000"), "{stdout}");
        }
    }
}

/// Bad input is a clear error naming what is wrong, never a panic, and writes nothing.
#[test]
fn segment_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("step.exr");
    step_exr(&input);
    let not_exr = dir.path().join("junk.exr");
    std::fs::write(&not_exr, b"not an image").unwrap();
    let out = dir.path().join("never.png");
    let i = input.to_str().unwrap();
    let o_ = out.to_str().unwrap();
    let missing = dir.path().join("missing.exr");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec![missing.to_str().unwrap()], "missing.exr: no such file"),
        (vec![not_exr.to_str().unwrap()], "junk.exr"),
        (vec![i, "--channels", "a,zz"], "no channel 'zz'"),
        (vec![i, "--channels", ""], "no channels to segment"),
        (vec![i, "--geometry", "objects"], "no channel 'objects'"),
        (vec![i, "--hr", "0"], "--hr must be a positive number"),
        (vec![i, "--hs", "nan"], "--hs must be a positive number"),
        (vec![i, "--rounding-radius", "-3"], "--rounding-radius"),
        (
            vec![i, "--segment", "pyramid", "--threshold", "0"],
            "--threshold",
        ),
        (vec![i, "--edges", "--sensitivity", "-1"], "--sensitivity"),
        (
            vec![i, "--truth", missing.to_str().unwrap()],
            "missing.exr: no such file",
        ),
    ];
    for (mut args, expect) in cases {
        args.insert(0, "segment");
        args.extend(["-o", o_]);
        let o = run(&args);
        let err = stderr(&o);
        assert!(!o.status.success(), "{args:?}");
        assert!(err.contains(expect), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists(), "{args:?} wrote an output");
    }
    let o = run(&[
        "segment",
        i,
        "-o",
        dir.path().join("x.jpg").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("must be a .png"), "{}", stderr(&o));
}

/// `bench synthetic` writes each image with its ground truth, as EXR and NumPy files.
#[test]
fn bench_synthetic_exports_images_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&[
        "bench",
        "synthetic",
        "-o",
        dir.path().to_str().unwrap(),
        "--per-set",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("index.json")).unwrap())
            .unwrap();
    let first = &index[0];
    let name = first["name"].as_str().unwrap();
    let img = glimpse::image::read_exr(&dir.path().join(format!("{name}.exr"))).unwrap();
    assert_eq!(img.width as u64, first["width"].as_u64().unwrap());
    let truth = labels_of(&dir.path().join(format!("{name}.truth.exr")));
    let regions = truth.iter().max().unwrap() + 1;
    assert_eq!(u64::from(regions), first["regions"].as_u64().unwrap());
    let npy = std::fs::read(dir.path().join(format!("{name}.truth.npy"))).unwrap();
    assert_eq!(&npy[..6], b"\x93NUMPY");
    let header = u16::from_le_bytes([npy[8], npy[9]]) as usize;
    assert_eq!((10 + header) % 64, 0);
    let tail: Vec<u32> = npy[10 + header..]
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    assert_eq!(tail, truth);
}

/// Reads a PNG's size.
fn png_size(path: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    ));
    let reader = decoder.read_info().unwrap();
    let info = reader.info();
    (info.width, info.height)
}

/// An incremental render writes the reader's pictures beside its intermediates: the threshold
/// map of the approximation, each step's region highlight, and the contact sheets (the 40-step
/// one only when there were more than 20 steps); `--no-intermediates` writes none of them.
#[test]
fn incremental_render_writes_region_threshold_and_contact_sheet_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("e.exr");
    let args = [
        "render",
        "glass-egg",
        "--resolution",
        "24x24",
        "--photons",
        "4000",
        "--max-spp",
        "8",
        "-o",
        out.to_str().unwrap(),
    ];
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = log(&dir.path().join("e.csv"));
    // Rows of steps 1, 2, …: one per component.
    let steps = csv
        .rows
        .iter()
        .filter_map(|r| r.1[0].parse::<u32>().ok())
        .filter(|&s| s > 0)
        .count();
    assert!(
        steps > 20,
        "the run needs more than 20 steps: {:?}",
        csv.rows
    );
    assert_eq!(png_size(&dir.path().join("e.threshold.png")), (24, 24));
    for step in 1..=steps {
        let p = dir.path().join(format!("e.{step:04}.region.png"));
        assert_eq!(png_size(&p), (24, 24), "{}", p.display());
    }
    assert!(
        !dir.path().join("e.0000.region.png").exists(),
        "step 0 renders nothing"
    );
    let (w20, h20) = png_size(&dir.path().join("e.sheet.png"));
    let (w40, h40) = png_size(&dir.path().join("e.sheet40.png"));
    // Five columns of cells at least a thumbnail wide (wider for long labels); 4 rows, then 8.
    assert!(w20 > 5 * 24 && w40 >= w20, "{w20}×{h20} vs {w40}×{h40}");
    assert!(h40 > h20 * 3 / 2, "{w20}×{h20} vs {w40}×{h40}");
    // No temporary files are left behind.
    for f in std::fs::read_dir(dir.path()).unwrap() {
        let name = f.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "{name}");
    }
    // Without intermediates: no pictures.
    let quiet = tempfile::tempdir().unwrap();
    let out2 = quiet.path().join("e.exr");
    let mut args2 = args.to_vec();
    let last = args2.len() - 1;
    args2[last] = out2.to_str().unwrap();
    args2.push("--no-intermediates");
    let o = run(&args2);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(quiet.path())
        .unwrap()
        .map(|f| f.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["e.csv", "e.exr", "e.png"]);
}

/// A tiny glass-egg run with `flag` (`--time` or `--budget`) at 1 ms, far below one
/// component's time: it must reach the limit after one component, cut and blended. Returns
/// (stderr, the component summary line, the run's directory).
fn one_component_run(flag: &str) -> (String, String, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.exr");
    let o = run(&[
        "render",
        "glass-egg",
        "--resolution",
        "24x24",
        "--photons",
        "4000",
        flag,
        "0.001",
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("reached the time limit"), "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("components: "))
        .unwrap_or_else(|| panic!("no component summary: {err}"))
        .to_string();
    assert!(
        line.contains(", 1 rendered, 0 finished (1 capped-time blended, "),
        "{line}"
    );
    (err, line, dir)
}

/// `--time` far below one component's time: the component running when the time is up is
/// cut by the limit (not by its own 30 s cap) and blended with its approximation, and the run
/// stops there.
#[test]
fn time_limit_cuts_the_running_component_and_blends_it() {
    let (err, _, _) = one_component_run("--time");
    assert!(
        err.contains("  capped-time (cut by --time: blended with its approximation): "),
        "{err}"
    );
}

/// A time-constrained run with a budget far below one component's time: the summary says
/// which components finished, which ran out of time (blended) and which were not rendered,
/// with the same status names as the log.
#[test]
fn a_tiny_budget_run_states_which_components_finished() {
    let (err, line, dir) = one_component_run("--budget");
    assert!(line.ends_with(" not rendered)"), "{line}");
    assert!(
        err.contains("  capped-time (out of its budget share: blended with its approximation): "),
        "{err}"
    );
    assert!(
        err.contains("  not rendered (shown as the approximation): "),
        "{err}"
    );
    assert!(err.contains("seam step: "), "{err}");
    let csv = log(&dir.path().join("b.csv"));
    assert!(
        csv.rows[1].1[5].ends_with(" capped-time blended"),
        "{:?}",
        csv.rows
    );
}

/// A reader that has already gone (`glimpse … | head -1` once head exits) ends glimpse the way
/// it ends any Unix filter — by SIGPIPE, or a clean exit — never by a panic in `println!`.
#[cfg(unix)]
#[test]
fn a_closed_stdout_is_not_a_panic() {
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let out = glimpse()
        .args(["info", "two-rooms"])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .expect("run glimpse");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(out.status.code(), Some(101), "{err}");
}

/// A tiny glass-egg render cut after its first component, with extra flags; returns the
/// number of components formed (from the summary).
fn components_formed(extra: &[&str]) -> usize {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.exr");
    let mut args = vec![
        "render",
        "glass-egg",
        "--resolution",
        "24x24",
        "--photons",
        "4000",
        "--time",
        "0.001",
        "--no-intermediates",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let o = run(&args);
    let err = stderr(&o);
    assert!(o.status.success(), "{extra:?}: {err}");
    let line = err
        .lines()
        .find_map(|l| l.strip_prefix("components: "))
        .unwrap_or_else(|| panic!("no component summary: {err}"));
    line.split(' ').next().unwrap().parse().unwrap()
}

/// `glimpse render` takes the segmenter of `estimate`: the photon segment components of a
/// `vc` run come from the chosen segmenter, so the pyramid forms another number of them than
/// mean shift (the default, the same as `--segment meanshift`).
#[test]
fn render_segments_with_the_chosen_segmenter() {
    let default = components_formed(&[]);
    assert_eq!(components_formed(&["--segment", "meanshift"]), default);
    let pyramid = components_formed(&["--segment", "pyramid"]);
    assert_ne!(
        pyramid, default,
        "pyramid and mean shift both formed {default}"
    );
    assert!(pyramid > 0);
}

/// Bad segmenter values are clap's or the segmenter's errors, before rendering.
#[test]
fn render_rejects_bad_segmenter_flags() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.exr");
    let o = run(&[
        "render",
        "glass-egg",
        "--segment",
        "watershed",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("invalid value 'watershed' for '--segment <METHOD>'"),
        "{err}"
    );
    assert!(
        err.contains("[possible values: meanshift, pyramid, edges]"),
        "{err}"
    );
    let o = run(&[
        "render",
        "glass-egg",
        "--bandwidth",
        "silverman",
        "--hr",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("error: --hr has no effect with --bandwidth silverman"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

/// A folder named like a bundled scene in the working directory — where a user keeps that
/// scene's runs — does not hide the bundled scene; `info` alone lists the bundled scenes.
#[test]
fn a_folder_named_like_a_bundled_scene_does_not_hide_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("glass-egg")).unwrap();
    let o = glimpse()
        .current_dir(dir.path())
        .args(["info", "glass-egg"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.starts_with("scene       glass-egg"), "{text}");
    let list = run_ok(&["info"]);
    for name in ["glass-egg", "cornell-bunny", "metal-ring", "two-rooms"] {
        assert!(
            list.lines().any(|l| l.trim_start().starts_with(name)),
            "{list}"
        );
    }
}

/// `--aov lpt` on an incremental render writes the composite's per-type layers — rendered
/// components where rendered, the blurred approximation elsewhere — and they sum to the
/// beauty image, whether the run ended with every component rendered or was cut short with
/// most of the image still approximated.
#[test]
fn incremental_lpt_layers_sum_to_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_scene("closed-box.gltf");
    for (method, extra) in [
        ("vc", &[][..]),
        ("om", &[][..]),
        ("vc+ab", &["--time", "0.05"][..]),
    ] {
        let out = dir.path().join(format!("{}.exr", method.replace('+', "_")));
        let o = glimpse()
            .args(["render", scene.to_str().unwrap(), "--method", method])
            .args([
                "--resolution",
                "24x24",
                "--photons",
                "20000",
                "--no-intermediates",
            ])
            .args(["--aov", "lpt", "-q", "-o", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        let img = glimpse::image::read_exr(&out).unwrap();
        let names = [
            "emitter",
            "direct",
            "caustic",
            "indirect",
            "multi-diffuse",
            "diffuse-caustic",
        ];
        let mut lit_types = 0;
        for c in ["R", "G", "B"] {
            let beauty = img.channel(c).unwrap();
            let layers: Vec<&[f32]> = names
                .iter()
                .map(|n| {
                    img.channel(&format!("lpt.{n}.{c}"))
                        .unwrap_or_else(|| panic!("{method}: no lpt.{n}.{c}"))
                })
                .collect();
            for (i, &b) in beauty.iter().enumerate() {
                let sum: f32 = layers.iter().map(|l| l[i]).sum();
                assert!(
                    (sum - b).abs() <= 1e-5 * b.abs().max(1.0),
                    "{method} {c} pixel {i}: layers sum to {sum}, the image is {b}"
                );
            }
            lit_types += layers.iter().filter(|l| l.iter().any(|&v| v > 0.0)).count();
        }
        // The emitter, its direct light and the light bounced between the walls at least.
        assert!(
            lit_types >= 3 * 3,
            "{method}: {lit_types} lit (type, channel) layers"
        );
    }
}

/// A flag the method ignores is a warning naming it, and the run goes on.
#[test]
fn an_ignored_flag_is_a_warning_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.exr");
    let scene = test_scene("lit-quad.gltf");
    let o = run(&[
        "render",
        scene.to_str().unwrap(),
        "--method",
        "pt",
        "--spp",
        "1",
        "--resolution",
        "8x8",
        "--k",
        "30",
        "--no-intermediates",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--k has no effect with --method pt"),
        "{}",
        stderr(&o)
    );
    assert!(out.exists());
}
