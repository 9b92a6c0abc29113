//! SIGINT and SIGTERM end a run the orderly way: the frames in flight are finished,
//! the video and the JSON are closed whole, the summary is printed and every ffmpeg
//! child ends (they run in process groups of their own, so the terminal's Ctrl-C
//! reaches only us, and we end them).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use signal_hook::consts::{SIGINT, SIGTERM};

/// Which signal arrived, if one did.
pub struct Signals {
    received: Arc<AtomicUsize>,
}

/// Sets `stop` on SIGINT or SIGTERM; a second signal ends the process at once.
pub fn stop_on_signal(stop: Arc<AtomicBool>) -> anyhow::Result<Signals> {
    let received = Arc::new(AtomicUsize::new(0));
    for signal in [SIGINT, SIGTERM] {
        // Registered first, so it runs only on a second signal: the way out of a
        // stuck stop.
        signal_hook::flag::register_conditional_shutdown(signal, 130, stop.clone())?;
        signal_hook::flag::register(signal, stop.clone())?;
        signal_hook::flag::register_usize(signal, received.clone(), signal as usize)?;
    }
    Ok(Signals { received })
}

impl Signals {
    /// The exit status for the signal received (128 + its number).
    pub fn received(&self) -> Option<u8> {
        match self.received.load(Ordering::SeqCst) {
            0 => None,
            s => Some(128 + s as u8),
        }
    }

    pub fn name(&self) -> &'static str {
        match self.received.load(Ordering::SeqCst) as i32 {
            SIGINT => "SIGINT",
            SIGTERM => "SIGTERM",
            _ => "a signal",
        }
    }
}
