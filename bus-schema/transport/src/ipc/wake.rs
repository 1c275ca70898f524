//! The wake-up rules of the iceoryx2 backend: which event service and event id a topic
//! wakes its hearers with, how a listener is read without losing a notification, the
//! `ppoll` a receive sleeps in and the yield before it (see the module docs of `ipc`).

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use crate::transport::TransportError;
use bus_schema::topic::{Speakers, Topic, TopicKind};

use super::io_err;

/// One topic family's event service: the notifier this process wakes it with (when it
/// publishes a topic of the family) and the listener it wakes on (when it subscribes).
pub(super) struct WakeFamily {
    pub(super) name: String,
    pub(super) notifier: Option<Notifier<ipc::Service>>,
    pub(super) listener: Option<Listener<ipc::Service>>,
}

/// The family event service of `topic`: its parent path (`cvt/lab/robot/7` ->
/// `cvt/lab/robot`). Every publisher notifies it; an endpoint that hears most of a
/// family (an observer, an agent without a communication range) listens to it: one
/// socket for every robot.
#[must_use]
pub fn wake_family(topic: &Topic) -> &str {
    let name = topic.as_str();
    name.rsplit_once('/').map_or(name, |(parent, _)| parent)
}

/// The topic's own event service, for the topics an endpoint may hear only a few of: a
/// robot's (`cvt/lab/robot/7`) and a tile's (`cvt/lab/tile/1/2`). Their publishers
/// notify it too; an endpoint with [`IpcConfig::wake_per_topic`](super::IpcConfig::wake_per_topic) listens to it, so it
/// is woken only by the robots and tiles it hears.
#[must_use]
pub fn own_wake(topic: &Topic) -> Option<&str> {
    matches!(topic.kind(), Some(TopicKind::Robot { .. } | TopicKind::Tile { .. })).then_some(topic.as_str())
}

/// Whether `topic` has one speaker (a robot's, a sensor's, the light's, see
/// `Topic::speakers`): its service allows exactly one publisher, the owner's port, so no
/// other process on the host can speak on it while the owner lives (a restarted owner
/// gets the port back: its advertise removes the dead node holding it). It also keeps
/// a subscriber's look at a topic short: every receive walks all publisher slots.
#[must_use]
pub fn owned_by_one(topic: &Topic) -> bool {
    topic.speakers() == Speakers::One
}

/// The event id `topic` is notified with in its family, in `0..=max`: the last path
/// segment when it is a number (robot and sensor ids, so ids below `max + 1` never share
/// one), else an FNV-1a hash of the name. Two topics on one id only cost the listener a
/// look at both.
#[must_use]
pub fn wake_event_id(topic: &Topic, max: usize) -> usize {
    let name = topic.as_str();
    let modulus = max as u64 + 1;
    let last = name.rsplit_once('/').map_or(name, |(_, last)| last);
    let v = last.parse::<u64>().unwrap_or_else(|_| {
        name.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
    });
    // `v % modulus <= max`, which is a usize.
    (v % modulus) as usize
}

/// Reads every notification off `listener`, calling `fired` with each event id, until a
/// `try_wait` finds none.
///
/// One `try_wait` is not enough. iceoryx2 0.10's listener resets its "notified" flag,
/// then empties the socket, then drains the id bits; a notifier that sets its bit and the
/// flag between the first two steps has its datagram swallowed, and every later notifier
/// sees the flag set and sends no datagram, so the socket stays silent while ids pile up:
/// the process goes deaf to that family (seen: an agent of a 32-robot swarm heard no pose
/// for two seconds and dropped every peer). The bit of such a notifier is drained in the
/// same call, so a call that drains nothing proves no notifier slipped in, and the next
/// notification comes with a datagram.
pub(super) fn take_notifications(
    listener: &Listener<ipc::Service>,
    mut fired: impl FnMut(usize),
) -> Result<(), TransportError> {
    while listener.try_wait(|a| fired(a.id.as_value())).map_err(|e| io_err("receive", e))? > 0 {}
    Ok(())
}

/// Gives up the CPU to the processes runnable on it (`sched_yield(2)`); returns at once
/// when there are none.
pub(super) fn yield_cpu() {
    // SAFETY: sched_yield takes no arguments and touches no memory of this process.
    let rc = unsafe { libc::sched_yield() };
    // It fails on no Linux; a failed yield only means the next look comes sooner.
    debug_assert_eq!(rc, 0);
}

/// Blocks in `ppoll(2)` on the `listeners`' sockets until one is readable or `timeout`
/// passes (a zero `timeout` only looks), and marks in `ready` which ones are, in the
/// order given. (An iceoryx2 WaitSet does the same with epoll, but its guards borrow the
/// listeners, so it would have to be rebuilt on every call: one `ppoll` is cheaper.)
pub(super) fn wait_for_events<'a>(
    listeners: impl Iterator<Item = &'a Listener<ipc::Service>>,
    timeout: Duration,
    ready: &mut Vec<bool>,
) -> Result<(), TransportError> {
    let mut fds: Vec<libc::pollfd> = listeners
        .map(|listener| libc::pollfd {
            // SAFETY: the descriptor is only used by the `ppoll` below, while its owner
            // `listener` is alive and borrowed; it is never stored or closed.
            fd: unsafe { listener.file_descriptor().native_handle() },
            events: libc::POLLIN,
            revents: 0,
        })
        .collect();
    let ts = libc::timespec {
        tv_sec: libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX),
        tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
    };
    // SAFETY: `fds` points to `fds.len()` initialised pollfd entries, `ts` is a valid
    // timespec, and a null signal mask keeps the current one.
    let rc = unsafe { libc::ppoll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, &ts, std::ptr::null()) };
    ready.clear();
    if rc < 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(io_err("receive", e));
        }
        ready.resize(fds.len(), false);
        return Ok(());
    }
    ready.extend(fds.iter().map(|f| f.revents != 0));
    Ok(())
}
