//! **Stage 2, the slow part.** Takes the record; gives its small signal and its slow part
//! (`detrend`: `[detrend]`'s line plus K (co)sines, or the raw signals in large-signal
//! mode), and a simulated experiment's validation record treated the same way
//! (`validation`).

pub mod detrend;
pub mod leakage;
pub mod static_map;
pub mod tones;
pub(crate) mod validation;
