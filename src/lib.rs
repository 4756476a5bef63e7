//! # ltvid
//!
//! Facade over the layered crates of the workspace; the end-to-end tests in `tests/` run
//! against it. See `docs/ARCHITECTURE.md` for the map.
//!
//! - [`signals`]: multisine design, detrending, DFT helpers.

pub use ltvid_signals as signals;
