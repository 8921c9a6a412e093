//! A variable-frequency drive's pulsating torques (`[drive]`, issue 23): the frequency rules of
//! a load-commutated inverter (LCI) and a PWM voltage-source inverter, the operating speed
//! range and the torque components as a drive vendor lists them.
//!
//! ```text
//! f_m(n) = p_p n / 60                          motor (stator) frequency at motor speed n [rpm],
//!                                              p_p the motor's pole pairs
//! LCI:   f = | k p1 f_s + sign m p2 f_m |      p1, p2 the rectifier's and the inverter's pulse
//!                                              numbers, f_s the supply frequency, k, m >= 0
//! PWM:   f = | m f_sw + sign n f_m |           f_sw the switching frequency, m, n >= 0
//! fixed: f = f_0
//! ```
//!
//! Every rule is `f = |a + b f_m|` with constants `a`, `b` ([`Component::line`]), so a line is
//! straight in speed except where it folds at zero. The components' amplitudes are in % of the
//! motor's rated torque, constant or linear between the points of a table against speed
//! (constant beyond its ends).

use serde::Serialize;

/// The converter type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DriveKind {
    /// Load-commutated (current-source) inverter: pulse numbers `p1`, `p2`.
    Lci,
    /// PWM voltage-source inverter: switching frequency `f_sw`.
    Pwm,
}

/// A component's frequency rule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "rule", rename_all = "lowercase")]
pub enum Rule {
    /// `|k p1 f_s + sign m p2 f_m|`.
    Lci {
        /// Supply-side order.
        k: u32,
        /// Motor-side order.
        m: u32,
        /// +1 or -1.
        sign: i32,
    },
    /// `|m f_sw + sign n f_m|`.
    Pwm {
        /// Switching-frequency order.
        m: u32,
        /// Motor-frequency order.
        n: u32,
        /// +1 or -1.
        sign: i32,
    },
    /// A frequency that does not move with speed [Hz].
    Fixed {
        /// The frequency [Hz].
        frequency_hz: f64,
    },
}

/// A component's amplitude in % of rated torque.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Amplitude {
    /// The same at every speed.
    Constant(f64),
    /// `(speed [rpm], amplitude [%])`, speeds strictly ascending: linear between the points,
    /// the end values beyond them.
    Table(Vec<(f64, f64)>),
}

impl Amplitude {
    /// The amplitude at motor speed `speed_rpm` [% rated torque].
    pub fn pct_at(&self, speed_rpm: f64) -> f64 {
        match self {
            Amplitude::Constant(a) => *a,
            Amplitude::Table(pts) => {
                let first = pts[0];
                let last = pts[pts.len() - 1];
                if speed_rpm <= first.0 {
                    return first.1;
                }
                if speed_rpm >= last.0 {
                    return last.1;
                }
                let j = pts.partition_point(|p| p.0 <= speed_rpm);
                let (x0, y0) = pts[j - 1];
                let (x1, y1) = pts[j];
                y0 + (y1 - y0) * (speed_rpm - x0) / (x1 - x0)
            }
        }
    }
}

/// One pulsating torque component of the drive.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Component {
    /// Its name (unique in the drive).
    pub name: String,
    /// The frequency rule.
    pub rule: Rule,
    /// The amplitude [% rated torque].
    pub amplitude_pct: Amplitude,
}

/// The resolved `[drive]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Drive {
    /// The converter type.
    pub kind: DriveKind,
    /// Rectifier pulse number `p1` (LCI; 0 for PWM).
    pub pulses_rectifier: u32,
    /// Inverter pulse number `p2` (LCI; 0 for PWM).
    pub pulses_inverter: u32,
    /// Switching frequency `f_sw` [Hz] (PWM; 0 for LCI).
    pub switching_frequency_hz: f64,
    /// Supply frequency `f_s` [Hz].
    pub supply_frequency_hz: f64,
    /// The motor's pole pairs `p_p` (from `[motor] poles`).
    pub pole_pairs: u32,
    /// Lowest continuous operating speed of the motor [rpm].
    pub speed_min_rpm: f64,
    /// Highest continuous operating speed of the motor [rpm].
    pub speed_max_rpm: f64,
    /// Required separation of every mode from every component over the range [%].
    pub required_margin_pct: f64,
    /// The Campbell diagram's modes are those below this frequency [Hz]; `None`: every mode
    /// a component's line reaches ([`Drive::reach_hz`]).
    pub max_frequency_hz: Option<f64>,
    /// The components.
    pub components: Vec<Component>,
    /// The speed-controlled ramp the start-up commands simulate (`[drive.ramp]`), if any.
    pub ramp: Option<Ramp>,
}

