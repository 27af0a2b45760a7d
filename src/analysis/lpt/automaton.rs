//! The automaton behind [`LptSet`](super::LptSet): symbol classes, a Thompson NFA of all types,
//! subset construction (forwards and on the reversed NFA), Moore minimisation, and the tables the
//! public API reads.
//!
//! Every NFA state belongs to exactly one pattern's fragment (a type, or the universe
//! `L[SDG]*E`), and there are no edges between fragments, so the subset a DFA state stands for
//! says, per pattern, where that pattern's runs can be. That is what makes
//! [`join`](Tables::join) of a forward and a reverse state possible: a path `u·w` is in pattern
//! `p` iff some state of `p` is both reachable reading `u` and co-reachable reading `w`.

use std::collections::HashMap;

use super::parse::{Ast, Item};
use super::{LptError, Symbol, VertexKind};

/// The most symbol classes (named ids plus one per letter and `E`): classes are `u16`, and the
/// subset construction's work grows with their number.
const MAX_CLASSES: usize = 4096;

/// The most states a subset construction may build: beyond, [`LptError::TooComplex`] (a
/// pattern like `[SDG]*D[SDG][SDG]…` has exponentially many).
const MAX_STATES: usize = 4096;

/// Bound on `states · classes · (states + NFA states)`: the work of the subset construction
/// (per state and class, a closure over up to every NFA state) and of the Moore minimisation
/// (in the worst case one round per state) together. Keeps every set that is accepted fast to
/// build; the sets people write are far below it.
const MAX_WORK: usize = 1 << 26;

/// The DFA's input alphabet: per letter L/D/G/S the ids some expression names, each its own
/// class, plus one class for "any other id"; `E` is one class.
#[derive(Clone, Debug)]
pub(crate) struct Alphabet {
    /// Sorted, deduplicated ids named for L, D, G, S.
    ids: [Vec<u32>; 4],
    /// First class of each letter, in `VertexKind` order; classes of a letter are its named
    /// ids in order, then "other".
    base: [u16; 5],
    len: u16,
}

impl Alphabet {
    pub fn new(asts: &[&Ast]) -> Result<Alphabet, LptError> {
        let mut ids: [Vec<u32>; 4] = Default::default();
        for ast in asts {
            ast.for_each_item(&mut |item| {
                if let (Some(id), Some(list)) = (item.id, ids.get_mut(item.kind as usize)) {
                    list.push(id);
                }
            });
        }
        let mut base = [0u16; 5];
        let mut next = 0usize;
        for (k, list) in ids.iter_mut().enumerate() {
            list.sort_unstable();
            list.dedup();
            base[k] = next as u16;
            next += list.len() + 1;
        }
        if next + 1 > MAX_CLASSES {
            return Err(LptError::TooComplex {
                reason: format!(
                    "it names {} distinct ids, at most {} are allowed",
                    next - 4,
                    MAX_CLASSES - 5
                ),
            });
        }
        base[4] = next as u16;
        let len = (next + 1) as u16;
        Ok(Alphabet { ids, base, len })
    }

    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// The class of a concrete symbol: a binary search over a handful of ids, no allocation.
    #[inline]
    pub fn class_of(&self, sym: Symbol) -> usize {
        let k = sym.kind as usize;
        let Some(ids) = self.ids.get(k) else {
            return self.base[4] as usize;
        };
        let offset = match ids.binary_search(&sym.id) {
            Ok(i) => i,
            Err(_) => ids.len(),
        };
        self.base[k] as usize + offset
    }

    /// The classes an item matches.
    fn classes_of(&self, item: Item) -> std::ops::Range<usize> {
        let k = item.kind as usize;
        let Some(ids) = self.ids.get(k) else {
            let e = self.base[4] as usize;
            return e..e + 1;
        };
        let base = self.base[k] as usize;
        match item.id {
            None => base..base + ids.len() + 1,
            Some(id) => {
                let i = ids.binary_search(&id).expect("every named id has a class");
                base + i..base + i + 1
            }
        }
    }

