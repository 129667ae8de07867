//! tacflow-msgs' integration tests: the Rust types against the `.msg` files.

mod msg_files;
