//! The GPU backend's resource discipline: steady-state frames create no GPU resources; the
//! CPU/GPU comparator of the tests. (Shader, buffer and lost-device errors need the crate's
//! own GPU factory: they are tested in `src/gpu/tests.rs`.)
//! Without an adapter the GPU tests fail, unless TACFLOW_ALLOW_NO_GPU=1 (loud skip).

use tacflow_test_support as gpu_common;

use gpu_common::*;
use tacflow::{BackendChoice, GpuContext, MarkerTracker};

#[test]
fn trackers_and_pipelines_stay_send() {
    fn assert_send<T: Send>() {}
    assert_send::<MarkerTracker>();
    assert_send::<tacflow::GpuPipeline>();
    assert_send::<GpuContext>();
}

#[test]
fn steady_state_frames_create_no_gpu_resources() {
    let test = "steady_state_resources";
    if !gpu_available(test) {
        return;
    }
    let dir = samples_dir().join("gsmini-press-slide");
    let paths = frames(&dir, "frame_");
    let reference = load(&paths[0]);
    let mut gpu = MarkerTracker::from_image(&reference, &config(BackendChoice::Gpu, true))
        .expect("GPU tracker");
    let built = gpu.gpu_counters().expect("GPU tracker has counters");
    // 6 stages: detect's one bind group, and one per batch slot for each of the other five
    // (they name the slot's upload, predictions or results); 26 entry points, one pipeline
    // each (the three passes of match_dots share their three).
    let slots = tacflow::default_batch_capacity(320 * 240 * 3) as u64;
    assert_eq!(slots, 32, "batch slots at 320 x 240");
    assert_eq!(built.bind_groups, 1 + 5 * slots, "{built:?}");
    assert_eq!(built.pipelines, 26, "{built:?}");
    assert_eq!(built.shader_modules, 6, "{built:?}");
    assert!(built.buffers >= 25, "{built:?}");
    let mut out = tacflow::TactileFrame::default();
    for (k, p) in paths.iter().step_by(20).enumerate() {
        let img = load(p);
        gpu.process_into(img.width(), img.height(), img.as_raw(), &mut out)
            .expect("frame");
        assert_eq!(
            gpu.gpu_counters().unwrap(),
            built,
            "frame {k} ({}) created GPU resources",
            p.display()
        );
    }
    assert!(out.matched > 0);
    let cpu = MarkerTracker::from_image(&reference, &config(BackendChoice::Cpu, true)).unwrap();
    assert!(cpu.gpu_counters().is_none() && cpu.adapter_name().is_none());
}

/// The comparator itself (no GPU needed): it passes equal results, flags differences beyond the
/// tolerances, and on failure writes both results and the frame to the folder it names.
#[test]
fn the_cpu_gpu_comparator_catches_differences_and_writes_them() {
    let reference = load(&samples_dir().join("gsmini-press-slide/frame_0000.png"));
    let frame = load(&samples_dir().join("gsmini-press-slide/frame_0100.png"));
    let mut t = MarkerTracker::from_image(&reference, &config(BackendChoice::Cpu, true)).unwrap();
    let a = t.process(&frame).unwrap();
    assert!(differences(&a, &a).is_empty());

    let mut near = a.clone();
    near.markers[0].position_px[0] += 0.5 * POSITION_TOL_PX;
    assert!(differences(&a, &near).is_empty());

    let mut far = a.clone();
    far.markers[0].position_px[0] += 2.0 * POSITION_TOL_PX;
    far.curl = far.curl.map(|c| c + 10.0 * MEAN_TOL);
    let i = far.markers.iter().position(|m| m.curl.is_some()).unwrap();
    far.markers[i].divergence = far.markers[i].divergence.map(|d| d + 10.0 * FIELD_TOL);
    let d = differences(&a, &far);
    assert_eq!(d.len(), 3, "{d:#?}");

    let msg = std::panic::catch_unwind(|| {
        assert_equal("comparator_self_test", "frame 0100", &frame, &a, &far)
    })
    .expect_err("assert_equal must fail")
    .downcast::<String>()
    .expect("panic message");
    let dir = gpu_common::failure_dir().join("comparator_self_test/frame_0100");
    assert!(msg.contains(&dir.display().to_string()), "{msg}");
    for f in ["cpu.json", "gpu.json", "frame.png"] {
        assert!(dir.join(f).is_file(), "{f} not written");
    }
    std::fs::remove_dir_all(dir.parent().unwrap()).ok();
}
