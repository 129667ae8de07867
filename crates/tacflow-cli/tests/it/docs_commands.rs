//! Every shell command of README.md and docs/*.md, run with the real `tacflow` binary, so the
//! documented commands cannot rot. One test per page; the rules, in full:
//!
//! - **Blocks.** Every fenced block carries an info string: `rust` (a doctest of
//!   `tacflow-control`), `python` (run by `crates/tacflow-py/tests/test_readme.py`), `sh` (run
//!   here) or `text` (output, tables, diagrams: never a command line). Any other, or none, fails:
//!   rustdoc would take a bare block for Rust.
//! - **Markers** are HTML comments on the lines directly above a block's opening fence:
//!   - `<!-- docs-test: no-run: REASON -->`: the block is not run here (a camera, an install,
//!     the test command itself). The reason is required; each page's test prints its list.
//!   - `<!-- docs-test: python: REASON -->`: the block needs the Python package; the Python
//!     tests run it (in the virtual environment that has the wheel), this test does not.
//!   - `<!-- docs-test: replace "FROM" "TO" -->`: long runs at a smaller size. Every FROM in the
//!     block becomes TO before it runs; a FROM that matches nothing fails, so a marker cannot
//!     outlive its command.
//! - **Fixed rewrites.** `cargo run --release -p tacflow-cli [--no-default-features] --` and
//!   `cargo run --profile test -p tacflow-cli --` become `tacflow` (CI's clippy builds the
//!   command line without default features); a line that is exactly `cargo build --release -p
//!   tacflow-cli` is satisfied by the binary cargo built for this test and is not run.
//! - **Where.** Each page runs in a fresh folder W, its blocks in page order, one logical line
//!   at a time (`\` continues a line; blank and `#` comment lines are skipped) with
//!   `bash -e -o pipefail -c LINE`. `tacflow` on PATH and `W/target/release/tacflow` are this
//!   test's binary; `W/samples` is a copy of the repository's `samples/` (so `synth --out
//!   samples/synthetic --force` rewrites the copy), `W/scripts` the repository's `scripts/`;
//!   `../shared/samples` from W, and `TACFLOW_SAMPLES`, are the real samples.
//! - **Checks.** Exit status 0. A `tacflow features` or `tacflow live` line whose output is not
//!   redirected prints at least one line, each a JSON object (with `--format csv`: a header and
//!   rows of as many fields). Every path named after `--out`, `--gif`, `--features`, `--csv`,
//!   `--plot`, `--trace`, `--annotate-out` or `>` exists afterwards and is not empty.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The repository root (the workspace), two levels above this crate.
fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The marker prefix of every test comment.
const MARKER: &str = "<!-- docs-test: ";

/// The info strings a fenced block may carry.
const INFO_STRINGS: [&str; 4] = ["rust", "python", "sh", "text"];

/// The flags whose next argument is a file or folder the command writes.
const OUTPUT_FLAGS: [&str; 7] = [
    "--out",
    "--gif",
    "--features",
    "--csv",
    "--plot",
    "--trace",
    "--annotate-out",
];

/// What the markers above a block say.
#[derive(Debug, Default)]
struct Markers {
    /// `no-run: REASON`.
    no_run: Option<String>,
    /// `python: REASON`.
    python: Option<String>,
    /// `replace "FROM" "TO"`, in order.
    replace: Vec<(String, String)>,
}

/// One fenced block of a page.
#[derive(Debug)]
struct Block {
    /// 1-based line of the opening fence.
    line: usize,
    /// The info string.
    info: String,
    /// The lines between the fences.
    body: Vec<String>,
    markers: Markers,
}

/// The two quoted strings of a `replace` marker.
fn quoted_pair(s: &str, page: &str, line: usize) -> (String, String) {
    let parts: Vec<&str> = s.split('"').collect();
    // `"FROM" "TO"` splits into ["", FROM, " ", TO, ""].
    assert!(
        parts.len() == 5 && parts[0].trim().is_empty() && parts[2] == " " && parts[4].is_empty(),
        "{page}:{line}: a replace marker is `replace \"FROM\" \"TO\"`, got {s:?}"
    );
    assert!(!parts[1].is_empty(), "{page}:{line}: empty FROM");
    (parts[1].to_string(), parts[3].to_string())
}

