//! Every metric declared once: name, unit, scope, type, cross-check tolerance and accessor.
//!
//! The JSON keys (serde field names of [`Metrics`], [`ElementMetrics`], [`RingMetrics`]),
//! the Parquet columns of the studies, the cross-check list and the study summaries are all
//! derived from the three tables here: [`MAIN`] (SPEC.md section 5, the main coupling),
//! [`ELEMENT`] (section 8.4, per train element) and [`RING`] (per ring). A test holds the
//! serde keys equal to these names, so a new metric is one line here plus its field.
//!
//! Column names of a train's outputs ([`columns`]): a main metric is its key; an element's is
//! `elem_<element>_<key>`, a ring's `ring_<ring>_<key>` (names are letters, digits and `_`,
//! so every column is a plain SQL identifier).

use super::{ElementMetrics, Metrics, RingMetrics};
use crate::engine::Outcome;
use crate::model::Train;

/// A metric's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A number (or null).
    Num(Option<f64>),
    /// A flag.
    Flag(bool),
}

impl Value {
    /// As `f64`: NaN for null, 0/1 for a flag.
    pub fn f64(self) -> f64 {
        match self {
            Value::Num(x) => x.unwrap_or(f64::NAN),
            Value::Flag(b) => b as u8 as f64,
        }
    }
}

/// How a backend's value is compared with the CPU `f64` reference (`torsim crosscheck`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Check {
    /// Relative difference, with the tolerance (`None`: reported only).
    Relative(Option<f64>),
    /// Absolute difference in seconds, with the tolerance (`None`: reported only).
    Seconds(Option<f64>),
    /// Absolute difference in per unit, with the tolerance (`None`: reported only): a
    /// smallest value that may be near zero (the terminal voltage in a fault), where a
    /// relative difference measures nothing.
    PerUnit(Option<f64>),
    /// Not compared as a number (flags, derived values).
    Not,
}

/// Where a metric lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// The start-up (SPEC.md section 5, the main coupling).
    Main,
    /// One train element.
    Element,
    /// One ring.
    Ring,
    /// One element in one event's window (SPEC.md 9.5).
    Event,
}

/// Which elements have a column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Needs {
    /// Every element.
    Always,
    /// Elements with an S-N curve of their own (rainflow cycles and damage; the main
    /// coupling's are the main metrics).
    SnCurve,
    /// Elements with a rainflow count (the main coupling, an S-N curve or a vibratory rating).
    Rainflow,
    /// Elements with a vibratory rating `T_KW`.
    Vibratory,
    /// A main metric of a motor modelled by its windings (SPEC.md 9.5).
    Windings,
    /// A train on a drive (`[drive]`): its steady range (issue 23, a study's sample).
    Drive,
}

/// What an element has, for its columns ([`Needs`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Has {
    /// An S-N curve of its own.
    pub sn_curve: bool,
    /// A rainflow count.
    pub rainflow: bool,
    /// A vibratory rating.
    pub vibratory: bool,
    /// A drive (`[drive]`).
    pub drive: bool,
}

impl Has {
    fn has(self, n: Needs) -> bool {
        match n {
            Needs::Always => true,
            Needs::SnCurve => self.sn_curve,
            Needs::Rainflow => self.rainflow,
            Needs::Vibratory => self.vibratory,
            Needs::Windings => false,
            Needs::Drive => self.drive,
        }
    }
}

/// One declared metric of records of type `T`.
#[derive(Clone, Copy, Debug)]
pub struct Def<T: 'static> {
    /// Key (JSON key, Parquet column or column suffix).
    pub key: &'static str,
    /// Unit as printed (`deg`, `% rated`, `s`, `N m`, `1`).
    pub unit: &'static str,
    /// Whether it is a flag.
    pub flag: bool,
    /// Cross-check.
    pub check: Check,
    /// Where the column exists (element rainflow, damage and rating columns are not on every
    /// element).
    pub needs: Needs,
    /// One-line description.
    pub doc: &'static str,
    /// The value of a record.
    pub get: fn(&T) -> Value,
}

