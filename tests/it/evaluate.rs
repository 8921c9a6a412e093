//! Given-design evaluation (`torsim evaluate`): the study's own sample values give the
//! study's rows bit for bit (CPU f64, and the GPU kernel against its own study), CSV and
//! Parquet designs agree, carried-through columns come back unchanged in input order, a
//! failed start-up keeps its row, bad designs exit 2 naming the row and the column and write
//! nothing, and `torsim study --fail-on` gates against the study's own exceedance rows.

use super::cli::torsim;
use polars_core::prelude::*;
use polars_io::prelude::*;
use std::path::{Path, PathBuf};
use torsim::backend::{Backend, CpuF64};
use torsim::scenario::Scenario;
use torsim::study::evaluate::{evaluate_bytes, evaluate_file};
use torsim::study::table::{read_parquet, write_parquet};
use torsim::study::{run, RunOptions, Shard, Study};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("torsim-eval-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `torsim evaluate paper-fig15 --inputs INPUTS --out OUT --backend cpu`.
fn evaluate_cli(inputs: &Path, out: &Path) -> std::process::Output {
    torsim(&[
        "evaluate",
        "paper-fig15",
        "--inputs",
        inputs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
    ])
}

fn study(samples: u64) -> Study {
    Study::new(
        &Scenario::preset("paper-fig15-study").unwrap(),
        Some(samples),
    )
    .unwrap()
}

/// Runs `st` on `backend` into `dir` and returns its samples.
fn run_study(st: &Study, backend: &dyn Backend, dir: &Path) -> DataFrame {
    let o = RunOptions {
        out: dir.to_path_buf(),
        shard: Shard::ALL,
        chunk: 1 << 14,
        resume: false,
        stop_after_chunks: None,
        progress: false,
    };
    run(st, backend, &o).unwrap();
    read_parquet(&dir.join("samples.parquet"), None).unwrap()
}

/// Asserts that every column of `expected` (but `skip`) is in `got` with identical values
/// (floats bit for bit, nulls in the same rows).
fn assert_same_columns(expected: &DataFrame, got: &DataFrame, skip: &[&str]) {
    assert_eq!(expected.height(), got.height());
    for c in expected.columns() {
        let name = c.name().as_str();
        if skip.contains(&name) {
            continue;
        }
        let g = got
            .column(name)
            .unwrap_or_else(|_| panic!("column {name} missing"));
        let (a, b) = (c.as_materialized_series(), g.as_materialized_series());
        if a.dtype() == &DataType::Float64 {
            let (a, b) = (a.f64().unwrap(), b.f64().unwrap());
            for (i, (x, y)) in a.iter().zip(b.iter()).enumerate() {
                assert_eq!(
                    x.map(f64::to_bits),
                    y.map(f64::to_bits),
                    "column {name} row {i}: {x:?} vs {y:?}"
                );
            }
        } else {
            assert!(a.equals_missing(b), "column {name} differs");
        }
    }
}

/// The study's input columns (entry keys and `also` keys) with its `sample_index`, as a design.
fn design_of(st: &Study, samples: &DataFrame) -> DataFrame {
    let mut cols = vec!["sample_index".to_string()];
    cols.extend(st.input_columns());
    samples.select(cols).unwrap()
}

#[test]
fn evaluate_on_the_study_values_gives_the_study_rows_bit_for_bit() {
    // Independent reference: the study's own rows (its sampler, copula and `also` keys).
    let st = study(40);
    let dir = scratch("same");
    let samples = run_study(&st, &CpuF64, &dir.join("study"));
    let mut design = design_of(&st, &samples);
    let inputs = dir.join("design.parquet");
    write_parquet(&inputs, &mut design).unwrap();
    let out = dir.join("out.parquet");
    let scenario = Scenario::preset("paper-fig15-study").unwrap();
    // Chunks of 16 rows: three chunks, the order must survive them.
    let r = evaluate_file(
        &scenario,
        &inputs,
        &out,
        || Ok(Box::new(CpuF64)),
        16,
        false,
        false,
    )
    .unwrap();
    assert_eq!((r.rows, r.ok + r.failed + r.invalid), (40, 40));
    assert_eq!(r.keys, st.input_columns());
    assert_eq!(r.carried, vec!["sample_index".to_string()]);
    let got = read_parquet(&out, None).unwrap();
    // Same columns in the same order, every value identical.
    assert_eq!(
        got.get_column_names(),
        samples.get_column_names(),
        "evaluate's columns are samples.parquet's"
    );
    assert_same_columns(&samples, &got, &[]);

    // The in-memory form (the Python package's) gives the same table.
    let mut buf = Vec::new();
    ParquetWriter::new(&mut buf).finish(&mut design).unwrap();
    let (bytes, r2) =
        evaluate_bytes(&scenario, &buf, || Ok(Box::new(CpuF64)), 7, false, false).unwrap();
    assert_eq!(r2.rows, 40);
    let mem = ParquetReader::new(std::io::Cursor::new(bytes))
        .finish()
        .unwrap();
    assert_same_columns(&samples, &mem, &[]);
}

#[test]
fn evaluate_on_the_gpu_gives_the_gpu_study_rows() {
    let Some(gpu) = super::gpu() else { return };
    let st = study(64);
    let dir = scratch("gpu");
    let samples = run_study(&st, &gpu, &dir.join("study"));
    let mut design = design_of(&st, &samples);
    let inputs = dir.join("design.parquet");
    write_parquet(&inputs, &mut design).unwrap();
    let out = dir.join("out.parquet");
    let scenario = Scenario::preset("paper-fig15-study").unwrap();
    evaluate_file(
        &scenario,
        &inputs,
        &out,
        || Ok(Box::new(&gpu)),
        1 << 14,
        false,
        false,
    )
    .unwrap();
    let got = read_parquet(&out, None).unwrap();
    // The same parameter sets in the same chunk and order on the same kernel: each lane
    // computes its sample alone, so the f32 results are identical.
    assert_same_columns(&samples, &got, &[]);
}

#[test]
fn csv_and_parquet_designs_agree_and_carry_their_columns() {
    let dir = scratch("csv");
    let scenario = Scenario::preset("paper-fig15").unwrap();
    // Values written with Rust's shortest round-trip formatting: the CSV holds the same f64s.
    let stiff = [0.9, 1.0, 1.13, 0.95];
    let mag = [2.5, 2.2, 2.9, 2.6];
    let mut csv = String::from(
        "unit,coupling.rubber_stiffness_scale,weight,coupling.dynamic_magnifier,batch\n",
    );
    for i in 0..4 {
        csv.push_str(&format!(
            "K-{i:03},{},{},{},{}\n",
            stiff[i],
            0.25 * (i + 1) as f64,
            mag[i],
            10 + i
        ));
    }
    let csv_path = dir.join("design.csv");
    std::fs::write(&csv_path, &csv).unwrap();
    let mut df = df!(
        "unit" => ["K-000", "K-001", "K-002", "K-003"],
        "coupling.rubber_stiffness_scale" => stiff,
        "weight" => [0.25, 0.5, 0.75, 1.0],
        "coupling.dynamic_magnifier" => mag,
        "batch" => [10i64, 11, 12, 13],
    )
    .unwrap();
    let pq_path = dir.join("design.parquet");
    write_parquet(&pq_path, &mut df).unwrap();
    let (out_csv, out_pq) = (dir.join("a.parquet"), dir.join("b.parquet"));
    for (i, o) in [(&csv_path, &out_csv), (&pq_path, &out_pq)] {
        let out = evaluate_cli(i, o);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains("4 rows") && text.contains("carried: unit, weight, batch"),
            "{text}"
        );
    }
    let (a, b) = (
        read_parquet(&out_csv, None).unwrap(),
        read_parquet(&out_pq, None).unwrap(),
    );
    assert_same_columns(&b, &a, &[]);
    // The design's columns first, in their order, unchanged; then the metrics.
    let names: Vec<&str> = a.get_column_names().iter().map(|s| s.as_str()).collect();
    assert_eq!(
        &names[..5],
        &[
            "unit",
            "coupling.rubber_stiffness_scale",
            "weight",
            "coupling.dynamic_magnifier",
            "batch"
        ]
    );
    let outputs = torsim::study::table::outcome_columns(&Study::nominal(&scenario).unwrap());
    assert_eq!(
        &names[5..],
        outputs.iter().map(|s| s.as_str()).collect::<Vec<_>>()
    );
    assert_same_columns(&df, &a, &[]);
    // Each row is the start-up of its own values: row 2 against `simulate` of that scenario,
    // its ring frozen at the nominal design as the evaluation freezes it (the ring built to
    // the drawing; the study-equality test above holds the freeze to the study's).
    let frozen = torsim::study::Study::nominal(&scenario).unwrap();
    let row2 = frozen
        .scenario_with(
            &[
                "coupling.rubber_stiffness_scale".into(),
                "coupling.dynamic_magnifier".into(),
            ],
            &[1.13, 2.9],
        )
        .unwrap();
    let m = torsim::engine::simulate(&torsim::model::SolverParams::<f64>::from_train(
        &row2.resolve().unwrap(),
    ));
    let got = a
        .column("max_coupling_torque_pct")
        .unwrap()
        .f64()
        .unwrap()
        .get(2)
        .unwrap();
    assert_eq!(got, m.metrics.max_coupling_torque_pct);
}

