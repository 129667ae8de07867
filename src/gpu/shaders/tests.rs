//! Validates every composed WGSL module with naga (no GPU needed) and checks the registry
//! against it: each listed entry point exists and is a compute entry point, the bindings the
//! host builds its layouts from are exactly the shader's (numbers, names, access modes), the
//! struct mirrors have the sizes of their Rust twins, and the shared constants agree.

use naga::valid::{Capabilities, ValidationFlags, Validator};

use super::{Access, Binding, ShaderStage, ALL, COMMON, MAX_STORAGE_BUFFERS_PER_STAGE};
use crate::params::{
    state, Affine, ContactParams, ContactSums, Dot, FrameSums, MarkerOut, StageParams,
};

fn parse_and_validate(stage: &ShaderStage) -> naga::Module {
    let src = stage.compose();
    let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| {
        panic!(
            "{}.wgsl does not parse:\n{}",
            stage.name,
            e.emit_to_string(&src)
        )
    });
    Validator::new(ValidationFlags::all(), Capabilities::default())
        .validate(&module)
        .unwrap_or_else(|e| {
            panic!(
                "{}.wgsl does not validate:\n{}",
                stage.name,
                e.emit_to_string(&src)
            )
        });
    module
}

#[test]
fn every_stage_shader_validates_with_naga() {
    assert_eq!(ALL.len(), crate::stage::Stage::ALL.len());
    for stage in &ALL {
        let module = parse_and_validate(stage);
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

/// (binding, access, name) of a module's bound variables, in binding order.
fn shader_bindings(stage: &ShaderStage, module: &naga::Module) -> Vec<(u32, Access, String)> {
    let mut v: Vec<(u32, Access, String)> = module
        .global_variables
        .iter()
        .filter_map(|(_, g)| {
            let rb = g.binding.as_ref()?;
            assert_eq!(
                rb.group, 0,
                "{}: {:?} is not in group 0",
                stage.name, g.name
            );
            let access = match g.space {
                naga::AddressSpace::Uniform => Access::Uniform,
                naga::AddressSpace::Storage { access } if access == naga::StorageAccess::LOAD => {
                    Access::Read
                }
                naga::AddressSpace::Storage { access }
                    if access == naga::StorageAccess::LOAD | naga::StorageAccess::STORE =>
                {
                    Access::ReadWrite
                }
                other => panic!("{}: {:?} in {other:?}", stage.name, g.name),
            };
            let name = g.name.clone().expect("bound variables are named");
            Some((rb.binding, access, name))
        })
        .collect();
    v.sort_by_key(|b| b.0);
    v
}

/// The registry's table in the same form.
fn registry_bindings(bindings: &[Binding]) -> Vec<(u32, Access, String)> {
    bindings
        .iter()
        .map(|b| (b.binding, b.access, b.name.to_string()))
        .collect()
}

#[test]
fn the_registry_bindings_are_the_shaders_numbers_names_and_access_modes() {
    for stage in &ALL {
        let module = parse_and_validate(stage);
        let got = shader_bindings(stage, &module);
        assert_eq!(
            got,
            registry_bindings(stage.bindings),
            "{}: shader bindings (left) differ from the registry (right)",
            stage.name
        );
        // In order from 0, so that the host's table order is the binding order.
        for (k, b) in stage.bindings.iter().enumerate() {
            assert_eq!(b.binding, k as u32, "{}: {}", stage.name, b.name);
        }
    }
}

#[test]
fn a_binding_mismatch_is_caught() {
    // The check above must see a changed access mode or number: the same comparison on a
    // registry table edited in each way.
    let stage = &ALL[3];
    let module = parse_and_validate(stage);
    let got = shader_bindings(stage, &module);
    assert_eq!(got, registry_bindings(stage.bindings));
    let mut access = stage.bindings.to_vec();
    access[1].access = Access::ReadWrite;
    assert_ne!(got, registry_bindings(&access));
    let mut number = stage.bindings.to_vec();
    number[1].binding = 7;
    assert_ne!(got, registry_bindings(&number));
}

#[test]
fn the_storage_limit_is_the_largest_stage() {
    assert_eq!(MAX_STORAGE_BUFFERS_PER_STAGE, 10, "match_dots binds 10");
    for stage in &ALL {
        assert!(stage.storage_buffers() <= MAX_STORAGE_BUFFERS_PER_STAGE);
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
    let module = parse_and_validate(&ALL[0]);
    let want = [
        ("Params", std::mem::size_of::<StageParams>()),
        ("Dot", std::mem::size_of::<Dot>()),
        ("MarkerOut", std::mem::size_of::<MarkerOut>()),
        ("FrameSums", std::mem::size_of::<FrameSums>()),
        ("Affine", std::mem::size_of::<Affine>()),
        (
            "DetectCounts",
            std::mem::size_of::<crate::gpu::layout::DetectCounts>(),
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
    // The contact stage's own structs, declared in its file.
    let module = parse_and_validate(&super::CONTACT);
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    for (name, size) in [
        ("ContactParams", std::mem::size_of::<ContactParams>()),
        ("ContactSums", std::mem::size_of::<ContactSums>()),
    ] {
        let (handle, _) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("contact.wgsl has no struct {name}"));
        assert_eq!(layouter[handle].size as usize, size, "size of {name}");
    }
}

/// `const NAME: T = V;` appears in `src`.
fn has_const(src: &str, name: &str, ty: &str, value: &str) -> bool {
    src.contains(&format!("const {name}: {ty} = {value};"))
}

#[test]
fn shared_constants_match_the_rust_ones() {
    for (name, v) in [
        ("STATE_MATCHED", state::MATCHED),
        ("STATE_INFERRED", state::INFERRED),
        ("STATE_MISSING", state::MISSING),
    ] {
        assert!(
            has_const(COMMON, name, "u32", &format!("{v}u")),
            "{name} is not {v} in common.wgsl"
        );
    }
    assert!(has_const(COMMON, "NONE", "u32", "0xffffffffu"));
    assert_eq!(crate::params::NONE, 0xffff_ffff);
    use crate::gpu::layout::{WG_1D, WG_2D};
    for (name, v) in [("WG_2D", WG_2D), ("WG_1D", WG_1D)] {
        assert!(has_const(COMMON, name, "u32", &format!("{v}u")), "{name}");
    }
    // f32 Display prints the shortest text that parses back to the same value.
    let spread = crate::cpu::lsq::LSQ_MIN_SPREAD;
    assert!(
        has_const(COMMON, "LSQ_MIN_SPREAD", "f32", &format!("{spread}")),
        "LSQ_MIN_SPREAD is not {spread} in common.wgsl"
    );
    let field = super::FIELD.source;
    let min_nb = crate::cpu::field::FIELD_MIN_NEIGHBORS;
    assert!(
        has_const(field, "FIELD_MIN_NEIGHBORS", "u32", &format!("{min_nb}u")),
        "FIELD_MIN_NEIGHBORS is not {min_nb} in field.wgsl"
    );
    let contact = super::CONTACT.source;
    for (name, v) in [
        ("CELL_MEASURED", crate::cpu::contact::cell::MEASURED),
        ("CELL_PASSED", crate::cpu::contact::cell::PASSED),
        ("CELL_BARE_SHIFT", crate::cpu::contact::cell::BARE_SHIFT),
    ] {
        assert!(
            has_const(contact, name, "u32", &format!("{v}u")),
            "{name} is not {v} in contact.wgsl"
        );
    }
    let matching = super::MATCH_DOTS.source;
    let min_pairs = crate::cpu::match_dots::AFFINE_MIN_PAIRS;
    assert!(
        has_const(
            matching,
            "AFFINE_MIN_PAIRS",
            "u32",
            &format!("{min_pairs}u")
        ),
        "AFFINE_MIN_PAIRS is not {min_pairs} in match_dots.wgsl"
    );
}

/// The depth module's Poisson solve: validates, its registry entry is the shader's, its header
/// names its twin, and its uniform has the size of its Rust mirror.
#[cfg(feature = "depth")]
#[test]
fn the_poisson_shader_validates_and_matches_its_registry_entry() {
    let stage = &super::POISSON;
    let module = parse_and_validate(stage);
    let mut eps: Vec<&str> = module
        .entry_points
        .iter()
        .map(|e| e.name.as_str())
        .collect();
    eps.sort_unstable();
    let mut want = stage.entry_points.to_vec();
    want.sort_unstable();
    assert_eq!(eps, want, "poisson.wgsl entry points");
    assert!(module
        .entry_points
        .iter()
        .all(|e| e.stage == naga::ShaderStage::Compute));
    assert_eq!(
        shader_bindings(stage, &module),
        registry_bindings(stage.bindings)
    );
    assert!(stage.storage_buffers() <= MAX_STORAGE_BUFFERS_PER_STAGE);
    assert!(stage.source.starts_with("// poisson.wgsl:"));
    assert!(stage.source.contains("twin: src/cpu/poisson.rs"));
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    let (handle, _) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("PoissonParams"))
        .expect("struct PoissonParams");
    assert_eq!(
        layouter[handle].size as usize,
        std::mem::size_of::<crate::gpu::poisson::PoissonParams>()
    );
}

/// The depth module's lookup and marker fill: validates, its registry entry is the shader's,
/// its header names its twin, and its uniform has the size of its Rust mirror.
#[cfg(feature = "depth")]
#[test]
fn the_depth_lookup_shader_validates_and_matches_its_registry_entry() {
    let stage = &super::DEPTH_LOOKUP;
    let module = parse_and_validate(stage);
    let mut eps: Vec<&str> = module
        .entry_points
        .iter()
        .map(|e| e.name.as_str())
        .collect();
    eps.sort_unstable();
    let mut want = stage.entry_points.to_vec();
    want.sort_unstable();
    assert_eq!(eps, want, "depth_lookup.wgsl entry points");
    assert!(module
        .entry_points
        .iter()
        .all(|e| e.stage == naga::ShaderStage::Compute));
    assert_eq!(
        shader_bindings(stage, &module),
        registry_bindings(stage.bindings)
    );
    assert!(stage.storage_buffers() <= MAX_STORAGE_BUFFERS_PER_STAGE);
    assert!(stage.source.starts_with("// depth_lookup.wgsl:"));
    assert!(stage.source.contains("twin: src/cpu/depth_lookup.rs"));
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    let (handle, _) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("DepthLookupParams"))
        .expect("struct DepthLookupParams");
    assert_eq!(
        layouter[handle].size as usize,
        std::mem::size_of::<crate::gpu::depth_lookup::DepthLookupParams>()
    );
}
