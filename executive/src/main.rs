//! `executive`: a thin main that maps errors to exit codes; the work lives in the library.

use clap::Parser;
use executive::scheduling::cycle_alloc::CycleAllocator;

/// Keeps the real-time cycle off the heap and counts what it asks for; every run reports it.
#[global_allocator]
static ALLOCATOR: CycleAllocator = CycleAllocator;

fn main() {
    CycleAllocator::mark_installed();
    let cli = executive::cli::Cli::parse();
    match executive::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            realtime::diag!("executive: error: {e}");
            std::process::exit(e.exit_code());
        }
    }
}
