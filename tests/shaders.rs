//! Validates every composed WGSL module with naga (no GPU needed) and checks that the registry's
//! entry points exist, are compute entry points, and that the struct mirrors have the sizes of
//! their Rust twins.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use tacflow::gpu::shaders::{ShaderStage, ALL};

fn parse_and_validate(stage: &ShaderStage) -> (naga::Module, naga::valid::ModuleInfo) {
    let src = stage.compose();
    let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| {
        panic!(
            "{}.wgsl does not parse:\n{}",
            stage.name,
            e.emit_to_string(&src)
        )
    });
    let info = Validator::new(ValidationFlags::all(), Capabilities::default())
        .validate(&module)
        .unwrap_or_else(|e| {
            panic!(
                "{}.wgsl does not validate:\n{}",
                stage.name,
                e.emit_to_string(&src)
            )
        });
    (module, info)
}

#[test]
fn every_stage_shader_validates_with_naga() {
    assert_eq!(ALL.len(), 5);
    for stage in &ALL {
        let (module, _) = parse_and_validate(stage);
        for ep in stage.entry_points {
            let found = module
                .entry_points
                .iter()
                .find(|e| e.name == *ep)
                .unwrap_or_else(|| panic!("{}.wgsl has no entry point {ep}", stage.name));
            assert_eq!(found.stage, naga::ShaderStage::Compute, "{ep}");
        }
        assert_eq!(
            module.entry_points.len(),
            stage.entry_points.len(),
            "{}.wgsl has entry points the registry does not list",
            stage.name
        );
    }
}

#[test]
fn every_stage_file_has_a_header_naming_its_cpu_twin() {
    for stage in &ALL {
        let first = stage.source.lines().next().unwrap_or("");
        assert!(
            first.starts_with(&format!("// {}.wgsl:", stage.name)),
            "{}: header line is {first:?}",
            stage.name
        );
        assert!(
            stage
                .source
                .contains(&format!("twin: src/cpu/{}.rs", stage.name)),
            "{} does not name its CPU twin",
            stage.name
        );
        assert!(stage.source.contains("Algorithm"), "{}", stage.name);
    }
}

#[test]
fn wgsl_struct_mirrors_have_the_rust_sizes() {
    let (module, _) = parse_and_validate(&ALL[0]);
    let want = [
        (
            "Params",
            std::mem::size_of::<tacflow::params::StageParams>(),
        ),
        ("Dot", std::mem::size_of::<tacflow::params::Dot>()),
        (
            "MarkerOut",
            std::mem::size_of::<tacflow::params::MarkerOut>(),
        ),
        (
            "FrameSums",
            std::mem::size_of::<tacflow::params::FrameSums>(),
        ),
        ("Affine", std::mem::size_of::<tacflow::params::Affine>()),
        (
            "DetectCounts",
            std::mem::size_of::<tacflow::gpu::layout::DetectCounts>(),
        ),
    ];
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    for (name, size) in want {
        let (handle, _) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("common.wgsl has no struct {name}"));
        assert_eq!(layouter[handle].size as usize, size, "size of {name}");
    }
}

#[test]
fn state_constants_match_the_rust_ones() {
    let src = tacflow::gpu::shaders::COMMON;
    use tacflow::params::state;
    for (name, v) in [
        ("STATE_MATCHED", state::MATCHED),
        ("STATE_INFERRED", state::INFERRED),
        ("STATE_MISSING", state::MISSING),
    ] {
        assert!(
            src.contains(&format!("const {name}: u32 = {v}u;")),
            "{name} is not {v} in common.wgsl"
        );
    }
    assert!(src.contains("const NONE: u32 = 0xffffffffu;"));
    use tacflow::gpu::layout::{WG_1D, WG_2D, WG_REDUCE};
    for (name, v) in [("WG_2D", WG_2D), ("WG_1D", WG_1D), ("WG_REDUCE", WG_REDUCE)] {
        assert!(
            src.contains(&format!("const {name}: u32 = {v}u;")),
            "{name}"
        );
    }
}
