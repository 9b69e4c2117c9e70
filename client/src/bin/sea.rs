//! `sea`: the command-line tool for sead (see `sea --help` and [`sea_client::cli`]).

fn main() -> std::process::ExitCode {
    sea_client::cli::main()
}
