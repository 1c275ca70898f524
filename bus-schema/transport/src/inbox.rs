//! A bounded, blocking frame queue shared by a receiving endpoint and whoever feeds it
//! (the in-memory hub, zenoh's callback threads). Never blocks the producer: when full it
//! drops the oldest frame and counts it.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use crate::transport::{ReceivedFrame, TransportStats};

#[derive(Debug)]
struct InboxState {
    frames: VecDeque<ReceivedFrame>,
    overflowed: u64,
    unattributed: u64,
}

/// Bounded queue with a condition variable.
#[derive(Debug)]
pub(crate) struct Inbox {
    capacity: usize,
    state: Mutex<InboxState>,
    ready: Condvar,
}

impl Inbox {
    /// A queue holding at most `capacity` frames (at least 1).
    pub(crate) fn new(capacity: usize) -> Self {
        Inbox {
            capacity: capacity.max(1),
            state: Mutex::new(InboxState { frames: VecDeque::new(), overflowed: 0, unattributed: 0 }),
            ready: Condvar::new(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, InboxState> {
        // A panic while holding the lock leaves a consistent queue (push/pop are atomic
        // with respect to it), so keep going with the inner value.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Appends a frame, dropping the oldest when full. Never blocks on the reader.
    pub(crate) fn push(&self, frame: ReceivedFrame) {
        let mut st = self.lock();
        if st.frames.len() >= self.capacity {
            st.frames.pop_front();
            st.overflowed += 1;
        }
        st.frames.push_back(frame);
        drop(st);
        self.ready.notify_one();
    }

    /// Counts a frame dropped before the queue for naming no publisher.
    pub(crate) fn count_unattributed(&self) {
        self.lock().unattributed += 1;
    }

    /// Waits up to `timeout` for a frame, then moves every queued frame to `out`.
    // Runtime module: a blocking wait with a deadline needs the monotonic clock.
    #[allow(clippy::disallowed_methods)]
    pub(crate) fn wait_drain(&self, timeout: Duration, out: &mut Vec<ReceivedFrame>) -> usize {
        let deadline = Instant::now().checked_add(timeout);
        let mut st = self.lock();
        while st.frames.is_empty() {
            let now = Instant::now();
            let left = match deadline {
                Some(d) if d > now => d - now,
                Some(_) => return 0,
                // A timeout too large to represent: wait in long slices.
                None => Duration::from_secs(3600),
            };
            st = self.ready.wait_timeout(st, left).unwrap_or_else(PoisonError::into_inner).0;
        }
        let n = st.frames.len();
        out.extend(st.frames.drain(..));
        n
    }

    /// The `Transport::receive` of a backend built on an inbox: [`Inbox::wait_drain`],
    /// counted in `stats`.
    pub(crate) fn receive(&self, timeout: Duration, out: &mut Vec<ReceivedFrame>, stats: &mut TransportStats) -> usize {
        let before = out.len();
        let n = self.wait_drain(timeout, out);
        stats.count_received(&out[before..]);
        n
    }

    /// `stats` with this inbox's overflow and unattributed counts.
    pub(crate) fn stats(&self, stats: TransportStats) -> TransportStats {
        let st = self.lock();
        TransportStats { frames_overflowed: st.overflowed, frames_unattributed: st.unattributed, ..stats }
    }
}