#[test]
fn a_failed_start_up_keeps_its_row_and_invalid_rows_can_be_kept() {
    let dir = scratch("failed");
    let mut scenario = Scenario::preset("paper-fig17").unwrap();
    // Newmark: the explicit step refuses row b's train as an input (its 130 kHz mode).
    scenario.simulation.integrator = "newmark".into();
    scenario.simulation.dt_s = 5e-4;
    let j1 = Study::nominal(&scenario)
        .unwrap()
        .nominal_value("test", "train.motor_inertia_kgm2")
        .unwrap();
    // Row b: a motor of 1e-6 kg m^2 on the non-linear rubber of Fig. 17 overflows in its first
    // steps (a valid value: the integration, not the input, fails). Row c: not a scenario.
    let csv = format!("id,train.motor_inertia_kgm2\na,{j1}\nb,1e-6\nc,-5\n");
    let path = dir.join("d.csv");
    std::fs::write(&path, csv).unwrap();
    let out = dir.join("o.parquet");
    // Row c cannot resolve: refused by default...
    let e = evaluate_file(
        &scenario,
        &path,
        &out,
        || Ok(Box::new(CpuF64)),
        64,
        false,
        false,
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("row 3 (line 4) column train.motor_inertia_kgm2") && msg.contains("> 0"),
        "{msg}"
    );
    assert!(!out.exists());
    // ... and kept with `invalid_input` on request.
    let r = evaluate_file(
        &scenario,
        &path,
        &out,
        || Ok(Box::new(CpuF64)),
        64,
        true,
        false,
    )
    .unwrap();
    assert_eq!((r.ok, r.failed, r.invalid), (1, 1, 1));
    let df = read_parquet(&out, None).unwrap();
    let status: Vec<Option<&str>> = df.column("status").unwrap().str().unwrap().iter().collect();
    assert_eq!(
        status,
        vec![Some("ok"), Some("non_finite"), Some("invalid_input")]
    );
    // The failed start-up keeps its solver statistics; the invalid row has none.
    let steps = df.column("steps").unwrap().u64().unwrap();
    assert!(steps.get(1).is_some() && steps.get(2).is_none());
    let id: Vec<Option<&str>> = df.column("id").unwrap().str().unwrap().iter().collect();
    assert_eq!(id, vec![Some("a"), Some("b"), Some("c")]);
    // Row a is the nominal start-up.
    let nominal = torsim::engine::simulate(&torsim::model::SolverParams::<f64>::from_train(
        &Study::nominal(&scenario)
            .unwrap()
            .base_scenario()
            .unwrap()
            .resolve()
            .unwrap(),
    ));
    let got = df.column("max_coupling_torque_pct").unwrap().f64().unwrap();
    assert_eq!(got.get(0), Some(nominal.metrics.max_coupling_torque_pct));
}

