//! [`Message`]: each message type's ROS 2 name, `.msg` definition and the types its fields use,
//! and from them its `ros2msg` schema (the format of MCAP's ROS 2 schemas, rosbag2's and
//! Foxglove's).

/// The line between a schema's definitions (rosbag2 and Foxglove write 80 `=`).
const SEPARATOR: &str =
    "================================================================================";

/// A ROS 2 message type.
pub trait Message {
    /// The type's full name, `package/msg/Name`.
    const NAME: &'static str;
    /// Its `.msg` definition.
    const DEFINITION: &'static str;

    /// Appends `(name, definition)` of every message type its fields use, directly or through
    /// another, each once, depth first.
    fn dependencies(out: &mut Vec<(&'static str, &'static str)>);

    /// The `ros2msg` schema: the definition, then each dependency's after a line of `=` and a
    /// `MSG: package/Name` line.
    fn schema() -> String {
        let mut deps = Vec::new();
        Self::dependencies(&mut deps);
        let mut s = Self::DEFINITION.trim_end().to_string();
        s.push('\n');
        for (name, def) in deps {
            s.push_str(SEPARATOR);
            s.push_str("\nMSG: ");
            s.push_str(&name.replacen("/msg/", "/", 1));
            s.push('\n');
            s.push_str(def.trim_end());
            s.push('\n');
        }
        s
    }
}

/// Implements [`Message`] for `$ty`, named `$name`, defined by the file `$file` (relative to
/// this crate's root), whose fields use the message types `$dep`.
macro_rules! message {
    ($ty:ty, $name:literal, $file:literal, [$($dep:ty),*]) => {
        impl $crate::schema::Message for $ty {
            const NAME: &'static str = $name;
            const DEFINITION: &'static str =
                include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/", $file));

            #[allow(unused_variables)]
            fn dependencies(out: &mut Vec<(&'static str, &'static str)>) {
                $(
                    if !out.iter().any(|(n, _)| *n == <$dep as $crate::schema::Message>::NAME) {
                        out.push((
                            <$dep as $crate::schema::Message>::NAME,
                            <$dep as $crate::schema::Message>::DEFINITION,
                        ));
                    }
                    <$dep as $crate::schema::Message>::dependencies(out);
                )*
            }
        }
    };
}
pub(crate) use message;
