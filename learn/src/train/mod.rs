//! The training side: what learns from the data side's tensors. So far the optimiser BYOL
//! pretrains with ([`lars`]) and its learning-rate schedule ([`schedule`]).

pub mod lars;
pub mod schedule;

pub use lars::{Lars, LarsConfig};
pub use schedule::WarmupCosine;
