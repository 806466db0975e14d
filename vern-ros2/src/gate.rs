//! The one way a command leaves the node: a gate that sends zero on every way out.
//!
//! The control loop sends each cycle's command through a [`CommandGate`]. Once the gate is
//! closed (the loop ended, Ctrl-C, SIGTERM, a panic anywhere, the node dropped) it sends only
//! zero. A [`Watchdog`] thread sends zero while the loop has sent nothing for its limit, so a
//! loop stuck in a long cycle or a blocked call stops the robot too. Nothing here can stop a
//! process that is killed outright (SIGKILL, power): a base-side command timeout is the last
//! guard, and the node's documentation asks for one.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, TryLockError, Weak};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use vern_nav::vern_core::Twist2;

/// Where commands go: the `/cmd_vel` writer, or a recorder in tests.
pub trait CommandSink: Send {
    /// Sends one command.
    ///
    /// # Errors
    /// Why it could not be sent, in words (a reliable reader too slow to take it, say).
    fn send(&mut self, command: Twist2) -> Result<(), String>;
}

impl CommandSink for ros2_client::Publisher<crate::msg::Twist> {
    fn send(&mut self, command: Twist2) -> Result<(), String> {
        self.publish(crate::convert::twist(command))
            .map_err(|e| e.to_string())
    }
}

/// The gate every command passes: open, it sends the command given; closed, only zero.
pub struct CommandGate {
    sink: Mutex<Box<dyn CommandSink>>,
    closed: AtomicBool,
    started: Instant,
    /// When the loop last sent, ns after `started`.
    loop_sent: AtomicU64,
    watchdog_zeros: AtomicUsize,
    failures: AtomicUsize,
}

impl core::fmt::Debug for CommandGate {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CommandGate")
            .field("closed", &self.is_closed())
            .field("watchdog_zeros", &self.watchdog_zeros())
            .field("failures", &self.failures())
            .finish_non_exhaustive()
    }
}

impl CommandGate {
    /// An open gate to `sink`.
    pub fn new(sink: Box<dyn CommandSink>) -> Arc<Self> {
        Arc::new(Self {
            sink: Mutex::new(sink),
            closed: AtomicBool::new(false),
            started: Instant::now(),
            loop_sent: AtomicU64::new(0),
            watchdog_zeros: AtomicUsize::new(0),
            failures: AtomicUsize::new(0),
        })
    }

    /// The sink, even if a thread panicked while holding it: a command must still go out.
    fn sink(&self) -> MutexGuard<'_, Box<dyn CommandSink>> {
        self.sink.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn deliver(&self, sink: &mut dyn CommandSink, command: Twist2) -> Result<(), String> {
        let command = if self.is_closed() {
            Twist2::ZERO
        } else {
            command
        };
        sink.send(command).inspect_err(|_| {
            self.failures.fetch_add(1, Ordering::Relaxed);
        })
    }

