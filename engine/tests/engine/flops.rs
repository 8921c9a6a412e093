//! Counted arithmetic (`torsim_engine::flops`), the basis of `torsim bench`'s flops per step:
//! it counts the operations of an expression as written (each operation 1, a fused
//! multiply-add 2, selects 0), and a start-up run on it is the `f64` run bit for bit, so the
//! count is that of the reference path's own arithmetic.

use num_traits::Float;
use torsim_engine::engine::simulate;
use torsim_engine::flops::Counted;
use torsim_engine::model::SolverParams;
use torsim_engine::scenario::Scenario;

#[test]
fn counted_arithmetic_counts_each_operation_and_changes_no_result() {
    let (a, b) = (Counted(1.5), Counted(2.0));
    Counted::reset();
    let c = a * b + a / b - b;
    assert_eq!(Counted::count(), 4);
    assert_eq!(c.0, 1.5 * 2.0 + 1.5 / 2.0 - 2.0);
    let d = c.mul_add(a, b).sqrt().max(a).abs();
    assert_eq!(Counted::count(), 7, "mul_add 2, sqrt 1, max and abs 0");
    assert_eq!(d.0, 1.75f64.mul_add(1.5, 2.0).sqrt().max(1.5));
    for name in ["paper-fig15", "paper-fig17", "general-gearbox-2casing"] {
        let train = Scenario::preset(name).unwrap().resolve().unwrap();
        let p = SolverParams::<f64>::from_train(&train);
        let reference = simulate(&p);
        let q: SolverParams<Counted> = p.cast();
        Counted::reset();
        let counted = simulate(&q);
        assert_eq!(counted, reference, "{name}: the counted run is the f64 run");
        let per_step = Counted::count() as f64 / counted.steps as f64;
        assert!(per_step > 50.0, "{name}: {per_step} operations a step");
    }
}
