//! The `oresight` command: the daemon (`run`), replay of recordings, and the
//! tools around them. Each subcommand lives in `cli/`.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    oresight::memory::keep_freed_memory();
    // Named workers: per-thread CPU in `top -H` and in benches/cameras.
    let _ = rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("rayon-{i}"))
        .build_global();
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
