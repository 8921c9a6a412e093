//! Rainflow counting (`torsim_engine::metrics::rainflow::Rainflow`) against ASTM E1049-85 (2017)
//! section 5.4.4: the standard's worked example (Fig. 6 and its table), hand-counted cases, the
//! equivalence of a densely sampled signal with its extracted reversals, Basquin/Miner damage
//! computed by hand, and the hysteresis gate (oscillations smaller than the gate are not
//! reversals).

use torsim_engine::metrics::rainflow::Rainflow;

/// A counter with a negligible gate and the neutral S-N curve `m = 1, S_ref = 1, N_ref = 1`.
fn counter(gate: f64) -> Rainflow<f64> {
    Rainflow::new(gate, 1.0, 1.0, 1.0).keeping_counts()
}

/// Counted cycles aggregated by range; ranges closer than `tol` are the same bin (the key is
/// the first range seen of the bin).
fn histogram(rf: &Rainflow<f64>, tol: f64) -> Vec<(f64, f64)> {
    let mut bins: Vec<(f64, f64)> = vec![];
    for &(r, n) in rf.counts() {
        match bins.iter_mut().find(|(b, _)| (b - r).abs() <= tol) {
            Some(bin) => bin.1 += n,
            None => bins.push((r, n)),
        }
    }
    bins.sort_by(|a, b| a.0.total_cmp(&b.0));
    bins
}

fn from_reversals(rev: &[f64]) -> (Rainflow<f64>, f64, f64) {
    let mut rf = counter(1e-9);
    for &x in rev {
        rf.push_reversal(x);
    }
    let (c, d) = rf.finish();
    (rf, c, d)
}

/// Exact equality of two histograms given as (range, count) lists.
fn assert_histogram(got: &[(f64, f64)], want: &[(f64, f64)], tol: f64) {
    assert_eq!(got.len(), want.len(), "got {got:?}, want {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g.0 - w.0).abs() <= tol && g.1 == w.1,
            "got {got:?}, want {want:?}"
        );
    }
}

/// ASTM E1049-85 section 5.4.4, Fig. 6: the reversals of the worked example.
const ASTM_REVERSALS: [f64; 9] = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
/// ASTM E1049-85 Fig. 6 table: range -> cycles (ranges 1, 2, 5, 7, 10 have zero counts).
const ASTM_TABLE: [(f64, f64); 5] = [(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)];

#[test]
fn rainflow_astm_e1049_example() {
    let (rf, cycles, _) = from_reversals(&ASTM_REVERSALS);
    let h = histogram(&rf, 1e-12);
    eprintln!("ASTM example: {h:?}, total {cycles}");
    // Integer ranges and half/whole counts: exact (tolerance 1e-12 only for the bin key).
    assert_histogram(&h, &ASTM_TABLE, 1e-12);
    // Total 4 cycles (the table's sum); also (reversals - 1)/2 = 4, the invariant of the
    // three-point algorithm (every range is counted once as a half, or twice as a whole).
    assert_eq!(cycles, 4.0);
}

#[test]
fn rainflow_alternating_hand() {
    // 0, 1, -1, 1, ..., ten alternating reversals after the start: by hand, 0 -> 1 is a half
    // cycle of range 1, and each of the nine swings of range 2 is a half cycle (every pair Y
    // contains the starting point when it is closed): range 1: 0.5, range 2: 4.5 (exact).
    let mut rev = vec![0.0];
    for i in 0..10 {
        rev.push(if i % 2 == 0 { 1.0 } else { -1.0 });
    }
    let (rf, cycles, _) = from_reversals(&rev);
    let h = histogram(&rf, 1e-12);
    eprintln!("alternating: {h:?}");
    assert_histogram(&h, &[(1.0, 0.5), (2.0, 4.5)], 0.0);
    assert_eq!(cycles, 5.0);
}

#[test]
fn rainflow_nested_cycle_hand() {
    // 0, 4, 1, 3, -2: the inner 1 -> 3 -> 1 loop is a full cycle of range 2 (it does not contain
    // the start); the rest leaves 0 -> 4 (half, range 4) and 4 -> -2 (half, range 6). Exact.
    let (rf, cycles, _) = from_reversals(&[0.0, 4.0, 1.0, 3.0, -2.0]);
    let h = histogram(&rf, 1e-12);
    eprintln!("nested: {h:?}");
    assert_histogram(&h, &[(2.0, 1.0), (4.0, 0.5), (6.0, 0.5)], 0.0);
    assert_eq!(cycles, 2.0);
}