/// Most components a ramp's time domain carries ([`crate::model::params::DriveParams`]).
pub const MAX_RAMP_COMPONENTS: usize = 8;
/// Most points of a component's amplitude table in a ramp's time domain.
pub const MAX_RAMP_POINTS: usize = 8;

/// `[drive.ramp]`: the drive's speed loop ramping the motor through a speed range (issue 23
/// item 4). The reference speed runs linearly from `from_rpm` to `to_rpm` at
/// `rate_rpm_per_s`, then holds for `hold_s`; the speed loop is a PI on the motor node,
/// tuned on the rigid train ([`Ramp::gains`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Ramp {
    /// The reference speed at `t = 0`, where the train runs steadily [rpm].
    pub from_rpm: f64,
    /// The reference speed at the ramp's end [rpm] (below `from_rpm`: a ramp down).
    pub to_rpm: f64,
    /// The ramp's rate, its magnitude [rpm/s].
    pub rate_rpm_per_s: f64,
    /// Time at `to_rpm` after the ramp [s].
    pub hold_s: f64,
    /// The speed loop's bandwidth: the natural frequency of the rigid train under the loop
    /// [Hz].
    pub bandwidth_hz: f64,
    /// The loop's damping ratio on the rigid train.
    pub damping_ratio: f64,
}

impl Ramp {
    /// The ramp's duration, `|to - from| / rate` [s].
    pub fn ramp_s(&self) -> f64 {
        (self.to_rpm - self.from_rpm).abs() / self.rate_rpm_per_s
    }

    /// The run's duration: the ramp and the hold [s].
    pub fn duration_s(&self) -> f64 {
        self.ramp_s() + self.hold_s
    }

    /// The reference's acceleration, signed [rad/s^2].
    pub fn acceleration_rad_s2(&self) -> f64 {
        (self.to_rpm - self.from_rpm).signum() * self.rate_rpm_per_s * RAD_S_PER_RPM
    }

    /// The reference speed at time `t` [rpm].
    pub fn speed_rpm_at(&self, t: f64) -> f64 {
        let s = (self.to_rpm - self.from_rpm).signum() * self.rate_rpm_per_s;
        self.from_rpm + s * t.clamp(0.0, self.ramp_s())
    }

    /// The PI gains `(K_p, K_i)` [N m s/rad, N m/rad] on a rigid train of inertia `j`
    /// [kg m^2]: `T = K_p e + K_i \int e dt`, `e = w_ref - w_motor`, whose closed loop
    /// `J s^2 + K_p s + K_i` has the natural frequency `w_n = 2 pi bandwidth_hz` and the
    /// damping ratio `damping_ratio`: `K_p = 2 zeta w_n J`, `K_i = w_n^2 J`.
    pub fn gains(&self, j: f64) -> (f64, f64) {
        let wn = 2.0 * std::f64::consts::PI * self.bandwidth_hz;
        (2.0 * self.damping_ratio * wn * j, wn * wn * j)
    }
}

/// `rad/s` per `rpm`.
pub const RAD_S_PER_RPM: f64 = std::f64::consts::PI / 30.0;

impl Drive {
    /// Motor (stator) frequency at motor speed `speed_rpm`: `p_p n / 60` [Hz].
    pub fn motor_frequency_hz(&self, speed_rpm: f64) -> f64 {
        self.pole_pairs as f64 * speed_rpm / 60.0
    }

