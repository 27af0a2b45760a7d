//! Errors of parsing and checking light path types.

use std::{fmt, path::PathBuf};

use super::Symbol;

/// Why an expression, a `name=EXPR` argument, a file or a set of types was rejected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LptError {
    /// A syntax error at char position `pos` (0-based) of `text`.
    Syntax {
        /// The whole text parsed: an expression, or a `name=EXPR` argument or file line.
        text: String,
        pos: usize,
        /// What stood at `pos`: `'X'` or `end of input`.
        found: String,
        expected: String,
    },
    /// A bad, duplicate or reserved type name.
    Name { name: String, reason: String },
    /// Two types match the same light path; `witness` is a shortest such path.
    Overlap {
        a: String,
        b: String,
        witness: String,
        path: Vec<Symbol>,
    },
    /// An error in the expression of type `name` (passed to [`LptSet::new`](super::LptSet::new)).
    Type { name: String, error: Box<LptError> },
    /// An error on line `line` (1-based; 0 for the file as a whole) of a types file.
    File {
        path: PathBuf,
        line: usize,
        error: Box<LptError>,
    },
    /// A types file that could not be read.
    Io { path: PathBuf, message: String },
    /// A set whose automaton would be too large to build in reasonable time and memory.
    TooComplex { reason: String },
}

impl LptError {
    /// The char position of a syntax error, looking through `Type`/`File` wrappers.
    pub fn position(&self) -> Option<usize> {
        match self {
            LptError::Syntax { pos, .. } => Some(*pos),
            LptError::Type { error, .. } | LptError::File { error, .. } => error.position(),
            _ => None,
        }
    }
}

impl fmt::Display for LptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LptError::Syntax {
                text,
                pos,
                found,
                expected,
            } => {
                writeln!(f, "'{text}' at {pos}: expected {expected}, found {found}")?;
                writeln!(f, "    {text}")?;
                // Keep tabs so the caret lines up under the same character.
                let pad: String = text
                    .chars()
                    .take(*pos)
                    .map(|c| if c == '\t' { '\t' } else { ' ' })
                    .collect();
                write!(f, "    {pad}^")
            }
            LptError::Name { name, reason } => write!(f, "type name '{name}': {reason}"),
            LptError::Overlap { a, b, witness, .. } => {
                write!(f, "types '{a}' and '{b}' overlap: both match {witness}")
            }
            LptError::Type { name, error } => write!(f, "type '{name}': {error}"),
            LptError::File { path, line, error } => {
                write!(f, "{}:{line}: {error}", path.display())
            }
            LptError::Io { path, message } => write!(f, "{}: {message}", path.display()),
            LptError::TooComplex { reason } => write!(
                f,
                "the set of types is too complex: {reason}; use fewer or shorter expressions \
                 (fewer distinct ids, fewer fixed-length runs after a '*')"
            ),
        }
    }
}

/// The wrapped error of `Type`/`File` is part of the message, so there is no `source()`: a
/// caller printing the chain (anyhow's `{:#}`) would show it twice.
impl std::error::Error for LptError {}
