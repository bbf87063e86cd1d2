//! The executive's one subscription to the plant's state.
//!
//! The clock (sensor and lockstep release wait for state k), both tasks (each flies the newest
//! state) and the monitor (which records every state) all read the plant's state. One subscriber
//! drained into a ring serves them all: the plant delivers each state once instead of once per
//! reader, and the executive receives it once. In lockstep, where a tick is a few microseconds,
//! the three extra subscribers cost about a fifth of the run's time.
//!
//! The ring holds the states the monitor has not recorded yet, as deep as the subscriber's
//! queue; it is allocated once, before the cycle. The inbox is shared between the clock and the
//! tasks on the dispatcher thread (`Rc<RefCell>`: no lock).

use bus::msg::PlantStateMsg;
use bus::port::Sub;
use bus::topic::Topic;
use std::cell::RefCell;
use std::rc::Rc;

#[derive(Debug)]
struct Inbox {
    sub: Sub<PlantStateMsg>,
    /// States not yet taken by the monitor, oldest at `head`.
    ring: Box<[PlantStateMsg]>,
    head: usize,
    len: usize,
    newest: Option<PlantStateMsg>,
    /// States received so far, and those the ring dropped unrecorded (it was full).
    received: u64,
    overflowed: u64,
}

impl Inbox {
    #[inline]
    fn poll(&mut self) {
        while let Ok(Some(sample)) = self.sub.receive() {
            let m = *sample;
            if self.len == self.ring.len() {
                self.head = (self.head + 1) % self.ring.len();
                self.len -= 1;
                self.overflowed += 1;
            }
            let slot = (self.head + self.len) % self.ring.len();
            self.ring[slot] = m;
            self.len += 1;
            self.newest = Some(m);
            self.received += 1;
        }
    }
}

/// A reader's place in the inbox: how many states it had seen when it last looked.
#[derive(Debug, Clone, Copy, Default)]
pub struct Seen(u64);

/// The shared inbox (cheap to clone: every clone reads the same subscriber).
#[derive(Debug, Clone)]
pub struct StateInbox(Rc<RefCell<Inbox>>);

impl StateInbox {
    pub fn new(sub: Sub<PlantStateMsg>) -> Self {
        let depth = Topic::PlantState.queue_depth();
        let ring = vec![PlantStateMsg::default(); depth].into_boxed_slice();
        Self(Rc::new(RefCell::new(Inbox { sub, ring, head: 0, len: 0, newest: None, received: 0, overflowed: 0 })))
    }

    pub fn subscriber_connect(&self) {
        bus::port::connect(&self.0.borrow().sub);
    }

    /// The newest state, if one came since `seen` (which is moved up to now).
    #[inline]
    pub fn newest_since(&self, seen: &mut Seen) -> Option<PlantStateMsg> {
        let mut inbox = self.0.borrow_mut();
        inbox.poll();
        if inbox.received == seen.0 {
            return None;
        }
        seen.0 = inbox.received;
        inbox.newest
    }

    /// The first state of cycle `cycle` or later that has come, looking at those the monitor
    /// has not taken yet and then at the newest: the state that releases frame `cycle`.
    #[inline]
    pub fn arrived(&self, cycle: u64) -> Option<PlantStateMsg> {
        let mut inbox = self.0.borrow_mut();
        inbox.poll();
        let n = inbox.ring.len();
        (0..inbox.len).map(|i| inbox.ring[(inbox.head + i) % n]).find(|s| s.cycle >= cycle).or(inbox.newest.filter(|s| s.cycle >= cycle))
    }

    /// The oldest state the monitor has not taken yet, taken.
    #[inline]
    pub fn take_unread(&self) -> Option<PlantStateMsg> {
        let mut inbox = self.0.borrow_mut();
        inbox.poll();
        if inbox.len == 0 {
            return None;
        }
        let m = inbox.ring[inbox.head];
        inbox.head = (inbox.head + 1) % inbox.ring.len();
        inbox.len -= 1;
        Some(m)
    }

    /// States dropped before the monitor recorded them (the ring was full: the dispatcher
    /// stalled for longer than the subscriber's queue lasts).
    pub fn overflowed(&self) -> u64 {
        self.0.borrow().overflowed
    }
}
