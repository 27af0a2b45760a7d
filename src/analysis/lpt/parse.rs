//! Recursive-descent parser for Heckbert-notation expressions, with positions for every error.
//!
//! Grammar (whitespace between tokens is ignored; an index must follow its letter directly):
//!
//! ```text
//! alt    := concat ('|' concat)*
//! concat := repeat+
//! repeat := atom ('*' | '+' | '?')*
//! atom   := vertex | '[' vertex+ ']' | '(' alt ')'
//! vertex := ('L' | 'D' | 'G' | 'S') digits? | 'E'
//! ```

use super::{LptError, VertexKind};

/// One vertex pattern: a letter, and the one id it must carry (`None`: any id).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Item {
    pub kind: VertexKind,
    pub id: Option<u32>,
}

/// A parsed expression.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Ast {
    /// One path vertex matching any of the items (a letter, or a class `[...]`).
    Vertex(Vec<Item>),
    Concat(Vec<Ast>),
    Alt(Vec<Ast>),
    Star(Box<Ast>),
    Plus(Box<Ast>),
    Opt(Box<Ast>),
}

impl Ast {
    /// Calls `f` on every item, for collecting the ids the alphabet must distinguish.
    pub fn for_each_item(&self, f: &mut impl FnMut(Item)) {
        match self {
            Ast::Vertex(items) => items.iter().copied().for_each(f),
            Ast::Concat(v) | Ast::Alt(v) => v.iter().for_each(|a| a.for_each_item(f)),
            Ast::Star(a) | Ast::Plus(a) | Ast::Opt(a) => a.for_each_item(f),
        }
    }
}

/// Why a concatenation is being parsed: decides what an empty one is reported as.
#[derive(Clone, Copy)]
enum Context {
    Start,
    AfterBar(usize),
    Group(usize),
}

pub(crate) struct Parser<'a> {
    text: &'a str,
    chars: Vec<char>,
    pos: usize,
    /// Open groups; `)` ends a concatenation only inside one.
    depth: usize,
}

const VERTEX: &str = "a vertex letter (L, D, G, S, E), '[' or '('";

/// The deepest nesting of groups an expression may have. The parser, the compiler and the
/// syntax tree's drop recurse once per level, so an unbounded depth (`((((…`) would overflow
/// the stack; no light path type needs more than a handful.
pub(crate) const MAX_DEPTH: usize = 64;

