//! Light path types: the compiled automaton against independent oracles — a backtracking regex
//! matcher written here, and docs/method.md, light path types's verbal description of the thesis set — over every path of
//! the universe `L[SDG]*E` up to a length bound.

use std::collections::{HashMap, HashSet};

use glimpse::analysis::lpt::*;
use glimpse::scene::SurfaceKind;

// ---------------------------------------------------------------------------------------------
// Oracle 1: a backtracking matcher with its own parser (it assumes well-formed expressions).

#[derive(Clone, Debug)]
enum Re {
    /// One vertex: any of (letter, required id).
    Sym(Vec<(char, Option<u32>)>),
    Cat(Vec<Re>),
    Alt(Vec<Re>),
    Star(Box<Re>),
    Opt(Box<Re>),
}

struct ReParser<'a> {
    s: &'a [u8],
    i: usize,
}

impl ReParser<'_> {
    fn parse(expr: &str) -> Re {
        let compact: String = expr.chars().filter(|c| !c.is_whitespace()).collect();
        let mut p = ReParser {
            s: compact.as_bytes(),
            i: 0,
        };
        let re = p.alt();
        assert_eq!(p.i, p.s.len(), "oracle parser stopped early in {expr}");
        re
    }
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }
    fn alt(&mut self) -> Re {
        let mut arms = vec![self.cat()];
        while self.peek() == Some(b'|') {
            self.i += 1;
            arms.push(self.cat());
        }
        Re::Alt(arms)
    }
    fn cat(&mut self) -> Re {
        let mut v = Vec::new();
        while let Some(c) = self.peek() {
            if c == b'|' || c == b')' {
                break;
            }
            let mut atom = self.atom();
            loop {
                atom = match self.peek() {
                    Some(b'*') => Re::Star(Box::new(atom)),
                    Some(b'+') => Re::Cat(vec![atom.clone(), Re::Star(Box::new(atom))]),
                    Some(b'?') => Re::Opt(Box::new(atom)),
                    _ => break,
                };
                self.i += 1;
            }
            v.push(atom);
        }
        Re::Cat(v)
    }
    fn letter(&mut self) -> (char, Option<u32>) {
        let c = self.s[self.i] as char;
        self.i += 1;
        let start = self.i;
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.i += 1;
        }
        let id = (self.i > start).then(|| {
            std::str::from_utf8(&self.s[start..self.i])
                .unwrap()
                .parse()
                .unwrap()
        });
        (c, id)
    }
    fn atom(&mut self) -> Re {
        match self.peek().unwrap() {
            b'(' => {
                self.i += 1;
                let re = self.alt();
                assert_eq!(self.peek(), Some(b')'));
                self.i += 1;
                re
            }
            b'[' => {
                self.i += 1;
                let mut items = Vec::new();
                while self.peek() != Some(b']') {
                    items.push(self.letter());
                }
                self.i += 1;
                Re::Sym(items)
            }
            _ => Re::Sym(vec![self.letter()]),
        }
    }
}

fn m(re: &Re, p: &[Symbol], i: usize, k: &mut dyn FnMut(usize) -> bool) -> bool {
    match re {
        Re::Sym(items) => {
            i < p.len()
                && items
                    .iter()
                    .any(|&(c, id)| p[i].kind.letter() == c && id.is_none_or(|id| id == p[i].id))
                && k(i + 1)
        }
        Re::Cat(v) => cat(v, p, i, k),
        Re::Alt(v) => v.iter().any(|r| m(r, p, i, k)),
        // One more iteration must consume something, so nullable bodies cannot loop.
        Re::Star(r) => k(i) || m(r, p, i, &mut |j| j > i && m(re, p, j, k)),
        Re::Opt(r) => k(i) || m(r, p, i, k),
    }
}

fn cat(v: &[Re], p: &[Symbol], i: usize, k: &mut dyn FnMut(usize) -> bool) -> bool {
    match v.split_first() {
        None => k(i),
        Some((first, rest)) => m(first, p, i, &mut |j| cat(rest, p, j, k)),
    }
}

fn matches(re: &Re, p: &[Symbol]) -> bool {
    m(re, p, 0, &mut |j| j == p.len())
}

/// The indices of the expressions that match `p`.
fn oracle(res: &[Re], p: &[Symbol]) -> Vec<usize> {
    (0..res.len()).filter(|&i| matches(&res[i], p)).collect()
}

