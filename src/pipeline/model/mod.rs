//! **Stage 3, the model.** Takes the small signal and the checked `[model]` and
//! `[estimator]`; gives the fitted LTV estimate: the estimator of the settings
//! (`estimator`), the noise path through the loop (`noise`: simulated, given or fitted
//! controller), the memory the fit will take (`limits`), the output's
//! delay behind the input, given or estimated (`delay`), the candidate structures
//! (`candidates`) and the structure search among them (`search`), each candidate scored
//! by its simulation through the loop (`simulate`).

pub(crate) mod candidates;
pub(crate) mod choose;
pub mod delay;
pub(crate) mod estimator;
pub(crate) mod limits;
pub mod noise;
pub mod search;
pub(crate) mod simulate;
