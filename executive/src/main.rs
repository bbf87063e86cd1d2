//! `executive`: a thin main that maps errors to exit codes; the work lives in the library.

use clap::Parser;

fn main() {
    let cli = executive::cli::Cli::parse();
    if let Err(e) = executive::cli::run(cli) {
        eprintln!("executive: error: {e}");
        std::process::exit(e.exit_code());
    }
}
