//! aurl-pipeline: the paper's protocol as a library. [`protocol::run`] makes every stage from
//! collection to Tables 1 and 2 and the data-scaling figure, cached by fingerprint under one
//! directory, over whatever robot backend its caller's factory makes (the `aurl` command passes
//! the simulator's); [`report`] writes the run's report page. A stage records the command line
//! that remakes it by hand, in words the caller supplies ([`protocol::StageCommands`]): the
//! `aurl` command writes its own, so that this crate knows no command-line parser.

pub mod plot;
pub mod protocol;
pub mod report;