    /// A concrete symbol of class `c` ("other" becomes the smallest id no expression names).
    pub fn example(&self, c: usize) -> Symbol {
        let k = (0..5).rev().find(|&k| self.base[k] as usize <= c).unwrap();
        let kind = VertexKind::ALL[k];
        let Some(ids) = self.ids.get(k) else {
            return Symbol { kind, id: 0 };
        };
        let i = c - self.base[k] as usize;
        let id = match ids.get(i) {
            Some(&id) => id,
            None => (0..).find(|id| ids.binary_search(id).is_err()).unwrap(),
        };
        Symbol { kind, id }
    }

    /// Whether the set tells ids of this letter apart (so a printed path should show them).
    pub fn names_ids(&self, kind: VertexKind) -> bool {
        self.ids
            .get(kind as usize)
            .is_some_and(|ids| !ids.is_empty())
    }

    /// The named ids, for the report.
    pub fn named(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (k, ids) in self.ids.iter().enumerate() {
            for id in ids {
                out.push(format!("{}{id}", VertexKind::ALL[k].letter()));
            }
        }
        out
    }
}

/// Thompson NFA over symbol classes; the fragments of several patterns side by side.
struct Nfa {
    eps: Vec<Vec<u32>>,
    /// Labelled edges `(class, target)`.
    edges: Vec<Vec<(u16, u32)>>,
    /// Owning pattern of every state.
    owner: Vec<u32>,
    starts: Vec<u32>,
    accepts: Vec<u32>,
}

impl Nfa {
    fn new() -> Nfa {
        Nfa {
            eps: vec![],
            edges: vec![],
            owner: vec![],
            starts: vec![],
            accepts: vec![],
        }
    }

    fn state(&mut self, owner: u32) -> u32 {
        self.eps.push(Vec::new());
        self.edges.push(Vec::new());
        self.owner.push(owner);
        (self.eps.len() - 1) as u32
    }

    fn add(&mut self, ast: &Ast, alphabet: &Alphabet) {
        let owner = self.starts.len() as u32;
        let (s, e) = self.fragment(ast, alphabet, owner);
        self.starts.push(s);
        self.accepts.push(e);
    }

    /// Builds `ast` as a fragment with one entry and one exit state (the exit has no edges).
    fn fragment(&mut self, ast: &Ast, alphabet: &Alphabet, owner: u32) -> (u32, u32) {
        match ast {
            Ast::Vertex(items) => {
                let (s, e) = (self.state(owner), self.state(owner));
                let mut classes: Vec<u16> = items
                    .iter()
                    .flat_map(|&i| alphabet.classes_of(i))
                    .map(|c| c as u16)
                    .collect();
                classes.sort_unstable();
                classes.dedup();
                self.edges[s as usize] = classes.into_iter().map(|c| (c, e)).collect();
                (s, e)
            }
            Ast::Concat(parts) => {
                let mut frags = parts.iter().map(|p| self.fragment(p, alphabet, owner));
                let (s, mut e) = frags
                    .next()
                    .expect("the parser rejects empty concatenations");
                for (ps, pe) in frags.collect::<Vec<_>>() {
                    self.eps[e as usize].push(ps);
                    e = pe;
                }
                (s, e)
            }
            Ast::Alt(arms) => {
                let (s, e) = (self.state(owner), self.state(owner));
                for arm in arms {
                    let (a, b) = self.fragment(arm, alphabet, owner);
                    self.eps[s as usize].push(a);
                    self.eps[b as usize].push(e);
                }
                (s, e)
            }
            Ast::Star(inner) | Ast::Plus(inner) | Ast::Opt(inner) => {
                let (s, e) = (self.state(owner), self.state(owner));
                let (a, b) = self.fragment(inner, alphabet, owner);
                self.eps[s as usize].push(a);
                self.eps[b as usize].push(e);
                if !matches!(ast, Ast::Plus(_)) {
                    self.eps[s as usize].push(e);
                }
                if !matches!(ast, Ast::Opt(_)) {
                    self.eps[b as usize].push(a);
                }
                (s, e)
            }
        }
    }

