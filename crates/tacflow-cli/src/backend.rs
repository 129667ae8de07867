//! Opening the trackers' backend: the GPU environment prepared before an adapter is opened,
//! and a tracker whose backend notice (`--backend auto` fell back to the CPU) reaches stderr.

/// Builds a tracker from the reference frame read from `reference_name` (a file, or a phrase
/// like "the first frame of DIR") and tells the user on stderr when `--backend auto` fell back
/// to the CPU. A GPU failure is reported as a backend problem, not as one of the reference file.
pub fn open_tracker(
    reference: &tacflow::RgbImage,
    reference_name: &str,
    config: &tacflow::TrackerConfig,
) -> anyhow::Result<tacflow::MarkerTracker> {
    if config.backend != tacflow::BackendChoice::Cpu {
        prepare_gpu_environment();
    }
    let tracker = tacflow_run::open_tracker(reference, reference_name, config)?;
    if let Some(notice) = tracker.backend_notice() {
        eprintln!("tacflow: notice: {notice}");
    }
    Ok(tracker)
}

/// Prepares the process environment before a GPU adapter is opened: when `XDG_RUNTIME_DIR` is
/// unset (a container, a cron job, `sudo`), Mesa's Vulkan drivers try Wayland and print
/// "XDG_RUNTIME_DIR is invalid or not set" twice. A private folder (mode 0700, owned by this
/// user, under the temp folder) is named instead; nothing is written into it. Runs before any
/// other thread exists (the commands call it before they start their work).
pub fn prepare_gpu_environment() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
        if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir()) {
            return;
        }
        // The owner of this process's /proc entry is its user: no libc call needed.
        let Ok(uid) = std::fs::metadata("/proc/self").map(|m| m.uid()) else {
            return;
        };
        let dir = std::env::temp_dir().join(format!("tacflow-runtime-{uid}"));
        let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
        // Use it only when it is a real folder of ours that nobody else can enter.
        let ok = std::fs::symlink_metadata(&dir)
            .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o077 == 0);
        if ok {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}
