//! Light path types (docs/method.md, light path types): Heckbert-notation regular expressions over path vertices, a set
//! of them checked to partition path space, and one automaton that classifies a path while it is
//! being built, one interaction at a time.
//!
//! A light path reads from the light to the eye, `L…E`. Its vertices are [`Symbol`]s: a
//! [`VertexKind`] (`L` light, `D` diffuse, `G` glossy, `S` specular, `E` eye) and an id (the light
//! for `L`, the object for `D`/`G`/`S`, unused for `E`). An expression is a regular expression over
//! them: concatenation, `|`, `( )`, `*`, `+`, `?` and classes `[DG]`; a letter without index
//! matches any id, `D9` (also inside a class, `[D9G]`) only id 9. Whitespace is ignored.
//!
//! **The universe.** Only paths of the form `L[SDG]*E` exist: one light vertex, then any number
//! of surface vertices, then one eye vertex. Every type is read as its expression *intersected
//! with the universe*: strings of other shapes are never matched, and never count as overlaps or
//! gaps. An [`LptSet`] must partition the universe: two types matching one path is an
//! [`LptError::Overlap`] (with a shortest such path); paths no type matches go to a type `rest`
//! added automatically, whose language is exactly that complement ([`LptSet::report`] says so,
//! with a shortest example).
//!
//! **The automaton.** All types and the universe are compiled into one Thompson NFA whose
//! fragments stay separate, determinised by subset construction and minimised (Moore); a DFA
//! state therefore knows which type the path read so far is in ([`LptSet::matched`]), which types
//! any continuation can still reach ([`LptSet::can_match`], for cancelling a path early, §3.9.2),
//! and whether nothing can ([`LptSet::is_dead`]). The input alphabet is the set of `(letter, id)`
//! classes the expressions name plus "any other id" per letter, so a step maps the symbol to its
//! class (a binary search over the few named ids) and reads one table entry — no allocation.
//! The same NFA reversed gives the automaton for paths read eye first (`*_rev`, for eye paths
//! built from the camera), and [`LptSet::join`] classifies a light prefix and an eye suffix from
//! their two states by one table lookup (a photon's state against a pixel's eye path, docs/method.md, Estimate).
//!
//! The automaton is hand-written (no dependency) rather than built with `regex-automata`: the
//! alphabet is a handful of symbol classes, not bytes, and the partition check, `can_match`, the
//! reversed automaton and `join` all read every state's per-type acceptance and its NFA subset,
//! which are direct here and would have to be reconstructed from a byte-level regex DFA.
//!
//! ```
//! use glimpse::analysis::lpt::{LptSet, parse_path};
//!
//! let set = LptSet::thesis_default();
//! assert_eq!(set.len(), 6); // a partition already: no `rest`
//! let path = parse_path("LSDE").unwrap(); // light, mirror, diffuse wall, eye
//! assert_eq!(set.types()[set.classify(&path).unwrap()].name, "caustic");
//!
//! // Stepped while the path is built: after `LS` it can no longer be `direct`.
//! let mut s = set.start();
//! for &sym in &path[..2] {
//!     s = set.step(s, sym);
//! }
//! assert!(!set.can_match(s, set.index_of("direct").unwrap()));
//! assert!(set.can_match(s, set.index_of("caustic").unwrap()));
//!
//! // Users bring their own types; gaps are filled by `rest`.
//! let mine = LptSet::new(vec![LptSet::parse_arg("direct=L[DG]E").unwrap()]).unwrap();
//! assert_eq!(mine.types()[1].name, "rest");
//! assert_eq!(mine.types()[mine.classify(&path).unwrap()].name, "rest");
//! ```

use std::{fmt, path::Path};

use crate::scene::SurfaceKind;

mod automaton;
mod error;
mod parse;

pub use error::LptError;

use automaton::{Check, DEAD, START, Tables};
use parse::{Ast, Parser};

/// The kind of a path vertex, in Heckbert notation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum VertexKind {
    /// A light (area emitter or point light).
    L,
    /// A diffuse surface.
    D,
    /// A glossy surface.
    G,
    /// A specular surface.
    S,
    /// The eye.
    E,
}

