//! `glimpse report`: on a tiny real run (glass-egg at 24×24 against a tiny reference) the HTML
//! page inlines the contact sheet and the charts, the accuracy table repeats the log's last row,
//! the timing medians are right on hand-made reports, and bad input is a clear error.

use std::{
    path::Path,
    process::{Command, Output},
};

fn run(args: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_glimpse"));
    c.env_remove("GLIMPSE_LOG");
    c.args(args).output().expect("run glimpse")
}

fn run_ok(args: &[&str]) {
    let o = run(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn run_err(args: &[&str]) -> String {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Decodes standard base64 (the test's own decoder, independent of the report's encoder).
fn unbase64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let mut out = Vec::new();
    for chunk in text.as_bytes().chunks(4) {
        let n = chunk.iter().filter(|&&c| c != b'=').count();
        let mut v = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            if c != b'=' {
                v |= u32::from(value(c)) << (18 - 6 * i);
            }
        }
        out.extend(&v.to_be_bytes()[1..n]);
    }
    out
}

fn png_size(b: &[u8]) -> (u32, u32) {
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "no PNG");
    let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

/// The `n`-th inlined PNG of an HTML page.
fn inlined_pngs(html: &str) -> Vec<Vec<u8>> {
    html.split("data:image/png;base64,")
        .skip(1)
        .map(|rest| unbase64(&rest[..rest.find('"').unwrap()]))
        .collect()
}

#[test]
fn report_of_a_tiny_run() {
    let dir = tempfile::tempdir().unwrap();
    // A plain render directory named after its scene: out/<scene>/<method>.*.
    let d = dir.path().join("glass-egg");
    std::fs::create_dir(&d).unwrap();
    let reference = dir.path().join("ref.exr");
    run_ok(&[
        "reference",
        "glass-egg",
        "--resolution",
        "24x24",
        "--spp",
        "16",
        "-o",
        s(&reference),
        "--quiet",
    ]);
    run_ok(&[
        "render",
        "glass-egg",
        "--resolution",
        "24x24",
        "--photons",
        "4000",
        "--max-spp",
        "8",
        "--time",
        "1",
        "--reference",
        s(&reference),
        "--stats-json",
        s(&d.join("vc+ab.json")),
        "-o",
        s(&d.join("vc+ab.exr")),
        "--quiet",
    ]);
    let html_path = dir.path().join("r.html");
    let md_path = dir.path().join("r.md");
    run_ok(&[
        "report",
        s(&d),
        "-o",
        s(&html_path),
        "--markdown",
        s(&md_path),
        "--title",
        "tiny",
        "--quiet",
    ]);
    let html = std::fs::read_to_string(&html_path).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.contains("<title>tiny</title>"));
    // Self-contained: no external requests.
    for bad in ["src=\"http", "href=\"http", "<link", "<script src"] {
        assert!(!html.contains(bad), "the page has {bad}");
    }
    // The contact sheet is inlined byte for byte; the charts are inline SVG.
    let sheet = std::fs::read(d.join("vc+ab.sheet.png")).unwrap();
    let pngs = inlined_pngs(&html);
    assert_eq!(pngs.len(), 1, "one contact sheet");
    assert_eq!(pngs[0], sheet);
    assert_eq!(png_size(&pngs[0]), png_size(&sheet));
    assert_eq!(html.matches("<svg").count(), 2, "error and timing charts");
    assert!(html.contains("glass-egg: error against time"));

    // The accuracy table's final cell is the log's last row.
    let log = glimpse::evaluation::chart::Csv::read(&d.join("vc+ab.csv")).unwrap();
    let last = &log.rows.last().unwrap().1;
    assert_eq!(last[0], "final");
    let num = |v: &str| Some(v.parse::<f64>().unwrap());
    let (secs, relmse, flip) = (num(&last[3]).unwrap(), num(&last[6]), num(&last[7]));
    let cell = format!(
        "{}, {}, {}",
        if secs < 10.0 {
            format!("{secs:.2} s")
        } else {
            format!("{secs:.1} s")
        },
        glimpse::evaluation::report::sig3(flip),
        glimpse::evaluation::report::sig3(relmse)
    );
    assert!(
        html.contains(&format!("<td>{cell}</td>")),
        "{cell} not in the page"
    );
    // Components: every logged step after 0, of the count step 0 names.
    let first = &log.rows[0].1;
    let formed: usize = first[5]
        .strip_prefix("approximation of ")
        .and_then(|x| x.strip_suffix(" components"))
        .expect("step 0 names the component count")
        .parse()
        .unwrap();
    let rendered = log
        .rows
        .iter()
        .filter(|r| r.1[0] != "0" && r.1[0] != "final")
        .count();
    assert!(
        html.contains(&format!("<td>{rendered} of {formed} (")),
        "{rendered} of {formed}"
    );

    // Markdown: the same tables, images as relative links to files written beside it.
    let md = std::fs::read_to_string(&md_path).unwrap();
    assert!(md.contains(&format!("| {cell} |")));
    // The reference marks glass-egg's shadows and caustic: Table 7.3's question, one row for
    // the run, a time or "never" per feature.
    let visible = md
        .lines()
        .skip_while(|l| !l.contains("Time until the shadow and the caustic are visible"))
        .find(|l| l.starts_with("| VC+AB |"))
        .unwrap_or_else(|| panic!("no visibility table: {md}"));
    assert_eq!(visible.matches('|').count(), 5, "{visible}");
    for f in [
        "glass-egg.error.png",
        "glass-egg.timing.png",
        "glass-egg.vc+ab.sheet.png",
    ] {
        assert!(md.contains(&format!("](r_files/{f})")), "{f}");
        assert!(dir.path().join("r_files").join(f).is_file(), "{f}");
    }
    assert_eq!(
        std::fs::read(dir.path().join("r_files/glass-egg.vc+ab.sheet.png")).unwrap(),
        sheet
    );
    // A second report keeps the text outside the markers.
    let edited = format!("Hand-written intro.\n\n{md}\nHand-written outro.\n");
    std::fs::write(&md_path, edited).unwrap();
    run_ok(&[
        "report",
        s(&d),
        "-o",
        s(&html_path),
        "--markdown",
        s(&md_path),
        "--quiet",
    ]);
    let again = std::fs::read_to_string(&md_path).unwrap();
    assert!(again.starts_with("Hand-written intro.") && again.ends_with("Hand-written outro.\n"));
    assert_eq!(
        again
            .matches(glimpse::evaluation::report::BEGIN_MARKER)
            .count(),
        1
    );
    for f in std::fs::read_dir(dir.path()).unwrap() {
        let name = f.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "{name}");
    }
}