// ---------------------------------------------------------------------------------------------
// Oracle 2: docs/method.md, light path types's description of the thesis set.

fn spec_classify(p: &[Symbol]) -> &'static str {
    let interior = &p[1..p.len() - 1];
    let dg: Vec<usize> = (0..interior.len())
        .filter(|&i| matches!(interior[i].kind, VertexKind::D | VertexKind::G))
        .collect();
    match dg.as_slice() {
        [] => "emitter",
        [only] => {
            if *only == 0 {
                "direct"
            } else {
                "caustic"
            }
        }
        [.., a, b] => {
            let adjacent = b - a == 1;
            let preceded = *a > 0;
            match (adjacent, preceded) {
                (true, false) => "indirect",
                (true, true) => "multi-diffuse",
                (false, _) => "diffuse-caustic",
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Path enumeration.

fn sym(kind: VertexKind, id: u32) -> Symbol {
    Symbol::new(kind, id)
}

fn plain(kind: VertexKind) -> Symbol {
    sym(kind, 0)
}

/// Every `L interior E` with the interior over `alphabet`, up to `max` interior vertices.
fn universe(lights: &[Symbol], alphabet: &[Symbol], max: usize) -> Vec<Vec<Symbol>> {
    let mut interiors: Vec<Vec<Symbol>> = vec![vec![]];
    let mut layer = vec![vec![]];
    for _ in 0..max {
        layer = layer
            .iter()
            .flat_map(|p: &Vec<Symbol>| {
                alphabet.iter().map(move |&s| {
                    let mut q = p.clone();
                    q.push(s);
                    q
                })
            })
            .collect();
        interiors.extend(layer.iter().cloned());
    }
    let mut out = Vec::new();
    for &l in lights {
        for i in &interiors {
            let mut p = vec![l];
            p.extend_from_slice(i);
            p.push(Symbol::EYE);
            out.push(p);
        }
    }
    out
}

fn dgs() -> Vec<Symbol> {
    vec![
        plain(VertexKind::D),
        plain(VertexKind::G),
        plain(VertexKind::S),
    ]
}

fn set_of(types: &[(&str, &str)]) -> Result<LptSet, LptError> {
    LptSet::new(types.iter().map(|(n, e)| Lpt::new(*n, *e)).collect())
}

fn name(set: &LptSet, ty: Option<usize>) -> &str {
    ty.map_or("<none>", |t| set.types()[t].name.as_str())
}

const THESIS: [(&str, &str); 6] = [
    ("emitter", "LS*E"),
    ("direct", "L[DG]S*E"),
    ("caustic", "LS+[DG]S*E"),
    ("indirect", "L[DG][DG]S*E"),
    ("multi-diffuse", "L[SDG]+[DG][DG]S*E"),
    ("diffuse-caustic", "L[SDG]*[DG]S+[DG]S*E"),
];

/// Checks the DFA (forwards, reversed, and joined at every split) against the regex oracle on
/// `paths`: each path gets the one user type matching it, or `rest` when none does.
fn check_against_oracle(set: &LptSet, types: &[(&str, &str)], paths: &[Vec<Symbol>]) {
    let res: Vec<Re> = types.iter().map(|(_, e)| ReParser::parse(e)).collect();
    for p in paths {
        let hits = oracle(&res, p);
        assert!(
            hits.len() <= 1,
            "{} matched by several types {hits:?}",
            set.format_path(p)
        );
        let want = hits.first().copied().or(set.rest());
        assert!(
            want.is_some(),
            "{} matched by nothing and there is no rest",
            set.format_path(p)
        );
        let fwd = set.classify(p);
        assert_eq!(
            fwd,
            want,
            "forward on {}: {} vs oracle {}",
            set.format_path(p),
            name(set, fwd),
            name(set, want)
        );
        assert_eq!(
            set.classify_rev(p),
            want,
            "reverse on {}",
            set.format_path(p)
        );
        // Prefix light first, suffix eye first, at every split.
        let mut f = set.start();
        for split in 0..=p.len() {
            let mut r = set.start_rev();
            for &s in p[split..].iter().rev() {
                r = set.step_rev(r, s);
            }
            assert_eq!(
                set.join(f, r),
                want,
                "join of {} at {split}",
                set.format_path(p)
            );
            if split < p.len() {
                f = set.step(f, p[split]);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------

#[test]
fn thesis_default_is_the_spec_table_and_a_partition_without_gaps() {
    let set = LptSet::thesis_default();
    let got: Vec<(&str, &str)> = set
        .types()
        .iter()
        .map(|t| (t.name.as_str(), t.expr.as_str()))
        .collect();
    assert_eq!(got, THESIS);
    assert_eq!(set.len(), 6);
    assert_eq!(set.rest(), None);
    assert!(
        set.report().contains("no overlaps; no gaps"),
        "{}",
        set.report()
    );
    assert_eq!(set.index_of("caustic"), Some(2));
    assert_eq!(set.index_of("rest"), None);
}

#[test]
fn thesis_set_agrees_with_spec_description_and_regex_oracle_up_to_8_bounces() {
    let set = LptSet::thesis_default();
    let res: Vec<Re> = THESIS.iter().map(|(_, e)| ReParser::parse(e)).collect();
    let paths = universe(&[plain(VertexKind::L)], &dgs(), 8);
    assert_eq!(paths.len(), (0..=8).map(|n| 3usize.pow(n)).sum::<usize>());
    let mut per_type = HashMap::new();
    for p in &paths {
        let hits = oracle(&res, p);
        assert_eq!(hits.len(), 1, "{} matched by {hits:?}", set.format_path(p));
        let dfa = set.classify(p);
        assert_eq!(dfa, Some(hits[0]), "{}", set.format_path(p));
        assert_eq!(name(&set, dfa), spec_classify(p), "{}", set.format_path(p));
        *per_type.entry(dfa.unwrap()).or_insert(0) += 1;
    }
    assert_eq!(per_type.len(), 6, "every type occurs");
}

#[test]
fn reversed_automaton_and_join_agree_with_forward_up_to_8_bounces() {
    let set = LptSet::thesis_default();
    check_against_oracle(&set, &THESIS, &universe(&[plain(VertexKind::L)], &dgs(), 8));
}

#[test]
fn indexed_letters_match_only_their_id() {
    let set = set_of(&[("nine", "LD9E"), ("class", "L[D9G]SE")]).unwrap();
    let p = |s: &str| parse_path(s).unwrap();
    assert_eq!(name(&set, set.classify(&p("LD9E"))), "nine");
    assert_eq!(
        name(&set, set.classify(&p("L3D9E"))),
        "nine",
        "L without index: any light"
    );
    assert_eq!(name(&set, set.classify(&p("LD3E"))), "rest");
    assert_eq!(name(&set, set.classify(&p("LD9SE"))), "class");
    assert_eq!(name(&set, set.classify(&p("LG4SE"))), "class");
    assert_eq!(name(&set, set.classify(&p("LD4SE"))), "rest");
    assert_eq!(name(&set, set.classify(&p("LS9SE"))), "rest");

    // `LDE` contains `LD9E`: the overlap is exactly the indexed path.
    let err = set_of(&[("nine", "LD9E"), ("any", "LDE")]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "types 'nine' and 'any' overlap: both match LD9E"
    );
    // ... and without overlap, D9 and the other D's part ways.
    let set = set_of(&[("nine", "LD9E"), ("any", "L[SG]*E|L[SDG]*D[SDG]+E")]).unwrap();
    assert_eq!(
        name(
            &set,
            set.classify(&[
                Symbol::light(0),
                Symbol::surface(SurfaceKind::Diffuse, 7),
                Symbol::EYE
            ])
        ),
        "rest"
    );
}

#[test]
fn indexed_set_agrees_with_oracle_on_lights_and_objects() {
    let types = [
        ("one", "L1[D9G]E"),
        ("tail", "L[SDG]*D9S+E"),
        ("zero", "L0S+E"),
        ("pair", "LD9D9+E"),
        ("glossy", "L2 [G D4] S* E"),
    ];
    let set = set_of(&types).unwrap();
    assert!(set.rest().is_some());
    assert!(
        set.report().contains("ids named: L0, L1, L2, D4, D9"),
        "{}",
        set.report()
    );
    let lights = [
        sym(VertexKind::L, 0),
        sym(VertexKind::L, 1),
        sym(VertexKind::L, 2),
        sym(VertexKind::L, 7),
    ];
    let interior = [
        sym(VertexKind::D, 9),
        sym(VertexKind::D, 4),
        sym(VertexKind::D, 5),
        sym(VertexKind::G, 9),
        sym(VertexKind::S, 0),
    ];
    check_against_oracle(&set, &types, &universe(&lights, &interior, 5));
}

#[test]
fn overlap_is_an_error_with_a_shortest_witness() {
    let mut types: Vec<(&str, &str)> = THESIS.to_vec();
    types.push(("mine", "LDE"));
    let err = set_of(&types).unwrap_err();
    assert_eq!(
        err.to_string(),
        "types 'direct' and 'mine' overlap: both match LDE"
    );

    // The shared path is longer than either type's shortest path; check minimality by brute force.
    let types = [("a", "L[DG]*E"), ("b", "LS*DDDE|LSSSE|LGDE?")];
    let LptError::Overlap {
        a,
        b,
        witness,
        path,
    } = set_of(&types).unwrap_err()
    else {
        panic!("expected an overlap");
    };
    assert_eq!((a.as_str(), b.as_str()), ("a", "b"));
    let res: Vec<Re> = types.iter().map(|(_, e)| ReParser::parse(e)).collect();
    assert_eq!(oracle(&res, &path), vec![0, 1], "the witness is in both");
    let shortest = universe(&[plain(VertexKind::L)], &dgs(), 6)
        .into_iter()
        .find(|p| oracle(&res, p).len() == 2)
        .unwrap();
    assert_eq!(path.len(), shortest.len());
    assert_eq!(witness, "LGDE");

    // Overlaps of many lengths: the witness is one of the shortest.
    let types = [("all", "L[SDG]*E"), ("some", "LSSSS+DE|LDGE|LSDDDSSE")];
    let res: Vec<Re> = types.iter().map(|(_, e)| ReParser::parse(e)).collect();
    let LptError::Overlap { path, .. } = set_of(&types).unwrap_err() else {
        panic!()
    };
    assert_eq!(oracle(&res, &path), vec![0, 1]);
    assert_eq!(path.len(), 4, "LDGE");
}

#[test]
fn strings_outside_the_universe_are_neither_overlaps_nor_matches() {
    // Both match `LDD` and `DE`, which are not light paths.
    let set = set_of(&[("a", "LD*|DE"), ("b", "LDD|D*E|LDE")]).unwrap();
    let p = |s: &str| parse_path(s).unwrap();
    assert_eq!(set.classify(&p("LDD")), None);
    assert_eq!(set.classify(&p("DE")), None);
    assert_eq!(name(&set, set.classify(&p("LDE"))), "b");
    assert_eq!(name(&set, set.classify(&p("LE"))), "rest");
}

#[test]
fn gaps_get_a_rest_type_that_is_exactly_the_complement() {
    let types = [("direct", "L[DG]S*E"), ("caustic", "LS+[DG]S*E")];
    let set = set_of(&types).unwrap();
    assert_eq!(set.len(), 3);
    assert_eq!(set.rest(), Some(2));
    assert_eq!(set.types()[2].name, "rest");
    assert!(
        set.report()
            .contains("gaps, filled by 'rest' (a shortest unmatched path: LE)"),
        "{}",
        set.report()
    );
    let paths = universe(&[plain(VertexKind::L)], &dgs(), 7);
    check_against_oracle(&set, &types, &paths);
    assert!(paths.iter().any(|p| set.classify(p) == Some(2)));

    // The thesis set without its last type: the shortest gap is the shortest diffuse caustic.
    let set = set_of(&THESIS[..5]).unwrap();
    assert!(
        set.report().contains("a shortest unmatched path: LDSDE"),
        "{}",
        set.report()
    );
    check_against_oracle(&set, &THESIS[..5], &paths);
}

#[test]
fn a_set_covering_everything_gets_no_rest() {
    for types in [
        &[("all", "L[SDG]*E")][..],
        &[("none", "LE"), ("some", "L[SDG]+E")],
        &[
            ("d", "LD[SDG]*E"),
            ("g", "LG(D|G|S)*E"),
            ("s", "LS[SDG]*E"),
            ("e", "LE"),
        ],
    ] {
        let set = set_of(types).unwrap();
        assert_eq!(set.rest(), None, "{types:?}");
        assert_eq!(set.len(), types.len());
        assert!(set.report().contains("no gaps"));
        check_against_oracle(&set, types, &universe(&[plain(VertexKind::L)], &dgs(), 6));
    }
    // The empty set: everything is rest.
    let set = LptSet::new(vec![]).unwrap();
    assert_eq!(set.rest(), Some(0));
    assert_eq!(set.classify(&parse_path("LSDE").unwrap()), Some(0));
}

#[test]
fn rest_is_reserved_only_when_there_are_gaps() {
    let err = set_of(&[("rest", "LDE")]).unwrap_err();
    assert!(
        matches!(&err, LptError::Name { name, .. } if name == "rest"),
        "{err}"
    );
    assert!(err.to_string().contains("e.g. LE"), "{err}");
    let set = set_of(&[
        ("direct", "LDE"),
        ("rest", "L[SG]*E|L[SDG]*[SG]+E|L[SDG][SDG]+E"),
    ]);
    // Covering set: a user type may be called rest.
    let set = set.unwrap();
    assert_eq!(set.rest(), None);
    assert_eq!(set.len(), 2);
}

#[test]
fn names_are_checked() {
    let err = set_of(&[("a", "LE"), ("a", "LDE")]).unwrap_err();
    assert_eq!(err.to_string(), "type name 'a': defined twice");
    let err = set_of(&[("a.b", "LE")]).unwrap_err();
    assert!(err.to_string().contains("letters, digits"), "{err}");
    let err = set_of(&[("good", "L[DG")]).unwrap_err();
    assert!(
        err.to_string().starts_with("type 'good': 'L[DG' at 4"),
        "{err}"
    );
    assert_eq!(err.position(), Some(4));
}

/// (expression, position, part of the expected-text).
const BAD: &[(&str, usize, &str)] = &[
    ("(LD", 3, "')' to close the group opened at 0"),
    ("L(D(S)E", 7, "')' to close the group opened at 1"),
    ("LD)E", 2, "no group is open"),
    ("L[DG", 4, "']' to close the class opened at 1"),
    ("L [D G", 6, "']' to close the class opened at 2"),
    ("L[]E", 2, "a class cannot be empty"),
    ("L[D*]E", 3, "']' to close the class opened at 1"),
    ("LXE", 1, "a vertex letter (L, D, G, S, E)"),
    ("LdE", 1, "upper case"),
    ("*LE", 0, "before '*'"),
    ("L(+D)E", 2, "before '+'"),
    ("L|", 2, "an expression after the '|' at 1"),
    ("|LE", 0, "an expression before '|'"),
    ("L||E", 2, "an expression before '|'"),
    ("L(D|)E", 4, "an expression after the '|' at 3"),
    ("L()E", 2, "an expression inside the group opened at 1"),
    ("L99999999999E", 1, "an index up to 4294967295"),
    ("LD 9E", 3, "an index must follow its letter directly"),
    ("LDE1", 3, "'E' without an index"),
    ("", 0, "an expression"),
    ("   ", 3, "an expression"),
];

#[test]
fn parse_errors_give_position_found_and_expected() {
    for &(expr, pos, expected) in BAD {
        let err = LptSet::new(vec![Lpt::new("t", expr)]).unwrap_err();
        let LptError::Type { error, .. } = &err else {
            panic!("{expr}: {err}")
        };
        let LptError::Syntax {
            pos: got,
            expected: exp,
            found,
            ..
        } = error.as_ref()
        else {
            panic!("{expr}: {err}")
        };
        assert_eq!(*got, pos, "{expr}: {err}");
        assert!(exp.contains(expected), "{expr}: {err}");
        let text = err.to_string();
        assert!(
            text.contains(&format!("'{expr}' at {pos}: expected ")),
            "{text}"
        );
        assert!(text.contains(&format!("found {found}")), "{text}");
        // The caret sits under the position.
        let caret = text.lines().last().unwrap();
        assert_eq!(caret, format!("    {}^", " ".repeat(pos)), "{text}");
    }
    let found = |expr: &str| match LptSet::new(vec![Lpt::new("t", expr)]).unwrap_err() {
        LptError::Type { error, .. } => match *error {
            LptError::Syntax { found, .. } => found,
            e => panic!("{e}"),
        },
        e => panic!("{e}"),
    };
    assert_eq!(found("L[DG"), "end of input");
    assert_eq!(found("LXE"), "'X'");
    assert_eq!(found("L99999999999E"), "'99999999999'");
}

#[test]
fn syntax_error_display_has_a_caret() {
    let err = LptSet::new(vec![Lpt::new("t", "L[DG")]).unwrap_err();
    let LptError::Type { error, .. } = err else {
        panic!()
    };
    assert_eq!(
        error.to_string(),
        "'L[DG' at 4: expected ']' to close the class opened at 1, found end of input\n    L[DG\n        ^"
    );
}

#[test]
fn cli_arguments() {
    assert_eq!(
        LptSet::parse_arg("direct=L[DG]S*E").unwrap(),
        Lpt::new("direct", "L[DG]S*E")
    );
    assert_eq!(
        LptSet::parse_arg(" my-type_2 = L D E ").unwrap(),
        Lpt::new("my-type_2", "L D E")
    );
    for (arg, pos, expected) in [
        ("direct=", 7, "an expression after '='"),
        ("direct=  ", 9, "an expression after '='"),
        ("direct", 6, "'=' between the type name and its expression"),
        ("=LDE", 0, "a type name before '='"),
        ("my type=LDE", 2, "a type name of letters"),
        ("direct=L[DG", 11, "']' to close the class opened at 8"),
    ] {
        let err = LptSet::parse_arg(arg).unwrap_err();
        let LptError::Syntax {
            pos: got,
            expected: exp,
            ..
        } = &err
        else {
            panic!("{err}")
        };
        assert_eq!((*got, exp.contains(expected)), (pos, true), "{arg}: {err}");
        assert!(
            err.to_string()
                .contains(&format!("'{arg}' at {pos}: expected")),
            "{err}"
        );
    }
}

#[test]
fn early_cancellation() {
    let set = LptSet::thesis_default();
    let ty = |n: &str| set.index_of(n).unwrap();
    let read = |s: &str| {
        parse_path(s)
            .unwrap()
            .into_iter()
            .fold(set.start(), |st, sym| set.step(st, sym))
    };
    let ls = read("LS");
    assert!(!set.can_match(ls, ty("direct")));
    assert!(!set.can_match(ls, ty("indirect")));
    assert!(set.can_match(ls, ty("caustic")));
    assert!(set.can_match(ls, ty("emitter")));
    assert!(set.can_match(ls, ty("multi-diffuse")));
    assert_eq!(set.matched(ls), None);
    assert!(!set.is_dead(ls));
    let ld = read("LD");
    assert!(!set.can_match(ld, ty("emitter")) && !set.can_match(ld, ty("caustic")));
    assert!(set.can_match(ld, ty("direct")));
    assert_eq!(set.matched(read("LSDSE")), Some(ty("caustic")));
    for dead in ["D", "E", "LL", "LDEE", "LSEL", "LDLE"] {
        assert!(set.is_dead(read(dead)), "{dead}");
    }
}

/// Over all strings of the full alphabet up to length 6 (not only light paths): a state is dead
/// iff it can match no type; `can_match` is exact (checked against continuations of up to 5
/// vertices, enough for the thesis set); dead states stay dead.
#[test]
fn can_match_and_dead_states_are_exact() {
    let set = &LptSet::thesis_default();
    let letters: Vec<Symbol> = VertexKind::ALL.iter().map(|&k| plain(k)).collect();
    let letters = &letters;
    let mut states = HashSet::from([set.start()]);
    let mut layer = states.clone();
    for _ in 0..6 {
        layer = layer
            .iter()
            .flat_map(|&s| letters.iter().map(move |&l| set.step(s, l)))
            .collect();
        states.extend(layer.iter().copied());
    }
    assert!(states.len() > 10);
    for &s in &states {
        let mut reachable = HashSet::new();
        let mut frontier = vec![s];
        for _ in 0..=5 {
            let mut next = Vec::new();
            for &t in &frontier {
                if let Some(ty) = set.matched(t) {
                    reachable.insert(ty);
                    assert!(!set.is_dead(t));
                }
                if set.is_dead(s) {
                    assert!(set.is_dead(t), "a continuation of a dead state is dead");
                }
                next.extend(letters.iter().map(|&l| set.step(t, l)));
            }
            frontier = next;
        }
        for ty in 0..set.len() {
            assert_eq!(
                set.can_match(s, ty),
                reachable.contains(&ty),
                "{s:?} type {ty}"
            );
        }
        assert_eq!(set.is_dead(s), reachable.is_empty(), "{s:?}");
        assert!(!set.can_match(s, set.len()), "out-of-range type");
    }
}

#[test]
fn reversed_cancellation() {
    let set = LptSet::thesis_default();
    let ty = |n: &str| set.index_of(n).unwrap();
    // Eye first: E, then a mirror, then a diffuse hit: the path ends in `DSE`.
    let r = [Symbol::EYE, plain(VertexKind::S), plain(VertexKind::D)]
        .into_iter()
        .fold(set.start_rev(), |s, sym| set.step_rev(s, sym));
    assert!(!set.can_match_rev(r, ty("emitter")));
    assert!(set.can_match_rev(r, ty("direct")) && set.can_match_rev(r, ty("caustic")));
    assert_eq!(
        set.matched_rev(set.step_rev(r, Symbol::light(3))),
        Some(ty("direct"))
    );
    assert!(set.is_dead_rev(set.step_rev(set.start_rev(), Symbol::light(0))));
}

fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("glimpse-lpt-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn types_from_a_file() {
    let good = "# my types\n\ndirect = L[DG]S*E   # one bounce\n  caustic=LS+[DG]S*E\n";
    let path = temp_file("good.lpt", good);
    let set = LptSet::from_file(&path).unwrap();
    let names: Vec<&str> = set.types().iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["direct", "caustic", "rest"]);
    assert_eq!(set.types()[0].expr, "L[DG]S*E");

    let bad = "# my types\n\ndirect = L[DG]S*E\ncaustic = LS+[DG S*E\n";
    let path = temp_file("bad.lpt", bad);
    let err = LptSet::from_file(&path).unwrap_err();
    let text = err.to_string();
    assert!(
        text.starts_with(&format!(
            "{}:4: 'caustic = LS+[DG S*E' at 18:",
            path.display()
        )),
        "{text}"
    );
    assert!(
        text.contains("']' to close the class opened at 13, found '*'"),
        "{text}"
    );
    assert_eq!(err.position(), Some(18));

    let dup = "a = LE\nb = LDE\na = LSE\n";
    let err = LptSet::from_file(&temp_file("dup.lpt", dup)).unwrap_err();
    assert!(
        err.to_string()
            .contains(":3: type name 'a': defined again (first on line 1)"),
        "{err}"
    );

    let overlap = "a = L[DG]E\n\n# mine\nb = LDE\n";
    let err = LptSet::from_file(&temp_file("overlap.lpt", overlap)).unwrap_err();
    assert!(
        err.to_string()
            .ends_with(":4: types 'a' and 'b' overlap: both match LDE"),
        "{err}"
    );

    let missing = std::env::temp_dir().join("glimpse-lpt-test-does-not-exist.lpt");
    assert!(matches!(
        LptSet::from_file(&missing),
        Err(LptError::Io { .. })
    ));
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn paths_and_symbols() {
    let p = parse_path("L2 D9 S E").unwrap();
    assert_eq!(
        p,
        [
            Symbol::light(2),
            Symbol::surface(SurfaceKind::Diffuse, 9),
            Symbol::surface(SurfaceKind::Specular, 0),
            Symbol::EYE
        ]
    );
    assert_eq!(
        p.iter().map(|s| s.to_string()).collect::<String>(),
        "L2D9S0E"
    );
    assert_eq!(LptSet::thesis_default().format_path(&p), "LDSE");
    assert_eq!(set_of(&[("a", "LD9E")]).unwrap().format_path(&p), "LD9SE");
    assert_eq!(parse_path("LQ").unwrap_err().position(), Some(1));
    assert_eq!(VertexKind::from(SurfaceKind::Glossy), VertexKind::G);
    // The eye's id is ignored.
    let set = LptSet::thesis_default();
    let eye5 = [
        Symbol::light(0),
        plain(VertexKind::D),
        Symbol::new(VertexKind::E, 5),
    ];
    assert_eq!(set.classify(&eye5), set.index_of("direct"));
}

#[test]
fn a_set_can_be_shared_between_threads() {
    fn shared<T: Send + Sync + 'static>() {}
    shared::<LptSet>();
    shared::<LptState>();
}
