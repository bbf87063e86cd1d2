//! Opening the run's node and ports with the project's quality of service, and cleaning up after
//! participants that died.
//!
//! All processes of one user share one iceoryx2 root (`/tmp/quadexec-<uid>/iceoryx2/`) and
//! shared-memory prefix (`qx<uid>_`), and runs keep apart by service name (`quadexec/<run>/…`).
//! Sharing the root is what lets any process see, and clean up, the nodes a killed process left
//! behind; keeping it per user is what keeps a root run's files (mode 0750) from blocking a normal
//! user's run.

use crate::topic::Topic;
use iceoryx2::node::NodeView;
use iceoryx2::port::{listener::Listener, notifier::Notifier, publisher::Publisher, subscriber::Subscriber};
use iceoryx2::prelude::*;
use std::fmt::Debug;

/// A run's name: 1–40 characters of `[A-Za-z0-9_-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    pub fn new(name: &str) -> Result<Self, BusError> {
        let ok = !name.is_empty()
            && name.len() <= 40
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if ok {
            Ok(Self(name.to_owned()))
        } else {
            Err(BusError::BadRunId(name.to_owned()))
        }
    }

    /// A fresh name for this process: `run-<pid>-<nanoseconds>`.
    pub fn unique() -> Self {
        Self(format!("run-{}-{}", std::process::id(), realtime::time::now_ns() % 1_000_000_000))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Failures to open the bus or its ports.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("invalid run name `{0}`: use 1-40 characters of A-Z, a-z, 0-9, '_' and '-'")]
    BadRunId(String),
    #[error("iceoryx2: cannot {what}: {detail}")]
    Iceoryx { what: String, detail: String },
}

fn iox(what: impl Into<String>) -> impl FnOnce(&dyn Debug) -> BusError {
    let what = what.into();
    move |e| BusError::Iceoryx { what, detail: format!("{e:?}") }
}

/// The iceoryx2 configuration every process of the project uses (see the module header).
pub fn iceoryx_config() -> Config {
    // SAFETY: geteuid has no preconditions and cannot fail.
    #[allow(unsafe_code)]
    let uid = unsafe { libc::geteuid() };
    let mut c = Config::default();
    c.global.set_root_path(&Path::new(format!("/tmp/quadexec-{uid}/iceoryx2/").as_bytes()).expect("valid path"));
    c.global.prefix = FileName::new(format!("qx{uid}_").as_bytes()).expect("valid prefix");
    c
}

pub type Pub<T> = Publisher<ipc::Service, T, ()>;
pub type Sub<T> = Subscriber<ipc::Service, T, ()>;

/// One process's membership of a run: its node, through which it opens ports.
#[derive(Debug)]
pub struct Bus {
    node: Node<ipc::Service>,
    run: RunId,
}

impl Bus {
    /// Joins run `run` as `role` (the node is named `<run>/<role>`). Signal handling stays with
    /// the caller.
    pub fn new(run: &RunId, role: &str) -> Result<Self, BusError> {
        // iceoryx2's own log lines would go to stderr from inside the cycle: errors only.
        set_log_level(LogLevel::Error);
        let name = NodeName::new(&format!("{run}/{role}")).map_err(|e| iox("name the node")(&e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&iceoryx_config())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| iox("create the node")(&e))?;
        Ok(Self { node, run: run.clone() })
    }

    pub fn run(&self) -> &RunId {
        &self.run
    }

    fn service<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>, BusError> {
        let name = topic.service_name(self.run.as_str());
        let service_name = ServiceName::new(&name).map_err(|e| iox(format!("name service {name}"))(&e))?;
        self.node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .subscriber_max_buffer_size(topic.queue_depth())
            .history_size(topic.history())
            .enable_safe_overflow(true)
            .max_publishers(4)
            .max_subscribers(topic.max_subscribers())
            .max_nodes(8)
            .open_or_create()
            .map_err(|e| iox(format!("open service {name}"))(&e))
    }