/// The fenced blocks of a page, with their markers; panics on a malformed block or marker.
fn blocks(page: &str, text: &str) -> Vec<Block> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i];
        if let Some(info) = l.trim_start().strip_prefix("```") {
            assert!(
                l.starts_with("```"),
                "{page}:{}: an indented fence; keep code blocks at the left margin",
                i + 1
            );
            assert!(
                INFO_STRINGS.contains(&info),
                "{page}:{}: a code block's info string must be one of {INFO_STRINGS:?}, got {info:?}",
                i + 1
            );
            let mut markers = Markers::default();
            let mut k = i;
            while k > 0 && lines[k - 1].starts_with(MARKER) {
                k -= 1;
            }
            for (n, m) in lines.iter().enumerate().take(i).skip(k) {
                let m = m
                    .strip_prefix(MARKER)
                    .and_then(|m| m.strip_suffix(" -->"))
                    .unwrap_or_else(|| panic!("{page}:{}: a marker ends with ` -->`", n + 1));
                if let Some(r) = m.strip_prefix("no-run: ") {
                    assert!(!r.trim().is_empty(), "{page}:{}: no reason", n + 1);
                    markers.no_run = Some(r.to_string());
                } else if let Some(r) = m.strip_prefix("python: ") {
                    assert!(!r.trim().is_empty(), "{page}:{}: no reason", n + 1);
                    markers.python = Some(r.to_string());
                } else if let Some(r) = m.strip_prefix("replace ") {
                    markers.replace.push(quoted_pair(r, page, n + 1));
                } else {
                    panic!("{page}:{}: unknown marker {m:?}", n + 1);
                }
            }
            let start = i;
            i += 1;
            let mut body = Vec::new();
            while i < lines.len() && lines[i] != "```" {
                body.push(lines[i].to_string());
                i += 1;
            }
            assert!(i < lines.len(), "{page}:{}: unclosed block", start + 1);
            if k < start {
                assert_eq!(
                    info,
                    "sh",
                    "{page}:{}: markers are for sh blocks",
                    start + 1
                );
            }
            out.push(Block {
                line: start + 1,
                info: info.to_string(),
                body,
                markers,
            });
        }
        i += 1;
    }
    out
}

/// A block's logical lines: continuations joined, blank and comment lines left out.
fn logical_lines(body: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for l in body {
        if let Some(head) = l.strip_suffix('\\') {
            cur.push_str(head);
            cur.push(' ');
            continue;
        }
        cur.push_str(l);
        let t = cur.trim();
        if !t.is_empty() && !t.starts_with('#') {
            out.push(t.to_string());
        }
        cur.clear();
    }
    assert!(cur.is_empty(), "a block ends with a `\\` continuation");
    out
}

/// The fixed rewrites, applied after the block's `replace` markers.
fn rewrite(line: &str) -> Option<String> {
    if line == "cargo build --release -p tacflow-cli" {
        return None; // the binary of this test is that build
    }
    Some(
        line.replace(
            "cargo run --release -p tacflow-cli --no-default-features --",
            "tacflow",
        )
        .replace("cargo run --release -p tacflow-cli --", "tacflow")
        .replace("cargo run --profile test -p tacflow-cli --", "tacflow"),
    )
}