impl VertexKind {
    /// All kinds, in the order of their discriminants.
    pub const ALL: [VertexKind; 5] = [
        VertexKind::L,
        VertexKind::D,
        VertexKind::G,
        VertexKind::S,
        VertexKind::E,
    ];

    /// The Heckbert letter.
    pub fn letter(self) -> char {
        match self {
            VertexKind::L => 'L',
            VertexKind::D => 'D',
            VertexKind::G => 'G',
            VertexKind::S => 'S',
            VertexKind::E => 'E',
        }
    }

    /// The kind of a letter (upper case only).
    pub fn from_letter(c: char) -> Option<VertexKind> {
        VertexKind::ALL.into_iter().find(|k| k.letter() == c)
    }
}

impl From<SurfaceKind> for VertexKind {
    fn from(kind: SurfaceKind) -> VertexKind {
        match kind {
            SurfaceKind::Diffuse => VertexKind::D,
            SurfaceKind::Glossy => VertexKind::G,
            SurfaceKind::Specular => VertexKind::S,
        }
    }
}

/// One vertex of a real path: its kind and the light id (`L`) or object id (`D`, `G`, `S`);
/// the id of `E` is ignored.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Symbol {
    pub kind: VertexKind,
    pub id: u32,
}

impl Symbol {
    /// The eye vertex.
    pub const EYE: Symbol = Symbol {
        kind: VertexKind::E,
        id: 0,
    };

    pub fn new(kind: VertexKind, id: u32) -> Symbol {
        Symbol { kind, id }
    }

    /// The light vertex of light `id`.
    pub fn light(id: u32) -> Symbol {
        Symbol {
            kind: VertexKind::L,
            id,
        }
    }

    /// A surface hit on object `object`.
    pub fn surface(kind: SurfaceKind, object: u32) -> Symbol {
        Symbol {
            kind: kind.into(),
            id: object,
        }
    }
}

/// `D9`, `L0`, `E`.
impl fmt::Display for Symbol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            VertexKind::E => f.write_str("E"),
            k => write!(f, "{}{}", k.letter(), self.id),
        }
    }
}

/// Parses a concrete path such as `LD9SE` (an omitted id is 0; whitespace ignored).
pub fn parse_path(s: &str) -> Result<Vec<Symbol>, LptError> {
    Parser::new(s, 0).parse_path()
}

/// A named light path type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Lpt {
    pub name: String,
    pub expr: String,
}

impl Lpt {
    pub fn new(name: impl Into<String>, expr: impl Into<String>) -> Lpt {
        Lpt {
            name: name.into(),
            expr: expr.into(),
        }
    }
}

/// A state of the forward automaton (path read light first). `Copy`, four bytes: a photon
/// carries the state after its partial path.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct LptState(u32);

/// A state of the reversed automaton (path read eye first); a separate type so the two are never
/// mixed up.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct LptRevState(u32);

/// The name of the type added for the paths no user type matches.
pub const REST: &str = "rest";

/// The `expr` of the `rest` type: a description, not a parseable expression.
pub const REST_EXPR: &str = "(every path of L[SDG]*E no other type matches)";

/// The universe of light paths.
pub const UNIVERSE: &str = "L[SDG]*E";

/// A set of light path types that partitions `L[SDG]*E`, compiled into one automaton.
#[derive(Clone, Debug)]
pub struct LptSet {
    types: Vec<Lpt>,
    rest: Option<usize>,
    tables: Tables,
    report: String,
}

/// The thesis's default set (docs/method.md, light path types, Table 3.3).
const THESIS: [(&str, &str); 6] = [
    ("emitter", "LS*E"),
    ("direct", "L[DG]S*E"),
    ("caustic", "LS+[DG]S*E"),
    ("indirect", "L[DG][DG]S*E"),
    ("multi-diffuse", "L[SDG]+[DG][DG]S*E"),
    ("diffuse-caustic", "L[SDG]*[DG]S+[DG]S*E"),
];

fn is_name_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

