//! Reports and figures: `torsim paper` ([`paper`]) and the plotting helpers ([`plot`]).

pub mod paper;
pub mod plot;