/// Each case: CSV body, then the fragments the one-line message must contain.
const BAD: &[(&str, &[&str])] = &[
    (
        "train.motor_inertia_kgmm2\n3000\n",
        &[
            "column train.motor_inertia_kgmm2",
            "existing numeric scenario key",
        ],
    ),
    (
        "simulation.newton_max_iterations\n20\n",
        &["column simulation.newton_max_iterations", "continuous"],
    ),
    (
        "study.samples\n20\n",
        &["column study.samples", "not a study setting"],
    ),
    (
        "coupling.rubber_stiffness_scale\nhard\n",
        &["column coupling.rubber_stiffness_scale", "numeric column"],
    ),
    (
        "coupling.rubber_stiffness_scale,id\n1.0,a\n1.1,b\n,c\n",
        &[
            "row 3 (line 4) column coupling.rubber_stiffness_scale",
            "null",
            "finite",
        ],
    ),
    (
        "coupling.rubber_stiffness_scale\n1.0\nNaN\n",
        &[
            "row 2 (line 3) column coupling.rubber_stiffness_scale",
            "NaN",
            "finite",
        ],
    ),
    (
        "id,train.motor_inertia_kgm2\na,3000\nb,-1\n",
        &[
            "row 2 (line 3) column train.motor_inertia_kgm2",
            "-1",
            "> 0",
        ],
    ),
    (
        "coupling.rubber_stiffness_scale,status\n1.0,x\n",
        &["column status", "not an output column"],
    ),
    ("unit,weight\na,1\n", &["header", "dotted scenario key"]),
    (
        "coupling.rubber_stiffness_scale\n",
        &["no rows", "at least one row"],
    ),
    (
        "train.element.no_such.stiffness_nm_per_rad\n1e6\n",
        &[
            "column train.element.no_such.stiffness_nm_per_rad",
            "existing numeric scenario key",
        ],
    ),
    (
        "coupling.dynamic_magnifier\n2.5\n0\n",
        &["row 2 (line 3) column coupling.dynamic_magnifier"],
    ),
];

