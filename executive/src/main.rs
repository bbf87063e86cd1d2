//! `executive`: the built-in flight, every subcommand; the work lives in the library
//! ([`executive::cli::main_with`]), and a user's own program is the same line with its changes.

executive::program!(executive::prelude::BuiltIn);
