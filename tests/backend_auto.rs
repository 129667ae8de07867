//! `BackendChoice::Auto` takes a software adapter (wgpu `DeviceType::Cpu`, e.g. lavapipe) only
//! when `WGPU_ADAPTER_NAME` names it, and says why it runs the CPU otherwise; `Gpu` takes any
//! adapter. Its own test binary because it sets `WGPU_ADAPTER_NAME` for the process.
//! Needs an adapter (lavapipe in CI); fails without one unless TACFLOW_ALLOW_NO_GPU=1.

use tacflow::SyntheticGel;
use tacflow::{BackendChoice, BackendKind, GpuContext, MarkerTracker};
use tacflow_test_support::{config, gpu_available};

fn tracker(backend: BackendChoice) -> MarkerTracker {
    let gel = SyntheticGel::default();
    let reference = gel.render(0, |_, _| (0.0, 0.0));
    MarkerTracker::from_image(&reference, &config(backend, true)).expect("tracker")
}

#[test]
fn auto_takes_a_software_adapter_only_when_named() {
    let test = "auto_takes_a_software_adapter_only_when_named";
    // One test function: the cases below change the process environment one after another.
    std::env::remove_var("WGPU_ADAPTER_NAME");
    if !gpu_available(test) {
        return;
    }
    let info = GpuContext::new().expect("adapter").adapter_info().clone();
    let software = info.device_type == wgpu::DeviceType::Cpu;
    eprintln!(
        "{test}: default adapter {} ({:?})",
        info.name, info.device_type
    );

    let auto = tracker(BackendChoice::Auto);
    if software {
        assert_eq!(auto.backend(), BackendKind::Cpu, "auto on {}", info.name);
        let notice = auto.backend_notice().expect("auto on the CPU says why");
        assert!(
            notice.contains("software") && notice.contains(&info.name),
            "notice names the skipped software adapter: {notice}"
        );
        assert!(
            notice.contains("--backend gpu"),
            "notice says how to ask: {notice}"
        );
    } else {
        assert_eq!(
            auto.backend(),
            BackendKind::Gpu,
            "auto on hardware {}",
            info.name
        );
        assert_eq!(auto.backend_notice(), None);
    }

    // `Gpu` takes whatever adapter opens, software included, and has nothing to explain.
    let gpu = tracker(BackendChoice::Gpu);
    assert_eq!(gpu.backend(), BackendKind::Gpu);
    assert_eq!(gpu.adapter_name(), Some(info.name.as_str()));
    assert_eq!(gpu.backend_notice(), None);

    // Naming the adapter is asking for it: Auto then runs on it even when it is software.
    std::env::set_var("WGPU_ADAPTER_NAME", &info.name);
    let named = tracker(BackendChoice::Auto);
    std::env::remove_var("WGPU_ADAPTER_NAME");
    assert_eq!(
        named.backend(),
        BackendKind::Gpu,
        "auto with WGPU_ADAPTER_NAME={}",
        info.name
    );
    assert_eq!(named.backend_notice(), None);

    // The CPU choice never opens a GPU and never has a notice.
    let cpu = tracker(BackendChoice::Cpu);
    assert_eq!(cpu.backend(), BackendKind::Cpu);
    assert_eq!(cpu.backend_notice(), None);
}