const fn num<T>(
    key: &'static str,
    unit: &'static str,
    check: Check,
    doc: &'static str,
    get: fn(&T) -> Value,
) -> Def<T> {
    Def {
        key,
        unit,
        flag: false,
        check,
        needs: Needs::Always,
        doc,
        get,
    }
}

const PEAK: Check = Check::Relative(Some(5e-3));
const TIME: Check = Check::Seconds(Some(5e-3));
/// A smallest voltage: 5e-3 p.u. absolute, the peaks' relative tolerance at rated voltage.
const LOW_PU: Check = Check::PerUnit(Some(5e-3));
const REPORT: Check = Check::Relative(None);

/// SPEC.md section 5: the start-up's metrics, for the main coupling.
pub const MAIN: [Def<Metrics>; 20] = [
    num(
        "max_pp_deflection_deg",
        "deg",
        PEAK,
        "largest difference of consecutive turning points of the main coupling twist",
        |m| Value::Num(Some(m.max_pp_deflection_deg)),
    ),
    num(
        "max_abs_deflection_deg",
        "deg",
        REPORT,
        "largest absolute main coupling twist",
        |m| Value::Num(Some(m.max_abs_deflection_deg)),
    ),
    num(
        "max_coupling_torque_pct",
        "% rated",
        PEAK,
        "largest total main coupling torque",
        |m| Value::Num(Some(m.max_coupling_torque_pct)),
    ),
    num(
        "max_elastic_torque_pct",
        "% rated",
        PEAK,
        "largest elastic main coupling torque",
        |m| Value::Num(Some(m.max_elastic_torque_pct)),
    ),
    num(
        "max_dynamic_torque_pct",
        "% rated",
        REPORT,
        "largest elastic torque less the rigid-train torque",
        |m| Value::Num(Some(m.max_dynamic_torque_pct)),
    ),
    num(
        "t_pullin_s",
        "s",
        TIME,
        "pull-in time (null if never)",
        |m| Value::Num(m.t_pullin_s),
    ),
    Def {
        key: "reached_pullin",
        unit: "1",
        flag: true,
        check: Check::Not,
        needs: Needs::Always,
        doc: "the motor reached the pull-in speed",
        get: |m| Value::Flag(m.reached_pullin),
    },
    num(
        "t_cross_s",
        "s",
        TIME,
        "first time the excitation falls to the base natural frequency",
        |m| Value::Num(m.t_cross_s),
    ),
    num(
        "transient_duration_s",
        "s",
        Check::Seconds(None),
        "first to last instant with a dynamic torque >= 0.5 rated",
        |m| Value::Num(Some(m.transient_duration_s)),
    ),
    num(
        "max_absorber_deflection_deg_motor",
        "deg",
        PEAK,
        "largest ring deflection on the motor side of the main coupling",
        |m| Value::Num(m.max_absorber_deflection_deg_motor),
    ),
    num(
        "max_absorber_deflection_deg_compressor",
        "deg",
        PEAK,
        "largest ring deflection on the far side of the main coupling",
        |m| Value::Num(m.max_absorber_deflection_deg_compressor),
    ),
    num(
        "rainflow_cycles",
        "1",
        REPORT,
        "rainflow cycles of the main coupling's elastic torque",
        |m| Value::Num(Some(m.rainflow_cycles)),
    ),
    num(
        "fatigue_damage",
        "1",
        REPORT,
        "Miner damage per start ([fatigue] S-N curve)",
        |m| Value::Num(Some(m.fatigue_damage)),
    ),
    num(
        "safe_starts",
        "1",
        Check::Not,
        "1 / fatigue_damage (null when 0)",
        |m| Value::Num(m.safe_starts),
    ),
    Def {
        key: "left_fit_range",
        unit: "1",
        flag: true,
        check: Check::Not,
        needs: Needs::Always,
        doc: "a non-linear rubber left its 2 deg fit range",
        get: |m| Value::Flag(m.left_fit_range),
    },
    Def {
        key: "max_airgap_torque_pct",
        unit: "% rated",
        flag: false,
        check: PEAK,
        needs: Needs::Windings,
        doc: "largest air-gap torque of the motor's windings",
        get: |m| Value::Num(m.max_airgap_torque_pct),
    },
    Def {
        key: "max_stator_current_pu",
        unit: "p.u.",
        flag: false,
        check: PEAK,
        needs: Needs::Windings,
        doc: "largest stator phase current over the rated peak phase current",
        get: |m| Value::Num(m.max_stator_current_pu),
    },
    Def {
        key: "min_terminal_voltage_pu",
        unit: "p.u.",
        flag: false,
        check: LOW_PU,
        needs: Needs::Windings,
        doc: "smallest terminal voltage over the rated peak phase voltage",
        get: |m| Value::Num(m.min_terminal_voltage_pu),
    },
    Def {
        key: "drive_min_margin_pct",
        unit: "%",
        flag: false,
        check: Check::Not,
        needs: Needs::Drive,
        doc: "smallest separation of any mode from any drive component over the operating range (0: a crossing in it)",
        get: |m| Value::Num(m.drive_min_margin_pct),
    },
    Def {
        key: "drive_crossings_in_range",
        unit: "1",
        flag: false,
        check: Check::Not,
        needs: Needs::Drive,
        doc: "crossings of a mode by a drive component in the operating range",
        get: |m| Value::Num(m.drive_crossings_in_range),
    },
];

