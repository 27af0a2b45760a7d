//! Fuzzed inputs: the glTF loader, the light-path-type parser and the EXR readers of `glimpse
//! segment` and `glimpse compare` fed structured mutations of valid inputs and raw random bytes.
//!
//! The bytes come from a SplitMix64 stream with fixed seeds, read through `arbitrary`'s
//! `Unstructured`, so every run tries the same cases and a failure names the case (kind, seed,
//! index) and prints its input. Properties, per case:
//!
//! * no panic (caught with `catch_unwind` and reported with the input);
//! * no hang: each case runs on a worker thread under [`CASE_BUDGET`]; a case past it fails the
//!   test instead of stalling CI;
//! * an error that says something: non-empty, and for files it names the file.
//!
//! Every input that once crashed or hung is kept in `tests/fuzz_corpus/<kind>/` and replayed by
//! [`replay_corpus`]: each file there must give an `Err`, not a panic.
//!
//! `GLIMPSE_FUZZ_CASES=N` multiplies the case counts by N (default 1) for a longer local run.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use arbitrary::Unstructured;
use glimpse::analysis::lpt::{LptSet, parse_path};
use glimpse::image::{Attribute, ChannelImage, read_exr, write_exr};
use serde_json::Value;

/// The time one case may take (the tests' profile is opt-level 1, and CI shares two cores).
const CASE_BUDGET: Duration = Duration::from_secs(20);

// ---------------------------------------------------------------------------------------------
// Deterministic bytes

/// SplitMix64: a tiny, fast, reproducible stream of 64-bit words.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn bytes(&mut self, n: usize) -> Vec<u8> {
        let mut out = Vec::with_capacity(n + 8);
        while out.len() < n {
            out.extend_from_slice(&self.next().to_le_bytes());
        }
        out.truncate(n);
        out
    }
}

/// The random bytes of case `index` of a stream `seed`.
fn case_bytes(seed: u64, index: usize, n: usize) -> Vec<u8> {
    let mut rng = SplitMix64(seed ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
    rng.bytes(n)
}

fn scale() -> usize {
    std::env::var("GLIMPSE_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
        .max(1)
}

// ---------------------------------------------------------------------------------------------
// Running a case: no panic, no hang

/// What a case's input looks like in a failure message.
fn show(input: &[u8]) -> String {
    const MAX: usize = 2000;
    let text = String::from_utf8_lossy(&input[..input.len().min(MAX)]);
    let more = if input.len() > MAX {
        format!(" … ({} bytes in all)", input.len())
    } else {
        String::new()
    };
    format!("{text:?}{more}")
}

/// Runs `f` on a worker thread: its panic and a run past [`CASE_BUDGET`] fail the test with
/// `what` and the input. `f` returns a problem with the result (`Some`) or `None`.
fn run_case(what: &str, input: &[u8], f: impl FnOnce() -> Option<String> + Send + 'static) {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name(what.to_owned())
        .spawn(move || {
            let result = catch_unwind(AssertUnwindSafe(f));
            let _ = tx.send(result);
        })
        .expect("spawn a fuzz worker");
    let start = Instant::now();
    let outcome = rx.recv_timeout(CASE_BUDGET);
    if start.elapsed() > Duration::from_millis(500) {
        eprintln!("{what}: slow ({:.1} s)", start.elapsed().as_secs_f64());
    }
    if !matches!(outcome, Ok(Ok(None))) {
        // The whole input, for the replay corpus.
        let name: String = what
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
            .collect();
        let saved = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-failure-{name}"));
        let _ = std::fs::write(&saved, input);
        eprintln!("{what}: input saved to {}", saved.display());
    }
    match outcome {
        Ok(Ok(None)) => {}
        Ok(Ok(Some(problem))) => panic!("{what}: {problem}\ninput: {}", show(input)),
        Ok(Err(panic)) => {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                .unwrap_or_default();
            panic!("{what}: panicked: {message}\ninput: {}", show(input))
        }
        Err(_) => panic!(
            "{what}: no answer within {CASE_BUDGET:?} (a hang)\ninput: {}",
            show(input)
        ),
    }
}

/// The problem with an error message: empty, or (for files) not naming the file.
fn check_message(message: &str, file: Option<&Path>) -> Option<String> {
    if message.trim().is_empty() {
        return Some("the error message is empty".to_owned());
    }
    if let Some(file) = file {
        let name = file.file_name().unwrap().to_string_lossy();
        if !message.contains(name.as_ref()) {
            return Some(format!(
                "the error does not name the file {name}: {message}"
            ));
        }
    }
    None
}

/// How many cases ended in an error (the rest were accepted), over all tests.
static ERRORS: [AtomicUsize; 3] = [const { AtomicUsize::new(0) }; 3];

/// Counts an error of input kind `kind` (0 glTF, 1 LPT, 2 EXR); with `GLIMPSE_FUZZ_VERBOSE`
/// set, prints it.
fn count_error(kind: usize, message: &str) {
    ERRORS[kind].fetch_add(1, Ordering::Relaxed);
    if std::env::var_os("GLIMPSE_FUZZ_VERBOSE").is_some() {
        let short: String = message.chars().take(200).collect();
        eprintln!("error {kind}: {short}");
    }
}

/// Reports how many cases ran in how long.
struct Tally {
    kind: &'static str,
    index: usize,
    cases: usize,
    start: Instant,
}

impl Tally {
    fn new(kind: &'static str, index: usize) -> Tally {
        Tally {
            kind,
            index,
            cases: 0,
            start: Instant::now(),
        }
    }
}

impl Drop for Tally {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let errors = ERRORS[self.index].load(Ordering::Relaxed);
            eprintln!(
                "fuzz {}: {} cases ({} errors, {} accepted) in {:.1} s",
                self.kind,
                self.cases,
                errors,
                self.cases.saturating_sub(errors),
                self.start.elapsed().as_secs_f64()
            );
        }
    }
}

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

