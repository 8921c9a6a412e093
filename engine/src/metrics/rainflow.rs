//! Streaming rainflow counting (ASTM E1049-85 (2017), section 5.4.4) and Miner damage.
//!
//! Reversals are extracted on the fly with a small hysteresis gate, then fed one at a time to
//! the standard's three-point algorithm:
//!
//! ```text
//! X = range of the most recent pair, Y = range of the pair before it
//! while X >= Y:  if Y contains the starting point: count Y as 1/2 cycle, drop the start
//!                else: count Y as 1 cycle, drop both points of Y
//! at the end, every range left on the stack counts as 1/2 cycle
//! ```
//!
//! The counter keeps the residual stack only (no history). On the CPU the stack is unbounded;
//! its length is the number of unclosed reversals, which stays small for start-up histories.
//!
//! Each counted cycle (or half cycle) between points `a` and `b` has the amplitude
//! `S_a = |b - a| / 2` and the mean `S_m = (a + b) / 2`. Its damage is Basquin's at the
//! amplitude a mean-stress correction makes of it ([`crate::model::MeanStress`]: Goodman or
//! Gerber, the denominator floored at [`crate::model::train::MEAN_STRESS_FLOOR`]); an
//! endurance limit applies to that corrected amplitude. Beside the damage the counter keeps
//! the largest amplitude and the cycles whose amplitude exceeds a vibratory rating (`T_KW`,
//! a catalogue amplitude, compared uncorrected).

use crate::model::Real;

/// Streaming ASTM E1049 rainflow counter with Basquin/Miner damage.
#[derive(Clone, Debug)]
pub struct Rainflow<F> {
    gate: F,
    stack: Vec<F>,
    started: bool,
    last_rev: F,
    cand: F,
    dir: i8,
    cycles: F,
    damage: F,
    exponent: F,
    inv_s_ref: F,
    inv_n_ref: F,
    endurance: F,
    mean_kind: u8,
    inv_ultimate: F,
    has_sn: bool,
    vibratory: F,
    above: F,
    max_amplitude: F,
    counted: Vec<(F, F)>,
    keep_counts: bool,
    max_depth: usize,
}

impl<F: Real> Rainflow<F> {
    /// A counter whose reversals must differ by at least `gate` (same unit as the signal), with
    /// damage `D = sum n (S_a/S_ref)^m / N_ref`, `S_a` = half the range.
    pub fn new(gate: F, exponent: F, s_ref: F, n_ref: F) -> Self {
        Self {
            gate,
            stack: Vec::with_capacity(64),
            started: false,
            last_rev: F::zero(),
            cand: F::zero(),
            dir: 0,
            cycles: F::zero(),
            damage: F::zero(),
            exponent,
            inv_s_ref: F::one() / s_ref,
            inv_n_ref: F::one() / n_ref,
            endurance: F::zero(),
            mean_kind: 0,
            inv_ultimate: F::zero(),
            has_sn: true,
            vibratory: F::zero(),
            above: F::zero(),
            max_amplitude: F::zero(),
            counted: Vec::new(),
            keep_counts: false,
            max_depth: 0,
        }
    }

    /// A counter resumed from a residual stack and running totals (a device's final state):
    /// the next [`Rainflow::push_reversal`] or [`Rainflow::finish`] continues exactly as the
    /// uninterrupted counter would.
    pub fn resume(
        gate: F,
        exponent: F,
        s_ref: F,
        n_ref: F,
        stack: &[F],
        cycles: F,
        damage: F,
    ) -> Self {
        let mut r = Self::new(gate, exponent, s_ref, n_ref);
        r.started = true;
        r.stack.extend_from_slice(stack);
        r.last_rev = stack.last().copied().unwrap_or(F::zero());
        r.cycles = cycles;
        r.damage = damage;
        r
    }

    /// Cycles with an amplitude (half range) below `endurance` [p.u.] count but do no damage
    /// (an S-N curve with an endurance limit; 0: none).
    pub fn with_endurance(mut self, endurance: F) -> Self {
        self.endurance = endurance;
        self
    }

    /// A mean-stress correction: `code` 0 none, 1 Goodman, 2 Gerber
    /// ([`crate::model::MeanStress::code`]), with the ultimate strength `ultimate` [p.u.].
    pub fn with_mean_stress(mut self, code: F, ultimate: F) -> Self {
        self.mean_kind = code.f64().round() as u8;
        self.inv_ultimate = if ultimate > F::zero() {
            F::one() / ultimate
        } else {
            F::zero()
        };
        self
    }

    /// Counts the cycles whose amplitude exceeds `threshold` [p.u.] (0: none counted).
    pub fn with_vibratory(mut self, threshold: F) -> Self {
        self.vibratory = threshold;
        self
    }

    /// No damage (a counter for a vibratory rating only: the S-N values are unused).
    pub fn without_damage(mut self) -> Self {
        self.has_sn = false;
        self
    }

    /// The totals a device carries beside the stack (for [`Rainflow::resume`]): cycles above
    /// the vibratory rating and the largest amplitude so far.
    pub fn with_totals(mut self, above: F, max_amplitude: F) -> Self {
        self.above = above;
        self.max_amplitude = max_amplitude;
        self
    }