#[test]
fn rainflow_dense_signal_astm() {
    // The ASTM history sampled densely: between consecutive reversals a monotone half-cosine
    // with 40 samples, ending exactly on the reversal. `push` must extract exactly the same
    // reversals, so the counts are identical (exact comparison).
    let mut rf = counter(1e-6);
    rf.push(ASTM_REVERSALS[0]);
    for w in ASTM_REVERSALS.windows(2) {
        let (a, b) = (w[0], w[1]);
        for k in 1..=40 {
            let s = k as f64 / 40.0;
            let x = if k == 40 {
                b
            } else {
                a + (b - a) * 0.5 * (1.0 - (std::f64::consts::PI * s).cos())
            };
            rf.push(x);
        }
    }
    let (cycles, _) = rf.finish();
    let (rf_rev, cycles_rev, _) = from_reversals(&ASTM_REVERSALS);
    assert_eq!(rf.counts(), rf_rev.counts());
    assert_eq!(cycles, cycles_rev);
    assert_histogram(&histogram(&rf, 1e-12), &ASTM_TABLE, 1e-12);
}

#[test]
fn rainflow_dense_sine() {
    // x_k = 0.8 sin(2 pi k / 200), k = 0..=1050 (5.25 periods). Reversals extracted here by a
    // different rule (sign change of consecutive differences, plus both end samples) and fed
    // to `push_reversal` must give exactly the counts of `push` on the samples. By hand: start
    // 0 and 11 peaks of +-0.8: range 0.8: 0.5 cycle, range 1.6: 5 cycles (bins 1e-9 wide: the
    // sampled peaks differ from 0.8 by rounding only, ~1e-16).
    let x: Vec<f64> = (0..=1050)
        .map(|k| 0.8 * (2.0 * std::f64::consts::PI * k as f64 / 200.0).sin())
        .collect();
    let mut rf = counter(1e-6);
    for &v in &x {
        rf.push(v);
    }
    let (cycles, _) = rf.finish();
    let mut rev = vec![x[0]];
    for k in 1..x.len() - 1 {
        if (x[k] - x[k - 1]) * (x[k + 1] - x[k]) < 0.0 {
            rev.push(x[k]);
        }
    }
    rev.push(x[x.len() - 1]);
    assert_eq!(rev.len(), 12, "start + 11 peaks");
    let (rf_rev, cycles_rev, _) = from_reversals(&rev);
    assert_eq!(rf.counts(), rf_rev.counts());
    assert_eq!(cycles, cycles_rev);
    let h = histogram(&rf, 1e-9);
    eprintln!("sine: {h:?}");
    assert_histogram(&h, &[(0.8, 0.5), (1.6, 5.0)], 1e-9);
}

#[test]
fn rainflow_damage_hand() {
    // Basquin/Miner: D = sum n (S_a/S_ref)^m / N_ref, S_a = range/2. With m = 3, S_ref = 0.5,
    // N_ref = 1e3: D = sum n range^3 / 1e3, by hand for the ASTM table:
    // 0.5*27 + 1.5*64 + 0.5*216 + 1*512 + 0.5*729 = 1094  ->  D = 1.094. Tolerance 1e-12
    // relative (a handful of additions and cubes).
    let mut rf = Rainflow::new(1e-9, 3.0, 0.5, 1e3);
    for &x in &ASTM_REVERSALS {
        rf.push_reversal(x);
    }
    let (cycles, d) = rf.finish();
    eprintln!("damage: {d} (hand 1.094), cycles {cycles}");
    assert!((d - 1.094).abs() <= 1e-12 * 1.094, "D = {d}");
    let by_table: f64 = ASTM_TABLE
        .iter()
        .map(|(r, n)| n * (r / 2.0 / 0.5f64).powi(3) / 1e3)
        .sum();
    assert!((d - by_table).abs() <= 1e-12 * by_table);
    // Default-like curve m = 6, S_ref = 1, N_ref = 1e6 on one full cycle of range 2 (S_a = 1):
    // the inner loop of 0, 4, 1, 3, -2 plus halves 4 and 6: D = (1 + 0.5*2^6 + 0.5*3^6)/1e6.
    let mut rf = Rainflow::new(1e-9, 6.0, 1.0, 1e6);
    for x in [0.0, 4.0, 1.0, 3.0, -2.0] {
        rf.push_reversal(x);
    }
    let (_, d) = rf.finish();
    let want: f64 = (1.0 + 0.5 * 64.0 + 0.5 * 729.0) / 1e6;
    assert!((d - want).abs() <= 1e-12 * want, "D = {d}, want {want}");
}