// ---------------------------------------------------------------------------------------------
// glTF

/// Loads `bytes` as the file `path`; `None` if all is well (`Ok`, or an error naming the file).
fn gltf_case(path: &Path, bytes: &[u8]) -> Option<String> {
    std::fs::write(path, bytes).unwrap();
    let result = glimpse::scene::load::load_scene(path);
    let _ = std::fs::remove_file(path);
    match result {
        Ok(scene) => {
            // An accepted scene is self-consistent.
            let n = scene.triangle_object.len();
            if scene.positions.len() != 3 * n || scene.normals.len() != 3 * n {
                return Some("an accepted scene has inconsistent arrays".to_owned());
            }
            None
        }
        Err(e) => {
            count_error(0, &e.to_string());
            check_message(&e.to_string(), Some(path))
        }
    }
}

fn gltf_seeds() -> Vec<(String, Value)> {
    let mut seeds = Vec::new();
    for dir in ["tests/scenes", "scenes"] {
        let mut files: Vec<PathBuf> = std::fs::read_dir(crate_dir().join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "gltf"))
            .collect();
        files.sort();
        for f in files {
            let value: Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
            seeds.push((f.file_name().unwrap().to_string_lossy().into_owned(), value));
        }
    }
    seeds
}

/// A path to a random node of `v`: object keys and array indices.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn random_path(u: &mut Unstructured, v: &Value) -> arbitrary::Result<Vec<Step>> {
    let mut path = Vec::new();
    let mut at = v;
    // Descend while the dice say so; big base64 strings and long arrays are reached as nodes.
    loop {
        let stop = u.ratio(1, 4)?;
        match at {
            Value::Object(map) if !map.is_empty() && (!stop || path.is_empty()) => {
                let i = u.choose_index(map.len())?;
                let (k, next) = map.iter().nth(i).unwrap();
                path.push(Step::Key(k.clone()));
                at = next;
            }
            Value::Array(a) if !a.is_empty() && !stop => {
                let i = u.choose_index(a.len())?;
                path.push(Step::Index(i));
                at = &a[i];
            }
            _ => return Ok(path),
        }
    }
}

fn node_mut<'v>(v: &'v mut Value, path: &[Step]) -> &'v mut Value {
    path.iter().fold(v, |v, step| match step {
        Step::Key(k) => &mut v[k.as_str()],
        Step::Index(i) => &mut v[*i],
    })
}

/// Numbers that break loaders: overflowing f32 (→ inf), huge counts and indices, negatives,
/// fractions where integers belong. Written as raw JSON tokens.
const NASTY_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1.5",
    "1e39",
    "-1e39",
    "3.4028235e38",
    "1e-45",
    "1e308",
    "255",
    "65535",
    "2147483647",
    "4294967295",
    "4294967296",
    "9007199254740993",
    "18446744073709551615",
    "18446744073709551616",
    "5126",
    "5125",
    "5123",
    "5121",
    "34963",
];

/// Strings the loader reads with meaning.
const NASTY_STRINGS: &[&str] = &[
    "",
    "VEC2",
    "VEC4",
    "SCALAR",
    "MAT4",
    "MASK",
    "BLEND",
    "spot",
    "directional",
    "orthographic",
    "perspective",
    "data:",
    "data:application/octet-stream;base64,",
    "data:application/octet-stream;base64,!!!!",
    "data:application/gltf-buffer;base64,AAAA",
    "missing.bin",
    "file:///nonexistent/x.bin",
    "../../../../etc/hostname",
    "KHR_materials_clearcoat",
    "KHR_texture_transform",
    "EXT_meshopt_compression",
    "KHR_draco_mesh_compression",
    "POSITION",
    "NORMAL",
    "TEXCOORD_0",
];

