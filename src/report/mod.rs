//! Reports and figures: `torsim paper` ([`paper`]), `torsim report` ([`study`]), the stacked
//! line panels ([`plot`]) and the study-report charts ([`charts`]).

pub mod charts;
pub mod paper;
pub mod plot;
pub mod study;