    /// `(a, b)` of component `c`'s line `f = |a + b f_m|` [Hz, -].
    pub fn line(&self, c: &Component) -> (f64, f64) {
        match c.rule {
            Rule::Lci { k, m, sign } => (
                (k * self.pulses_rectifier) as f64 * self.supply_frequency_hz,
                (sign * (m * self.pulses_inverter) as i32) as f64,
            ),
            Rule::Pwm { m, n, sign } => (
                m as f64 * self.switching_frequency_hz,
                (sign * n as i32) as f64,
            ),
            Rule::Fixed { frequency_hz } => (frequency_hz, 0.0),
        }
    }

    /// Component `c`'s frequency at motor speed `speed_rpm` [Hz].
    pub fn frequency_hz(&self, c: &Component, speed_rpm: f64) -> f64 {
        let (a, b) = self.line(c);
        (a + b * self.motor_frequency_hz(speed_rpm)).abs()
    }

    /// The speed where component `c`'s line folds at zero (`a + b f_m = 0`), if it has one
    /// [rpm].
    pub fn fold_rpm(&self, c: &Component) -> Option<f64> {
        let (a, b) = self.line(c);
        (b != 0.0).then(|| -a / b * 60.0 / self.pole_pairs as f64)
    }

    /// The speeds in `[lo, hi]` where component `c`'s frequency equals `f_hz` [rpm],
    /// ascending: `a + b f_m = +-f_hz` solved for `f_m`.
    pub fn crossings_rpm(&self, c: &Component, f_hz: f64, lo: f64, hi: f64) -> Vec<f64> {
        let (a, b) = self.line(c);
        if b == 0.0 {
            return vec![];
        }
        let mut out: Vec<f64> = [f_hz, -f_hz]
            .iter()
            .map(|rhs| (rhs - a) / b * 60.0 / self.pole_pairs as f64)
            .filter(|n| *n >= lo && *n <= hi)
            .collect();
        out.sort_by(f64::total_cmp);
        out.dedup();
        out
    }

    /// The range of component `c`'s frequency over motor speeds `[lo, hi]`: `(min, max)` [Hz]
    /// (the ends, and zero where the line folds inside).
    pub fn frequency_range_hz(&self, c: &Component, lo: f64, hi: f64) -> (f64, f64) {
        let (f_lo, f_hi) = (self.frequency_hz(c, lo), self.frequency_hz(c, hi));
        let min = match self.fold_rpm(c) {
            Some(n) if n > lo && n < hi => 0.0,
            _ => f_lo.min(f_hi),
        };
        (min, f_lo.max(f_hi))
    }

    /// The top of the Campbell diagram's speed axis: the range's top plus the required
    /// margin [rpm]. The axis starts at standstill, where a drive's ramp starts.
    pub fn plot_top_rpm(&self) -> f64 {
        self.speed_max_rpm * (1.0 + self.required_margin_pct / 100.0)
    }

    /// The highest frequency any component reaches from standstill to [`Drive::plot_top_rpm`],
    /// plus the required margin [Hz]: the default mode cut-off.
    pub fn reach_hz(&self) -> f64 {
        let top = self.plot_top_rpm();
        let f = self
            .components
            .iter()
            .map(|c| self.frequency_range_hz(c, 0.0, top).1)
            .fold(0.0, f64::max);
        f * (1.0 + self.required_margin_pct / 100.0)
    }

    /// The highest frequency any component reaches over motor speeds `[lo, hi]` [Hz].
    pub fn highest_hz(&self, lo: f64, hi: f64) -> f64 {
        self.components
            .iter()
            .map(|c| self.frequency_range_hz(c, lo, hi).1)
            .fold(0.0, f64::max)
    }

    /// A component's rule as a formula with the drive's numbers, e.g. `|600 - 6 f_m| Hz`.
    pub fn formula(&self, c: &Component) -> String {
        let (a, b) = self.line(c);
        if b == 0.0 {
            return format!("{a} Hz");
        }
        let bm = if b.abs() == 1.0 {
            "f_m".to_string()
        } else {
            format!("{} f_m", b.abs())
        };
        match (a == 0.0, b < 0.0) {
            (true, _) => bm,
            (false, false) => format!("|{a} + {bm}|"),
            (false, true) => format!("|{a} - {bm}|"),
        }
    }
}