/// One structured change of a glTF document. Numbers are spliced in as placeholders
/// (`"\u{1}N"`) that [`serialize`] turns into raw tokens.
fn mutate_gltf(u: &mut Unstructured, doc: &mut Value) -> arbitrary::Result<()> {
    let path = random_path(u, doc)?;
    let op = u.int_in_range(0..=13)?;
    // Targeted: the parent of the chosen node, to delete or duplicate it.
    let (parent_path, last) = match path.split_last() {
        Some((last, parent)) => (parent.to_vec(), Some(last.clone())),
        None => (Vec::new(), None),
    };
    match op {
        // Delete the node.
        0 | 1 => match (node_mut(doc, &parent_path), last) {
            (Value::Object(map), Some(Step::Key(k))) => {
                map.remove(&k);
            }
            (Value::Array(a), Some(Step::Index(i))) => {
                a.remove(i);
            }
            _ => {}
        },
        // Duplicate the node (an array element; or a key under a new name).
        2 => match (node_mut(doc, &parent_path), last) {
            (Value::Array(a), Some(Step::Index(i))) => {
                let copy = a[i].clone();
                let at = u.int_in_range(0..=a.len())?;
                a.insert(at, copy);
            }
            (Value::Object(map), Some(Step::Key(k))) => {
                let copy = map[&k].clone();
                map.insert(format!("{k}2"), copy);
            }
            _ => {}
        },
        // A value of the wrong type.
        3 => {
            let replacement = match u.int_in_range(0..=5)? {
                0 => Value::Null,
                1 => Value::Bool(u.arbitrary()?),
                2 => Value::String(u.choose(NASTY_STRINGS)?.to_string()),
                3 => Value::Array(vec![]),
                4 => Value::Object(Default::default()),
                _ => serde_json::json!([1, "x", null, {"a": []}]),
            };
            *node_mut(doc, &path) = replacement;
        }
        // A nasty number.
        4..=6 => {
            let token = u.choose(NASTY_NUMBERS)?;
            *node_mut(doc, &path) = Value::String(format!("\u{1}{token}"));
        }
        // A number nudged: an index one past the end, or just off.
        7 => {
            let node = node_mut(doc, &path);
            if let Some(n) = node.as_i64() {
                let delta: i64 = u.int_in_range(-3..=3)?;
                *node = Value::from(n.saturating_add(delta));
            } else if let Some(x) = node.as_f64() {
                *node = Value::from(-x);
            } else if let Value::Bool(b) = node {
                *b = !*b;
            }
        }
        // A string cut short (a truncated base64 buffer) or garbled.
        8 | 9 => {
            let node = node_mut(doc, &path);
            if let Value::String(s) = node {
                let n = s.len();
                let cut = u.int_in_range(0..=n)?;
                let mut cut = cut.min(n);
                while !s.is_char_boundary(cut) {
                    cut -= 1;
                }
                if op == 8 {
                    s.truncate(cut);
                } else {
                    s.insert(cut, *u.choose(&['=', '!', '\u{e9}', '\0', '/'])?);
                }
            } else {
                *node = Value::String(u.choose(NASTY_STRINGS)?.to_string());
            }
        }
        // Unknown extensions, required or used, on the root or on a material.
        10 => {
            let name = u.choose(&[
                "KHR_materials_clearcoat",
                "KHR_materials_volume",
                "KHR_draco_mesh_compression",
                "EXT_unknown_thing",
                "KHR_lights_punctual",
                "KHR_materials_transmission",
            ])?;
            let list = if u.arbitrary()? {
                "extensionsRequired"
            } else {
                "extensionsUsed"
            };
            let root = doc.as_object_mut().unwrap();
            if let Some(a) = root
                .entry(list)
                .or_insert_with(|| Value::Array(vec![]))
                .as_array_mut()
            {
                a.push(Value::from(*name));
            }
            if let Some(Value::Array(materials)) = root.get_mut("materials")
                && !materials.is_empty()
            {
                let i = u.choose_index(materials.len())?;
                let feature = match u.int_in_range(0..=3)? {
                    0 => serde_json::json!({"clearcoatFactor": 1.0}),
                    1 => serde_json::json!({"transmissionFactor": "1"}),
                    2 => serde_json::json!({"ior": 0.5}),
                    _ => serde_json::json!({"emissiveStrength": -1.0}),
                };
                if let Some(m) = materials[i].as_object_mut() {
                    m.entry("extensions")
                        .or_insert_with(|| Value::Object(Default::default()))
                        .as_object_mut()
                        .map(|e| e.insert(name.to_string(), feature));
                }
            }
        }
        // Textures, sparse accessors, strides: features the loader reads or ignores.
        11 => {
            let root = doc.as_object_mut().unwrap();
            match u.int_in_range(0..=3)? {
                0 => {
                    if let Some(Value::Array(materials)) = root.get_mut("materials")
                        && let Some(Value::Object(m)) = materials.first_mut()
                    {
                        m.insert(
                            "normalTexture".into(),
                            serde_json::json!({"index": u.int_in_range(0..=3)?}),
                        );
                    }
                }
                1 => {
                    if let Some(Value::Array(accessors)) = root.get_mut("accessors")
                        && !accessors.is_empty()
                    {
                        let i = u.choose_index(accessors.len())?;
                        let count = *u.choose(&[0, 1, 3, 1000, 1 << 31])?;
                        let view = u.int_in_range(0..=4)?;
                        if let Some(a) = accessors[i].as_object_mut() {
                            a.insert(
                                "sparse".into(),
                                serde_json::json!({
                                    "count": count,
                                    "indices": {"bufferView": view, "componentType": 5125},
                                    "values": {"bufferView": view, "byteOffset": 4},
                                }),
                            );
                        }
                    }
                }
                2 => {
                    if let Some(Value::Array(views)) = root.get_mut("bufferViews")
                        && !views.is_empty()
                    {
                        let i = u.choose_index(views.len())?;
                        let stride = *u.choose(&[0, 3, 4, 12, 13, 252, 256, 1 << 20])?;
                        if let Some(v) = views[i].as_object_mut() {
                            v.insert("byteStride".into(), Value::from(stride));
                        }
                    }
                }
                _ => {
                    // Node cycles and shared children.
                    if let Some(Value::Array(nodes)) = root.get_mut("nodes")
                        && !nodes.is_empty()
                    {
                        let i = u.choose_index(nodes.len())?;
                        let j = u.choose_index(nodes.len())?;
                        if let Some(n) = nodes[i].as_object_mut()
                            && let Some(c) = n
                                .entry("children")
                                .or_insert_with(|| Value::Array(vec![]))
                                .as_array_mut()
                        {
                            c.push(Value::from(j));
                        }
                    }
                }
            }
        }
        // Swap two elements of an array.
        12 => {
            if let Value::Array(a) = node_mut(doc, &parent_path)
                && a.len() > 1
            {
                let i = u.choose_index(a.len())?;
                let j = u.choose_index(a.len())?;
                a.swap(i, j);
            }
        }
        // Deep nesting: a long chain of nodes.
        _ => {
            let root = doc.as_object_mut().unwrap();
            if let Some(Value::Array(nodes)) = root.get_mut("nodes") {
                let first = nodes.len();
                let depth = u.int_in_range(1..=3000)?;
                for k in 0..depth {
                    nodes.push(serde_json::json!({"children": [first + k + 1]}));
                }
                nodes.push(serde_json::json!({"mesh": 0}));
                if let Some(Value::Array(scenes)) = root.get_mut("scenes")
                    && let Some(Value::Object(s)) = scenes.first_mut()
                {
                    s.insert("nodes".into(), serde_json::json!([first]));
                }
            }
        }
    }
    Ok(())
}

