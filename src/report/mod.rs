//! Reports and figures: `torsim paper` ([`paper`]), `torsim report` ([`study`]) with its
//! start-up assessment pages ([`assessment`]), the stacked line panels ([`plot`]) and the
//! study-report charts ([`charts`]).

pub mod assessment;
pub mod charts;
pub mod paper;
pub mod plot;
pub mod study;