/// Writes `body` to `path`, runs `torsim evaluate` on it, and checks that it is refused (exit
/// 2) with every fragment of `want` in its stderr, which it returns.
fn refused(path: &Path, body: &str, want: &[&str], out: &Path) -> String {
    std::fs::write(path, body).unwrap();
    let o = evaluate_cli(path, out);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let case = path.display();
    assert_eq!(o.status.code(), Some(2), "{case}: {err}");
    for w in want {
        assert!(err.contains(w), "{case}: `{w}` not in: {err}");
    }
    err
}

#[test]
fn bad_designs_exit_2_naming_row_and_column_and_write_nothing() {
    let dir = scratch("bad");
    let out = dir.join("out.parquet");
    // An older result at --out must survive a refused design.
    std::fs::write(&out, b"previous result").unwrap();
    for (i, (body, want)) in BAD.iter().enumerate() {
        refused(&dir.join(format!("bad{i}.csv")), body, want, &out);
        assert_eq!(std::fs::read(&out).unwrap(), b"previous result", "case {i}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !n.ends_with(".csv") && n != "out.parquet")
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    // A missing design file.
    let o = evaluate_cli(&dir.join("none.csv"), &out);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn issue_20_a_repeated_design_column_exits_2_before_the_backend_starts() {
    // A key set twice, and a carried column twice: refused at the header (exit 2, the column
    // and both positions named), before the backend is opened: stderr holds the error line
    // only, not the backend's notice (which `--backend cpu` prints once it starts).
    let dir = scratch("repeated");
    let out = dir.join("out.parquet");
    let cases: [(&str, &[&str]); 2] = [
        (
            "coupling.rubber_stiffness_scale,id,coupling.rubber_stiffness_scale\n1.0,a,1.1\n",
            &[
                "column coupling.rubber_stiffness_scale",
                "columns 1 and 3",
                "each column name once",
            ],
        ),
        (
            "id,coupling.rubber_stiffness_scale,id\na,1.0,b\n",
            &["column id", "columns 1 and 3"],
        ),
    ];
    for (i, (body, want)) in cases.iter().enumerate() {
        let err = refused(&dir.join(format!("rep{i}.csv")), body, want, &out);
        assert_eq!(err.trim_end().lines().count(), 1, "case {i}: {err}");
        assert!(!out.exists(), "case {i}");
    }
}

#[test]
fn fail_on_gates_on_the_upper_bound_of_the_exceedance() {
    let dir = scratch("gate");
    let st = study(200);
    // The limit names a gate takes are exactly the study's exceedance rows.
    let samples_dir = dir.join("s");
    run_study(&st, &CpuF64, &samples_dir);
    let rows = torsim::study::read_exceedance(&samples_dir).unwrap();
    let names: Vec<String> = rows.iter().map(|e| e.limit.clone()).collect();
    assert_eq!(names, st.limit_names());
    // The gates, with P either side of the limit's own upper bound (recomputed here from the
    // counts by the Clopper-Pearson formula of the statistics module's test reference).
    let sep = rows
        .iter()
        .find(|e| e.limit == "separation_margin")
        .unwrap();
    let (_, hi) = torsim::study::stats::clopper_pearson(sep.exceedances, sep.count);
    assert_eq!(hi, sep.probability_hi);
    let above = format!("separation_margin>{}", hi * 0.999);
    let within = format!("separation_margin>{}", (hi * 1.001).min(1.0));
    // Resuming the finished study reads its exceedance.parquet: no start-up is rerun.
    let args = |gate: &str| {
        torsim(&[
            "study",
            "paper-fig15-study",
            "--samples",
            "200",
            "--out",
            samples_dir.to_str().unwrap(),
            "--resume",
            "--backend",
            "cpu",
            "--fail-on",
            gate,
        ])
    };
    let o = args(&above);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("gate failed: separation_margin"), "{err}");
    let o = args(&within);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("gate passed: separation_margin"), "{err}");
    // A bad gate is refused before anything runs (exit 2, the limit names listed).
    for bad in [
        "no_such_limit>0.1",
        "separation_margin>0",
        "separation_margin>2",
        "separation_margin",
    ] {
        let o = args(bad);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(
            err.contains("--fail-on") && err.contains("coupling_peak_torque_pct"),
            "{bad}: {err}"
        );
    }
}