fn check_name(name: &str) -> Result<(), LptError> {
    let bad = |reason: &str| {
        Err(LptError::Name {
            name: name.into(),
            reason: reason.into(),
        })
    };
    if name.is_empty() {
        return bad("a type needs a name");
    }
    // Names become EXR layer names (`lpt.<name>.R`), so no dots or spaces.
    if !name.chars().all(is_name_char) {
        return bad("use only letters, digits, '_' and '-'");
    }
    Ok(())
}

impl LptSet {
    /// The six types of docs/method.md, light path types (thesis Table 3.3); a partition of the universe without gaps.
    pub fn thesis_default() -> LptSet {
        let types = THESIS.iter().map(|(n, e)| Lpt::new(*n, *e)).collect();
        LptSet::new(types).expect("the thesis set is a partition")
    }

    /// Parses and compiles `types`, checks that no two overlap, and adds `rest` (last) if they
    /// leave gaps.
    pub fn new(types: Vec<Lpt>) -> Result<LptSet, LptError> {
        let mut asts = Vec::with_capacity(types.len());
        for (i, ty) in types.iter().enumerate() {
            check_name(&ty.name)?;
            if types[..i].iter().any(|t| t.name == ty.name) {
                return Err(LptError::Name {
                    name: ty.name.clone(),
                    reason: "defined twice".into(),
                });
            }
            let ast = Parser::new(&ty.expr, 0)
                .parse_all()
                .map_err(|e| LptError::Type {
                    name: ty.name.clone(),
                    error: Box::new(e),
                })?;
            asts.push(ast);
        }
        let universe: Ast = Parser::new(UNIVERSE, 0)
            .parse_all()
            .expect("the universe parses");
        let (check, compiled) = automaton::compile(&asts, &universe)?;
        let shown = |path: &[Symbol]| format_symbols(path, |k| check.names_ids[k as usize]);
        if let Some((a, b, path)) = &check.overlap {
            return Err(LptError::Overlap {
                a: types[*a].name.clone(),
                b: types[*b].name.clone(),
                witness: shown(path),
                path: path.clone(),
            });
        }
        if let Some(gap) = &check.gap
            && types.iter().any(|t| t.name == REST)
        {
            return Err(LptError::Name {
                name: REST.into(),
                reason: format!(
                    "is reserved for the automatic type of unmatched paths, and this set leaves \
                     some (e.g. {})",
                    shown(gap)
                ),
            });
        }
        let tables = compiled.finish(check.gap.is_some())?;
        let report = write_report(&types, &check, &tables);
        let mut types = types;
        let rest = check.gap.is_some().then(|| {
            types.push(Lpt::new(REST, REST_EXPR));
            types.len() - 1
        });
        Ok(LptSet {
            types,
            rest,
            tables,
            report,
        })
    }

    /// Parses a CLI argument `name=EXPR` (`--lpt name=EXPR`); error positions count from the
    /// start of the argument.
    pub fn parse_arg(s: &str) -> Result<Lpt, LptError> {
        let chars: Vec<char> = s.chars().collect();
        let p = Parser::new(s, 0);
        let Some(eq) = chars.iter().position(|&c| c == '=') else {
            return Err(p.error(
                chars.len(),
                "'=' between the type name and its expression (name=EXPR)",
            ));
        };
        let name_start = chars
            .iter()
            .position(|c| !c.is_whitespace())
            .unwrap_or(eq)
            .min(eq);
        if name_start == eq {
            return Err(p.error(eq, "a type name before '='"));
        }
        let name: String = chars[..eq].iter().collect::<String>().trim().to_string();
        let name_end = name_start + name.chars().count();
        if let Some(bad) = (name_start..name_end).find(|&i| !is_name_char(chars[i])) {
            return Err(p.error(bad, "a type name of letters, digits, '_' and '-', then '='"));
        }
        if chars[eq + 1..].iter().all(|c| c.is_whitespace()) {
            return Err(p.error(chars.len(), "an expression after '='"));
        }
        Parser::new(s, eq + 1).parse_all()?;
        let expr: String = chars[eq + 1..]
            .iter()
            .collect::<String>()
            .trim()
            .to_string();
        Ok(Lpt { name, expr })
    }

