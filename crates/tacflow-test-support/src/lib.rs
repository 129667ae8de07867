//! Helpers shared by the integration tests and benches of every tacflow crate: where the real
//! samples are, loading frames, opening a GPU or failing loudly, and comparing the GPU backend
//! with its CPU twin. Not published.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use tacflow::{press_twist_slide, SyntheticGel};
use tacflow::{BackendChoice, MarkerTracker, TactileFrame, TrackerConfig};

/// The folder of the real GelSight samples: `TACFLOW_SAMPLES`, else `../shared/samples` beside
/// the workspace. Tests fail (never skip) when it is missing: CI always has it.
pub fn samples_dir() -> PathBuf {
    private_runtime_dir();
    let dir = std::env::var_os("TACFLOW_SAMPLES")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/samples")
        });
    assert!(
        dir.join("gsmini-press-slide/frame_0000.png").is_file(),
        "real samples not found at {} (set TACFLOW_SAMPLES to the folder holding gsmini-press-slide/ and gelslim-ball-press/)",
        dir.display()
    );
    dir
}

/// `tacflow::bench_frames` of the real GelSight Mini samples, scaled to `width` x
/// `height`: the reference and `count` frames of the press and slide.
pub fn bench_frames(width: u32, height: u32, count: usize) -> tacflow::BenchFrames {
    let dir = samples_dir().join("gsmini-press-slide");
    let load = |i: usize| tacflow_io::load_rgb(&gsmini(i));
    let samples = tacflow::BenchSamples {
        load: &load,
        origin: dir.display().to_string(),
    };
    tacflow::bench_frames(Some(samples), width, height, count)
        .unwrap_or_else(|e| panic!("bench frames: {e}"))
}

/// GelSight Mini frame `i` of `gsmini-press-slide` (0-218).
pub fn gsmini(i: usize) -> PathBuf {
    samples_dir().join(format!("gsmini-press-slide/frame_{i:04}.png"))
}

/// The GelSlim reference (no contact) frame.
pub fn gelslim_ref() -> PathBuf {
    samples_dir().join("gelslim-ball-press/ref.jpg")
}

/// The GelSlim press frames `sample_N.jpg`.
pub fn gelslim_samples() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(samples_dir().join("gelslim-ball-press"))
        .expect("gelslim folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("sample_")
        })
        .collect();
    v.sort();
    v
}

/// Loads a frame, panicking with the error's text.
pub fn load(p: &std::path::Path) -> image::RgbImage {
    tacflow_io::load_rgb(p).unwrap_or_else(|e| panic!("{e}"))
}

/// Tolerances of the GPU backend against its CPU twin.
/// Marker positions, px.
pub const POSITION_TOL_PX: f32 = 0.02;
/// Per-marker curl and divergence (dimensionless).
pub const FIELD_TOL: f32 = 1e-4;
/// Frame means (dimensionless or px).
pub const MEAN_TOL: f32 = 1e-5;

/// True when a GPU adapter opens. Without one the test fails, unless TACFLOW_ALLOW_NO_GPU=1,
/// where it prints a loud notice and the caller returns (skips).
pub fn gpu_available(test: &str) -> bool {
    private_runtime_dir();
    match tacflow::GpuContext::new() {
        Ok(ctx) => {
            eprintln!("{test}: GPU adapter: {}", ctx.adapter_name());
            true
        }
        Err(e) => {
            if std::env::var("TACFLOW_ALLOW_NO_GPU").as_deref() == Ok("1") {
                eprintln!(
                    "\n!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!\n\
                     !!! {test}: SKIPPED, no GPU adapter ({e})\n\
                     !!! TACFLOW_ALLOW_NO_GPU=1 is set, so this is not a failure.\n\
                     !!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!\n"
                );
                false
            } else {
                panic!(
                    "{test}: no GPU adapter: {e}. Install a Vulkan driver (Debian: \
                     mesa-vulkan-drivers for lavapipe) or set TACFLOW_ALLOW_NO_GPU=1 to skip."
                );
            }
        }
    }
}

/// Sorted image files of a folder whose names start with `prefix`.
pub fn frames(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n.starts_with(prefix) && (n.ends_with(".png") || n.ends_with(".jpg"))
            })
        })
        .collect();
    v.sort();
    v
}

/// A tracker configuration with the given backend and sequence tracking.
pub fn config(backend: BackendChoice, track_sequence: bool) -> TrackerConfig {
    private_runtime_dir();
    TrackerConfig {
        backend,
        track_sequence,
        ..TrackerConfig::default()
    }
}

