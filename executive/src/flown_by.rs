//! What flew a run: the program and its task set (every task's name and release, the laws and the
//! mixer), written into the run's folder, so that `replay`, `margin --from` and `compare` fly a
//! run again with the tasks that flew it, or refuse it naming the program that can.
//!
//! The task set is known by a hash of what the schedule and the flight are built from; the
//! program's name is what a user is told to run. A task's code is not in the hash: a law whose
//! gains changed under the same name flies, and the replay's digest check says it differs.

use crate::plan::Plan;
use flight::tasks::{Customisation, TaskSetError};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The program and the task set that flew a run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlownBy {
    /// The program's name: its executable's file name (`executive`, `user_controller`).
    pub program: String,
    /// The schedule's tasks, in table order.
    pub tasks: Vec<String>,
    pub position_law: String,
    pub attitude_law: String,
    pub mixer: String,
    /// The first 16 hex digits of the SHA-256 of the tasks' names and releases and the names of
    /// the laws and the mixer.
    pub task_set: String,
}

impl FlownBy {
    /// What this program flies for `plan` with `custom`'s changes.
    pub fn of(plan: &Plan, custom: &dyn Customisation) -> Result<Self, TaskSetError> {
        let table = plan.schedule(custom)?;
        let position_law = position_law_name(plan, custom).to_owned();
        let attitude_law = attitude_law_name(plan, custom).to_owned();
        let mixer = custom.mixer(&plan.flight).map_or_else(|| flight::cores::MixerLaw::name(&plan.flight.control.mixer), |m| m.name()).to_owned();
        let mut hash = Sha256::new();
        for t in table.tasks() {
            hash.update(format!("{} period {} offset {} deadline {} order {} budget {};", t.name, t.period_us, t.offset_us, t.deadline_us, t.order, t.budget_us));
        }
        hash.update(format!("position law {position_law}; attitude law {attitude_law}; mixer {mixer}"));
        Ok(Self { program: this_program(), tasks: table.tasks().iter().map(|t| t.name.to_owned()).collect(), position_law, attitude_law, mixer, task_set: hex::encode(&hash.finalize()[..8]) })
    }

    /// `Ok` where `self` (this program) flies the task set that flew `recorded`; otherwise what
    /// the user must run instead.
    pub fn can_fly(&self, recorded: &FlownBy) -> Result<(), String> {
        if self.task_set == recorded.task_set {
            return Ok(());
        }
        if self.program == recorded.program {
            return Err(format!(
                "the run was flown by another build of `{}` ({}), and this build flies {}: a task's or a law's name or release differs; run this command with the build that flew it",
                recorded.program,
                recorded.describe(),
                self.describe()
            ));
        }
        Err(format!(
            "the run was flown by `{}` ({}), and this program, `{}`, flies {}: run this command with `{}`",
            recorded.program,
            recorded.describe(),
            self.program,
            self.describe(),
            recorded.program
        ))
    }
}

impl FlownBy {
    /// Its tasks, laws and hash, for a line of text.
    pub fn describe(&self) -> String {
        format!("tasks {}, position law {}, attitude law {}, mixer {}, task set {}", self.tasks.join(", "), self.position_law, self.attitude_law, self.mixer, self.task_set)
    }
}

/// The position law a flight of `plan` with `custom` flies: the user's, or the plan's.
pub fn position_law_name(plan: &Plan, custom: &dyn Customisation) -> &'static str {
    custom.position_law(&plan.flight).map_or(plan.choices.controller.name(), |l| l.name())
}

/// The attitude law a flight of `plan` with `custom` flies: the user's, or the cascade PID.
pub fn attitude_law_name(plan: &Plan, custom: &dyn Customisation) -> &'static str {
    custom.attitude_law(&plan.flight).map_or_else(|| flight::cores::AttitudeLaw::name(&plan.flight.control.attitude), |l| l.name())
}

/// This program's name: its executable's file name.
pub fn this_program() -> String {
    std::env::current_exe().ok().and_then(|p| Some(p.file_name()?.to_str()?.to_owned())).unwrap_or_else(|| "executive".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use flight::tasks::BuiltIn;

    #[test]
    fn the_task_set_is_known_by_its_releases_and_law_and_a_mismatch_names_the_program() {
        let plan = Plan::new(Config::default()).unwrap();
        let built_in = FlownBy::of(&plan, &BuiltIn).unwrap();
        assert_eq!(built_in.tasks, ["position", "attitude"]);
        assert_eq!((built_in.position_law.as_str(), built_in.attitude_law.as_str()), ("ntsmc", "cascade-pid"));
        assert_eq!(FlownBy::of(&plan, &BuiltIn).unwrap(), built_in, "the same every time");
        assert!(built_in.can_fly(&built_in).is_ok());
        let mut smc = Config::default();
        smc.position.controller = crate::config::ControllerKind::Smc;
        let other = FlownBy { program: "user_controller".into(), ..FlownBy::of(&Plan::new(smc).unwrap(), &BuiltIn).unwrap() };
        assert_ne!(other.task_set, built_in.task_set, "another law, another task set");
        let why = built_in.can_fly(&other).unwrap_err();
        assert!(why.contains("flown by `user_controller`") && why.ends_with("run this command with `user_controller`"), "{why}");
        let rebuilt = FlownBy { program: built_in.program.clone(), ..other };
        assert!(built_in.can_fly(&rebuilt).unwrap_err().contains("another build of"), "the same program, another task set");
    }
}
