//! The evaluation: what the paper's tables and figure are made of, computed from the run
//! directories the training side writes and, for the rollouts, from the robot again.
//!
//! - [`rollout`]: Table 2's stage: each method's predicted action for each test recording
//!   executed through a [`aurl_gym::RobotBackend`] and recorded, the produced sound's distance
//!   to the desired one on the scale of the distances between repeats.
//! - [`search`]: beyond the paper, an upper bound only a simulator allows: the cross-entropy
//!   method's closest-sounding action for each desired sound, scored as a method's prediction.

pub mod rollout;
pub mod search;