/// JSON text with the number placeholders of [`mutate_gltf`] spliced in as raw tokens.
fn serialize(doc: &Value) -> Vec<u8> {
    let text = serde_json::to_string(doc).unwrap();
    let mut out = String::with_capacity(text.len());
    let mut rest = text.as_str();
    while let Some(at) = rest.find("\"\\u0001") {
        out.push_str(&rest[..at]);
        let after = &rest[at + 7..];
        let end = after.find('"').unwrap();
        out.push_str(&after[..end]);
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    out.into_bytes()
}

/// `json` in a GLB container, with an optional BIN chunk.
fn glb(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
    let mut json = json.to_vec();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    if let Some(bin) = bin {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(bin);
    }
    let len = out.len() as u32;
    out[8..12].copy_from_slice(&len.to_le_bytes());
    out
}

/// Byte-level damage: truncation, bit flips, overwritten words.
fn damage_bytes(u: &mut Unstructured, bytes: &mut Vec<u8>) -> arbitrary::Result<()> {
    for _ in 0..u.int_in_range(1..=4)? {
        if bytes.is_empty() {
            return Ok(());
        }
        match u.int_in_range(0..=3)? {
            0 => {
                let at = u.choose_index(bytes.len())?;
                bytes.truncate(at);
            }
            1 => {
                let at = u.choose_index(bytes.len())?;
                bytes[at] ^= 1 << u.int_in_range(0..=7)?;
            }
            2 => {
                let at = u.choose_index(bytes.len())?;
                let word: u32 = *u.choose(&[0, 1, 0xFFFF_FFFF, 0x8000_0000, 0x7FFF_FFFF, 12])?;
                for (k, b) in word.to_le_bytes().iter().enumerate() {
                    if let Some(x) = bytes.get_mut(at + k) {
                        *x = *b;
                    }
                }
            }
            _ => {
                let at = u.choose_index(bytes.len())?;
                let n = u.int_in_range(1..=64)?.min(bytes.len() - at);
                let copy = bytes[at..at + n].to_vec();
                let to = u.choose_index(bytes.len())?;
                bytes.splice(to..to, copy);
            }
        }
    }
    Ok(())
}

#[test]
fn gltf_mutations_and_random_bytes() {
    let seeds = gltf_seeds();
    let dir = tempfile::tempdir().unwrap();
    let mut tally = Tally::new("gltf", 0);
    // Every seed loads as it is (the harness reads them right).
    for (name, doc) in &seeds {
        let path = dir.path().join(name);
        let bytes = serialize(doc);
        run_case(&format!("gltf seed {name}"), &[], move || {
            std::fs::write(&path, &bytes).unwrap();
            glimpse::scene::load::load_scene(&path)
                .err()
                .map(|e| format!("a bundled scene fails to load: {e}"))
        });
    }
    // The small test scenes are mutated most; the big bundled ones less often (each parse of
    // 100–300 kB of JSON costs).
    let small: Vec<usize> = (0..seeds.len())
        .filter(|&i| serde_json::to_string(&seeds[i].1).unwrap().len() < 20_000)
        .collect();
    let cases = 1200 * scale();
    for index in 0..cases {
        let raw = case_bytes(0x617C_0F00, index, 256);
        let mut u = Unstructured::new(&raw);
        let pick = if index % 8 == 7 {
            index / 8 % seeds.len()
        } else {
            small[index % small.len()]
        };
        let (name, seed) = &seeds[pick];
        let mut doc = seed.clone();
        let mutations = u.int_in_range(1..=3).unwrap_or(1);
        for _ in 0..mutations {
            let _ = mutate_gltf(&mut u, &mut doc);
        }
        let mut bytes = serialize(&doc);
        let glb_kind = u.int_in_range(0..=9).unwrap_or(0);
        let ext = if glb_kind >= 8 {
            let bin = case_bytes(index as u64, 1, u.int_in_range(0..=64).unwrap_or(0));
            bytes = glb(&bytes, (glb_kind == 9).then_some(&bin[..]));
            if u.ratio(1, 2).unwrap_or(false) {
                let _ = damage_bytes(&mut u, &mut bytes);
            }
            "glb"
        } else {
            "gltf"
        };
        let path = dir.path().join(format!("case-{index}-{name}.{ext}"));
        let input = bytes.clone();
        let what = format!("gltf case {index} (seed {name})");
        run_case(&what, &input, move || gltf_case(&path, &bytes));
        tally.cases += 1;
    }
    // Raw bytes: random, JSON-looking, GLB-looking.
    for index in 0..400 * scale() {
        let raw = case_bytes(0x617C_0F01, index, 8 + index % 300);
        let mut u = Unstructured::new(&raw);
        let mut bytes = match index % 4 {
            0 => raw.clone(),
            1 => {
                let alphabet = b"{}[]\":,0123456789.-eE truefalsnl\"asset\"\"version\"\"2.0\"";
                raw.iter()
                    .map(|b| alphabet[*b as usize % alphabet.len()])
                    .collect()
            }
            2 => glb(&raw, None),
            _ => {
                let mut b = b"glTF\x02\x00\x00\x00".to_vec();
                b.extend_from_slice(&raw);
                b
            }
        };
        if index % 3 == 0 {
            let _ = damage_bytes(&mut u, &mut bytes);
        }
        let path = dir.path().join(format!("raw-{index}.gltf"));
        let input = bytes.clone();
        run_case(&format!("gltf raw case {index}"), &input, move || {
            gltf_case(&path, &bytes)
        });
        tally.cases += 1;
    }
}

// ---------------------------------------------------------------------------------------------
// Light path types

/// Valid expressions (from the light path type tests and the thesis set).
const LPT_SEEDS: &[&str] = &[
    "LS*E",
    "L[DG]S*E",
    "LS+[DG]S*E",
    "L[DG][DG]S*E",
    "L[SDG]+[DG][DG]S*E",
    "L[SDG]*[DG]S+[DG]S*E",
    "L[SDG]*E",
    "L2 [G D4] S* E",
    "L1[D9G]E",
    "L[SDG]*D9S+E",
    "LG(D|G|S)*E",
    "LS*DDDE|LSSSE|LGDE?",
    "LSSSS+DE|LDGE|LSDDDSSE",
    "L[SG]*E|L[SDG]*D[SDG]+E",
    "L[SG]*E|L[SDG]*[SG]+E|L[SDG][SDG]+E",
    "LD9D9+E",
    "LDD|D*E|LDE",
    "L0S+E",
];

/// What the parser's entry points do with `text`; a problem, or `None`.
fn lpt_case(text: &str, file_text: &str, file: &Path) -> Option<String> {
    // A concrete path.
    if let Err(e) = parse_path(text)
        && let Some(p) = check_message(&e.to_string(), None)
    {
        return Some(format!("parse_path: {p}"));
    }
    // One `name=EXPR` argument, and a set of it.
    let arg = format!("t={text}");
    match LptSet::parse_arg(&arg) {
        Ok(lpt) => match LptSet::new(vec![lpt]) {
            Ok(set) => {
                // Step the automaton over a few paths: nothing may panic.
                for path in ["LE", "LDE", "LS9D3GE", "LDDDDDDSE"] {
                    let symbols = parse_path(path).unwrap();
                    let _ = set.classify(&symbols);
                    let _ = set.classify_rev(&symbols);
                }
                let _ = set.report();
            }
            Err(e) => {
                if let Some(p) = check_message(&e.to_string(), None) {
                    return Some(format!("LptSet::new: {p}"));
                }
            }
        },
        Err(e) => {
            if let Some(p) = check_message(&e.to_string(), None) {
                return Some(format!("parse_arg: {p}"));
            }
        }
    }
    // As a types file (several lines, comments).
    std::fs::write(file, file_text).unwrap();
    let result = LptSet::from_file(file);
    let _ = std::fs::remove_file(file);
    match result {
        Ok(_) => None,
        Err(e) => {
            count_error(1, &e.to_string());
            check_message(&e.to_string(), Some(file)).map(|p| format!("from_file: {p}"))
        }
    }
}

/// The longest expression a case tries.
const MAX_LPT_CHARS: usize = 20_000;

/// One edit of an expression.
fn mutate_lpt(u: &mut Unstructured, text: &mut Vec<char>) -> arbitrary::Result<()> {
    const CHARS: &[char] = &[
        'L', 'D', 'G', 'S', 'E', 'l', 'd', 'x', '0', '1', '9', '[', ']', '(', ')', '|', '*', '+',
        '?', '=', ' ', '\t', '\n', '#', '\u{e9}', '\u{2028}', '\u{0}', '-', '_',
    ];
    let n = text.len();
    match u.int_in_range(0..=8)? {
        0 | 1 => {
            let at = u.int_in_range(0..=n)?;
            text.insert(at, *u.choose(CHARS)?);
        }
        2 if n > 0 => {
            let at = u.choose_index(n)?;
            text.remove(at);
        }
        3 if n > 1 => {
            let i = u.choose_index(n)?;
            let j = u.choose_index(n)?;
            text.swap(i, j);
        }
        4 if n > 0 => {
            let at = u.choose_index(n)?;
            text[at] = *u.choose(CHARS)?;
        }
        // Deep nesting: groups, classes left open, stacked quantifiers.
        5 => {
            let depth = u.int_in_range(1..=20_000)?;
            let (open, close) = *u.choose(&[("(", ")"), ("(", ")*"), ("((", ")|L)"), ("(", "")])?;
            let inner: String = text.iter().collect();
            let s = format!("{}{inner}{}", open.repeat(depth), close.repeat(depth));
            *text = s.chars().collect();
        }
        6 => {
            let depth = u.int_in_range(1..=50_000)?;
            let q = *u.choose(&['*', '+', '?'])?;
            let at = u.int_in_range(0..=n)?;
            text.splice(at..at, std::iter::repeat_n(q, depth));
        }
        // Long inputs: the expression repeated, alternated, or many ids.
        7 => {
            let times = u.int_in_range(2..=400)?;
            let sep = *u.choose(&["", "|", " ", "\n", "\nx="])?;
            let inner: String = text.iter().collect();
            *text = vec![inner; times].join(sep).chars().collect();
        }
        _ => {
            let count = u.int_in_range(1..=3000)?;
            let letter = *u.choose(&['L', 'D', 'G', 'S'])?;
            let start: u32 = u.arbitrary()?;
            let ids: Vec<String> = (0..count)
                .map(|k| format!("{letter}{}", start.wrapping_add(k)))
                .collect();
            let s = format!("L[SDG]*({})[SDG]*E", ids.join("|"));
            *text = s.chars().collect();
        }
    }
    Ok(())
}

#[test]
fn lpt_mutations_and_random_text() {
    let dir = tempfile::tempdir().unwrap();
    let mut tally = Tally::new("lpt", 1);
    let cases = 1500 * scale();
    for index in 0..cases {
        let raw = case_bytes(0x1C7_0000, index, 64);
        let mut u = Unstructured::new(&raw);
        let seed = LPT_SEEDS[index % LPT_SEEDS.len()];
        let mut text: Vec<char> = seed.chars().collect();
        for _ in 0..u.int_in_range(1..=4).unwrap_or(1) {
            let _ = mutate_lpt(&mut u, &mut text);
            // Long, not huge: the work is linear in the length past this.
            text.truncate(MAX_LPT_CHARS);
        }
        let text: String = text.into_iter().collect();
        let file = dir.path().join(format!("types-{index}.lpt"));
        let input = text.clone().into_bytes();
        run_case(&format!("lpt case {index}"), &input, move || {
            lpt_case(&text, &format!("t={text}"), &file)
        });
        tally.cases += 1;
    }
    // Random text: arbitrary strings, and strings over the expression alphabet.
    for index in 0..600 * scale() {
        let raw = case_bytes(0x1C7_0001, index, 4 + index % 200);
        let text = if index % 2 == 0 {
            String::from_utf8_lossy(&raw).into_owned()
        } else {
            let alphabet: Vec<char> = "LDGSE0123456789[]()|*+? =\n#".chars().collect();
            raw.iter()
                .map(|b| alphabet[*b as usize % alphabet.len()])
                .collect()
        };
        let file = dir.path().join(format!("random-{index}.lpt"));
        let input = text.clone().into_bytes();
        run_case(&format!("lpt random case {index}"), &input, move || {
            lpt_case(&text, &text, &file)
        });
        tally.cases += 1;
    }
}

// ---------------------------------------------------------------------------------------------
// EXR

/// Every reader of `glimpse segment` and `glimpse compare` on the file `path`.
fn exr_case(path: &Path, bytes: &[u8]) -> Option<String> {
    use glimpse::commands::{compare, segment};
    use glimpse::evaluation::measure::ReferenceImage;
    std::fs::write(path, bytes).unwrap();
    let problem = (|| {
        let img = match read_exr(path) {
            Ok(img) => img,
            Err(e) => {
                count_error(2, &format!("{e:#}"));
                return check_message(&format!("{e:#}"), Some(path));
            }
        };
        let (w, h) = (img.width, img.height);
        // What an accepted image promises its readers.
        if let Some((name, data)) = img.channels.iter().find(|(_, d)| d.len() != w * h) {
            return Some(format!(
                "read_exr accepted channel {name} with {} values for {w}×{h}",
                data.len()
            ));
        }
        if let Some((name, data)) = img.uint_channels.iter().find(|(_, d)| d.len() != w * h) {
            return Some(format!(
                "read_exr accepted UINT channel {name} with {} values for {w}×{h}",
                data.len()
            ));
        }
        let report = |what: &str, e: anyhow::Error| {
            check_message(&format!("{e:#}"), Some(path)).map(|p| format!("{what}: {p}"))
        };
        // glimpse segment: the range image, a geometry channel, the ground truth.
        if let Ok(names) = segment::channel_names(&img, path, &[], None)
            && let Err(e) = segment::range_image(&img, path, &names)
        {
            return report("range_image", e);
        }
        if let Some((_, data)) = img.channels.first() {
            let ids: Vec<Option<u32>> = data
                .iter()
                .map(|&v| (v.is_finite() && v >= 0.0).then(|| v.round() as u32))
                .collect();
            let _ = glimpse::systems::segmentation::object_labels(w, h, &ids);
        }
        if let Err(e) = segment::read_truth(path, w, h)
            && let Some(p) = report("read_truth", e)
        {
            return Some(p);
        }
        // --reference and glimpse compare (the image against itself).
        if let Err(e) = ReferenceImage::load(path, w as u32, h as u32)
            && let Some(p) = report("ReferenceImage::load", e)
        {
            return Some(p);
        }
        if w * h <= 1 << 16 {
            match compare::compare(path, path) {
                Ok(c) => {
                    if c.rel_mse.value.is_nan() && c.rel_mse.invalid == 0 {
                        return Some("compare: NaN relMSE without invalid pixels".into());
                    }
                }
                Err(e) => return report("compare", e),
            }
        }
        None
    })();
    let _ = std::fs::remove_file(path);
    problem
}

/// Small valid EXRs as `write_exr` writes them: RGB renders, references with masks, labels
/// (float as earlier versions wrote them, and `UINT`).
fn exr_seeds(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut seeds = Vec::new();
    let mut add = |name: &str, img: ChannelImage| {
        let path = dir.join(name);
        write_exr(&path, &img).unwrap();
        seeds.push((name.to_owned(), std::fs::read(&path).unwrap()));
        std::fs::remove_file(&path).unwrap();
    };
    for (w, h) in [(1, 1), (3, 2), (16, 9), (40, 33)] {
        let n = w * h;
        let ramp: Vec<f32> = (0..n).map(|i| i as f32 / n as f32).collect();
        let mut rgb = ChannelImage::new(w, h);
        for c in ["R", "G", "B"] {
            rgb.push_channel(c, ramp.clone());
        }
        rgb.attributes
            .push(("glimpse.spp".into(), Attribute::I32(64)));
        rgb.attributes.push((
            "glimpse.scene".into(),
            Attribute::Text("cornell-box".into()),
        ));
        rgb.attributes
            .push(("glimpse.time".into(), Attribute::F32(1.5)));
        add(&format!("rgb-{w}x{h}.exr"), rgb.clone());
        let mut reference = rgb.clone();
        reference.push_channel("variance", vec![0.01; n]);
        reference.push_channel(
            "shadow",
            ramp.iter().map(|&v| (v > 0.5) as u8 as f32).collect(),
        );
        reference.push_channel("caustic", vec![1.0; n]);
        add(&format!("reference-{w}x{h}.exr"), reference);
        let mut labels = ChannelImage::new(w, h);
        labels.push_channel("label", (0..n).map(|i| (i % 5) as f32).collect());
        add(&format!("labels-{w}x{h}.exr"), labels);
        let mut ids = ChannelImage::new(w, h);
        ids.push_uint_channel(
            "label",
            (0..n as u32)
                .map(|i| i.wrapping_mul(2_654_435_761))
                .collect(),
        );
        add(&format!("uint-labels-{w}x{h}.exr"), ids);
    }
    seeds
}

/// Edits an EXR header: the bytes after a named attribute (its type, size and value).
fn edit_exr_header(u: &mut Unstructured, bytes: &mut [u8]) -> arbitrary::Result<()> {
    let names: &[&[u8]] = &[
        b"dataWindow\0",
        b"displayWindow\0",
        b"channels\0",
        b"compression\0",
        b"lineOrder\0",
        b"pixelAspectRatio\0",
        b"screenWindowWidth\0",
        b"glimpse.spp\0",
        b"glimpse.scene\0",
        b"R\0",
        b"G\0",
        b"label\0",
    ];
    let name = u.choose(names)?;
    let Some(at) = bytes.windows(name.len()).position(|w| w == *name) else {
        return Ok(());
    };
    let after = at + name.len();
    // Skip the attribute's type name (for attributes) to reach its size and value.
    let type_end = bytes[after..]
        .iter()
        .position(|&b| b == 0)
        .map_or(after, |p| after + p + 1);
    let offset = *u.choose(&[0usize, 4, 8, 12, 16, 20])?;
    let target = if u.arbitrary()? { type_end } else { after };
    let word: u32 = *u.choose(&[
        0,
        1,
        2,
        3,
        7,
        9,
        0xFF,
        0xFFFF,
        0x7FFF_FFFF,
        0x8000_0000,
        0xFFFF_FFFF,
        1 << 20,
        u32::MAX - 1,
    ])?;
    for (k, b) in word.to_le_bytes().iter().enumerate() {
        if let Some(x) = bytes.get_mut(target + offset + k) {
            *x = *b;
        }
    }
    Ok(())
}

#[test]
fn exr_mutations_and_random_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let seeds = exr_seeds(dir.path());
    let mut tally = Tally::new("exr", 2);
    for (name, bytes) in &seeds {
        let path = dir.path().join(format!("seed-{name}"));
        let bytes = bytes.clone();
        run_case(&format!("exr seed {name}"), &[], move || {
            std::fs::write(&path, &bytes).unwrap();
            read_exr(&path)
                .err()
                .map(|e| format!("a written EXR does not read back: {e:#}"))
        });
    }
    let cases = 1500 * scale();
    for index in 0..cases {
        let raw = case_bytes(0xE8_0000, index, 128);
        let mut u = Unstructured::new(&raw);
        let (name, seed) = &seeds[index % seeds.len()];
        let mut bytes = seed.clone();
        match u.int_in_range(0..=5).unwrap_or(0) {
            // Truncated.
            0 => {
                let at = u.choose_index(bytes.len()).unwrap_or(0);
                bytes.truncate(at);
            }
            // Bit flips, anywhere or in the header.
            1 | 2 => {
                let header = bytes.len().min(400);
                for _ in 0..u.int_in_range(1..=8).unwrap_or(1) {
                    let range = if u.arbitrary().unwrap_or(false) {
                        header
                    } else {
                        bytes.len()
                    };
                    let at = u.choose_index(range).unwrap_or(0);
                    bytes[at] ^= 1 << u.int_in_range(0..=7).unwrap_or(0);
                }
            }
            // Header attributes edited.
            3 | 4 => {
                for _ in 0..u.int_in_range(1..=3).unwrap_or(1) {
                    let _ = edit_exr_header(&mut u, &mut bytes);
                }
            }
            _ => {
                let _ = damage_bytes(&mut u, &mut bytes);
            }
        }
        let path = dir.path().join(format!("case-{index}-{name}"));
        let input = bytes.clone();
        run_case(
            &format!("exr case {index} (seed {name})"),
            &input,
            move || exr_case(&path, &bytes),
        );
        tally.cases += 1;
    }
    // Raw bytes, bare and behind the EXR magic number and version.
    for index in 0..500 * scale() {
        let raw = case_bytes(0xE8_0001, index, 4 + index % 400);
        let bytes = if index % 2 == 0 {
            raw
        } else {
            let mut b = vec![0x76, 0x2f, 0x31, 0x01, 0x02, 0, 0, 0];
            b.extend_from_slice(&raw);
            b
        };
        let path = dir.path().join(format!("raw-{index}.exr"));
        let input = bytes.clone();
        run_case(&format!("exr raw case {index}"), &input, move || {
            exr_case(&path, &bytes)
        });
        tally.cases += 1;
    }
}