/// The words of a command line, quotes removed (enough for the documented commands: no
/// escapes inside quotes).
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quote = None;
    for c in line.chars() {
        match (quote, c) {
            (None, '\'' | '"') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, ' ') => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
            _ => cur.push(c),
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// The `tacflow` subcommand a line runs (`features`, ...), past environment assignments and a
/// `taskset -c CPUS` prefix; None for any other program.
fn tacflow_subcommand(w: &[String]) -> Option<&str> {
    let mut k = 0;
    while k < w.len() && w[k].contains('=') && !w[k].starts_with('-') {
        k += 1;
    }
    if w.get(k).map(String::as_str) == Some("taskset") {
        k += 3;
    }
    let program = w.get(k)?;
    (program == "tacflow" || program.ends_with("/tacflow"))
        .then(|| w.get(k + 1).map(String::as_str))?
}

/// Checks what one successful command line printed and wrote.
fn check_outputs(page: &str, line: &str, stdout: &str, dir: &Path) {
    let w = words(line);
    let redirected = line.contains('>') || line.contains('|');
    if !redirected && !line.starts_with("for ") {
        if let Some("features" | "live") = tacflow_subcommand(&w) {
            let rows: Vec<&str> = stdout.lines().collect();
            assert!(!rows.is_empty(), "{page}: `{line}` printed nothing");
            if w.iter().any(|a| a == "csv") {
                let fields = rows[0].split(',').count();
                assert!(rows.len() >= 2, "{page}: `{line}`: a CSV header and no row");
                for r in &rows {
                    assert_eq!(r.split(',').count(), fields, "{page}: `{line}`: row {r:?}");
                }
            } else {
                for r in &rows {
                    let v: serde_json::Value = serde_json::from_str(r)
                        .unwrap_or_else(|e| panic!("{page}: `{line}`: {e}: {r:?}"));
                    assert!(v.is_object(), "{page}: `{line}`: {r:?}");
                }
            }
        }
    }
    let mut outputs = Vec::new();
    for (k, a) in w.iter().enumerate() {
        if OUTPUT_FLAGS.contains(&a.as_str()) || a == ">" {
            if let Some(p) = w.get(k + 1) {
                outputs.push(p.clone());
            }
        }
    }
    let outputs = outputs.iter().map(|p| p.trim_end_matches(';'));
    for p in outputs.filter(|&p| p != "/dev/null") {
        let path = dir.join(p);
        let full = if path.is_dir() {
            std::fs::read_dir(&path).unwrap().next().is_some()
        } else {
            std::fs::metadata(&path).is_ok_and(|m| m.len() > 0)
        };
        assert!(full, "{page}: `{line}` left {p} missing or empty");
    }
}

/// Copies a folder tree (the repository's small `samples/`).
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// The folder a page runs in: W (returned) under a fresh root that holds `shared/samples`; the
/// root is removed when the returned guard drops.
fn workspace(name: &str) -> (tacflow_test_support::TempDir, PathBuf) {
    let samples = tacflow_test_support::samples_dir().canonicalize().unwrap();
    let root = tacflow_test_support::fresh_dir("tacflow-docs", name);
    std::fs::create_dir_all(root.join("shared")).unwrap();
    std::os::unix::fs::symlink(&samples, root.join("shared/samples")).unwrap();
    let w = root.join("work");
    copy_tree(&repo().join("samples"), &w.join("samples"));
    std::os::unix::fs::symlink(
        repo().join("scripts").canonicalize().unwrap(),
        w.join("scripts"),
    )
    .unwrap();
    std::fs::create_dir_all(w.join("target/release")).unwrap();
    std::os::unix::fs::symlink(
        env!("CARGO_BIN_EXE_tacflow"),
        w.join("target/release/tacflow"),
    )
    .unwrap();
    std::fs::create_dir_all(root.join("bin")).unwrap();
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_tacflow"), root.join("bin/tacflow")).unwrap();
    (root, w)
}

/// Runs every `sh` block of `page` (relative to the repository root) that carries no `no-run`
/// or `python` marker, and returns the lines run.
fn run_page(page: &str) -> usize {
    let text = std::fs::read_to_string(repo().join(page)).unwrap();
    let name = page.replace(['/', '.'], "-");
    let (_root, dir) = workspace(&name);
    let bin_dir = dir.parent().unwrap().join("bin");
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let samples = tacflow_test_support::samples_dir().canonicalize().unwrap();
    let mut ran = 0;
    for b in blocks(page, &text) {
        if b.info == "text" {
            for l in &b.body {
                let t = l.trim_start();
                assert!(
                    !t.starts_with("tacflow ") && !t.starts_with("cargo "),
                    "{page}:{}: a command in a text block; make it an sh block",
                    b.line
                );
            }
        }
        if b.info != "sh" {
            continue;
        }
        if let Some(r) = b.markers.no_run.as_ref().or(b.markers.python.as_ref()) {
            eprintln!("{page}:{}: not run here: {r}", b.line);
            continue;
        }
        let mut body = b.body.join("\n");
        for (from, to) in &b.markers.replace {
            assert!(
                body.contains(from.as_str()),
                "{page}:{}: replace marker {from:?} matches nothing",
                b.line
            );
            body = body.replace(from.as_str(), to);
        }
        let body: Vec<String> = body.lines().map(str::to_string).collect();
        for line in logical_lines(&body).iter().filter_map(|l| rewrite(l)) {
            let t0 = Instant::now();
            let out = Command::new("bash")
                .args(["-e", "-o", "pipefail", "-c", &line])
                .current_dir(&dir)
                .env("PATH", &path)
                .env("TACFLOW_SAMPLES", &samples)
                .output()
                .expect("run bash");
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success(),
                "{page}:{}: `{line}` failed ({}):\n{}\n{stdout}",
                b.line,
                out.status,
                String::from_utf8_lossy(&out.stderr)
            );
            check_outputs(page, &line, &stdout, &dir);
            eprintln!(
                "{page}:{}: {:.1} s: {line}",
                b.line,
                t0.elapsed().as_secs_f64()
            );
            ran += 1;
        }
    }
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
    ran
}