impl<'a> Parser<'a> {
    /// A parser for the characters of `text` from char position `start` on; error positions and
    /// the caret refer to the whole `text`.
    pub fn new(text: &'a str, start: usize) -> Parser<'a> {
        Parser {
            text,
            chars: text.chars().collect(),
            pos: start,
            depth: 0,
        }
    }

    pub fn error(&self, pos: usize, expected: impl Into<String>) -> LptError {
        let found = match self.chars.get(pos) {
            Some(c) => format!("'{c}'"),
            None => "end of input".to_string(),
        };
        self.error_found(pos, found, expected)
    }

    fn error_found(&self, pos: usize, found: String, expected: impl Into<String>) -> LptError {
        LptError::Syntax {
            text: self.text.to_string(),
            pos,
            found,
            expected: expected.into(),
        }
    }

    fn skip_ws(&mut self) {
        while self.chars.get(self.pos).is_some_and(|c| c.is_whitespace()) {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<char> {
        self.skip_ws();
        self.chars.get(self.pos).copied()
    }

    /// Parses the rest of the text as one expression.
    pub fn parse_all(mut self) -> Result<Ast, LptError> {
        let ast = self.alt(Context::Start)?;
        // `alt` at depth 0 only stops at the end: a stray `)` is reported by `atom`.
        debug_assert!(self.peek().is_none());
        Ok(ast)
    }

    /// Parses a path: vertices with optional ids, nothing else (ids default to 0).
    pub fn parse_path(mut self) -> Result<Vec<super::Symbol>, LptError> {
        let mut path = Vec::new();
        while self.peek().is_some() {
            let item = self.vertex("a vertex letter (L, D, G, S, E)")?;
            path.push(super::Symbol {
                kind: item.kind,
                id: item.id.unwrap_or(0),
            });
        }
        Ok(path)
    }

    fn alt(&mut self, ctx: Context) -> Result<Ast, LptError> {
        let mut arms = vec![self.concat(ctx)?];
        while self.peek() == Some('|') {
            let bar = self.pos;
            self.pos += 1;
            arms.push(self.concat(Context::AfterBar(bar))?);
        }
        Ok(if arms.len() == 1 {
            arms.pop().unwrap()
        } else {
            Ast::Alt(arms)
        })
    }

    fn concat(&mut self, ctx: Context) -> Result<Ast, LptError> {
        let mut parts = Vec::new();
        loop {
            match self.peek() {
                None | Some('|') => break,
                Some(')') if self.depth > 0 => break,
                _ => parts.push(self.repeat()?),
            }
        }
        if parts.is_empty() {
            let next = self.peek();
            let expected = match (ctx, next) {
                (_, Some('|')) => "an expression before '|'".to_string(),
                (Context::AfterBar(bar), _) => format!("an expression after the '|' at {bar}"),
                (Context::Group(open), _) => {
                    format!("an expression inside the group opened at {open}")
                }
                (Context::Start, _) => "an expression".to_string(),
            };
            return Err(self.error(self.pos, expected));
        }
        Ok(if parts.len() == 1 {
            parts.pop().unwrap()
        } else {
            Ast::Concat(parts)
        })
    }

    /// An atom and its quantifiers. Stacked quantifiers fold into one (`X++` is `X+`, `X??` is
    /// `X?`, any other pair is `X*`): the same language, and the tree stays as deep as the
    /// groups however many quantifiers follow.
    fn repeat(&mut self) -> Result<Ast, LptError> {
        let mut ast = self.atom()?;
        loop {
            let q = match self.peek() {
                Some(q @ ('*' | '+' | '?')) => q,
                _ => return Ok(ast),
            };
            self.pos += 1;
            ast = match (ast, q) {
                (Ast::Plus(inner), '+') => Ast::Plus(inner),
                (Ast::Opt(inner), '?') => Ast::Opt(inner),
                (Ast::Star(inner) | Ast::Plus(inner) | Ast::Opt(inner), _) => Ast::Star(inner),
                (ast, '*') => Ast::Star(Box::new(ast)),
                (ast, '+') => Ast::Plus(Box::new(ast)),
                (ast, _) => Ast::Opt(Box::new(ast)),
            };
        }
    }

    fn atom(&mut self) -> Result<Ast, LptError> {
        let start = self.pos;
        match self.peek() {
            Some('(') => {
                if self.depth >= MAX_DEPTH {
                    return Err(self.error(
                        self.pos,
                        format!(
                            "a vertex letter (L, D, G, S, E) or '[': at most {MAX_DEPTH} groups \
                             can be nested"
                        ),
                    ));
                }
                self.pos += 1;
                self.depth += 1;
                let inner = self.alt(Context::Group(start))?;
                self.depth -= 1;
                if self.peek() != Some(')') {
                    let pos = self.pos;
                    return Err(
                        self.error(pos, format!("')' to close the group opened at {start}"))
                    );
                }
                self.pos += 1;
                Ok(inner)
            }
            Some('[') => {
                self.pos += 1;
                let mut items = Vec::new();
                loop {
                    match self.peek() {
                        Some(']') if items.is_empty() => {
                            let pos = self.pos;
                            return Err(self.error(
                                pos,
                                format!(
                                    "a vertex letter inside the class opened at {start} \
                                     (a class cannot be empty)"
                                ),
                            ));
                        }
                        Some(']') => {
                            self.pos += 1;
                            return Ok(Ast::Vertex(items));
                        }
                        None => {
                            let pos = self.pos;
                            return Err(self
                                .error(pos, format!("']' to close the class opened at {start}")));
                        }
                        Some(_) => items.push(self.vertex(&format!(
                            "a vertex letter (L, D, G, S, E) or ']' to close the class opened \
                             at {start}"
                        ))?),
                    }
                }
            }
            Some(c @ ('*' | '+' | '?')) => Err(self.error(
                self.pos,
                format!("{VERTEX} before '{c}' (a quantifier needs something to repeat)"),
            )),
            Some(')') => Err(self.error(
                self.pos,
                format!("{VERTEX} (no group is open for ')' to close)"),
            )),
            Some(_) => Ok(Ast::Vertex(vec![self.vertex(VERTEX)?])),
            None => unreachable!("concat stops at the end"),
        }
    }

    /// A letter and its optional index; `expected` describes what may stand here.
    fn vertex(&mut self, expected: &str) -> Result<Item, LptError> {
        self.skip_ws();
        let at = self.pos;
        let Some(c) = self.chars.get(at).copied() else {
            return Err(self.error(at, expected));
        };
        let Some(kind) = VertexKind::from_letter(c) else {
            let hint = if c.is_ascii_digit() {
                " (an index must follow its letter directly, as in D9)"
            } else if VertexKind::from_letter(c.to_ascii_uppercase()).is_some() {
                " (vertex letters are upper case)"
            } else {
                ""
            };
            return Err(self.error(at, format!("{expected}{hint}")));
        };
        self.pos += 1;
        let digits_at = self.pos;
        while self.chars.get(self.pos).is_some_and(|c| c.is_ascii_digit()) {
            self.pos += 1;
        }
        if self.pos == digits_at {
            return Ok(Item { kind, id: None });
        }
        let digits: String = self.chars[digits_at..self.pos].iter().collect();
        if kind == VertexKind::E {
            return Err(self.error(digits_at, "'E' without an index (the eye has no id)"));
        }
        match digits.parse::<u32>() {
            Ok(id) => Ok(Item { kind, id: Some(id) }),
            Err(_) => Err(self.error_found(
                digits_at,
                format!("'{digits}'"),
                format!("an index up to {}", u32::MAX),
            )),
        }
    }
}