/// A CPU and a GPU tracker calibrated on the same reference.
pub fn tracker_pair(
    reference: &image::RgbImage,
    track_sequence: bool,
) -> (MarkerTracker, MarkerTracker) {
    let cpu = MarkerTracker::from_image(reference, &config(BackendChoice::Cpu, track_sequence))
        .expect("CPU tracker");
    let gpu = MarkerTracker::from_image(reference, &config(BackendChoice::Gpu, track_sequence))
        .expect("GPU tracker");
    (cpu, gpu)
}

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol
}

fn close_opt(a: Option<f32>, b: Option<f32>, tol: f32) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => close(a, b, tol),
        (None, None) => true,
        _ => false,
    }
}

/// Every difference between the CPU and the GPU result beyond the tolerances, one line each.
pub fn differences(cpu: &TactileFrame, gpu: &TactileFrame) -> Vec<String> {
    let mut d = Vec::new();
    let counts = [
        ("markers", cpu.markers.len(), gpu.markers.len()),
        (
            "markers_detected",
            cpu.markers_detected,
            gpu.markers_detected,
        ),
        ("candidates", cpu.candidates, gpu.candidates),
        ("dot_overflow", cpu.dot_overflow, gpu.dot_overflow),
        ("matched", cpu.matched, gpu.matched),
        ("inferred", cpu.inferred, gpu.inferred),
        ("missing", cpu.missing, gpu.missing),
        ("field_markers", cpu.field_markers, gpu.field_markers),
    ];
    for (name, c, g) in counts {
        if c != g {
            d.push(format!("{name}: cpu {c}, gpu {g}"));
        }
    }
    if cpu.flags != gpu.flags {
        d.push(format!("flags: cpu {:?}, gpu {:?}", cpu.flags, gpu.flags));
    }
    for (i, (c, g)) in cpu.markers.iter().zip(&gpu.markers).enumerate() {
        if c.state != g.state {
            d.push(format!(
                "marker {i}: state cpu {:?}, gpu {:?}",
                c.state, g.state
            ));
            continue;
        }
        for k in 0..2 {
            if !close(c.position_px[k], g.position_px[k], POSITION_TOL_PX) {
                d.push(format!(
                    "marker {i}: position cpu {:?}, gpu {:?}",
                    c.position_px, g.position_px
                ));
                break;
            }
        }
        if !close_opt(c.curl, g.curl, FIELD_TOL)
            || !close_opt(c.divergence, g.divergence, FIELD_TOL)
        {
            d.push(format!(
                "marker {i}: curl/div cpu {:?}/{:?}, gpu {:?}/{:?}",
                c.curl, c.divergence, g.curl, g.divergence
            ));
        }
    }
    if !close_opt(cpu.curl, gpu.curl, MEAN_TOL)
        || !close_opt(cpu.divergence, gpu.divergence, MEAN_TOL)
    {
        d.push(format!(
            "mean curl/div cpu {:?}/{:?}, gpu {:?}/{:?}",
            cpu.curl, cpu.divergence, gpu.curl, gpu.divergence
        ));
    }
    match (cpu.mean_displacement_px, gpu.mean_displacement_px) {
        (Some(c), Some(g)) if close(c[0], g[0], MEAN_TOL) && close(c[1], g[1], MEAN_TOL) => {}
        (None, None) => {}
        (c, g) => d.push(format!("mean displacement cpu {c:?}, gpu {g:?}")),
    }
    // Contact: the mask and the decisions exactly (integer moment sums on both backends), the
    // numbers from them within the marker tolerances (the slip analysis reads the positions).
    let (c, g) = (&cpu.contact, &gpu.contact);
    if c.mask != g.mask || c.in_contact != g.in_contact || c.area_px2 != g.area_px2 {
        d.push(format!(
            "contact mask: cpu in_contact {} area {}, gpu in_contact {} area {}",
            c.in_contact, c.area_px2, g.in_contact, g.area_px2
        ));
    }
    if c.centroid_px != g.centroid_px || c.axes_px != g.axes_px {
        d.push(format!(
            "contact ellipse: cpu {:?} {:?}, gpu {:?} {:?}",
            c.centroid_px, c.axes_px, g.centroid_px, g.axes_px
        ));
    }
    if c.contact_markers != g.contact_markers
        || c.partial_slip != g.partial_slip
        || c.gross_slip != g.gross_slip
        || !close_opt(c.stick_ratio, g.stick_ratio, 1e-6)
        || !close_opt(c.shading, g.shading, 1e-3)
        || !close_opt(c.curl, g.curl, MEAN_TOL)
        || !close_opt(c.divergence, g.divergence, MEAN_TOL)
    {
        d.push(format!(
            "contact slip: cpu markers {} stick {:?} slip {}/{} shading {:?}, gpu markers {} stick {:?} slip {}/{} shading {:?}",
            c.contact_markers, c.stick_ratio, c.partial_slip, c.gross_slip, c.shading,
            g.contact_markers, g.stick_ratio, g.partial_slip, g.gross_slip, g.shading
        ));
    }
    d
}