/// The pages this file tests, one test each below.
const PAGES: [&str; 15] = [
    "README.md",
    "docs/output-fields.md",
    "docs/conventions.md",
    "docs/pipeline.md",
    "docs/gpu.md",
    "docs/sources-and-cameras.md",
    "docs/annotate.md",
    "docs/controller.md",
    "docs/simulator.md",
    "docs/python.md",
    "docs/benchmarks.md",
    "docs/accuracy.md",
    "docs/uneven-dots.md",
    "docs/ros2.md",
    "docs/depth.md",
];

/// A new page in docs/ needs its test here (and its doctest include in tacflow-control).
#[test]
fn every_docs_page_is_tested() {
    let mut found: Vec<String> = std::fs::read_dir(repo().join("docs"))
        .unwrap()
        .map(|e| format!("docs/{}", e.unwrap().file_name().to_string_lossy()))
        .collect();
    found.sort();
    let mut listed: Vec<String> = PAGES[1..].iter().map(|p| p.to_string()).collect();
    listed.sort();
    assert_eq!(found, listed);
    // Their Rust blocks are doctests of tacflow-control.
    let lib = std::fs::read_to_string(repo().join("crates/tacflow-control/src/lib.rs")).unwrap();
    for page in PAGES {
        let include = format!("#[doc = include_str!(\"../../../{page}\")]");
        assert!(
            lib.contains(&include),
            "tacflow-control does not doctest {page}"
        );
    }
}

