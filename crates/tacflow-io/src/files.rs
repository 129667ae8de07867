//! Image files, folders and `*` patterns, in natural order (`sample_3` before `sample_29`).

use std::cmp::Ordering;
use std::path::{Path, PathBuf};

use crate::error::{IoError, Result};

/// Extensions read as still images.
pub fn is_image_name(n: &str) -> bool {
    let l = n.to_ascii_lowercase();
    l.ends_with(".png") || l.ends_with(".jpg") || l.ends_with(".jpeg")
}

/// Compares names so that runs of digits compare by value: `f2` < `f10`.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i].is_ascii_digit() && b[j].is_ascii_digit() {
            let si = i;
            while i < a.len() && a[i].is_ascii_digit() {
                i += 1;
            }
            let sj = j;
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            let (da, db) = (trim_zeros(&a[si..i]), trim_zeros(&b[sj..j]));
            let ord = da.len().cmp(&db.len()).then_with(|| da.cmp(db));
            if ord != Ordering::Equal {
                return ord;
            }
        } else {
            let ord = a[i].cmp(&b[j]);
            if ord != Ordering::Equal {
                return ord;
            }
            i += 1;
            j += 1;
        }
    }
    (a.len() - i).cmp(&(b.len() - j)).then_with(|| a.cmp(b))
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let k = d.iter().take_while(|&&c| c == b'0').count();
    &d[k.min(d.len().saturating_sub(1))..]
}

/// `*` and `?` wildcard match of a whole file name (the core's, so both read patterns alike).
/// `*` and `?` wildcard match of a whole file name (the frame sources' patterns).
pub fn glob_match(pat: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pat.chars().collect(), name.chars().collect());
    let (mut pi, mut ni, mut star, mut mark) = (0usize, 0usize, None, 0usize);
    while ni < n.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == n[ni]) {
            pi += 1;
            ni += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some(pi);
            mark = ni;
            pi += 1;
        } else if let Some(s) = star {
            pi = s + 1;
            mark += 1;
            ni = mark;
        } else {
            return false;
        }
    }
    while pi < p.len() && p[pi] == '*' {
        pi += 1;
    }
    pi == p.len()
}

/// Whether an argument is a folder or a `*`/`?` pattern of image files.
pub fn is_image_set(arg: &Path) -> bool {
    arg.is_dir() || is_pattern(arg)
}

/// Whether an argument's file name is a `*`/`?` pattern (matched within its folder).
pub fn is_pattern(arg: &Path) -> bool {
    arg.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.contains(['*', '?']))
}

/// Expands arguments into image paths: a folder gives its PNG/JPEG files, a pattern with `*` or
/// `?` in its file name matches within its folder (both in natural order), anything else is a
/// file. A path equal to `exclude` (the reference frame) is left out of folders and patterns.
/// Arguments that list no image at all (empty folders) are an error naming them.
pub fn expand_image_args(args: &[PathBuf], exclude: Option<&Path>) -> Result<Vec<PathBuf>> {
    let exclude = exclude.and_then(|p| std::fs::canonicalize(p).ok());
    let mut out = Vec::new();
    let mut excluded = false;
    for a in args {
        let mut listed = if a.is_dir() {
            list_images(a, |_| true)?
        } else if let Some(name) = a
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| n.contains(['*', '?']))
        {
            let dir = a
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            let v = list_images(dir, |n| glob_match(name, n))?;
            if v.is_empty() {
                return Err(IoError::Spec(format!(
                    "{}: the pattern matches no image",
                    a.display()
                )));
            }
            v
        } else {
            out.push(a.clone());
            continue;
        };
        if let Some(ex) = &exclude {
            let n = listed.len();
            listed.retain(|p| std::fs::canonicalize(p).ok().as_ref() != Some(ex));
            excluded |= listed.len() < n;
        }
        out.append(&mut listed);
    }
    if out.is_empty() {
        return Err(IoError::Spec(format!(
            "no PNG or JPEG file {}in {}",
            if excluded {
                "besides the reference "
            } else {
                ""
            },
            args.iter()
                .map(|a| a.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok(out)
}

fn list_images(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| IoError::Read {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| is_image_name(n) && keep(n))
        })
        .collect();
    v.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glob_matches_names() {
        assert!(glob_match("frame_*.png", "frame_0001.png"));
        assert!(glob_match("f?.jpg", "f1.jpg"));
        assert!(!glob_match("frame_*.png", "frame_0001.jpg"));
        assert!(!glob_match("a*b", "acd"));
    }

    #[test]
    fn natural_order_puts_3_before_29() {
        let mut v = vec![
            "sample_29.png",
            "sample_3.png",
            "sample_100.png",
            "sample_03.png",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            [
                "sample_03.png",
                "sample_3.png",
                "sample_29.png",
                "sample_100.png"
            ]
        );
        assert_eq!(
            natural_cmp("frame_0009.png", "frame_0010.png"),
            Ordering::Less
        );
    }
}
