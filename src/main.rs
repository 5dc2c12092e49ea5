//! The `oresight` command: the daemon (`run`), replay of recordings, and the
//! tools around them. Each subcommand lives in `cli/`.

mod cli;

use clap::Parser;
use std::process::ExitCode;

/// Every frame pair allocates and frees tens of megabytes (clouds, label
/// images): mimalloc keeps that memory for the next pair, where glibc's
/// malloc handed it back to the kernel and took the page faults again
/// (a tenth of the analysis time; `cargo bench --bench pipeline`).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    cli::logging::init(args.verbose);
    match cli::dispatch(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
