//! A fixed-capacity delay line: values go in stamped with the tick at which they become
//! available and come out, oldest first, once that tick has come. It is the position sensor's
//! latency queue, and a const-size array, so holding samples in flight never allocates; a full
//! line hands the value back ([`Full`]) instead of dropping one silently.

/// The value a full [`DelayLine`] could not take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Full<T>(pub T);

/// Up to `N` values in flight, released in the order they went in.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayLine<T: Copy, const N: usize> {
    slots: [Option<(u64, T)>; N],
    head: usize,
    len: usize,
}

impl<T: Copy, const N: usize> Default for DelayLine<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy, const N: usize> DelayLine<T, N> {
    /// How many values the line holds at most.
    pub const CAPACITY: usize = N;

    pub fn new() -> Self {
        Self { slots: [None; N], head: 0, len: 0 }
    }

    /// Queues `value`, to be released at tick `release` or later. Release ticks must not decrease
    /// from one push to the next (a constant latency gives that).
    pub fn push(&mut self, release: u64, value: T) -> Result<(), Full<T>> {
        if self.len == N {
            return Err(Full(value));
        }
        debug_assert!(self.newest_release().is_none_or(|r| r <= release), "release ticks must not decrease");
        self.slots[(self.head + self.len) % N] = Some((release, value));
        self.len += 1;
        Ok(())
    }

    /// The oldest value whose release tick is `now` or earlier, taken out of the line.
    pub fn pop_due(&mut self, now: u64) -> Option<T> {
        match self.slots[self.head] {
            Some((release, value)) if self.len > 0 && release <= now => {
                self.slots[self.head] = None;
                self.head = (self.head + 1) % N;
                self.len -= 1;
                Some(value)
            }
            _ => None,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn newest_release(&self) -> Option<u64> {
        (self.len > 0).then(|| self.slots[(self.head + self.len - 1) % N].map_or(0, |(r, _)| r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn values_come_out_at_their_tick_oldest_first() {
        let mut sut: DelayLine<u32, 4> = DelayLine::new();
        sut.push(3, 30).unwrap();
        sut.push(3, 31).unwrap();
        sut.push(5, 50).unwrap();
        assert_eq!(sut.pop_due(2), None);
        assert_eq!(sut.pop_due(3), Some(30));
        assert_eq!(sut.pop_due(3), Some(31));
        assert_eq!(sut.pop_due(4), None);
        assert_eq!(sut.pop_due(9), Some(50));
        assert!(sut.is_empty());
    }

    #[test]
    fn a_full_line_hands_the_value_back() {
        let mut sut: DelayLine<u32, 2> = DelayLine::new();
        sut.push(1, 1).unwrap();
        sut.push(2, 2).unwrap();
        assert_eq!(sut.push(3, 3), Err(Full(3)));
        assert_eq!(sut.pop_due(1), Some(1));
        sut.push(3, 3).unwrap();
        assert_eq!(sut.len(), 2);
    }

    proptest! {
        /// A constant delay through a line that wraps many times: every value out exactly once,
        /// in order, exactly `delay` ticks after it went in.
        #[test]
        fn a_constant_delay_is_exact_across_wraps(delay in 0u64..7, every in 1u64..4) {
            let mut sut: DelayLine<u64, 8> = DelayLine::new();
            let mut expected = 0u64;
            for now in 0..500u64 {
                if now % every == 0 {
                    sut.push(now + delay, now).unwrap();
                }
                if let Some(v) = sut.pop_due(now) {
                    prop_assert_eq!(v, expected);
                    prop_assert_eq!(now, v + delay);
                    expected += every;
                }
            }
        }
    }
}