#[test]
fn rainflow_gate_small_wiggles() {
    // Gate 0.1: wiggles of 0.05, 0.08 and 0.099 on the way between the reversals 0, 1, -1, 1
    // are not reversals, so the counts equal those of the clean reversals exactly
    // (range 1: 0.5, range 2: 1.0).
    let noisy = [
        0.0, 0.04, -0.05, 0.5, 1.0, 0.95, 1.0, 0.92, 0.97, 0.3, -1.0, -0.901, -0.95, 0.2, 0.9, 1.0,
        0.99,
    ];
    let mut rf = counter(0.1);
    for &v in &noisy {
        rf.push(v);
    }
    rf.finish();
    let (clean, _, _) = from_reversals(&[0.0, 1.0, -1.0, 1.0]);
    eprintln!("gate: {:?} vs clean {:?}", rf.counts(), clean.counts());
    assert_eq!(rf.counts(), clean.counts());
    assert_histogram(&histogram(&rf, 0.0), &[(1.0, 0.5), (2.0, 1.0)], 0.0);
}

#[test]
fn rainflow_gate_large_wiggle() {
    // The gate must not hide a real reversal: with gate 0.1 a dip of 0.125 (1 -> 0.875 -> 1)
    // between 1 and -1 is a full cycle of range 0.125 on top of the clean counts (hand count:
    // stack 0, 1, 0.875, 1 closes the inner pair as one cycle). 0.875 = 1 - 1/8 is exactly
    // representable, so the range is exact.
    let mut rf = counter(0.1);
    for v in [0.0, 0.5, 1.0, 0.875, 1.0, -1.0, 1.0] {
        rf.push(v);
    }
    rf.finish();
    let h = histogram(&rf, 0.0);
    eprintln!("large wiggle: {h:?}");
    assert_histogram(&h, &[(0.125, 1.0), (1.0, 0.5), (2.0, 1.0)], 0.0);
}

// ---------------------------------------------------------------------------------------------
// The peak-to-peak twists' turning points (`torsim_engine::metrics::Turns`).

/// `Turns` fed with the extrema `ys` (alternating, the first a maximum when `first_max`).
fn max_pp(ys: &[f64], first_max: bool, gate: f64) -> f64 {
    let mut t = torsim_engine::metrics::Turns::<f64>::new();
    for (k, &y) in ys.iter().enumerate() {
        t.turn(y, first_max == (k % 2 == 0), gate);
    }
    t.max_pp()
}

#[test]
fn peak_to_peak_turning_points_pass_the_gate() {
    // With a zero gate the largest difference of consecutive extrema (SPEC.md section 5),
    // computed here directly, on 200 alternating extrema of a growing and decaying swing.
    let ys: Vec<f64> = (0..200)
        .map(|k| {
            let k = k as f64;
            let amp = 1.0 + 3.0 * (-(k - 80.0).powi(2) / 800.0).exp();
            0.2 * (0.05 * k).sin() + if (k as i64) % 2 == 0 { amp } else { -amp }
        })
        .collect();
    let direct = ys
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert_eq!(max_pp(&ys, true, 0.0), direct);
    // A rise 0 -> 10 whose slope just reverses at 5 (a dip of 0.01): below the gate the
    // swing stays whole (10), beyond it the reversal splits it (0 -> 5, 4.99 -> 10: 5.01).
    let dip = [-1.0, 5.0, 4.99, 10.0, -1.0];
    assert_eq!(max_pp(&dip, false, 0.1), 11.0);
    assert_eq!(max_pp(&dip[..4], false, 0.1), 11.0);
    assert!((max_pp(&dip[..4], false, 0.001) - 6.0).abs() < 1e-12);
    assert!((max_pp(&[0.0, 5.0, 4.99, 10.0], false, 0.001) - 5.01).abs() < 1e-12);
    // The last extremum counts at the window's end; a single one makes no difference.
    assert_eq!(max_pp(&[0.0, 3.0], false, 0.1), 3.0);
    assert_eq!(max_pp(&[3.0], true, 0.1), 0.0);
}
