//! The `tacflow` command line. Thin by design: arguments, a validated config, then `run()`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