    /// Reads a set from a file: one `name = EXPR` per line, `#` starts a comment, blank lines
    /// are skipped. Errors name `file:line`.
    pub fn from_file(path: &Path) -> Result<LptSet, LptError> {
        let text = std::fs::read_to_string(path).map_err(|e| LptError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let at = |line: usize, error: LptError| LptError::File {
            path: path.to_path_buf(),
            line,
            error: Box::new(error),
        };
        let mut types: Vec<(usize, Lpt)> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let body = line.split('#').next().unwrap_or("");
            if body.trim().is_empty() {
                continue;
            }
            let ty = LptSet::parse_arg(body).map_err(|e| at(i + 1, e))?;
            if let Some((first, _)) = types.iter().find(|(_, t)| t.name == ty.name) {
                let reason = format!("defined again (first on line {first})");
                return Err(at(
                    i + 1,
                    LptError::Name {
                        name: ty.name,
                        reason,
                    },
                ));
            }
            types.push((i + 1, ty));
        }
        let line_of = |name: &str| types.iter().find(|(_, t)| t.name == name).map(|(l, _)| *l);
        LptSet::new(types.iter().map(|(_, t)| t.clone()).collect()).map_err(|e| {
            let line = match &e {
                LptError::Overlap { b, .. } => line_of(b),
                LptError::Name { name, .. } | LptError::Type { name, .. } => line_of(name),
                _ => None,
            };
            match line {
                Some(line) => at(line, e),
                None => LptError::File {
                    path: path.to_path_buf(),
                    line: 0,
                    error: Box::new(e),
                },
            }
        })
    }

    /// The types, `rest` last if it was added.
    pub fn types(&self) -> &[Lpt] {
        &self.types
    }

    pub fn len(&self) -> usize {
        self.types.len()
    }

    /// Always false: a partition of a non-empty universe has at least one type.
    pub fn is_empty(&self) -> bool {
        self.types.is_empty()
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.types.iter().position(|t| t.name == name)
    }

    /// The index of the automatic `rest` type, if the user's types left gaps.
    pub fn rest(&self) -> Option<usize> {
        self.rest
    }

    /// What the partition check found: the types with a shortest example path each, whether
    /// `rest` was added (with a shortest gap path), and the automaton's size.
    pub fn report(&self) -> String {
        self.report.clone()
    }

    /// A path as the set sees it: ids shown only for letters some expression indexes.
    pub fn format_path(&self, path: &[Symbol]) -> String {
        format_symbols(path, |k| self.tables.alphabet.names_ids(k))
    }

    /// The state before any vertex (before the `L`).
    pub fn start(&self) -> LptState {
        LptState(START)
    }

    /// Reads one more vertex (towards the eye).
    #[inline]
    pub fn step(&self, s: LptState, sym: Symbol) -> LptState {
        LptState(
            self.tables
                .forward
                .step(s.0, self.tables.alphabet.class_of(sym)),
        )
    }

    /// No continuation of the path read so far is in any type (in particular: it left the
    /// universe); every further step stays dead.
    #[inline]
    pub fn is_dead(&self, s: LptState) -> bool {
        s.0 == DEAD
    }

    /// The type the path read so far belongs to, if it is a complete path (`L…E`).
    #[inline]
    pub fn matched(&self, s: LptState) -> Option<usize> {
        self.tables.forward.matched(s.0)
    }

    /// Whether some continuation of the path read so far belongs to type `ty`.
    #[inline]
    pub fn can_match(&self, s: LptState, ty: usize) -> bool {
        self.tables.forward.can_match(s.0, ty)
    }

    /// The type of a whole path, light first.
    pub fn classify(&self, path: &[Symbol]) -> Option<usize> {
        let mut s = self.start();
        for &sym in path {
            s = self.step(s, sym);
            if self.is_dead(s) {
                return None;
            }
        }
        self.matched(s)
    }

    /// The reversed automaton's state before any vertex (before the `E`).
    pub fn start_rev(&self) -> LptRevState {
        LptRevState(START)
    }

