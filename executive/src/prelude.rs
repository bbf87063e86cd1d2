//! What a user's own program imports, in one line: `use executive::prelude::*;`. The traits a
//! flight is changed through (a position law, an attitude law, a mixer, a task, the
//! customisation that hands them over),
//! the values they see and return, and [`program!`](crate::program) to make the program.

pub use controllers::{AttitudeSetpoint, Extraction, MixerOutput, PositionOutput, RefSample, Vec3};
pub use flight::cores::{AttitudeLaw, MixerLaw, PositionLaw};
pub use flight::estimation::PositionBelief;
pub use flight::io::StateSample;
pub use flight::plan::{ATTITUDE, Anchor, ESTIMATOR, FlightPlan, POSITION, POSITION_ESTIMATOR, Period, Release};
pub use flight::signals::{Command, Cx, Estimate, PositionEstimate, Reference, Setpoint, Signal, State};
pub use flight::tasks::{BuiltIn, Customisation, Task, UserTask};
pub use nalgebra::{Matrix3, UnitQuaternion};
pub use plant::PlantState;
pub use scheduling::cycle_alloc::CycleAllocator;

/// A program of the executive in one line: `executive::program!(UserFlight);` installs the
/// cycle allocator as the global allocator (marked installed, so every run reports the cycle's
/// allocations) and defines `main`, which runs the command line, every subcommand, with
/// `UserFlight`'s changes to the flight.
#[macro_export]
macro_rules! program {
    ($custom:expr) => {
        /// Keeps the real-time cycle off the heap and counts what it asks for; every run reports it.
        #[global_allocator]
        static ALLOCATOR: $crate::prelude::CycleAllocator = $crate::prelude::CycleAllocator;

        fn main() {
            $crate::prelude::CycleAllocator::mark_installed();
            $crate::cli::main_with(::std::sync::Arc::new($custom));
        }
    };
}