    /// The same NFA with every edge flipped, starts and accepts swapped.
    fn reversed(&self) -> Nfa {
        let n = self.eps.len();
        let mut eps = vec![Vec::new(); n];
        let mut edges = vec![Vec::new(); n];
        for from in 0..n {
            for &to in &self.eps[from] {
                eps[to as usize].push(from as u32);
            }
            for &(c, to) in &self.edges[from] {
                edges[to as usize].push((c, from as u32));
            }
        }
        Nfa {
            eps,
            edges,
            owner: self.owner.clone(),
            starts: self.accepts.clone(),
            accepts: self.starts.clone(),
        }
    }

    fn closure(&self, set: &mut Vec<u32>, seen: &mut [bool]) {
        let mut i = 0;
        while i < set.len() {
            for &t in &self.eps[set[i] as usize] {
                if !std::mem::replace(&mut seen[t as usize], true) {
                    set.push(t);
                }
            }
            i += 1;
        }
        for &s in set.iter() {
            seen[s as usize] = false;
        }
        set.sort_unstable();
    }
}

/// A DFA straight from subset construction: every state keeps its NFA subset.
struct SubsetDfa {
    classes: usize,
    trans: Vec<u32>,
    subsets: Vec<Vec<u32>>,
    /// Patterns whose accept state is in the subset, ascending.
    accepts: Vec<Vec<u32>>,
}

/// Raw state 0 is always the empty subset, so a dead state exists. Past [`MAX_STATES`] states
/// or [`MAX_WORK`], [`LptError::TooComplex`].
fn determinize(nfa: &Nfa, classes: usize) -> Result<SubsetDfa, LptError> {
    let n = nfa.eps.len();
    let mut seen = vec![false; n];
    let mut ids: HashMap<Vec<u32>, u32> = HashMap::new();
    let mut subsets: Vec<Vec<u32>> = Vec::new();
    let mut intern = |set: Vec<u32>, subsets: &mut Vec<Vec<u32>>| -> u32 {
        *ids.entry(set).or_insert_with_key(|set| {
            subsets.push(set.clone());
            (subsets.len() - 1) as u32
        })
    };
    intern(Vec::new(), &mut subsets);
    let mut start = nfa.starts.clone();
    start.iter().for_each(|&s| seen[s as usize] = true);
    nfa.closure(&mut start, &mut seen);
    let start_id = intern(start, &mut subsets);
    debug_assert_eq!(start_id, 1);
    let mut trans = Vec::new();
    // The targets of the current subset's edges, per class, in the order the edges are met.
    let mut by_class: Vec<Vec<u32>> = vec![Vec::new(); classes];
    let mut next = 0;
    while next < subsets.len() {
        let n = subsets.len();
        let work = n
            .saturating_mul(classes)
            .saturating_mul(n.saturating_add(nfa.eps.len()));
        if n > MAX_STATES || work > MAX_WORK {
            return Err(LptError::TooComplex {
                reason: format!(
                    "its automaton grows past {} states over {classes} symbol classes (from {} \
                     pattern states)",
                    n - 1,
                    nfa.eps.len()
                ),
            });
        }
        for &s in &subsets[next] {
            for &(c, t) in &nfa.edges[s as usize] {
                by_class[c as usize].push(t);
            }
        }
        for targets in by_class.iter_mut() {
            let mut to = Vec::new();
            for t in targets.drain(..) {
                if !std::mem::replace(&mut seen[t as usize], true) {
                    to.push(t);
                }
            }
            nfa.closure(&mut to, &mut seen);
            trans.push(intern(to, &mut subsets));
        }
        next += 1;
    }
    let accepts = subsets
        .iter()
        .map(|set| {
            (0..nfa.accepts.len() as u32)
                .filter(|&p| set.binary_search(&nfa.accepts[p as usize]).is_ok())
                .collect()
        })
        .collect();
    Ok(SubsetDfa {
        classes,
        trans,
        subsets,
        accepts,
    })
}

