//! The `torsim` command line: raw flags ([`args`]) are parsed by clap, scenarios are loaded and
//! validated, the library does the work, and results are printed as a table or, with `--json`,
//! as one JSON object on stdout.
//!
//! Exit codes: 0 success, 1 a run-time failure, 2 bad input (a scenario value out of range, an
//! unknown key, a wrong type, a bad flag, a folder where a file belongs, a folder that is not a
//! study), 3 a cross-check tolerance exceeded or a design gate failed (`study --fail-on`).

pub mod args;
mod commands;

use crate::error::Error;
use clap::Parser;

/// Exit code of a cross-check whose tolerance was exceeded.
pub const EXIT_CROSSCHECK: u8 = 3;

/// Exit code for bad input.
pub const EXIT_BAD_INPUT: u8 = 2;

/// Parses the process arguments and runs the command; returns the exit code.
pub fn main() -> u8 {
    main_from(std::env::args_os())
}

/// [`main`] with the given arguments (the first is the program name): `python -m torsim`
/// runs the CLI in-process this way.
pub fn main_from<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match args::Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
        }
    };
    match commands::run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("torsim: error: {e:#}");
            if e.downcast_ref::<commands::CrosscheckFailed>().is_some()
                || e.downcast_ref::<commands::GateFailed>().is_some()
            {
                return EXIT_CROSSCHECK;
            }
            let bad_input = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<Error>(),
                    Some(
                        Error::Invalid { .. }
                            | Error::Parse { .. }
                            | Error::UnknownScenario(_)
                            | Error::BadInput(_)
                    )
                )
            });
            if bad_input {
                EXIT_BAD_INPUT
            } else {
                1
            }
        }
    }
}
