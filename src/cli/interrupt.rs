//! SIGINT and SIGTERM for the commands that write images: the first one raises a flag that the
//! command checks between frames (the frame in flight is finished and written, or discarded before
//! anything is written), and the command then exits 128 + the signal's number (130, 143), as a
//! shell reports a process ended by it, so that a farm tells an interrupted task from a failed one.
//! A second signal while the flag is raised exits at once with that code (files are written through
//! a temporary name and a rename, so an image on disk is still whole).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use signal_hook::consts::{SIGINT, SIGTERM};

use super::CliError;

/// The installed handlers' state.
pub struct Interrupt {
    /// Raised by the first signal.
    pub stop: Arc<AtomicBool>,
    /// The number of the last signal received (0: none).
    which: Arc<AtomicUsize>,
}

impl Interrupt {
    /// Installs the handlers for SIGINT and SIGTERM.
    pub fn install() -> Result<Self, CliError> {
        let stop = Arc::new(AtomicBool::new(false));
        let which = Arc::new(AtomicUsize::new(0));
        for signal in [SIGINT, SIGTERM] {
            signal_hook::flag::register_conditional_shutdown(signal, exit_code(signal) as i32, stop.clone())
                .and_then(|_| signal_hook::flag::register_usize(signal, which.clone(), signal as usize))
                .and_then(|_| signal_hook::flag::register(signal, stop.clone()))
                .map_err(|e| CliError::failure(format!("could not install the signal handler: {e}")))?;
        }
        Ok(Self { stop, which })
    }

    /// The signal received, if any: its name and the exit code it calls for.
    pub fn received(&self) -> Option<(&'static str, u8)> {
        if !self.stop.load(Ordering::SeqCst) {
            return None;
        }
        let signal = self.which.load(Ordering::SeqCst) as i32;
        Some((if signal == SIGINT { "SIGINT" } else { "SIGTERM" }, exit_code(signal)))
    }
}

/// 128 + the signal's number.
fn exit_code(signal: i32) -> u8 {
    (128 + signal) as u8
}
