//! `cargo bench -p ltvid-estimator --bench fit`
#![allow(missing_docs)]
fn main() {}