    /// The counter of S-N slot `f` of a run (its curve, correction and vibratory rating).
    pub fn for_slot(gate: F, f: &crate::model::params::FatigueParams<F>) -> Self {
        let r = Self::new(
            gate,
            f.basquin_exponent,
            f.reference_amplitude_pu,
            f.reference_cycles,
        )
        .with_endurance(f.endurance_limit_pu)
        .with_mean_stress(f.mean_stress, f.ultimate_pu)
        .with_vibratory(f.vibratory_pu);
        if f.has_sn > F::zero() {
            r
        } else {
            r.without_damage()
        }
    }

    /// Cycles (half cycles 1/2) whose amplitude exceeded the vibratory rating.
    pub fn cycles_above(&self) -> F {
        self.above
    }

    /// The largest amplitude (half range) counted.
    pub fn max_amplitude(&self) -> F {
        self.max_amplitude
    }

    /// The amplitude of a fully reversed cycle as damaging as amplitude `s_a` about mean
    /// `s_m` (the mean-stress correction; `s_a` itself without one).
    pub fn equivalent_amplitude(&self, s_a: F, s_m: F) -> F {
        let r = s_m.abs() * self.inv_ultimate;
        let floor = F::c(crate::model::train::MEAN_STRESS_FLOOR);
        match self.mean_kind {
            1 => s_a / (F::one() - r).max(floor),
            2 => s_a / (F::one() - r * r).max(floor),
            _ => s_a,
        }
    }

    /// Deepest residual stack seen so far (the device keeps a bounded one).
    pub fn max_depth(&self) -> usize {
        self.max_depth
    }

    /// Also keep every counted `(range, count)` pair (for tests and reports).
    pub fn keeping_counts(mut self) -> Self {
        self.keep_counts = true;
        self
    }

    /// Feeds the next sample of the signal.
    #[inline]
    pub fn push(&mut self, x: F) {
        if !self.started {
            self.started = true;
            self.last_rev = x;
            self.cand = x;
            self.reversal(x);
            return;
        }
        match self.dir {
            0 => {
                if (x - self.last_rev).abs() >= self.gate {
                    self.dir = if x > self.last_rev { 1 } else { -1 };
                    self.cand = x;
                }
            }
            1 => {
                if x > self.cand {
                    self.cand = x;
                } else if self.cand - x >= self.gate {
                    let r = self.cand;
                    self.reversal(r);
                    self.last_rev = r;
                    self.dir = -1;
                    self.cand = x;
                }
            }
            _ => {
                if x < self.cand {
                    self.cand = x;
                } else if x - self.cand >= self.gate {
                    let r = self.cand;
                    self.reversal(r);
                    self.last_rev = r;
                    self.dir = 1;
                    self.cand = x;
                }
            }
        }
    }

    /// Feeds an already extracted reversal (the standard's worked examples are given so).
    pub fn push_reversal(&mut self, x: F) {
        self.started = true;
        self.reversal(x);
    }

    /// Counts the cycle (`n = 1`) or half cycle (`n = 1/2`) between points `a` and `b`.
    fn count(&mut self, a: F, b: F, n: F) {
        let range = (b - a).abs();
        let s_a = range * F::c(0.5);
        self.cycles = self.cycles + n;
        if s_a > self.max_amplitude {
            self.max_amplitude = s_a;
        }
        if self.vibratory > F::zero() && s_a > self.vibratory {
            self.above = self.above + n;
        }
        if self.has_sn {
            let s_eq = self.equivalent_amplitude(s_a, (a + b) * F::c(0.5));
            if s_eq >= self.endurance {
                let x = s_eq * self.inv_s_ref;
                self.damage = self.damage + n * x.powf(self.exponent) * self.inv_n_ref;
            }
        }
        if self.keep_counts {
            self.counted.push((range, n));
        }
    }

    fn reversal(&mut self, x: F) {
        self.stack.push(x);
        self.max_depth = self.max_depth.max(self.stack.len());
        while self.stack.len() >= 3 {
            let n = self.stack.len();
            let xr = (self.stack[n - 1] - self.stack[n - 2]).abs();
            let (ya, yb) = (self.stack[n - 3], self.stack[n - 2]);
            let yr = (yb - ya).abs();
            if xr < yr {
                break;
            }
            if n == 3 {
                self.count(ya, yb, F::c(0.5));
                self.stack.remove(0);
            } else {
                self.count(ya, yb, F::one());
                let last = self.stack[n - 1];
                self.stack.truncate(n - 3);
                self.stack.push(last);
            }
        }
    }

    /// Closes the history: the pending extreme becomes the last reversal and the residual stack
    /// is counted as half cycles. Returns `(cycles, damage)`.
    pub fn finish(&mut self) -> (F, F) {
        if self.dir != 0 {
            let r = self.cand;
            self.reversal(r);
            self.dir = 0;
        }
        let res: Vec<(F, F)> = self.stack.windows(2).map(|w| (w[0], w[1])).collect();
        for (a, b) in res {
            self.count(a, b, F::c(0.5));
        }
        self.stack.clear();
        (self.cycles, self.damage)
    }

    /// Every counted `(range, count)`, when built with [`Rainflow::keeping_counts`].
    pub fn counts(&self) -> &[(F, F)] {
        &self.counted
    }
}