/// Asserts equality; on failure writes cpu.json, gpu.json and frame.png into a folder under
/// [`failure_dir`] and names it in the panic message.
pub fn assert_equal(
    test: &str,
    label: &str,
    frame: &image::RgbImage,
    cpu: &TactileFrame,
    gpu: &TactileFrame,
) {
    let diffs = differences(cpu, gpu);
    if diffs.is_empty() {
        return;
    }
    let safe: String = label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let dir = failure_dir().join(test).join(safe);
    let written = std::fs::create_dir_all(&dir)
        .and_then(|_| {
            std::fs::write(
                dir.join("cpu.json"),
                serde_json::to_string_pretty(cpu).unwrap(),
            )
        })
        .and_then(|_| {
            std::fs::write(
                dir.join("gpu.json"),
                serde_json::to_string_pretty(gpu).unwrap(),
            )
        })
        .map_err(|e| e.to_string())
        .and_then(|_| frame.save(dir.join("frame.png")).map_err(|e| e.to_string()));
    let shown: Vec<&String> = diffs.iter().take(12).collect();
    panic!(
        "{test}: {label}: GPU differs from CPU in {} ways: {shown:#?}\nresults and frame written to {} ({})",
        diffs.len(),
        dir.display(),
        match written {
            Ok(()) => "ok".to_string(),
            Err(e) => format!("writing failed: {e}"),
        }
    );
}

/// Runs both trackers on `frame` and asserts equality; returns the GPU result.
pub fn check_frame(
    test: &str,
    label: &str,
    cpu: &mut MarkerTracker,
    gpu: &mut MarkerTracker,
    frame: &image::RgbImage,
) -> TactileFrame {
    check_frame_both(test, label, cpu, gpu, frame).1
}

/// Like [`check_frame`], returning the CPU and the GPU result.
pub fn check_frame_both(
    test: &str,
    label: &str,
    cpu: &mut MarkerTracker,
    gpu: &mut MarkerTracker,
    frame: &image::RgbImage,
) -> (TactileFrame, TactileFrame) {
    let c = cpu
        .process(frame)
        .unwrap_or_else(|e| panic!("{label}: cpu: {e}"));
    let g = gpu
        .process(frame)
        .unwrap_or_else(|e| panic!("{label}: gpu: {e}"));
    assert_eq!(g.backend, Some(tacflow::BackendKind::Gpu));
    assert!(
        g.adapter.is_some(),
        "{label}: the GPU result names no adapter"
    );
    assert_equal(test, label, frame, &c, &g);
    (c, g)
}

/// Where failing comparisons leave their evidence: `tacflow-test-failures/` in the workspace's
/// `target/` folder.
pub fn failure_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/tacflow-test-failures")
}

pub mod fuzz;

/// Parses every line of a program's output as JSON, panicking with the line that is not.
pub fn json_lines(out: &[u8]) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(out)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