    /// Reads one more vertex towards the light: feed `E` first, the `L` last.
    #[inline]
    pub fn step_rev(&self, s: LptRevState, sym: Symbol) -> LptRevState {
        LptRevState(
            self.tables
                .reverse
                .step(s.0, self.tables.alphabet.class_of(sym)),
        )
    }

    #[inline]
    pub fn is_dead_rev(&self, s: LptRevState) -> bool {
        s.0 == DEAD
    }

    /// The type of the path read so far (eye first), if it is complete.
    #[inline]
    pub fn matched_rev(&self, s: LptRevState) -> Option<usize> {
        self.tables.reverse.matched(s.0)
    }

    /// Whether some light-side extension of the eye path read so far belongs to type `ty`.
    #[inline]
    pub fn can_match_rev(&self, s: LptRevState, ty: usize) -> bool {
        self.tables.reverse.can_match(s.0, ty)
    }

    /// The type of a whole path given light first, read backwards (eye first) by the reversed
    /// automaton; equals [`classify`](Self::classify).
    pub fn classify_rev(&self, path: &[Symbol]) -> Option<usize> {
        let mut s = self.start_rev();
        for &sym in path.iter().rev() {
            s = self.step_rev(s, sym);
            if self.is_dead_rev(s) {
                return None;
            }
        }
        self.matched_rev(s)
    }

    /// The type of `prefix · suffix` from the forward state after `prefix` (e.g. a photon's
    /// path, light first) and the reverse state after `suffix` (e.g. a pixel's eye path, read
    /// eye first): one table lookup.
    #[inline]
    pub fn join(&self, prefix: LptState, suffix: LptRevState) -> Option<usize> {
        self.tables.join(prefix.0, suffix.0)
    }
}

/// `s` padded with spaces to `width` characters, as `{s:width$}` would, for any width
/// (`format!` panics on widths above `u16::MAX`, and expressions can be that long).
fn padded(s: &str, width: usize) -> String {
    let mut out = s.to_owned();
    out.extend(std::iter::repeat_n(
        ' ',
        width.saturating_sub(s.chars().count()),
    ));
    out
}

/// The text of [`LptSet::report`]; `types` are the user's.
fn write_report(types: &[Lpt], check: &Check, tables: &Tables) -> String {
    let shown = |path: &[Symbol]| format_symbols(path, |k| tables.alphabet.names_ids(k));
    let mut report = format!("light path types, a partition of {UNIVERSE}:\n");
    let added = "(added)";
    let width = types.iter().map(|t| t.name.len()).chain([REST.len()]).max();
    let width = width.unwrap_or(0);
    let ewidth = types
        .iter()
        .map(|t| t.expr.len())
        .chain([added.len()])
        .max();
    let ewidth = ewidth.unwrap_or(0);
    for (ty, example) in types.iter().zip(&check.examples) {
        let example = match example {
            Some(p) => format!("e.g. {}", shown(p)),
            None => format!("matches no path of {UNIVERSE}"),
        };
        let (name, expr) = (padded(&ty.name, width), padded(&ty.expr, ewidth));
        report += &format!("  {name}  {expr}  {example}\n");
    }
    match &check.gap {
        Some(gap) => {
            let gap = shown(gap);
            let (name, expr) = (padded(REST, width), padded(added, ewidth));
            report += &format!("  {name}  {expr}  e.g. {gap}\n");
            report += &format!(
                "no overlaps; gaps, filled by '{REST}' (a shortest unmatched path: {gap})\n"
            );
        }
        None => report += "no overlaps; no gaps\n",
    }
    let named = tables.alphabet.named();
    let named = match named.is_empty() {
        true => String::new(),
        false => format!(" (ids named: {})", named.join(", ")),
    };
    report += &format!(
        "automaton: {} symbol classes{named}, forward DFA {} states, reverse DFA {} states\n",
        tables.alphabet.len(),
        tables.forward.len(),
        tables.reverse.len(),
    );
    report
}

fn format_symbols(path: &[Symbol], show_id: impl Fn(VertexKind) -> bool) -> String {
    let mut s = String::new();
    for sym in path {
        s.push(sym.kind.letter());
        if sym.kind != VertexKind::E && show_id(sym.kind) {
            s += &sym.id.to_string();
        }
    }
    s
}