// ---------------------------------------------------------------------------------------------
// The replay corpus

/// Every file of `tests/fuzz_corpus/<kind>/` gives an error, not a panic or a hang.
#[test]
fn replay_corpus() {
    let root = crate_dir().join("tests/fuzz_corpus");
    let dir = tempfile::tempdir().unwrap();
    let mut replayed = 0;
    for kind in ["gltf", "lpt", "exr"] {
        let Ok(entries) = std::fs::read_dir(root.join(kind)) else {
            continue;
        };
        let mut files: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).collect();
        files.sort();
        for file in files {
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with('.') || name == "README.md" {
                continue;
            }
            let bytes = std::fs::read(&file).unwrap();
            let input = bytes.clone();
            let copy = dir.path().join(&name);
            let what = format!("corpus {kind}/{name}");
            run_case(&what, &input, move || match kind {
                "gltf" => {
                    std::fs::write(&copy, &bytes).unwrap();
                    match glimpse::scene::load::load_scene(&copy) {
                        Ok(_) => Some("loads, but it must be an error".into()),
                        Err(e) => check_message(&e.to_string(), Some(&copy)),
                    }
                }
                "lpt" => {
                    std::fs::write(&copy, &bytes).unwrap();
                    match LptSet::from_file(&copy) {
                        Ok(_) => Some("is accepted, but it must be an error".into()),
                        Err(e) => check_message(&e.to_string(), Some(&copy)),
                    }
                }
                _ => {
                    std::fs::write(&copy, &bytes).unwrap();
                    match read_exr(&copy) {
                        Ok(_) => Some("reads, but it must be an error".into()),
                        Err(e) => check_message(&format!("{e:#}"), Some(&copy)),
                    }
                }
            });
            replayed += 1;
        }
    }
    eprintln!("fuzz corpus: {replayed} files replayed");
}