/// A fresh, empty folder under the temp dir, removed (with what the test wrote into it) when
/// dropped. Each one has its own name: the test file's prefix, the case, this process and a
/// counter, so tests running beside each other never share one.
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl TempDir {
    /// Makes `<temp>/<prefix>-<name>-<process>-<n>`, empty.
    pub fn new(prefix: &str, name: &str) -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let d = std::env::temp_dir().join(format!(
            "{prefix}-{name}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d)
            .unwrap_or_else(|e| panic!("create the temp folder {}: {e}", d.display()));
        Self(d)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for TempDir {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A fresh, empty folder under the temp dir, named for the test file and the case; removed when
/// the returned guard is dropped.
pub fn fresh_dir(prefix: &str, name: &str) -> TempDir {
    TempDir::new(prefix, name)
}

/// A private runtime folder (mode 0700, this user's, under the temp dir) named in
/// `XDG_RUNTIME_DIR` for this test process and the programs it starts, when the environment
/// names none that exists. Mesa's Vulkan drivers (lavapipe in CI) otherwise print
/// "XDG_RUNTIME_DIR is invalid or not set" for every device opened: hundreds of lines in a
/// `cargo test` run. The CLI does the same for itself (`prepare_gpu_environment`). Nothing is
/// written into the folder. Returns the folder in use, if any.
///
/// The variable is set at most once per process, the first time a helper of this crate runs
/// (opening a GPU, loading a sample, making a tracker configuration or a `tacflow` command).
/// Setting a variable that is not yet in the environment copies the process's original
/// environment array and never frees it, so a thread that reads the environment at that moment
/// (a GPU opened beside it) reads the old array or the new one, both valid.
pub fn private_runtime_dir() -> Option<&'static Path> {
    static DIR: OnceLock<Option<PathBuf>> = OnceLock::new();
    DIR.get_or_init(|| {
        if let Some(d) = std::env::var_os("XDG_RUNTIME_DIR").filter(|d| Path::new(d).is_dir()) {
            return Some(PathBuf::from(d));
        }
        let dir = make_private_dir()?;
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
        Some(dir)
    })
    .as_deref()
}

#[cfg(unix)]
fn make_private_dir() -> Option<PathBuf> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    // The owner of this process's /proc entry is its user: no libc call needed.
    let uid = std::fs::metadata("/proc/self").ok()?.uid();
    let dir = std::env::temp_dir().join(format!("tacflow-test-runtime-{uid}"));
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    // Use it only when it is a real folder of ours that nobody else can enter.
    std::fs::symlink_metadata(&dir)
        .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o077 == 0)
        .then_some(dir)
}

#[cfg(not(unix))]
fn make_private_dir() -> Option<PathBuf> {
    None
}

/// A command for the `tacflow` program at `exe` (the CLI's tests pass
/// `env!("CARGO_BIN_EXE_tacflow")`), with [`private_runtime_dir`] in its environment.
pub fn tacflow_command(exe: &str) -> Command {
    let mut c = Command::new(exe);
    if let Some(d) = private_runtime_dir() {
        c.env("XDG_RUNTIME_DIR", d);
    }
    c
}

/// Runs `command` to its end, its output captured; panics when it cannot start.
pub fn output(command: &mut Command) -> Output {
    command
        .output()
        .unwrap_or_else(|e| panic!("running {command:?}: {e}"))
}

/// A synthetic `width` x `height` px gel: a lattice of `spacing` px with dots of `dot_radius` px,
/// the first dot 0.6 and 0.55 spacings in from the top left, as many columns and rows as fit.
pub fn gel_of_size(width: u32, height: u32, spacing: f64, dot_radius: f64) -> SyntheticGel {
    let origin = [0.6 * spacing, 0.55 * spacing];
    SyntheticGel {
        width,
        height,
        spacing,
        dot_radius,
        origin,
        cols: ((width as f64 - origin[0]) / spacing).floor() as u32,
        rows: ((height as f64 - origin[1]) / spacing).floor() as u32,
        ..SyntheticGel::default()
    }
}

/// The odd-sized synthetic gel of the GPU tests: 333 x 251 px, no multiple of the 16 x 16
/// workgroup, and 333 x 251 x 3 RGB bytes no multiple of 4 (the padded last upload word); 9 x 6
/// dots of radius 5 px, 34 px apart.
pub fn odd_size_gel() -> SyntheticGel {
    SyntheticGel {
        width: 333,
        height: 251,
        spacing: 34.0,
        dot_radius: 5.0,
        origin: [20.4, 18.7],
        cols: 9,
        rows: 6,
        ..SyntheticGel::default()
    }
}

/// `gel` at rest (the reference), then frames `1..=frames` of a press, twist and slide over
/// `steps` steps ([`tacflow::press_twist_slide`]), frame `k` rendered with noise seed `k`.
pub fn press_twist_slide_frames(
    gel: &SyntheticGel,
    frames: u32,
    steps: u32,
) -> (image::RgbImage, Vec<image::RgbImage>) {
    let reference = gel.render(0, |_, _| (0.0, 0.0));
    let moved = (1..=frames)
        .map(|k| {
            gel.render(
                k as u64,
                press_twist_slide(k, steps, gel.width as f64, gel.height as f64),
            )
        })
        .collect();
    (reference, moved)
}

/// Panics with the program's stderr unless it succeeded.
pub fn assert_success(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// GelSight Mini frame `i` encoded as a JPEG (quality 90), for stream and recording tests.
pub fn gsmini_jpeg(i: usize) -> Vec<u8> {
    let img = load(&gsmini(i));
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, 90)
        .encode_image(&img)
        .expect("encode a JPEG");
    buf
}