    /// Subscribers connected to `topic` now.
    pub fn subscribers_of<T: Debug + Copy + ZeroCopySend + 'static>(&self, topic: Topic) -> Result<usize, BusError> {
        Ok(self.service::<T>(topic)?.dynamic_config().number_of_subscribers())
    }

    pub fn publisher<T: Debug + Copy + ZeroCopySend + 'static>(&self, topic: Topic) -> Result<Pub<T>, BusError> {
        self.service::<T>(topic)?
            .publisher_builder()
            .max_loaned_samples(2)
            .create()
            .map_err(|e| iox(format!("publish on {}", topic.suffix()))(&e))
    }

    pub fn subscriber<T: Debug + Copy + ZeroCopySend + 'static>(&self, topic: Topic) -> Result<Sub<T>, BusError> {
        self.service::<T>(topic)?
            .subscriber_builder()
            .buffer_size(topic.queue_depth())
            .create()
            .map_err(|e| iox(format!("subscribe to {}", topic.suffix()))(&e))
    }

    fn event(&self, topic: Topic) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, BusError> {
        let name = topic.service_name(self.run.as_str());
        let service_name = ServiceName::new(&name).map_err(|e| iox(format!("name service {name}"))(&e))?;
        self.node
            .service_builder(&service_name)
            .event()
            .open_or_create()
            .map_err(|e| iox(format!("open event {name}"))(&e))
    }

    pub fn notifier(&self, topic: Topic) -> Result<Notifier<ipc::Service>, BusError> {
        self.event(topic)?.notifier_builder().create().map_err(|e| iox(format!("notify on {}", topic.suffix()))(&e))
    }

    pub fn listener(&self, topic: Topic) -> Result<Listener<ipc::Service>, BusError> {
        self.event(topic)?.listener_builder().create().map_err(|e| iox(format!("listen on {}", topic.suffix()))(&e))
    }

    /// Process ids of the live nodes of `run` named `<run>/<role>`.
    pub fn live_nodes(run: &RunId, role: &str) -> Vec<u32> {
        let name = format!("{run}/{role}");
        let mut pids = Vec::new();
        let _ = Node::<ipc::Service>::list(&iceoryx_config(), |state| {
            if let NodeState::Alive(view) = state
                && let Some(d) = view.details()
                && d.name().as_str() == name
            {
                pids.push(d.process_id().value() as u32);
            }
            CallbackProgression::Continue
        });
        pids
    }

    /// Roles and process ids of every live node of `run`.
    pub fn live_nodes_of_run(run: &RunId) -> Vec<(String, u32)> {
        let prefix = format!("{run}/");
        let mut nodes = Vec::new();
        let _ = Node::<ipc::Service>::list(&iceoryx_config(), |state| {
            if let NodeState::Alive(view) = state
                && let Some(d) = view.details()
                && let Some(role) = d.name().as_str().strip_prefix(&prefix)
            {
                nodes.push((role.to_owned(), d.process_id().value() as u32));
            }
            CallbackProgression::Continue
        });
        nodes
    }

    /// The names of the dead nodes of every run of this user (killed processes leave their
    /// iceoryx2 resources behind); with `remove`, their resources are removed.
    pub fn dead_nodes(remove: bool) -> Vec<String> {
        let mut dead = Vec::new();
        let _ = Node::<ipc::Service>::list(&iceoryx_config(), |state| {
            if let NodeState::Dead(view) = state {
                dead.push(view.details().as_ref().map_or_else(|| format!("{:?}", view.id()), |d| d.name().as_str().to_owned()));
                if remove {
                    let _ = view.try_remove_stale_resources();
                }
            }
            CallbackProgression::Continue
        });
        dead
    }

    /// Removes the resources of every dead node (of any run), and returns the names of those that
    /// belonged to this run.
    pub fn clean_up_dead_nodes(&self) -> Vec<String> {
        let prefix = format!("{}/", self.run);
        Self::dead_nodes(true).into_iter().filter_map(|name| name.strip_prefix(&prefix).map(str::to_owned)).collect()
    }
}

/// Receives everything queued on `sub` and returns the newest sample, if any.
#[inline]
pub fn latest<T: Debug + Copy + ZeroCopySend>(sub: &Sub<T>) -> Option<T> {
    let mut newest = None;
    while let Ok(Some(sample)) = sub.receive() {
        newest = Some(*sample);
    }
    newest
}

/// Sends a copy of `value` to every subscriber. A failed send (no memory left, peer gone) is
/// reported as false, not as an error: the cycle carries on and counts it.
#[inline]
pub fn send<T: Debug + Copy + ZeroCopySend>(publisher: &Pub<T>, value: T) -> bool {
    publisher.send_copy(value).is_ok()
}

/// Connects `port` to every counterpart that exists now (mapping their shared memory), which
/// its first send or receive would otherwise do, mid-cycle: measured at about 0.3 ms for the
/// first frame of a run. Call it once every participant has joined, before the cycle.
pub fn connect(port: &impl iceoryx2::port::update_connections::UpdateConnections) {
    let _ = port.update_connections();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{ControlMsg, PlantStateMsg};

    #[test]
    fn run_ids_are_checked() {
        assert!(RunId::new("bench_1-a").is_ok());
        for bad in ["", "a/b", "with space", &"x".repeat(41)] {
            assert!(RunId::new(bad).is_err(), "{bad:?}");
        }
        assert_ne!(RunId::unique(), RunId::new("run").unwrap());
    }

    #[test]
    fn a_sample_crosses_between_two_nodes_of_one_run_and_not_to_another_run() {
        let run = RunId::new(&format!("bus-test-{}", std::process::id())).unwrap();
        let other = RunId::new(&format!("bus-other-{}", std::process::id())).unwrap();
        let a = Bus::new(&run, "a").unwrap();
        let b = Bus::new(&run, "b").unwrap();
        let c = Bus::new(&other, "c").unwrap();
        let sub = b.subscriber::<PlantStateMsg>(Topic::PlantState).unwrap();
        let foreign = c.subscriber::<PlantStateMsg>(Topic::PlantState).unwrap();
        let publisher = a.publisher::<PlantStateMsg>(Topic::PlantState).unwrap();
        for cycle in 0..3 {
            assert!(send(&publisher, PlantStateMsg { cycle, ..Default::default() }));
        }
        assert_eq!(latest(&sub).map(|s| s.cycle), Some(2));
        assert_eq!(latest(&sub), None);
        assert_eq!(latest(&foreign), None);
    }

    #[test]
    fn overflow_drops_the_oldest_and_never_blocks() {
        let run = RunId::new(&format!("bus-overflow-{}", std::process::id())).unwrap();
        let bus = Bus::new(&run, "x").unwrap();
        let sub = bus.subscriber::<ControlMsg>(Topic::Control).unwrap();
        let publisher = bus.publisher::<ControlMsg>(Topic::Control).unwrap();
        for cycle in 0..100 {
            assert!(send(&publisher, ControlMsg::tick(cycle)));
        }
        let mut got = Vec::new();
        while let Ok(Some(s)) = sub.receive() {
            got.push(s.cycle);
        }
        let depth = Topic::Control.queue_depth() as u64;
        assert_eq!(got, (100 - depth..100).collect::<Vec<_>>());
    }
}
