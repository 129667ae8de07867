//! Every message struct against its `.msg` file: the same fields in the same order with the
//! same types, so that the CDR written here is what a node generated from the package reads
//! (CDR is the fields in order, without names or tags). The Rust side is traced through serde
//! (`serde-reflection`), exactly as the encoder sees it, not from a list kept by hand.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_reflection::{ContainerFormat, Format, Named, Tracer, TracerConfig};
use tacflow_msgs::{geometry_msgs, sensor_msgs, std_msgs, tactile, Message};

/// `(file, type name)` of every `.msg` file of the workspace: tacflow_msgs' and the standard
/// ones bundled in this crate.
fn msg_files() -> Vec<(PathBuf, String)> {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut dirs = vec![crate_dir.join("../../ros/tacflow_msgs/msg")];
    for pkg in std::fs::read_dir(crate_dir.join("msg")).unwrap() {
        let pkg = pkg.unwrap().path();
        if pkg.is_dir() {
            dirs.push(pkg);
        }
    }
    let mut out = Vec::new();
    for d in dirs {
        for f in std::fs::read_dir(&d).unwrap() {
            let f = f.unwrap().path();
            if f.extension().is_some_and(|e| e == "msg") {
                let name = f.file_stem().unwrap().to_str().unwrap().to_string();
                out.push((f, name));
            }
        }
    }
    out.sort();
    out
}

/// A `.msg` field type as serde-reflection describes the Rust field that must hold it.
fn format_of(ros_type: &str) -> Format {
    if let Some(inner) = ros_type.strip_suffix("[]") {
        return match inner {
            // uint8[] is serde_bytes: one length and the bytes, as CDR's sequence of octets.
            "uint8" => Format::Bytes,
            _ => Format::Seq(Box::new(format_of(inner))),
        };
    }
    if let Some((inner, n)) = ros_type.strip_suffix(']').and_then(|t| t.split_once('[')) {
        return Format::TupleArray {
            content: Box::new(format_of(inner)),
            size: n.parse().expect("a fixed array size"),
        };
    }
    match ros_type {
        "bool" => Format::Bool,
        "uint8" | "byte" | "char" => Format::U8,
        "int32" => Format::I32,
        "uint32" => Format::U32,
        "uint64" => Format::U64,
        "float32" => Format::F32,
        "float64" => Format::F64,
        "string" => Format::Str,
        other => {
            assert!(
                other.chars().next().unwrap().is_ascii_uppercase() || other.contains('/'),
                "unknown .msg type {other}"
            );
            // A message type: `pkg/Name` or `Name` of the same package; the Rust struct has
            // the ROS name.
            Format::TypeName(other.rsplit('/').next().unwrap().to_string())
        }
    }
}

/// The fields of a `.msg` file, `(type, name)`, and its constants, `(type, name, value)`.
type Parsed = (Vec<(String, String)>, Vec<(String, String, String)>);

fn parse(text: &str) -> Parsed {
    let (mut fields, mut constants) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let line = line.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let ty = words.next().unwrap().to_string();
        let rest: Vec<&str> = words.collect();
        let joined = rest.join(" ");
        if let Some((name, value)) = joined.split_once('=') {
            constants.push((ty, name.trim().to_string(), value.trim().to_string()));
        } else {
            // `TYPE NAME [DEFAULT]`.
            fields.push((ty, rest[0].to_string()));
        }
    }
    (fields, constants)
}

fn traced() -> BTreeMap<String, ContainerFormat> {
    let mut tracer = Tracer::new(TracerConfig::default());
    tracer
        .trace_simple_type::<tactile::TactileFeatures>()
        .unwrap();
    tracer.trace_simple_type::<tactile::MarkerField>().unwrap();
    tracer.trace_simple_type::<tactile::PairFeatures>().unwrap();
    tracer.trace_simple_type::<tactile::PlacingState>().unwrap();
    tracer.trace_simple_type::<tactile::NodeState>().unwrap();
    tracer
        .trace_simple_type::<sensor_msgs::CompressedImage>()
        .unwrap();
    tracer.trace_simple_type::<sensor_msgs::Image>().unwrap();
    tracer.trace_simple_type::<std_msgs::Bool>().unwrap();
    tracer
        .trace_simple_type::<geometry_msgs::PoseStamped>()
        .unwrap();
    tracer
        .trace_simple_type::<geometry_msgs::TwistStamped>()
        .unwrap();
    tracer
        .trace_simple_type::<geometry_msgs::WrenchStamped>()
        .unwrap();
    tracer.registry().unwrap()
}

#[test]
fn every_rust_message_has_the_fields_of_its_msg_file_in_order() {
    let registry = traced();
    let files = msg_files();
    assert!(files.len() >= 19, "found only {} .msg files", files.len());
    for (path, name) in &files {
        let (fields, _) = parse(&std::fs::read_to_string(path).unwrap());
        let Some(ContainerFormat::Struct(rust)) = registry.get(name) else {
            panic!("{}: no Rust struct {name} traced", path.display());
        };
        let want: Vec<Named<Format>> = fields
            .iter()
            .map(|(ty, field)| Named {
                name: field.clone(),
                value: format_of(ty),
            })
            .collect();
        assert_eq!(rust, &want, "{}", path.display());
    }
    // And no traced struct lacks a file.
    for name in registry.keys() {
        assert!(
            files.iter().any(|(_, n)| n == name),
            "the Rust message {name} has no .msg file"
        );
    }
}

#[test]
fn the_marker_states_are_the_msg_constants() {
    let (_, constants) = parse(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros/tacflow_msgs/msg/Marker.msg"),
        )
        .unwrap(),
    );
    let rust = [
        ("MATCHED", tactile::Marker::MATCHED),
        ("INFERRED", tactile::Marker::INFERRED),
        ("MISSING", tactile::Marker::MISSING),
    ];
    assert_eq!(constants.len(), rust.len());
    for ((ty, name, value), (rust_name, rust_value)) in constants.iter().zip(rust) {
        assert_eq!((ty.as_str(), name.as_str()), ("uint8", rust_name));
        assert_eq!(value.parse::<u8>().unwrap(), rust_value);
    }
}

#[test]
fn the_cmake_list_names_every_tacflow_msg_file() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros/tacflow_msgs");
    let cmake = std::fs::read_to_string(root.join("CMakeLists.txt")).unwrap();
    for (path, name) in msg_files() {
        if path.starts_with(&root) {
            assert!(
                cmake.contains(&format!("\"msg/{name}.msg\"")),
                "CMakeLists.txt does not generate {name}"
            );
        }
    }
}

#[test]
fn schemas_hold_every_dependency_once() {
    let s = tactile::MarkerField::schema();
    assert!(s.starts_with(tactile::MarkerField::DEFINITION.trim_end()));
    for dep in [
        "MSG: std_msgs/Header\n",
        "MSG: builtin_interfaces/Time\n",
        "MSG: tacflow_msgs/Marker\n",
    ] {
        assert_eq!(s.matches(dep).count(), 1, "{dep} in\n{s}");
    }
    let pose = geometry_msgs::PoseStamped::schema();
    for dep in [
        "MSG: std_msgs/Header\n",
        "MSG: geometry_msgs/Pose\n",
        "MSG: geometry_msgs/Point\n",
        "MSG: geometry_msgs/Quaternion\n",
    ] {
        assert_eq!(pose.matches(dep).count(), 1, "{dep} in\n{pose}");
    }
}
