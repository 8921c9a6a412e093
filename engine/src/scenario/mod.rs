//! The scenario file of SPEC.md sections 7 and 8: parse, validate, resolve into a [`Train`].
//!
//! Every key carries its unit; omitted keys take the paper's values; an unknown key, a wrong
//! type or an out-of-range value is an [`Error`] naming the key, the value and the allowed range.
//! The presets in `scenarios/` are embedded in the binary.
//!
//! Split by concern: [`schema`] the serde types of the file, `check` the value checks shared by
//! every key (range messages), `resolve` the resolution of the motor, couplings, settings and
//! S-N curves, `tree` the train (the paper shorthand or a general tree of nodes and elements,
//! referral to motor speed, the ring designs).
//!
//! Decisions where SPEC.md is silent:
//! - `rubber_stiffness_scale` (hardness) also multiplies `linearised_stiffness_nm_per_rad`: a
//!   harder rubber is stiffer in every analysis, linear or not.
//! - Detuning scales compose: a ring's value is design (or override) x the common
//!   `[absorber]` scale x the ring's own scale (`[absorber.motor]` / `[absorber.compressor]` in
//!   the shorthand, the `[[absorber.ring]]` entry's in a general train).
//! - The absorber is designed on the scenario's own inertias with the design rubber stiffness;
//!   a study that must keep the ring fixed while the machine varies sets explicit overrides.
//! - `dt_s` must resolve twice the line frequency with at least 10 steps a cycle, and
//!   `pullin_speed_pu` lies in (0, 1.1) where the torque curves are defined.

mod check;
pub mod drive;
mod resolve;
pub mod schema;
mod tree;
mod windings;

pub use resolve::{rk4_damped_bound, rk4_gain, DampedBound, RK4_DAMPED_MARGIN, RK4_MODE_BOUND};
pub use schema::*;

use crate::error::{Error, Result};
use crate::model::Train;

impl Scenario {
    /// Parses TOML text; `origin` names the file or preset in messages.
    ///
    /// ```
    /// let s = torsim_engine::scenario::Scenario::from_toml_str("[train]\nmotor_inertia_kgm2 = 150.0", "x").unwrap();
    /// assert_eq!(s.train.motor_inertia_kgm2, Some(150.0));
    /// let e = torsim_engine::scenario::Scenario::from_toml_str("[train]\nmotr_inertia = 1.0", "x").unwrap_err();
    /// assert!(e.to_string().contains("motr_inertia"));
    /// ```
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        let mut s = toml::from_str::<Scenario>(text).map_err(|e| {
            let mut message = e.message().trim().replace('\n', " ");
            if let Some(span) = e.span() {
                let line_no = text[..span.start.min(text.len())].matches('\n').count() + 1;
                let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
                message = format!("line {line_no} (`{line}`): {message}");
            }
            Error::Parse {
                origin: origin.to_string(),
                message,
            }
        })?;
        s.normalise()?;
        Ok(s)
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        let text = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .ok_or_else(|| Error::UnknownScenario(name.to_string()))?;
        Self::from_toml_str(text, name)
    }

    /// Whether the scenario uses the general form (`[[train.node]]`) rather than the paper
    /// shorthand.
    pub fn is_general(&self) -> bool {
        !self.train.node.is_empty()
    }

    /// Refuses a scenario that mixes the shorthand and the general form, then fills the
    /// defaults that the serialised form must carry (so that every variable key of a study has
    /// a nominal value): the shorthand's inertias, `[coupling]` and absorber design for a
    /// shorthand scenario, a coupling element's `[coupling]` keys in a general one, and for a
    /// motor modelled by its windings the supply's, the field's and the events' optional
    /// numeric keys (`windings::fill_defaults`).
    pub fn normalise(&mut self) -> Result<()> {
        tree::check_form(self)?;
        if self.is_general() {
            for e in &mut self.train.element {
                if e.kind == "coupling" {
                    tree::fill_coupling_defaults(e);
                }
            }
        } else {
            let t = &mut self.train;
            t.motor_inertia_kgm2.get_or_insert(SHORTHAND_INERTIA_KGM2.0);
            t.compressor_inertia_kgm2
                .get_or_insert(SHORTHAND_INERTIA_KGM2.1);
            self.coupling.get_or_insert_with(CouplingSpec::default);
            let a = &mut self.absorber;
            a.placement.get_or_insert(crate::model::Placement::None);
            a.mass_ratio.get_or_insert(SHORTHAND_ABSORBER.0);
            a.design_rubber_stiffness_nm_per_rad
                .get_or_insert(SHORTHAND_ABSORBER.1);
            a.motor.get_or_insert_with(RingScales::default);
            a.compressor.get_or_insert_with(RingScales::default);
        }
        windings::fill_defaults(self);
        Ok(())
    }

    /// Validates every value and resolves defaults, the train (shorthand or general), the
    /// absorber designs, overrides and scales.
    pub fn resolve(&self) -> Result<Train> {
        resolve::resolve(self)
    }

    /// Validates and resolves `[motor]` (and `[supply]`) alone (`torsim motor`).
    pub fn resolve_motor(&self) -> Result<crate::model::Motor> {
        resolve::motor_and_supply(self)
    }
}

/// The built-in presets: `(name, TOML text)`.
pub const PRESETS: [(&str, &str); 18] = [
    (
        "paper-fig08",
        include_str!("../../../scenarios/paper-fig08.toml"),
    ),
    (
        "paper-fig09",
        include_str!("../../../scenarios/paper-fig09.toml"),
    ),
    (
        "paper-fig10",
        include_str!("../../../scenarios/paper-fig10.toml"),
    ),
    (
        "paper-fig14",
        include_str!("../../../scenarios/paper-fig14.toml"),
    ),
    (
        "paper-fig15",
        include_str!("../../../scenarios/paper-fig15.toml"),
    ),
    (
        "paper-fig17",
        include_str!("../../../scenarios/paper-fig17.toml"),
    ),
    (
        "paper-fig15-study",
        include_str!("../../../scenarios/paper-fig15-study.toml"),
    ),
    (
        "paper-fig17-general",
        include_str!("../../../scenarios/paper-fig17-general.toml"),
    ),
    (
        "general-gearbox-2casing",
        include_str!("../../../scenarios/general-gearbox-2casing.toml"),
    ),
    (
        "general-integrally-geared",
        include_str!("../../../scenarios/general-integrally-geared.toml"),
    ),
    (
        "sync-dol-start",
        include_str!("../../../scenarios/sync-dol-start.toml"),
    ),
    (
        "sync-fault-abc",
        include_str!("../../../scenarios/sync-fault-abc.toml"),
    ),
    (
        "sync-fault-bc",
        include_str!("../../../scenarios/sync-fault-bc.toml"),
    ),
    (
        "induction-dol-pump",
        include_str!("../../../scenarios/induction-dol-pump.toml"),
    ),
    (
        "induction-bus-transfer",
        include_str!("../../../scenarios/induction-bus-transfer.toml"),
    ),
    (
        "induction-star-delta",
        include_str!("../../../scenarios/induction-star-delta.toml"),
    ),
    (
        "lci-compressor-ramp",
        include_str!("../../../scenarios/lci-compressor-ramp.toml"),
    ),
    (
        "pwm-compressor-ramp",
        include_str!("../../../scenarios/pwm-compressor-ramp.toml"),
    ),
];
