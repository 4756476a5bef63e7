//! **Stage 1, the record.** Takes the checked experiment (`config`); gives the record a
//! run starts from, simulated by `[simulate]` or read from `[data]`'s CSV (`load`), with a
//! simulation's truth beside it (`truth`) and the excitation's period read against the
//! declared one (`period`).

pub mod csv;
pub(crate) mod load;
pub mod period;
pub mod truth;

pub use csv::read_csv;
