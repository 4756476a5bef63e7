//! No code: this crate only turns on dependency features, so that the applications'
//! own builds (`cargo xtask`, the Python package) have the feature set of the workspace's
//! test build and reuse its artifacts (see `Cargo.toml`).