/// The markers and info strings parse, and the exemptions stay few: every `no-run` block is
/// listed here with its page, so a new one is a visible change to this test.
#[test]
fn the_exemptions_are_the_listed_ones() {
    let mut exempt = Vec::new();
    for page in PAGES {
        let text = std::fs::read_to_string(repo().join(page)).unwrap();
        for b in blocks(page, &text) {
            if b.markers.no_run.is_some() {
                exempt.push(page);
            }
        }
    }
    assert_eq!(
        exempt,
        [
            "README.md",                   // cargo install, pip install
            "README.md",                   // the test command
            "README.md",                   // GelSight Mini cameras
            "docs/sources-and-cameras.md", // a GelSight Mini camera
            "docs/sources-and-cameras.md", // two GelSight Mini cameras
            "docs/sources-and-cameras.md", // the decoders side by side (a cargo example)
            "docs/annotate.md",            // a GelSight Mini camera, until Ctrl-C
            "docs/annotate.md",            // pngquant
            "docs/simulator.md",           // Table II, 540 trials
            "docs/python.md",              // pip install
            "docs/benchmarks.md",          // valgrind
            "docs/benchmarks.md",          // cold release builds
            "docs/ros2.md",                // colcon
            "docs/ros2.md",                // a GelSight Mini camera and ros2 topic echo
            "docs/ros2.md",                // ros2 bag
            "docs/ros2.md",                // a network namespace (root) and the test venv
            "docs/ros2.md",                // the latency script: a network namespace, cyclonedds
        ]
    );
}

/// GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || [' ', '-', '_'].contains(c))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// Every relative link of the pages names a file that exists and, with `#`, one of its headings.
#[test]
fn every_relative_link_resolves() {
    for page in PAGES {
        let path = repo().join(page);
        let text = std::fs::read_to_string(&path).unwrap();
        for (k, _) in text.match_indices("](") {
            let rest = &text[k + 2..];
            let target = &rest[..rest.find(')').expect("a closed link")];
            if target.starts_with("http") || target.starts_with('<') {
                continue;
            }
            let (file, frag) = target.split_once('#').unwrap_or((target, ""));
            let linked = if file.is_empty() {
                path.clone()
            } else {
                path.parent().unwrap().join(file)
            };
            assert!(linked.exists(), "{page}: link to {target}: no such file");
            if !frag.is_empty() {
                let body = std::fs::read_to_string(&linked).unwrap();
                let anchors: Vec<String> = body
                    .lines()
                    .filter_map(|l| l.strip_prefix('#'))
                    .map(|l| anchor(l.trim_start_matches('#')))
                    .collect();
                assert!(
                    anchors.iter().any(|a| a == frag),
                    "{page}: link to {target}: no such heading (have {anchors:?})"
                );
            }
        }
    }
}

/// The README's test command is the one `.ci/run` runs (there with `--locked`).
#[test]
fn ci_runs_the_readme_test_command() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let command = "cargo test --workspace --all-targets && cargo test --workspace --doc";
    assert!(readme.contains(&format!("```sh\n{command}\n```")));
    let ci = std::fs::read_to_string(repo().join(".ci/run")).unwrap();
    assert!(ci.contains(
        "cargo test --workspace --all-targets --locked && cargo test --workspace --doc --locked"
    ));
}

macro_rules! page_tests {
    ($($name:ident => $page:expr,)*) => {$(
        #[doc = concat!("Every shell command of ", $page, " runs.")]
        #[test]
        fn $name() {
            let text = std::fs::read_to_string(repo().join($page)).unwrap();
            let runnable = blocks($page, &text)
                .iter()
                .any(|b| b.info == "sh" && b.markers.no_run.is_none() && b.markers.python.is_none());
            let ran = run_page($page);
            assert_eq!(runnable, ran > 0, "{}: ran {ran} lines", $page);
        }
    )*};
}

page_tests! {
    readme => "README.md",
    docs_output_fields => "docs/output-fields.md",
    docs_conventions => "docs/conventions.md",
    docs_pipeline => "docs/pipeline.md",
    docs_gpu => "docs/gpu.md",
    docs_sources_and_cameras => "docs/sources-and-cameras.md",
    docs_annotate => "docs/annotate.md",
    docs_controller => "docs/controller.md",
    docs_simulator => "docs/simulator.md",
    docs_python => "docs/python.md",
    docs_benchmarks => "docs/benchmarks.md",
    docs_accuracy => "docs/accuracy.md",
    docs_uneven_dots => "docs/uneven-dots.md",
    docs_ros2 => "docs/ros2.md",
    docs_depth => "docs/depth.md",
}