/// SPEC.md section 8.4: per train element.
pub const ELEMENT: [Def<ElementMetrics>; 14] = [
    num(
        "max_pp_twist_deg",
        "deg",
        PEAK,
        "largest difference of consecutive turning points of the physical twist",
        |m| Value::Num(Some(m.max_pp_twist_deg)),
    ),
    num(
        "max_abs_twist_deg",
        "deg",
        PEAK,
        "largest absolute physical twist",
        |m| Value::Num(Some(m.max_abs_twist_deg)),
    ),
    num(
        "max_torque_pct",
        "% rated",
        PEAK,
        "largest total torque",
        |m| Value::Num(Some(m.max_torque_pct)),
    ),
    num(
        "max_elastic_torque_pct",
        "% rated",
        PEAK,
        "largest elastic torque",
        |m| Value::Num(Some(m.max_elastic_torque_pct)),
    ),
    num(
        "max_dynamic_torque_pct",
        "% rated",
        PEAK,
        "largest elastic torque less the rigid-train torque",
        |m| Value::Num(Some(m.max_dynamic_torque_pct)),
    ),
    num(
        "max_torque_nm",
        "N m",
        PEAK,
        "largest total torque on the element's own shaft",
        |m| Value::Num(Some(m.max_torque_nm)),
    ),
    num(
        "steady_torque_nm",
        "N m",
        Check::Not,
        "steady torque at synchronism on the element's own shaft (the load beyond it)",
        |m| Value::Num(Some(m.steady_torque_nm)),
    ),
    Def {
        key: "rainflow_cycles",
        unit: "1",
        flag: false,
        check: REPORT,
        needs: Needs::SnCurve,
        doc: "rainflow cycles of the elastic torque",
        get: |m| Value::Num(m.rainflow_cycles),
    },
    Def {
        key: "fatigue_damage",
        unit: "1",
        flag: false,
        check: Check::Relative(Some(2e-2)),
        needs: Needs::SnCurve,
        doc: "Miner damage per start (the element's S-N curve)",
        get: |m| Value::Num(m.fatigue_damage),
    },
    Def {
        key: "max_cycle_amplitude_nm",
        unit: "N m",
        flag: false,
        check: PEAK,
        needs: Needs::Rainflow,
        doc: "largest rainflow amplitude of the elastic torque on the element's own shaft",
        get: |m| Value::Num(m.max_cycle_amplitude_nm),
    },
    Def {
        key: "vibratory_cycles",
        unit: "1",
        flag: false,
        check: REPORT,
        needs: Needs::Vibratory,
        doc: "rainflow cycles with an amplitude above the vibratory rating T_KW",
        get: |m| Value::Num(m.vibratory_cycles),
    },
    Def {
        key: "vibratory_share",
        unit: "1",
        flag: false,
        check: REPORT,
        needs: Needs::Vibratory,
        doc: "their share of the element's rainflow cycles",
        get: |m| Value::Num(m.vibratory_share),
    },
    Def {
        key: "steady_vibratory_torque_nm",
        unit: "N m",
        flag: false,
        check: Check::Not,
        needs: Needs::Drive,
        doc: "worst steady vibratory torque over the drive's operating range (components in phase) on the element's own shaft",
        get: |m| Value::Num(m.steady_vibratory_torque_nm),
    },
    Def {
        key: "steady_vibratory_speed_rpm",
        unit: "rpm",
        flag: false,
        check: Check::Not,
        needs: Needs::Drive,
        doc: "the motor speed where it is worst",
        get: |m| Value::Num(m.steady_vibratory_speed_rpm),
    },
];

