//! `executive`: a thin main; the work lives in the library ([`executive::cli::main_with`]).

use scheduling::cycle_alloc::CycleAllocator;

/// Keeps the real-time cycle off the heap and counts what it asks for; every run reports it.
#[global_allocator]
static ALLOCATOR: CycleAllocator = CycleAllocator;

fn main() {
    CycleAllocator::mark_installed();
    executive::cli::main_with(std::sync::Arc::new(flight::tasks::BuiltIn));
}
