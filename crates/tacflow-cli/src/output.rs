//! Output helpers shared by the subcommands: printing that survives a closed pipe, and output
//! paths checked before any work is done.

use std::io::{self, Write};
// The output-file checks are the simulator commands' (`place --trace`, `reproduce --csv`).
#[cfg(feature = "sim")]
use std::path::Path;

#[cfg(feature = "sim")]
use anyhow::{bail, Context, Result};

/// Standard output that stops quietly at a closed pipe (`tacflow place --list | head -1`).
///
/// Writes go to the locked stdout with `write!`, never `println!` (which panics on a closed
/// pipe). After the first broken-pipe error every later write is skipped, so a command can
/// still finish its other outputs (a CSV file) and then return [`Printer::finish`]'s error,
/// which `main` turns into a quiet, successful exit.
pub struct Printer {
    out: io::StdoutLock<'static>,
    closed: Option<io::Error>,
}

impl Printer {
    /// Locks stdout.
    pub fn new() -> Self {
        Self {
            out: io::stdout().lock(),
            closed: None,
        }
    }

    /// Writes `args` and a newline; a broken pipe is remembered, any other error returned.
    #[cfg(feature = "sim")]
    pub fn line(&mut self, args: std::fmt::Arguments<'_>) -> io::Result<()> {
        self.write(format_args!("{args}\n"))
    }

    /// Writes `args`; a broken pipe is remembered, any other error returned.
    pub fn write(&mut self, args: std::fmt::Arguments<'_>) -> io::Result<()> {
        if self.closed.is_some() {
            return Ok(());
        }
        match self.out.write_fmt(args) {
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                self.closed = Some(e);
                Ok(())
            }
            other => other,
        }
    }

    /// Flushes; returns the broken-pipe error if the reader went away (quiet exit in `main`).
    pub fn finish(mut self) -> io::Result<()> {
        if let Some(e) = self.closed.take() {
            return Err(e);
        }
        match self.out.flush() {
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Err(e),
            other => other,
        }
    }
}

#[cfg(feature = "sim")]
/// Checks an output file before the work that produces it: its folder must exist, the path must
/// not be a folder, an existing file needs `force`, and the extension must be one of `exts`
/// (lower case, without the dot; empty: any). `flag` names the option in messages.
pub fn check_output_file(flag: &str, path: &Path, exts: &[&str], force: bool) -> Result<()> {
    if path.is_dir() {
        bail!(
            "{flag} {} is a folder; give a file name inside it",
            path.display()
        );
    }
    if !exts.is_empty() {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !ext.as_deref().is_some_and(|e| exts.contains(&e)) {
            bail!(
                "{flag} {}: the file name must end in .{}",
                path.display(),
                exts.join(" or .")
            );
        }
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        bail!(
            "{flag} {}: the folder {} does not exist",
            path.display(),
            parent.display()
        );
    }
    if path.exists() && !force {
        bail!(
            "{flag} {} exists; use --force to overwrite it",
            path.display()
        );
    }
    Ok(())
}

#[cfg(feature = "sim")]
/// Writes `bytes` to `path`, naming the file in any error (a full disk included).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all().or_else(ignore_unsupported_sync))
        .with_context(|| format!("writing {}", path.display()))
}

#[cfg(feature = "sim")]
/// `sync_all` on a character device (`/dev/full`, `/dev/stdout`) fails with EINVAL; the data
/// was written (or its error reported by `write_all`), so that is not an error.
fn ignore_unsupported_sync(e: io::Error) -> io::Result<()> {
    if e.kind() == io::ErrorKind::InvalidInput {
        Ok(())
    } else {
        Err(e)
    }
}

#[cfg(all(test, feature = "sim"))]
mod tests {
    use super::*;

    #[test]
    fn output_file_checks() {
        let dir = std::env::temp_dir().join(format!("tacflow-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.png");
        assert!(check_output_file("--plot", &f, &["png"], false).is_ok());
        let e = check_output_file("--plot", &dir.join("a.jpg"), &["png"], false).unwrap_err();
        assert!(e.to_string().contains(".png"), "{e}");
        let e = check_output_file("--plot", &dir, &[], false).unwrap_err();
        assert!(e.to_string().contains("is a folder"), "{e}");
        let e = check_output_file("--trace", &dir.join("no/such/t.csv"), &[], false).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        std::fs::write(&f, b"x").unwrap();
        assert!(check_output_file("--plot", &f, &["png"], false).is_err());
        assert!(check_output_file("--plot", &f, &["png"], true).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
