//! The `torsim` binary: everything lives in the library's [`torsim::cli`].

fn main() -> std::process::ExitCode {
    std::process::ExitCode::from(torsim::cli::main())
}