/// The minimised automaton the API steps: state 0 is the one dead state, state 1 the start.
#[derive(Clone, Debug)]
pub(crate) struct Dfa {
    classes: usize,
    /// `trans[s * classes + c]`.
    trans: Vec<u32>,
    /// Matched type per state, `NONE` for none.
    out: Vec<u32>,
    /// Bitset per state of the types some continuation reaches.
    reach: Vec<u64>,
    words: usize,
}

const NONE: u32 = u32::MAX;
pub(crate) const DEAD: u32 = 0;
pub(crate) const START: u32 = 1;

impl Dfa {
    #[inline]
    pub fn step(&self, s: u32, class: usize) -> u32 {
        self.trans[s as usize * self.classes + class]
    }

    #[inline]
    pub fn matched(&self, s: u32) -> Option<usize> {
        let t = self.out[s as usize];
        (t != NONE).then_some(t as usize)
    }

    #[inline]
    pub fn can_match(&self, s: u32, ty: usize) -> bool {
        ty / 64 < self.words && self.reach[s as usize * self.words + ty / 64] >> (ty % 64) & 1 == 1
    }

    pub fn len(&self) -> usize {
        self.out.len()
    }
}

/// Moore minimisation of `raw` with output `out[s]`; returns the DFA and the class of every raw
/// state. Dead (the class of the empty subset) becomes 0, the start 1, the rest in BFS order.
fn minimize(raw: &SubsetDfa, out: &[u32], types: usize) -> (Dfa, Vec<u32>) {
    let n = out.len();
    let k = raw.classes;
    let mut block: Vec<u32> = {
        let mut ids = HashMap::new();
        out.iter()
            .map(|o| {
                let next = ids.len() as u32;
                *ids.entry(*o).or_insert(next)
            })
            .collect()
    };
    let mut blocks = block.iter().max().map_or(0, |m| *m as usize + 1);
    loop {
        let mut ids: HashMap<Vec<u32>, u32> = HashMap::new();
        let refined: Vec<u32> = (0..n)
            .map(|s| {
                let mut sig = Vec::with_capacity(k + 1);
                sig.push(block[s]);
                sig.extend((0..k).map(|c| block[raw.trans[s * k + c] as usize]));
                let next = ids.len() as u32;
                *ids.entry(sig).or_insert(next)
            })
            .collect();
        let count = ids.len();
        block = refined;
        if count == blocks {
            break;
        }
        blocks = count;
    }
    // Number the blocks: dead first, then breadth-first from the start.
    let mut number = vec![NONE; blocks];
    let mut order = vec![0usize, 1]; // raw representatives
    number[block[0] as usize] = DEAD;
    // A valid set covers the whole universe (with `rest` if need be), so the start is never dead.
    assert_eq!(
        number[block[1] as usize], NONE,
        "the start state of a partition is live"
    );
    number[block[1] as usize] = START;
    let mut i = 1;
    while i < order.len() {
        let s = order[i];
        for c in 0..k {
            let t = raw.trans[s * k + c] as usize;
            if number[block[t] as usize] == NONE {
                number[block[t] as usize] = order.len() as u32;
                order.push(t);
            }
        }
        i += 1;
    }
    let mut trans = Vec::with_capacity(order.len() * k);
    for &s in &order {
        trans.extend((0..k).map(|c| number[block[raw.trans[s * k + c] as usize] as usize]));
    }
    let out_min: Vec<u32> = order.iter().map(|&s| out[s]).collect();
    let words = types.div_ceil(64).max(1);
    let m = order.len();
    let mut reach = vec![0u64; m * words];
    for s in 0..m {
        if out_min[s] != NONE {
            reach[s * words + out_min[s] as usize / 64] |= 1 << (out_min[s] % 64);
        }
    }
    // Propagate backwards to a fixpoint (the automata are small).
    let mut changed = true;
    while changed {
        changed = false;
        for s in 0..m {
            for c in 0..k {
                let t = trans[s * k + c] as usize;
                for w in 0..words {
                    let add = reach[t * words + w] & !reach[s * words + w];
                    if add != 0 {
                        reach[s * words + w] |= add;
                        changed = true;
                    }
                }
            }
        }
    }
    let raw_to_min = block.iter().map(|&b| number[b as usize]).collect();
    (
        Dfa {
            classes: k,
            trans,
            out: out_min,
            reach,
            words,
        },
        raw_to_min,
    )
}