fn report_json(scene: &str, method: &str, estimate: f64, segment: f64, wall: f64) -> String {
    serde_json::json!({
        "command": "render", "scene": scene, "method": method, "width": 16, "height": 16,
        "wall_seconds": wall,
        "systems": [
            {"stage": "Prepare", "system": "build_bvh", "calls": 1, "seconds": 0.5},
            {"stage": "Estimate", "system": "estimation::estimate_full", "calls": 1, "seconds": estimate},
            {"stage": "Segment", "system": "segmentation::segment_by_object", "calls": 1, "seconds": segment},
            {"stage": "Render", "system": "components::render_next_component", "calls": 1, "seconds": 9.0},
            {"stage": "-", "system": "path_tracing::method_is_pt", "calls": 1, "seconds": 0.0},
        ],
        "stages": [],
    })
    .to_string()
}

/// Three runs of OM and one of VB in the run.sh layout: each cell is the median of its runs,
/// the total the median of the runs' preprocessing sums.
#[test]
fn timing_table_medians() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (r, est, seg) in [(1, 1.0, 0.2), (2, 3.0, 0.1), (3, 2.0, 0.6)] {
        let run = d.join(format!("pre/run{r}"));
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(
            run.join("egg.om.json"),
            report_json("egg", "om", est, seg, 10.0 + r as f64),
        )
        .unwrap();
        if r == 1 {
            std::fs::write(
                run.join("egg.vb.json"),
                report_json("egg", "vb", 4.0, 0.25, 7.0),
            )
            .unwrap();
        }
    }
    let html = d.join("r.html");
    run_ok(&["report", s(d), "-o", s(&html), "--quiet"]);
    let page = std::fs::read_to_string(&html).unwrap();
    let row = |name: &str| {
        let i = page
            .find(&format!("<td>{name}</td>"))
            .unwrap_or_else(|| panic!("no row {name}"));
        let end = i + page[i..].find("</tr>").unwrap();
        page[i..end].to_string()
    };
    assert!(
        page.contains("<th>OM (3 runs)</th><th>VB (1 run)</th>"),
        "{page}"
    );
    // Estimate: median of 1, 3, 2 = 2; segmentation: median of 0.2, 0.1, 0.6 = 0.2.
    assert_eq!(
        row("Estimate · estimation::estimate_full"),
        "<td>Estimate · estimation::estimate_full</td><td>2.000</td><td>4.000</td>"
    );
    assert_eq!(
        row("Segment · segmentation::segment_by_object"),
        "<td>Segment · segmentation::segment_by_object</td><td>0.200</td><td>0.250</td>"
    );
    // Totals per run 1.7, 3.6, 3.1 → 3.1 (not the sum of the medians, 2.7); VB 4.75.
    let total = row("<b>preprocessing total</b>");
    assert!(
        total.contains("<td><b>3.100</b></td><td><b>4.750</b></td>"),
        "{total}"
    );
    assert!(row("wall clock (whole run)").contains("<td>12.000</td><td>7.000</td>"));
    // Render and condition rows are not preprocessing.
    assert!(!page.contains("render_next_component"));
    assert!(!page.contains("method_is_pt"));
}

