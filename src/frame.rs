//! Reading frames from disk with errors that name the file.

use std::path::{Path, PathBuf};

use crate::error::{Result, TacflowError};

/// Loads an image file (PNG, JPEG, GIF) as RGB8.
pub fn load_rgb(path: &Path) -> Result<image::RgbImage> {
    let io = |source| TacflowError::Io {
        path: path.to_path_buf(),
        source,
    };
    let img = image::ImageReader::open(path)
        .map_err(io)?
        .with_guessed_format()
        .map_err(io)?
        .decode()
        .map_err(|source| TacflowError::ImageDecode {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(img.to_rgb8())
}

/// Expands arguments into frame paths: a folder gives its PNG/JPEG files sorted by name, a
/// pattern with `*` or `?` in its file name matches within its folder, anything else is a file.
pub fn expand_frame_args(args: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for a in args {
        if a.is_dir() {
            let mut v = list_images(a, |_| true)?;
            out.append(&mut v);
        } else if let Some(name) = a
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| n.contains(['*', '?']))
        {
            let dir = a
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            let pat = name.to_string();
            let mut v = list_images(dir, |n| glob_match(&pat, n))?;
            if v.is_empty() {
                return Err(TacflowError::NoImages {
                    path: a.clone(),
                    reason: "the pattern matches no PNG or JPEG file".into(),
                });
            }
            out.append(&mut v);
        } else {
            out.push(a.clone());
        }
    }
    Ok(out)
}

fn is_image_name(n: &str) -> bool {
    let l = n.to_ascii_lowercase();
    l.ends_with(".png") || l.ends_with(".jpg") || l.ends_with(".jpeg")
}

fn list_images(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|source| TacflowError::Io {
        path: dir.to_path_buf(),
        source,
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
    v.sort();
    Ok(v)
}

/// `*` and `?` wildcard match of a whole file name.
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

#[cfg(test)]
mod tests {
    use super::glob_match;

    #[test]
    fn glob_matches_names() {
        assert!(glob_match("frame_*.png", "frame_0001.png"));
        assert!(glob_match("f?.jpg", "f1.jpg"));
        assert!(!glob_match("frame_*.png", "frame_0001.jpg"));
        assert!(!glob_match("a*b", "acd"));
    }
}
