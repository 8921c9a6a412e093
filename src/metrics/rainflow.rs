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

    fn count(&mut self, range: F, n: F) {
        self.cycles = self.cycles + n;
        if range * F::c(0.5) >= self.endurance {
            let s_a = range * F::c(0.5) * self.inv_s_ref;
            self.damage = self.damage + n * s_a.powf(self.exponent) * self.inv_n_ref;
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
            let yr = (self.stack[n - 2] - self.stack[n - 3]).abs();
            if xr < yr {
                break;
            }
            if n == 3 {
                self.count(yr, F::c(0.5));
                self.stack.remove(0);
            } else {
                self.count(yr, F::one());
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
        let res: Vec<F> = self.stack.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
        for r in res {
            self.count(r, F::c(0.5));
        }
        self.stack.clear();
        (self.cycles, self.damage)
    }

    /// Every counted `(range, count)`, when built with [`Rainflow::keeping_counts`].
    pub fn counts(&self) -> &[(F, F)] {
        &self.counted
    }
}
