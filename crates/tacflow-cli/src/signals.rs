//! SIGINT (Ctrl-C) and SIGTERM: the documented way to stop a camera's `record` or `live`.
//!
//! A command that stops cleanly ([`stop_cleanly`]: `record`, `live`) sees the first signal
//! through [`stopped`], ends its loop after the frame in hand and finishes its outputs (the AVI's
//! index, the MCAP summary), then says so; a second signal ends the program at once. Any other
//! command ends at the first signal. A program that ends on a signal first removes the
//! temporary files it registered ([`TempFile`]: the `.NAME.tmp-PID` files of `annotate`'s
//! outputs), so that none is left behind; the user's own files are never touched, and every
//! recording on disk stays readable (its writers keep it so at every frame).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use anyhow::{Context, Result};

/// A signal asked the program to stop.
static STOP: AtomicBool = AtomicBool::new(false);
/// The running command checks [`stopped`] and finishes its outputs itself.
static CLEAN_STOP: AtomicBool = AtomicBool::new(false);
/// Temporary files to remove when the program ends on a signal.
static TEMPS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Exit status of a program ended by a signal: 128 + SIGINT's number, as shells report it.
const SIGNAL_EXIT: i32 = 130;

/// Installs the handler (once, at the start of `main`).
pub fn install() -> Result<()> {
    ctrlc::set_handler(|| {
        if CLEAN_STOP.load(Ordering::SeqCst) && !STOP.swap(true, Ordering::SeqCst) {
            return; // the command stops after the frame in hand
        }
        STOP.store(true, Ordering::SeqCst);
        remove_temps();
        std::process::exit(SIGNAL_EXIT);
    })
    .context("installing the SIGINT/SIGTERM handler")
}

/// The running command stops by itself on the first signal: it checks [`stopped`].
pub fn stop_cleanly() {
    CLEAN_STOP.store(true, Ordering::SeqCst);
}

/// Whether a signal asked the program to stop.
pub fn stopped() -> bool {
    STOP.load(Ordering::SeqCst)
}

fn remove_temps() {
    let temps = TEMPS.lock().unwrap_or_else(|p| p.into_inner());
    for t in temps.iter() {
        let _ = std::fs::remove_file(t);
    }
}

/// A temporary file's path, registered for removal if the program ends on a signal while it
/// exists; dropped (after its rename or removal), it is no longer registered.
pub struct TempFile(PathBuf);

impl TempFile {
    /// `.NAME.tmp-PID` beside `dest`.
    pub fn beside(dest: &Path) -> Self {
        let name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let path = dest.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
        TEMPS
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(path.clone());
        Self(path)
    }

    /// The temporary path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let mut temps = TEMPS.lock().unwrap_or_else(|p| p.into_inner());
        temps.retain(|t| t != &self.0);
    }
}