#[test]
fn bad_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("r.html");
    // Nothing to report.
    let empty = d.join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = run_err(&["report", s(&empty), "-o", s(&out)]);
    assert!(
        err.contains("no runs found") && err.contains("empty"),
        "{err}"
    );
    let err = run_err(&["report", s(&d.join("missing")), "-o", s(&out)]);
    assert!(
        err.contains("missing") && err.contains("not a directory"),
        "{err}"
    );
    // A log with a field that is not a number: file, line and column.
    let bad = d.join("bad");
    std::fs::create_dir(&bad).unwrap();
    std::fs::write(
        bad.join("pt.csv"),
        "step,pass,spp,seconds,file,component,relmse,flip\n1,1,1,0.1,pt.0001.exr,,0.5,0.3\n2,2,2,0.2,pt.0002.exr,,0.4,soon\n",
    )
    .unwrap();
    let err = run_err(&["report", s(&bad), "-o", s(&out)]);
    assert!(
        err.contains("pt.csv:3") && err.contains("'flip'") && err.contains("'soon'"),
        "{err}"
    );
    // A short row.
    std::fs::write(
        bad.join("pt.csv"),
        "step,pass,spp,seconds,file,component,relmse,flip\n1,1,1,0.1\n",
    )
    .unwrap();
    let err = run_err(&["report", s(&bad), "-o", s(&out)]);
    assert!(
        err.contains("pt.csv:2") && err.contains("4 fields"),
        "{err}"
    );
    // A JSON that is no timing report: file and line.
    std::fs::remove_file(bad.join("pt.csv")).unwrap();
    std::fs::write(
        bad.join("s.json"),
        "{\n  \"command\": \"render\",\n  \"wall_seconds\": 1\n}",
    )
    .unwrap();
    let err = run_err(&["report", s(&bad), "-o", s(&out)]);
    assert!(
        err.contains("s.json:") && err.contains("missing field"),
        "{err}"
    );
    assert!(!out.exists(), "no page on bad input");
    for f in std::fs::read_dir(d).unwrap() {
        let name = f.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "{name}");
    }
}