/// SPEC.md section 8.4: per ring.
pub const RING: [Def<RingMetrics>; 1] = [num(
    "max_deflection_deg",
    "deg",
    PEAK,
    "largest absolute physical ring deflection",
    |m| Value::Num(Some(m.max_deflection_deg)),
)];

/// SPEC.md 9.5: per event and train element, in the event's window.
pub const EVENT: [Def<f64>; 1] = [num(
    "max_torque_nm",
    "N m",
    PEAK,
    "largest total torque on the element's own shaft in the event's window",
    |x| Value::Num(Some(*x)),
)];

/// Section 5 metric `key` of `m` (panics on a key the catalog does not declare: callers pass
/// catalog keys).
pub fn main_value(m: &Metrics, key: &str) -> Value {
    let d = MAIN
        .iter()
        .find(|d| d.key == key)
        .unwrap_or_else(|| panic!("unknown metric {key}"));
    (d.get)(m)
}

/// The SPEC.md section 5 keys (and, for a motor modelled by its windings, section 9.5's),
/// in output order.
pub fn main_keys(windings: bool) -> impl Iterator<Item = &'static str> {
    MAIN.iter()
        .filter(move |d| (windings || d.needs != Needs::Windings) && d.needs != Needs::Drive)
        .map(|d| d.key)
}

