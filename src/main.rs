//! The `volcast` binary: a thin shell over `volcast::cli`.
fn main() -> std::process::ExitCode {
    volcast::cli::main()
}
