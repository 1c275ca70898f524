//! A bounded, blocking frame queue shared by a receiving endpoint and whoever feeds it
//! (the in-memory hub, zenoh's callback threads). Never blocks the producer: when full it
//! drops the oldest frame and counts it.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use crate::transport::{POLLED_EVERY, ReceivedFrame, TransportStats};

#[derive(Debug)]
struct InboxState {
    frames: VecDeque<ReceivedFrame>,
    /// A frame that ends a reader's wait (not a polled subscription's) is queued.
    waking: bool,
    /// When the oldest queued polled frame arrived: it is due [`POLLED_EVERY`] later.
    quiet_since: Option<Instant>,
    /// Until when the reader waits, while it does.
    waiting_until: Option<Instant>,
    overflowed: u64,
    unattributed: u64,
}

/// Whether a queued frame ends a reader's wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Wake {
    /// It does (an ordinary subscription).
    Reader,
    /// It does not: it goes with the next frame that does, the reader's timeout, or
    /// [`POLLED_EVERY`] after it arrived, whichever comes first.
    No,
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
            state: Mutex::new(InboxState {
                frames: VecDeque::new(),
                waking: false,
                quiet_since: None,
                waiting_until: None,
                overflowed: 0,
                unattributed: 0,
            }),
            ready: Condvar::new(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, InboxState> {
        // A panic while holding the lock leaves a consistent queue (push/pop are atomic
        // with respect to it), so keep going with the inner value.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Appends a frame, dropping the oldest when full; never blocks on the reader. With
    /// [`Wake::Reader`] it wakes a waiting reader; with [`Wake::No`] (a polled subscription)
    /// a waiting reader takes it with the next frame that wakes it, at its timeout, or
    /// [`POLLED_EVERY`] after the oldest polled frame queued, whichever is first: only
    /// a reader that would sleep past that is woken, to shorten its wait.
    // The monotonic clock times a polled frame's due look; it synchronises nothing.
    #[allow(clippy::disallowed_methods)]
    pub(crate) fn push(&self, frame: ReceivedFrame, wake: Wake) {
        let mut st = self.lock();
        let mut notify = wake == Wake::Reader;
        if wake == Wake::No && st.quiet_since.is_none() {
            let now = Instant::now();
            st.quiet_since = Some(now);
            notify = st.waiting_until.is_some_and(|until| until > now + POLLED_EVERY);
        }
        if st.frames.len() >= self.capacity {
            st.frames.pop_front();
            st.overflowed += 1;
        }
        st.frames.push_back(frame);
        st.waking |= wake == Wake::Reader;
        drop(st);
        if notify {
            self.ready.notify_one();
        }
    }

    /// Counts a frame dropped before the queue for naming no publisher.
    pub(crate) fn count_unattributed(&self) {
        self.lock().unattributed += 1;
    }

    /// Waits up to `timeout` for a frame that wakes the reader, then moves every queued
    /// frame to `out` (at the timeout, those that do not wake it).
    // Runtime module: a blocking wait with a deadline needs the monotonic clock.
    #[allow(clippy::disallowed_methods)]
    pub(crate) fn wait_drain(&self, timeout: Duration, out: &mut Vec<ReceivedFrame>) -> usize {
        let deadline = Instant::now().checked_add(timeout);
        let mut st = self.lock();
        while !st.waking {
            let now = Instant::now();
            let due = st.quiet_since.map(|at| at + POLLED_EVERY);
            let until = match (deadline, due) {
                (Some(d), Some(p)) => Some(d.min(p)),
                (d, p) => d.or(p),
            };
            let left = match until {
                Some(u) if u > now => u - now,
                Some(_) => break,
                // A timeout too large to represent: wait in long slices.
                None => Duration::from_secs(3600),
            };
            st.waiting_until = Some(now + left);
            st = self.ready.wait_timeout(st, left).unwrap_or_else(PoisonError::into_inner).0;
        }
        st.waiting_until = None;
        let n = st.frames.len();
        out.extend(st.frames.drain(..));
        st.waking = false;
        st.quiet_since = None;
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

#[cfg(test)]
// Waiting on a condition with a deadline needs the clock.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;
    use bus_schema::topic::{SwarmName, Topic, TopicKind};
    use std::sync::Arc;

    fn frame(source: u64) -> ReceivedFrame {
        let swarm = SwarmName::new("inbox").unwrap();
        ReceivedFrame { topic: Topic::new(&swarm, TopicKind::Sensor { sensor_id: 0 }), payload: vec![1], source }
    }

    /// Waits (with a deadline) until a reader is blocked in `wait_drain`.
    fn until_waiting(inbox: &Inbox) {
        let deadline = Instant::now() + Duration::from_secs(30);
        while inbox.lock().waiting_until.is_none() {
            assert!(Instant::now() < deadline, "the reader never waited");
            std::thread::yield_now();
        }
    }

    #[test]
    fn a_polled_frame_comes_with_the_next_frame_that_wakes_the_reader() {
        let inbox = Inbox::new(8);
        inbox.push(frame(1), Wake::No);
        inbox.push(frame(2), Wake::Reader);
        let mut out = Vec::new();
        assert_eq!(inbox.wait_drain(Duration::from_secs(30), &mut out), 2);
        assert_eq!(out.iter().map(|f| f.source).collect::<Vec<_>>(), vec![1, 2]);
    }

    #[test]
    fn a_reader_waiting_long_takes_a_polled_frame_when_it_is_due_not_at_its_timeout() {
        // Before polled frames had a due time, a reader blocked for an hour would have
        // held a reading until the hour was up.
        let inbox = Arc::new(Inbox::new(8));
        let reader = {
            let inbox = Arc::clone(&inbox);
            std::thread::spawn(move || {
                let mut out = Vec::new();
                let start = Instant::now();
                let n = inbox.wait_drain(Duration::from_secs(3600), &mut out);
                (n, start.elapsed())
            })
        };
        until_waiting(&inbox);
        inbox.push(frame(7), Wake::No);
        let (n, waited) = reader.join().unwrap();
        assert_eq!(n, 1);
        assert!(waited < Duration::from_secs(3600), "taken at the timeout, not when due");
    }

    #[test]
    fn a_receive_that_times_out_takes_the_polled_frames() {
        let inbox = Inbox::new(8);
        inbox.push(frame(3), Wake::No);
        let mut out = Vec::new();
        assert_eq!(inbox.wait_drain(Duration::ZERO, &mut out), 1);
        assert_eq!(inbox.wait_drain(Duration::ZERO, &mut out), 0, "drained once");
    }
}
