//! The crate's modules import each other without cycles: the ground floor (`image`, the data
//! model) imports nothing of the method, no kernel imports the pipeline or a system, and the
//! pipeline is assembled on top of the systems.
//!
//! Every source file under `src/` and `systems/` is one module; its uses are the `crate::…`
//! and `super::…` paths in its code (use trees expanded; comments and its `#[cfg(test)]` module
//! left out), each resolved to the longest module path it names. The test fails on a strongly
//! connected component of more than one module and names its members.

use std::{
    collections::{BTreeMap, BTreeSet},
    path::{Path, PathBuf},
};

/// `src/a/b.rs` → `a::b`, `src/a/mod.rs` → `a`, `systems/x.rs` → `systems::x`.
fn module_of(root: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(root).ok()?;
    let mut parts: Vec<String> = rel
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts[0] == "src" {
        parts.remove(0);
    }
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    match parts.as_slice() {
        [] => None,
        [one] if one == "lib" || one == "main" => None,
        _ => Some(parts.join("::")),
    }
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without comments, string contents, and its test module.
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => text,
    };
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// Expands a use tree's body (`a::{b, c::d}, e`) into full paths under `prefix`.
fn expand_tree(prefix: &str, body: &str, out: &mut Vec<String>) {
    let mut depth = 0;
    let mut item = String::new();
    let mut items = Vec::new();
    for ch in body.chars() {
        match ch {
            '{' => depth += 1,
            '}' => depth -= 1,
            _ => {}
        }
        if ch == ',' && depth == 0 {
            items.push(std::mem::take(&mut item));
        } else {
            item.push(ch);
        }
    }
    items.push(item);
    for it in items {
        let it: String = it.chars().filter(|c| !c.is_whitespace()).collect();
        if it.is_empty() {
            continue;
        }
        match it.find('{') {
            Some(i) => {
                let head = it[..i].trim_end_matches("::");
                let inner = &it[i + 1..it.len() - 1];
                expand_tree(&format!("{prefix}::{head}"), inner, out);
            }
            None => out.push(format!("{prefix}::{it}")),
        }
    }
}

/// Every `crate::…`/`super::…` path of `code`, with `super` resolved against `module`.
fn paths_of(module: &str, code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let parent = module.rsplit_once("::").map_or("", |(p, _)| p).to_string();
    for (start, base) in [("crate::", String::new()), ("super::", parent)] {
        let mut rest = code;
        while let Some(i) = rest.find(start) {
            let before = rest[..i].chars().last();
            rest = &rest[i + start.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let prefix = if base.is_empty() {
                "crate".to_string()
            } else {
                format!("crate::{base}")
            };
            if let Some(body) = rest.strip_prefix('{') {
                let mut depth = 1;
                let end = body
                    .char_indices()
                    .find(|&(_, c)| {
                        match c {
                            '{' => depth += 1,
                            '}' => depth -= 1,
                            _ => {}
                        }
                        depth == 0
                    })
                    .map(|(i, _)| i)
                    .unwrap_or(body.len());
                expand_tree(&prefix, &body[..end], &mut out);
            } else {
                let path: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                    .collect();
                out.push(format!("{prefix}::{path}"));
            }
        }
    }
    out
}

#[test]
fn modules_import_each_other_without_cycles() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    rust_files(&root.join("systems"), &mut files);
    let modules: BTreeMap<String, PathBuf> = files
        .iter()
        .filter_map(|f| module_of(root, f).map(|m| (m, f.clone())))
        .collect();
    let mut edges: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for (m, f) in &modules {
        let code = code_of(&std::fs::read_to_string(f).unwrap());
        let deps = edges.entry(m).or_default();
        for p in paths_of(m, &code) {
            let segs: Vec<&str> = p.trim_start_matches("crate::").split("::").collect();
            let target = (1..=segs.len())
                .rev()
                .map(|n| segs[..n].join("::"))
                .find_map(|cand| modules.get_key_value(&cand).map(|(k, _)| k.as_str()));
            if let Some(t) = target
                && t != m
                // A module's own children are its implementation, not a dependency.
                && !t.starts_with(&format!("{m}::"))
            {
                deps.insert(t);
            }
        }
    }
    // The kernels and the data model import no system, pipeline or command.
    let top = ["pipeline", "systems", "commands", "cli"];
    for (m, deps) in &edges {
        if top
            .iter()
            .any(|t| m == t || m.starts_with(&format!("{t}::")))
        {
            continue;
        }
        let up: Vec<&&str> = deps
            .iter()
            .filter(|d| {
                top.iter()
                    .any(|t| *d == t || d.starts_with(&format!("{t}::")))
            })
            .collect();
        assert!(up.is_empty(), "{m} imports {up:?}, which sit above it");
    }
    // Tarjan's strongly connected components.
    struct Tarjan<'a> {
        edges: &'a BTreeMap<&'a str, BTreeSet<&'a str>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        cycles: Vec<Vec<&'a str>>,
    }
    impl<'a> Tarjan<'a> {
        fn visit(&mut self, v: &'a str) {
            let n = self.index.len();
            self.index.insert(v, n);
            self.low.insert(v, n);
            self.stack.push(v);
            for &w in self.edges.get(v).into_iter().flatten() {
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let l = self.low[v].min(self.low[w]);
                    self.low.insert(v, l);
                } else if self.stack.contains(&w) {
                    let l = self.low[v].min(self.index[w]);
                    self.low.insert(v, l);
                }
            }
            if self.low[v] == self.index[v] {
                let mut comp = Vec::new();
                while let Some(w) = self.stack.pop() {
                    comp.push(w);
                    if w == v {
                        break;
                    }
                }
                if comp.len() > 1 {
                    comp.sort();
                    self.cycles.push(comp);
                }
            }
        }
    }
    let mut t = Tarjan {
        edges: &edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        cycles: Vec::new(),
    };
    for &m in edges.keys() {
        if !t.index.contains_key(m) {
            t.visit(m);
        }
    }
    let report: Vec<String> = t
        .cycles
        .iter()
        .map(|c| {
            let within: Vec<String> = c
                .iter()
                .flat_map(|a| {
                    edges[a]
                        .iter()
                        .filter(|b| c.contains(b))
                        .map(move |b| format!("{a} → {b}"))
                })
                .collect();
            format!("{{{}}}: {}", c.join(", "), within.join("; "))
        })
        .collect();
    assert!(
        report.is_empty(),
        "import cycles between modules:\n{}",
        report.join("\n")
    );
}
