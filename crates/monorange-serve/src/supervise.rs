//! What the live source is doing, said truthfully: `live` while frames come,
//! `ended` when a source that is not looped runs out, `retrying` (with the wait
//! before the next try) after a failure, `failed` when it will not be tried
//! again; with the last error and since when. And the wait between tries: 1 s,
//! doubling to 30 s, back to 1 s once frames come again.

use std::sync::{Condvar, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceState {
    /// Opened, no frame yet.
    Starting,
    Live,
    Ended,
    Retrying,
    Failed,
    /// The server is shutting down.
    Stopped,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceStatus {
    pub state: SourceState,
    /// The last error, kept while the source is not live again.
    pub error: Option<String>,
    /// When the state began, milliseconds since the Unix epoch.
    pub since_ms: u64,
    /// While retrying: seconds until the next try.
    pub retry_in_s: Option<f64>,
}

impl SourceStatus {
    pub fn new(state: SourceState, error: Option<String>) -> SourceStatus {
        let since_ms = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as u64);
        SourceStatus {
            state,
            error,
            since_ms,
            retry_in_s: None,
        }
    }
}

/// The wait before each try of a failing source.
#[derive(Debug, Clone)]
pub struct Backoff {
    next: Duration,
}

pub const FIRST_RETRY: Duration = Duration::from_secs(1);
pub const LONGEST_RETRY: Duration = Duration::from_secs(30);

impl Default for Backoff {
    fn default() -> Self {
        Backoff { next: FIRST_RETRY }
    }
}

impl Backoff {
    /// The wait before this try; the one after it is twice as long, up to the cap.
    pub fn wait(&mut self) -> Duration {
        let now = self.next;
        self.next = (self.next * 2).min(LONGEST_RETRY);
        now
    }

    /// Frames came: the next failure waits the shortest time again.
    pub fn reset(&mut self) {
        self.next = FIRST_RETRY;
    }
}

/// A stop that a sleeping thread wakes for at once.
#[derive(Debug, Default)]
pub struct StopFlag {
    stopped: Mutex<bool>,
    wake: Condvar,
}

impl StopFlag {
    pub fn stop(&self) {
        *self.stopped.lock().unwrap_or_else(|e| e.into_inner()) = true;
        self.wake.notify_all();
    }

    pub fn is_stopped(&self) -> bool {
        *self.stopped.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Sleeps for `d` or until stopped; true when stopped.
    pub fn sleep(&self, d: Duration) -> bool {
        let guard = self.stopped.lock().unwrap_or_else(|e| e.into_inner());
        let (guard, _) = self
            .wake
            .wait_timeout_while(guard, d, |stopped| !*stopped)
            .unwrap_or_else(|e| e.into_inner());
        *guard
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wait_doubles_from_one_second_to_thirty_and_resets() {
        let mut b = Backoff::default();
        let waits: Vec<u64> = (0..7).map(|_| b.wait().as_secs()).collect();
        assert_eq!(waits, [1, 2, 4, 8, 16, 30, 30]);
        b.reset();
        assert_eq!(b.wait().as_secs(), 1);
    }

    #[test]
    fn a_stop_wakes_a_sleeper_at_once() {
        let flag = std::sync::Arc::new(StopFlag::default());
        let f = flag.clone();
        let t0 = std::time::Instant::now();
        let sleeper = std::thread::spawn(move || f.sleep(Duration::from_secs(60)));
        std::thread::sleep(Duration::from_millis(50));
        flag.stop();
        assert!(sleeper.join().unwrap());
        assert!(t0.elapsed() < Duration::from_secs(30));
        assert!(flag.sleep(Duration::from_secs(60)), "stopped stays stopped");
    }
}
