//! Linear analyses of a train: natural frequencies and mode shapes, the interference
//! (Campbell) crossings, the API 617 separation check, and the frequency response; and the
//! motor's characteristic (`motor`: both motor models at locked slips).
//!
//! All of them use the linear (or linearised, for a non-linear rubber) coupling stiffness, in
//! absolute node coordinates referred to motor speed (train nodes, then rings).

pub mod campbell;
pub mod frf;
pub mod modes;
pub mod motor;
pub mod steady;

pub use campbell::{campbell, Campbell};
pub use frf::{frf, FrfPeak, FrfPeaks, FrfPoint, FrfReport};
pub use modes::{modes, separation_check, LinearModel, Modes, Separation, API617_MARGIN_PCT};
pub use motor::{motor_report, MotorPoint, MotorReport};
pub use steady::{steady, Steady};