/// Which record a column reads.
#[derive(Clone, Copy, Debug)]
pub enum Source {
    /// A main metric.
    Main(&'static Def<Metrics>),
    /// Metric of element `index`.
    Element(usize, &'static Def<ElementMetrics>),
    /// Metric of ring `index`.
    Ring(usize, &'static Def<RingMetrics>),
    /// Metric of element `index` (second) in event `index`'s window (first).
    Event(usize, usize, &'static Def<f64>),
}

/// One output column of a train's start-ups.
#[derive(Clone, Debug)]
pub struct Column {
    /// Column name.
    pub name: String,
    /// What it reads.
    pub source: Source,
}

impl Column {
    /// Its value in one start-up's outcome.
    pub fn value(&self, o: &Outcome) -> Value {
        match self.source {
            Source::Main(d) => (d.get)(&o.metrics),
            Source::Element(i, d) => o.elements.get(i).map_or(Value::Num(None), d.get),
            Source::Ring(i, d) => o.rings.get(i).map_or(Value::Num(None), d.get),
            Source::Event(e, i, d) => o
                .events
                .get(e)
                .and_then(|per| per.get(i))
                .map_or(Value::Num(None), d.get),
        }
    }

    /// Unit.
    pub fn unit(&self) -> &'static str {
        match self.source {
            Source::Main(d) => d.unit,
            Source::Element(_, d) => d.unit,
            Source::Ring(_, d) => d.unit,
            Source::Event(_, _, d) => d.unit,
        }
    }

    /// Whether it is a flag.
    pub fn flag(&self) -> bool {
        match self.source {
            Source::Main(d) => d.flag,
            Source::Element(_, d) => d.flag,
            Source::Ring(_, d) => d.flag,
            Source::Event(_, _, d) => d.flag,
        }
    }

    /// Cross-check.
    pub fn check(&self) -> Check {
        match self.source {
            Source::Main(d) => d.check,
            Source::Element(_, d) => d.check,
            Source::Ring(_, d) => d.check,
            Source::Event(_, _, d) => d.check,
        }
    }

    /// Scope.
    pub fn scope(&self) -> Scope {
        match self.source {
            Source::Main(_) => Scope::Main,
            Source::Element(..) => Scope::Element,
            Source::Ring(..) => Scope::Ring,
            Source::Event(..) => Scope::Event,
        }
    }
}

/// Every output column of `train`: the main metrics, then each element's (rainflow and
/// damage only where the element has an S-N curve, the main coupling's being the main ones;
/// the largest cycle amplitude where it has a rainflow count; the vibratory counts where it
/// has a vibratory rating), then each ring's.
pub fn columns(train: &Train) -> Vec<Column> {
    let drive = train.drive.is_some();
    columns_of(
        train.elements.iter().enumerate().map(|(e, el)| {
            let vibratory = el.ratings.vibratory_torque_nm.is_some();
            let sn_curve = el.fatigue.is_some();
            (
                el.name.clone(),
                Has {
                    sn_curve,
                    rainflow: e == train.main_coupling || sn_curve || vibratory,
                    vibratory,
                    drive,
                },
            )
        }),
        train.rings.iter().map(|r| r.name.clone()),
        train.motor.windings.is_some(),
        drive,
        train
            .motor
            .windings
            .iter()
            .flat_map(|w| w.events.iter().map(|e| e.name.clone())),
    )
}

/// The columns of a start-up's metrics when the train is not at hand: elements and rings
/// named by index (`elem_0_...`, `ring_0_...`); an element has the rainflow, damage and
/// rating columns its metrics carry.
pub fn columns_by_index(o: &Outcome) -> Vec<Column> {
    columns_of(
        o.elements.iter().enumerate().map(|(i, e)| {
            (
                i.to_string(),
                Has {
                    sn_curve: e.fatigue_damage.is_some(),
                    rainflow: e.max_cycle_amplitude_nm.is_some(),
                    vibratory: e.vibratory_cycles.is_some(),
                    drive: e.steady_vibratory_torque_nm.is_some(),
                },
            )
        }),
        (0..o.rings.len()).map(|i| i.to_string()),
        o.metrics.max_airgap_torque_pct.is_some(),
        o.metrics.drive_min_margin_pct.is_some(),
        (0..o.events.len()).map(|e| e.to_string()),
    )
}

/// The columns of elements `(name, what it has)`, rings `name` and events `name`, in that
/// order after the main metrics (section 9.5's where the motor is modelled by its windings,
/// the steady range's on a drive): an event's are `event_<event>_elem_<element>_<key>` for
/// every element.
fn columns_of(
    elements: impl Iterator<Item = (String, Has)>,
    rings: impl Iterator<Item = String>,
    windings: bool,
    drive: bool,
    events: impl Iterator<Item = String>,
) -> Vec<Column> {
    let mut out: Vec<Column> = MAIN
        .iter()
        .filter(|d| match d.needs {
            Needs::Windings => windings,
            Needs::Drive => drive,
            _ => true,
        })
        .map(|d| Column {
            name: d.key.to_string(),
            source: Source::Main(d),
        })
        .collect();
    let elements: Vec<(String, Has)> = elements.collect();
    for (i, (name, has)) in elements.iter().enumerate() {
        for d in ELEMENT.iter().filter(|d| has.has(d.needs)) {
            out.push(Column {
                name: format!("elem_{name}_{}", d.key),
                source: Source::Element(i, d),
            });
        }
    }
    for (i, name) in rings.enumerate() {
        for d in &RING {
            out.push(Column {
                name: format!("ring_{name}_{}", d.key),
                source: Source::Ring(i, d),
            });
        }
    }
    for (e, event) in events.enumerate() {
        for (i, (name, _)) in elements.iter().enumerate() {
            for d in &EVENT {
                out.push(Column {
                    name: format!("event_{event}_elem_{name}_{}", d.key),
                    source: Source::Event(e, i, d),
                });
            }
        }
    }
    out
}
