//! Parameter files: `--params FILE.yaml` in the ROS 2 layout,
//!
//! ```yaml
//! tacflow_sensor:          # or /**: for any node
//!   ros__parameters:
//!     namespace: /tacflow/left
//!     markers: true
//! ```
//!
//! Each parameter is the long flag of the same name (`_` or `-`), placed before the command
//! line's own flags, so that the command line wins and clap validates both alike.

use std::ffi::OsString;
use std::path::Path;

use anyhow::{bail, Context, Result};
use serde_yaml::Value;

/// `argv` with each `--params FILE` replaced by the flags its file holds for the subcommand's
/// node, ahead of the other flags.
pub fn expand(argv: Vec<OsString>) -> Result<Vec<OsString>> {
    let Some(sub) = argv.get(1).and_then(|s| s.to_str()).map(str::to_string) else {
        return Ok(argv);
    };
    let mut from_files = Vec::new();
    let mut rest = Vec::new();
    let mut it = argv.iter().skip(2);
    while let Some(a) = it.next() {
        if a == "--params" {
            let Some(file) = it.next() else {
                bail!("--params needs a file");
            };
            from_files.extend(flags_of(Path::new(file), &sub)?);
        } else if let Some(file) = a.to_str().and_then(|s| s.strip_prefix("--params=")) {
            from_files.extend(flags_of(Path::new(file), &sub)?);
        } else {
            rest.push(a.clone());
        }
    }
    let mut out: Vec<OsString> = argv[..2].to_vec();
    out.extend(from_files);
    out.extend(rest);
    Ok(out)
}

/// The node name of a subcommand in parameter files.
fn node_name(sub: &str) -> String {
    format!("tacflow_{sub}")
}

/// The flags of `file` for the node of `sub`: its `ros__parameters`, then those of `/**`.
fn flags_of(file: &Path, sub: &str) -> Result<Vec<OsString>> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    let doc: Value =
        serde_yaml::from_str(&text).with_context(|| format!("parsing {}", file.display()))?;
    let Value::Mapping(nodes) = doc else {
        bail!(
            "{}: expected `NODE: {{ros__parameters: ...}}`",
            file.display()
        );
    };
    let mut flags = Vec::new();
    for key in ["/**".to_string(), node_name(sub)] {
        let Some(node) = nodes.get(Value::String(key.clone())) else {
            continue;
        };
        let Some(Value::Mapping(params)) = node.get("ros__parameters") else {
            bail!("{}: {key} has no ros__parameters mapping", file.display());
        };
        for (k, v) in params {
            let Value::String(k) = k else {
                bail!("{}: a parameter name is not text", file.display());
            };
            let flag = format!("--{}", k.replace('_', "-"));
            match v {
                Value::Bool(true) => flags.push(flag.into()),
                Value::Bool(false) => {}
                Value::Sequence(items) => {
                    for i in items {
                        flags.push(flag.clone().into());
                        flags.push(scalar(i, file, k)?.into());
                    }
                }
                other => {
                    flags.push(flag.into());
                    flags.push(scalar(other, file, k)?.into());
                }
            }
        }
    }
    Ok(flags)
}

fn scalar(v: &Value, file: &Path, key: &str) -> Result<String> {
    Ok(match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => n.to_string(),
        Value::Bool(b) => b.to_string(),
        _ => bail!(
            "{}: parameter {key} is not a number, text or flag",
            file.display()
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_become_flags_before_the_command_line() {
        let dir = std::env::temp_dir().join(format!("tacflow-ros2-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("p.yaml");
        std::fs::write(
            &file,
            "/**:\n  ros__parameters:\n    frame_id: gel\ntacflow_sensor:\n  ros__parameters:\n    namespace: /t/left\n    markers: true\n    realtime: false\n    max_skew_ms: 20\n",
        )
        .unwrap();
        let argv: Vec<OsString> = [
            "tacflow-ros2",
            "sensor",
            "--params",
            file.to_str().unwrap(),
            "--namespace",
            "/x",
        ]
        .iter()
        .map(OsString::from)
        .collect();
        let out: Vec<String> = expand(argv)
            .unwrap()
            .into_iter()
            .map(|s| s.into_string().unwrap())
            .collect();
        assert_eq!(
            out,
            [
                "tacflow-ros2",
                "sensor",
                "--frame-id",
                "gel",
                "--namespace",
                "/t/left",
                "--markers",
                "--max-skew-ms",
                "20",
                "--namespace",
                "/x"
            ]
        );
        std::fs::write(&file, "- a list\n").unwrap();
        let argv: Vec<OsString> = ["tacflow-ros2", "pair", "--params", file.to_str().unwrap()]
            .iter()
            .map(OsString::from)
            .collect();
        assert!(expand(argv).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