    /// The control loop's command for this cycle (zero once the gate is closed). The loop is
    /// alive while it sends, whether or not the send succeeds.
    ///
    /// # Errors
    /// The sink's, when the command could not be sent: the caller logs it and sends again
    /// next cycle.
    pub fn send(&self, command: Twist2) -> Result<(), String> {
        let ns = u64::try_from(self.started.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.loop_sent.store(ns, Ordering::Relaxed);
        self.deliver(self.sink().as_mut(), command)
    }

    /// Closes the gate and sends zero: from now on every command sent is zero.
    ///
    /// # Errors
    /// The sink's, when the zero could not be sent.
    pub fn close(&self) -> Result<(), String> {
        self.closed.store(true, Ordering::SeqCst);
        self.deliver(self.sink().as_mut(), Twist2::ZERO)
    }

    /// [`CommandGate::close`] from a panic hook: the panicking thread may hold the sink, so
    /// it is only tried for a moment (the node's drop guards send zero again as it unwinds).
    fn close_from_panic(&self) {
        self.closed.store(true, Ordering::SeqCst);
        for _ in 0..20 {
            match self.sink.try_lock() {
                Ok(mut sink) => {
                    let _ = self.deliver(sink.as_mut(), Twist2::ZERO);
                    return;
                }
                Err(TryLockError::Poisoned(p)) => {
                    let _ = self.deliver(p.into_inner().as_mut(), Twist2::ZERO);
                    return;
                }
                Err(TryLockError::WouldBlock) => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    }

    /// Closed: only zero goes out.
    pub fn is_closed(&self) -> bool {
        self.closed.load(Ordering::SeqCst)
    }

    /// How long since the control loop last sent.
    pub fn since_loop_sent(&self) -> Duration {
        let ns = self.loop_sent.load(Ordering::Relaxed);
        self.started
            .elapsed()
            .saturating_sub(Duration::from_nanos(ns))
    }

    /// Zeros the watchdog sent.
    pub fn watchdog_zeros(&self) -> usize {
        self.watchdog_zeros.load(Ordering::Relaxed)
    }

    /// Sends that failed.
    pub fn failures(&self) -> usize {
        self.failures.load(Ordering::Relaxed)
    }
}

/// Closes a gate when dropped: on every way out of a scope, a panic's unwinding included.
#[derive(Debug)]
pub struct CloseOnDrop(pub Arc<CommandGate>);

impl Drop for CloseOnDrop {
    fn drop(&mut self) {
        let _ = self.0.close();
    }
}

/// A thread that sends zero through a gate while its control loop has sent nothing for a
/// limit, once a period until the loop sends again. It ends when dropped or the gate
/// closes.
#[derive(Debug)]
pub struct Watchdog {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl Watchdog {
    /// Watches `gate`: zero once the loop has been silent for `limit`, and every `period`
    /// while it stays silent.
    ///
    /// # Errors
    /// The operating system's, when the thread cannot be started.
    pub fn spawn(
        gate: Arc<CommandGate>,
        limit: Duration,
        period: Duration,
    ) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let nap = (period / 4).max(Duration::from_millis(1));
        let handle = std::thread::Builder::new()
            .name("vern-watchdog".into())
            .spawn(move || {
                let mut last_zero: Option<Instant> = None;
                while !flag.load(Ordering::Relaxed) && !gate.is_closed() {
                    std::thread::sleep(nap);
                    if gate.since_loop_sent() < limit {
                        last_zero = None;
                        continue;
                    }
                    if last_zero.is_none_or(|t| t.elapsed() >= period) {
                        let _ = gate.deliver(gate.sink().as_mut(), Twist2::ZERO);
                        gate.watchdog_zeros.fetch_add(1, Ordering::Relaxed);
                        last_zero = Some(Instant::now());
                    }
                }
            })?;
        Ok(Self {
            stop,
            handle: Some(handle),
        })
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Adds a panic hook that closes `gate` (sends zero) before the hook that was there runs:
/// a panic in any thread stops the robot, also in a build that aborts on panic. The hook
/// holds the gate weakly and does nothing once it is gone.
pub fn close_on_panic(gate: &Arc<CommandGate>) {
    let weak: Weak<CommandGate> = Arc::downgrade(gate);
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if let Some(gate) = weak.upgrade() {
            gate.close_from_panic();
        }
        previous(info);
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records what it is sent; fails while `fail` is set.
    #[derive(Clone, Default)]
    struct Recorder {
        sent: Arc<Mutex<Vec<Twist2>>>,
        fail: Arc<AtomicBool>,
    }

    impl CommandSink for Recorder {
        fn send(&mut self, command: Twist2) -> Result<(), String> {
            if self.fail.load(Ordering::Relaxed) {
                return Err("refused".into());
            }
            self.sent.lock().unwrap().push(command);
            Ok(())
        }
    }

    const GO: Twist2 = Twist2 {
        vx: 0.5,
        vy: 0.0,
        wz: 0.1,
    };

    #[test]
    fn a_closed_gate_sends_only_zero() {
        let rec = Recorder::default();
        let gate = CommandGate::new(Box::new(rec.clone()));
        gate.send(GO).unwrap();
        gate.close().unwrap();
        gate.send(GO).unwrap();
        assert_eq!(
            *rec.sent.lock().unwrap(),
            vec![GO, Twist2::ZERO, Twist2::ZERO]
        );
    }

    #[test]
    fn a_failed_send_is_counted_and_the_next_goes_out() {
        let rec = Recorder::default();
        let gate = CommandGate::new(Box::new(rec.clone()));
        rec.fail.store(true, Ordering::Relaxed);
        assert!(gate.send(GO).is_err());
        rec.fail.store(false, Ordering::Relaxed);
        gate.send(GO).unwrap();
        assert_eq!(gate.failures(), 1);
        assert_eq!(*rec.sent.lock().unwrap(), vec![GO]);
    }

    #[test]
    fn the_watchdog_sends_zero_while_the_loop_is_silent() {
        let rec = Recorder::default();
        let gate = CommandGate::new(Box::new(rec.clone()));
        let dog = Watchdog::spawn(
            Arc::clone(&gate),
            Duration::from_millis(100),
            Duration::from_millis(20),
        )
        .unwrap();
        gate.send(GO).unwrap();
        // The loop stalls for half a second.
        std::thread::sleep(Duration::from_millis(500));
        drop(dog);
        let sent = rec.sent.lock().unwrap().clone();
        assert_eq!(sent[0], GO);
        assert!(sent.len() >= 3, "{sent:?}");
        assert!(sent[1..].iter().all(|c| *c == Twist2::ZERO), "{sent:?}");
        assert_eq!(gate.watchdog_zeros(), sent.len() - 1);
    }

    #[test]
    fn a_panic_closes_the_gate_and_the_guard_sends_zero_as_it_unwinds() {
        let rec = Recorder::default();
        let gate = CommandGate::new(Box::new(rec.clone()));
        close_on_panic(&gate);
        let inner = Arc::clone(&gate);
        let joined = std::thread::spawn(move || {
            let _guard = CloseOnDrop(Arc::clone(&inner));
            inner.send(GO).unwrap();
            panic!("a bug in the loop");
        })
        .join();
        assert!(joined.is_err());
        assert!(gate.is_closed());
        let sent = rec.sent.lock().unwrap().clone();
        assert_eq!(sent[0], GO);
        // The hook's zero, then the guard's (and one more for each panic of another test that
        // ran meanwhile: the hook answers a panic in any thread).
        assert!(sent.len() >= 3, "{sent:?}");
        assert!(sent[1..].iter().all(|c| *c == Twist2::ZERO), "{sent:?}");
    }
}
