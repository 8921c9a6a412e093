//! The library's error type.

use thiserror::Error;

/// Everything the library can refuse or fail at.
#[derive(Debug, Error)]
pub enum Error {
    /// A scenario value outside its allowed range.
    #[error("invalid scenario value `{key}` = {value}: allowed {allowed}")]
    Invalid {
        /// Dotted scenario key.
        key: String,
        /// The offending value as written.
        value: String,
        /// The allowed range or set.
        allowed: String,
    },
    /// A scenario file that is not valid TOML or does not match the schema.
    #[error("{origin}: {message}")]
    Parse {
        /// File name or preset name.
        origin: String,
        /// One-line description naming the key and line.
        message: String,
    },
    /// An unknown preset name.
    #[error(
        "unknown scenario `{0}`: not a preset (see `torsim scenarios`) and not a readable file"
    )]
    UnknownScenario(String),
    /// Input that is not what the command reads (a folder given as a scenario file, a folder
    /// that is not a study): the message says what it is and what it lacks.
    #[error("{0}")]
    BadInput(String),
    /// A numerical failure (e.g. an eigen-solve that did not converge).
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// The run was stopped by its caller ([`crate::cancel::with_cancel`]: Ctrl-C in Python).
    #[error("cancelled before the batch finished")]
    Cancelled,
    /// File input/output. The cause is part of the message and deliberately not the error's
    /// `source()`: a chain printed with `{:#}` (the binary's anyhow) would repeat it.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
}

/// Library result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Shorthand for an [`Error::Invalid`].
pub fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> Error {
    Error::Invalid {
        key: key.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

/// An option whose values have names (the CLI's `--backend gpu`, the Python package's
/// `backend="gpu"`, a report's field), declared once on the library's own type: the CLI
/// parses and lists it through this trait (a clap value parser in the app crate), Python
/// through [`Named::parse`].
pub trait Named: Copy + PartialEq + Send + Sync + 'static {
    /// The option's name in error messages.
    const FIELD: &'static str;
    /// Every value, with its name and a one-line help.
    const VALUES: &'static [(Self, &'static str, &'static str)];

    /// The value's name.
    fn name(self) -> &'static str {
        Self::VALUES
            .iter()
            .find(|(v, _, _)| *v == self)
            .map_or("?", |(_, n, _)| n)
    }

    /// The value named `s`, or an error naming the option and every allowed name.
    fn parse(s: &str) -> Result<Self> {
        Self::VALUES
            .iter()
            .find(|(_, n, _)| *n == s)
            .map(|(v, _, _)| *v)
            .ok_or_else(|| invalid(Self::FIELD, format!("\"{s}\""), &Self::allowed()))
    }

    /// The allowed names, quoted: `"a", "b" or "c"`.
    fn allowed() -> String {
        let names: Vec<String> = Self::VALUES
            .iter()
            .map(|(_, n, _)| format!("\"{n}\""))
            .collect();
        match names.split_last() {
            Some((last, [])) => last.clone(),
            Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
            None => String::new(),
        }
    }
}