/// What the partition check found, on the forward automaton.
pub(crate) struct Check {
    /// Shortest path two types share, and the two types.
    pub overlap: Option<(usize, usize, Vec<Symbol>)>,
    /// Shortest path of the universe that no type matches.
    pub gap: Option<Vec<Symbol>>,
    /// Shortest example per type (`None`: the type matches no path of the universe).
    pub examples: Vec<Option<Vec<Symbol>>>,
    /// Per letter, whether some expression names an id of it (so printed paths show ids).
    pub names_ids: [bool; 5],
}

/// Everything an `LptSet` steps and looks up.
#[derive(Clone, Debug)]
pub(crate) struct Tables {
    pub alphabet: Alphabet,
    pub forward: Dfa,
    pub reverse: Dfa,
    /// `join[f * reverse.len() + r]`: the type of `prefix · suffix`, `NONE` for none.
    join: Vec<u32>,
}

impl Tables {
    #[inline]
    pub fn join(&self, f: u32, r: u32) -> Option<usize> {
        let t = self.join[f as usize * self.reverse.len() + r as usize];
        (t != NONE).then_some(t as usize)
    }
}

/// The user types and the universe compiled and checked, before the tables are built (which
/// depends on whether `rest` is added).
pub(crate) struct Compiled {
    alphabet: Alphabet,
    nfa: Nfa,
    fwd: SubsetDfa,
    /// Number of user types; also the pattern index of the universe.
    n_user: usize,
}

/// Compiles the user types plus the universe and runs the partition check.
pub(crate) fn compile(types: &[Ast], universe: &Ast) -> Result<(Check, Compiled), LptError> {
    let all: Vec<&Ast> = types.iter().chain(std::iter::once(universe)).collect();
    let alphabet = Alphabet::new(&all)?;
    let mut nfa = Nfa::new();
    for ast in &all {
        nfa.add(ast, &alphabet);
    }
    let n_user = types.len();
    let u = n_user as u32;
    let fwd = determinize(&nfa, alphabet.len())?;

    // Breadth-first search from the start over the DFA (a product with the universe already,
    // since the universe is one of its patterns): the first state of each kind found is reached
    // by a shortest path, and among those the first in class order L < D < G < S < E.
    let n = fwd.subsets.len();
    let k = fwd.classes;
    let mut parent: Vec<Option<(u32, u16)>> = vec![None; n];
    let mut visited = vec![false; n];
    visited[START as usize] = true;
    let mut queue = std::collections::VecDeque::from([START]);
    let mut check = Check {
        overlap: None,
        gap: None,
        examples: vec![None; n_user],
        names_ids: VertexKind::ALL.map(|k| alphabet.names_ids(k)),
    };
    let path_to = |s: u32, parent: &[Option<(u32, u16)>]| {
        let mut path = Vec::new();
        let mut s = s;
        while let Some((p, c)) = parent[s as usize] {
            path.push(alphabet.example(c as usize));
            s = p;
        }
        path.reverse();
        path
    };
    while let Some(s) = queue.pop_front() {
        let acc = &fwd.accepts[s as usize];
        // Only paths of the universe count, for overlaps and gaps alike.
        if acc.last() == Some(&u) {
            let ts = &acc[..acc.len() - 1];
            match ts {
                [] if check.gap.is_none() => check.gap = Some(path_to(s, &parent)),
                [a, b, ..] if check.overlap.is_none() => {
                    check.overlap = Some((*a as usize, *b as usize, path_to(s, &parent)));
                }
                _ => {}
            }
            for &t in ts {
                if check.examples[t as usize].is_none() {
                    check.examples[t as usize] = Some(path_to(s, &parent));
                }
            }
        }
        for c in 0..k {
            let t = fwd.trans[s as usize * k + c];
            if !std::mem::replace(&mut visited[t as usize], true) {
                parent[t as usize] = Some((s, c as u16));
                queue.push_back(t);
            }
        }
    }
    let compiled = Compiled {
        alphabet,
        nfa,
        fwd,
        n_user,
    };
    Ok((check, compiled))
}

