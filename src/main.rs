//! The `raylit` command line. Exit codes: 0 success, 1 failure (the message says why), 2 usage error.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