/// Inputs the fuzzing found that are valid, so they cannot be corpus files (which must fail):
/// they must be accepted, quickly and without a crash.
#[test]
fn valid_inputs_the_fuzzing_found() {
    // 50 000 stacked quantifiers once nested the syntax tree 50 000 deep (a stack overflow on
    // drop and compile); they fold into one.
    let stacked = format!("s=LD{}E", "*".repeat(50_000));
    let input = stacked.clone().into_bytes();
    run_case("stacked quantifiers", &input, move || {
        let lpt = LptSet::parse_arg(&stacked)
            .map_err(|e| e.to_string())
            .err()?;
        Some(lpt)
    });
    let stacked = LptSet::parse_arg(&format!("s=LD{}E", "*+?".repeat(1000))).unwrap();
    let plain = LptSet::new(vec![LptSet::parse_arg("s=LD*E").unwrap()]).unwrap();
    let folded = LptSet::new(vec![stacked]).unwrap();
    for path in ["LE", "LDE", "LDDDE", "LSE"] {
        let p = parse_path(path).unwrap();
        assert_eq!(plain.classify(&p), folded.classify(&p), "{path}");
    }
    // An expression of 70 000 characters made the report's column formatting panic (a width
    // above u16::MAX).
    let long = format!("l=L{}D*E", " ".repeat(70_000));
    let input = long.clone().into_bytes();
    run_case("a 70 000-character expression", &input, move || {
        let lpt = match LptSet::parse_arg(&long) {
            Ok(lpt) => lpt,
            Err(e) => return Some(e.to_string()),
        };
        match LptSet::new(vec![lpt]) {
            Ok(set) => (!set.report().contains("  l    ")).then(|| "no report line".to_owned()),
            Err(e) => Some(e.to_string()),
        }
    });
}