impl Compiled {
    /// Builds the tables of a set that passed the check (no overlap; `add_rest` iff a gap).
    /// `rest`, if added, is type index `n_user`.
    /// The reverse automaton can exceed the limits the forward one kept:
    /// [`LptError::TooComplex`].
    pub fn finish(self, add_rest: bool) -> Result<Tables, LptError> {
        let Compiled {
            alphabet,
            nfa,
            fwd,
            n_user,
            ..
        } = self;
        let u = n_user as u32;
        let rest = if add_rest { u } else { NONE };
        // A state's type: the user type it accepts (at most one, after the check), else `rest`,
        // but only if the universe accepts too.
        let output = |acc: &[u32]| match acc {
            [.., last] if *last == u => acc.first().copied().filter(|&t| t != u).unwrap_or(rest),
            _ => NONE,
        };
        let ntypes = n_user + add_rest as usize;
        let out_f: Vec<u32> = fwd.accepts.iter().map(|a| output(a)).collect();
        let (forward, f_of) = minimize(&fwd, &out_f, ntypes);

        let rnfa = nfa.reversed();
        let rev = determinize(&rnfa, alphabet.len())?;
        let out_r: Vec<u32> = rev.accepts.iter().map(|a| output(a)).collect();
        let (reverse, r_of) = minimize(&rev, &out_r, ntypes);

        // Join table from one raw representative per minimised state: `u·w` is in pattern `p`
        // iff the forward subset after `u` and the reverse subset after `w` share a state of `p`.
        let rep = |of: &[u32], m: usize| {
            let mut rep = vec![0usize; m];
            for (raw, &min) in of.iter().enumerate().rev() {
                rep[min as usize] = raw;
            }
            rep
        };
        let (fr, rr) = (rep(&f_of, forward.len()), rep(&r_of, reverse.len()));
        let mut join = vec![NONE; forward.len() * reverse.len()];
        let mut owners = Vec::new();
        for (f, &fs) in fr.iter().enumerate() {
            for (r, &rs) in rr.iter().enumerate() {
                owners.clear();
                let (a, b) = (&fwd.subsets[fs], &rev.subsets[rs]);
                let (mut i, mut j) = (0, 0);
                while i < a.len() && j < b.len() {
                    match a[i].cmp(&b[j]) {
                        std::cmp::Ordering::Less => i += 1,
                        std::cmp::Ordering::Greater => j += 1,
                        std::cmp::Ordering::Equal => {
                            owners.push(nfa.owner[a[i] as usize]);
                            i += 1;
                            j += 1;
                        }
                    }
                }
                owners.sort_unstable();
                owners.dedup();
                join[f * reverse.len() + r] = output(&owners);
            }
        }
        Ok(Tables {
            alphabet,
            forward,
            reverse,
            join,
        })
    }
}
