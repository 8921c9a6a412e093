//! The `torsim` binary end to end: bad input exits 2 with one message that names the key, the
//! value and the allowed range; nothing already written is touched; JSON outputs carry the
//! documented keys.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the binary (shared with the other end-to-end tests).
pub(crate) fn torsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_torsim"))
        .args(args)
        .output()
        .expect("run torsim")
}

/// A scratch folder of this test process (also the motor tests').
pub(crate) fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("torsim-it-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Each case: file body, then the fragments the one-line message must contain.
const BAD: &[(&str, &[&str])] = &[
    (
        "[train]\nmotor_inertia_kgm2 = 0.0\n",
        &["train.motor_inertia_kgm2", "0", "> 0"],
    ),
    (
        "[train]\ncompressor_inertia_kgm2 = -224.0\n",
        &["train.compressor_inertia_kgm2", "-224", "> 0"],
    ),
    (
        "[train]\nmotor_inertia_kgm2 = nan\n",
        &["train.motor_inertia_kgm2", "NaN", "finite"],
    ),
    (
        "[coupling]\ngear_stiffness_nm_per_rad = inf\n",
        &["coupling.gear_stiffness_nm_per_rad", "inf", "finite"],
    ),
    (
        "[coupling]\ngear_stiffness_nm_per_rad = -9.77e7\n",
        &["coupling.gear_stiffness_nm_per_rad", "-97700000", "> 0"],
    ),
    (
        "[coupling]\nrubber_stiffness_nm_per_rad = 0.0\n",
        &["coupling.rubber_stiffness_nm_per_rad", "0", "> 0"],
    ),
    (
        "frobnicate = 1\n",
        &["frobnicate", "unknown field", "line 1"],
    ),
    // The motor's winding models (SPEC.md 9.1).
    (
        "[motor]\nmodel = \"synchronus\"\n",
        &["motor.model", "synchronus", "\"curves\", \"synchronous\""],
    ),
    (
        "[motor]\nx_d = 1.8\n",
        &["motor.x_d", "1.8", "not read by model = \"curves\""],
    ),
    (
        concat!(
            "[motor]\nmodel = \"synchronous\"\nrated_apparent_power_va = 2.5e6\n",
            "rated_voltage_v = 6600.0\nx_d = 1.8\nx_q = 1.2\nx_l = 0.15\nx_d_t = 0.2\n",
            "x_d_st = 0.2\nx_q_st = 0.25\nT_d0_t_s = 5.0\nT_d0_st_s = 0.03\n",
            "T_q0_st_s = 0.05\nr_s = 0.005\n"
        ),
        &["motor.x_d_t", "0.2", "> x_d_st = 0.2"],
    ),
    (
        concat!(
            "[motor]\nmodel = \"synchronous\"\nrated_apparent_power_va = 2.5e6\n",
            "x_d = 1.8\n"
        ),
        &["motor.rated_voltage_v", "missing", "> 0"],
    ),
    (
        concat!(
            "[motor]\nmodel = \"induction\"\nrated_apparent_power_va = 2.5e6\n",
            "rated_voltage_v = 6600.0\nmagnetising_d_h = 0.05\n"
        ),
        &["motor.magnetising_d_h", "not read by model = \"induction\""],
    ),
    (
        concat!(
            "[motor]\nmodel = \"synchronous\"\nrated_apparent_power_va = 2.5e6\n",
            "rated_voltage_v = 6600.0\nx_d = 1.8\nx_q = 1.2\nx_l = 0.15\nx_d_t = 0.3\n",
            "x_d_st = 0.2\nx_q_st = 0.25\nT_d0_t_s = 5.0\nT_d0_st_s = 0.03\n",
            "T_q0_st_s = 0.05\nr_s = 0.005\n[[event]]\nname = \"f\"\nkind = \"short_circuit\"\n",
            "phases = \"bc\"\nt_s = 0.5\nduration_s = 0.1\nwindow_s = -1.0\n"
        ),
        &["event.f.window_s", "-1"],
    ),
    (
        "[supply]\nvoltage_v = 6600.0\n",
        &["supply", "only with a motor modelled by its windings"],
    ),
    (
        concat!(
            "[motor]\nmodel = \"induction\"\nrated_apparent_power_va = 2.3e6\n",
            "rated_voltage_v = 6600.0\nstator_resistance_ohm = 0.11\nstator_leakage_h = 0.0068\n",
            "magnetising_h = 0.30\nrotor_resistance_ohm = 0.75\nrotor_leakage_h = 0.0035\n",
            "[supply]\nshort_circuit_mva = 60.0\n"
        ),
        &["supply.x_over_r", "missing", "short_circuit_mva"],
    ),
    (
        concat!(
            "[motor]\nmodel = \"induction\"\nrated_apparent_power_va = 2.3e6\n",
            "rated_voltage_v = 6600.0\nstator_resistance_ohm = 0.11\nstator_leakage_h = 0.0068\n",
            "magnetising_h = 0.30\nrotor_resistance_ohm = 0.75\nrotor_leakage_h = 0.0035\n",
            "[supply]\nswitch_on_angle_deg = 400.0\n"
        ),
        &["supply.switch_on_angle_deg", "400", "[-360, 360]"],
    ),
    (
        "[train]\nmotr_inertia = 139.0\n",
        &["motr_inertia", "unknown field", "motor_inertia_kgm2"],
    ),
    (
        "[train]\nmotor_inertia_kgm2 = \"heavy\"\n",
        &["motor_inertia_kgm2", "heavy", "expected f64"],
    ),
    (
        "[motor]\npoles = 3\n",
        &["motor.poles", "3", "even integer"],
    ),
    (
        "[motor]\npoles = 0\n",
        &["motor.poles", "0", "even integer"],
    ),
    (
        "[simulation]\ndt_s = 2e-3\n",
        &["simulation.dt_s", "0.002", "10 steps a cycle"],
    ),
    (
        "[motor]\nline_frequency_hz = 60.0\n[simulation]\ndt_s = 9e-4\n",
        &["simulation.dt_s", "0.0009", "120 Hz"],
    ),
    (
        "[simulation]\nt_end_s = 0.0\n",
        &["simulation.t_end_s", "0", "(0, 3600]"],
    ),
    (
        "[simulation]\nt_end_s = -1.0\n",
        &["simulation.t_end_s", "-1", "(0, 3600]"],
    ),
    (
        "[absorber]\nplacement = \"dual\"\nmass_ratio = 0.0\n",
        &["absorber.mass_ratio", "0", "(0, 1]"],
    ),
    (
        "[absorber]\nmass_ratio = 1.5\n",
        &["absorber.mass_ratio", "1.5", "(0, 1]"],
    ),
    (
        "[coupling]\nrubber_stiffness_scale = -0.1\n",
        &["coupling.rubber_stiffness_scale", "-0.1", "> 0"],
    ),
    (
        "[motor]\naverage_torque_scale = -1.0\n",
        &["motor.average_torque_scale", "-1", ">= 0"],
    ),
    (
        "[absorber.motor]\nstiffness_scale = -1.0\n",
        &["absorber.motor.stiffness_scale", "-1", "> 0"],
    ),
    (
        "[absorber]\ndamping_scale = -0.5\n",
        &["absorber.damping_scale", "-0.5", ">= 0"],
    ),
    (
        "[absorber]\nplacement = \"both\"\n",
        &["placement", "both", "dual"],
    ),
    (
        "[coupling]\ndynamic_magnifier = 0.0\n",
        &["coupling.dynamic_magnifier", "0", "> 0"],
    ),
    (
        "[coupling]\nrubber = \"rubbery\"\n",
        &["coupling.rubber", "rubbery", "paper-table2"],
    ),
    (
        "[coupling]\ngear_damping_nms_per_rad = \"soft\"\n",
        &["coupling.gear_damping_nms_per_rad", "soft", "rigid"],
    ),
    (
        "[simulation]\npullin_speed_pu = 1.2\n",
        &["simulation.pullin_speed_pu", "1.2", "(0, 1.1)"],
    ),
    (
        "[motor]\ntorque_curves = \"inline\"\n",
        &["motor.curves", "missing", "avg, osc, load"],
    ),
    (
        "[motor]\nrated_power_w = 0.0\n",
        &["motor.rated_power_w", "0", "> 0"],
    ),
    (
        "[fatigue]\nbasquin_exponent = -6.0\n",
        &["fatigue.basquin_exponent", "-6", "> 0"],
    ),
    ("[[[\n", &["line 1", "[[["]),
];

#[test]
fn cli_bad_scenarios_exit_2_with_one_message() {
    let dir = scratch("bad");
    assert!(BAD.len() >= 20);
    for (i, (body, fragments)) in BAD.iter().enumerate() {
        let path = dir.join(format!("case{i:02}.toml"));
        std::fs::write(&path, body).unwrap();
        let out = torsim(&["simulate", path.to_str().unwrap(), "--json"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "case {i} ({body:?}): exit {:?}, stderr {err}",
            out.status.code()
        );
        assert_eq!(
            err.trim().lines().count(),
            1,
            "case {i}: one message, got {err}"
        );
        for f in *fragments {
            assert!(
                err.contains(f),
                "case {i} ({body:?}): message lacks {f:?}: {err}"
            );
        }
        assert!(out.stdout.is_empty(), "case {i}: nothing on stdout");
    }
}

#[test]
fn cli_unknown_preset_exits_2() {
    let out = torsim(&["modes", "paper-fig99"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("paper-fig99"));
}

#[test]
fn cli_bad_input_leaves_existing_outputs_untouched() {
    let dir = scratch("keep");
    let trace = dir.join("trace.csv");
    std::fs::write(&trace, "previous contents\n").unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[train]\nmotor_inertia_kgm2 = -1.0\n").unwrap();
    let out = torsim(&[
        "simulate",
        bad.to_str().unwrap(),
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        std::fs::read_to_string(&trace).unwrap(),
        "previous contents\n"
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name())
        .collect();
    assert_eq!(leftovers.len(), 2, "no temporary files left: {leftovers:?}");
}

#[test]
fn cli_failed_render_keeps_previous_file() {
    // The atomic writer removes its temporary file and leaves the destination alone when the
    // render step fails.
    let dir = scratch("atomic");
    let f = dir.join("out.png");
    std::fs::write(&f, b"old").unwrap();
    let r = torsim::io::write_atomic_with(&f, |_tmp: &Path| Err::<(), _>("render failed"));
    assert!(r.is_err());
    assert_eq!(std::fs::read(&f).unwrap(), b"old");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
}

#[test]
fn cli_simulate_json_has_exactly_the_spec_keys() {
    let out = torsim(&["simulate", "paper-fig08", "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let keys: Vec<&String> = v["metrics"].as_object().unwrap().keys().collect();
    let mut want: Vec<&str> = torsim::metrics::catalog::main_keys(false).collect();
    want.sort();
    let mut got: Vec<&str> = keys.iter().map(|s| s.as_str()).collect();
    got.sort();
    assert_eq!(got, want);
    assert_eq!(v["status"], "ok");
    // The paper presets' explicit order-4 step (README, "Integrators").
    assert_eq!(v["solver"]["dt_s"], 2e-3);
    // SPEC.md section 6: 3.7 deg within 3 %.
    let pp = v["metrics"]["max_pp_deflection_deg"].as_f64().unwrap();
    assert!((pp / 3.7 - 1.0).abs() <= 0.03, "{pp}");
}

#[test]
fn cli_modes_json_gives_the_paper_frequency() {
    let out = torsim(&["modes", "paper-fig08", "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = v["natural_frequencies_hz"][1].as_f64().unwrap();
    assert!((f - 11.75).abs() <= 0.01, "{f}");
    // crossing n = 1 - f/(2 f_l) at 50 Hz
    let n = v["crossing_speeds_pu"][1].as_f64().unwrap();
    assert!((n - (1.0 - f / 100.0)).abs() < 1e-12);
    assert_eq!(v["separation"].as_array().unwrap().len(), 3);
}

#[test]
fn cli_frf_csv_and_trace_files_are_written() {
    let dir = scratch("files");
    let csv = dir.join("frf.csv");
    let out = torsim(&[
        "frf",
        "paper-fig15",
        "--csv",
        csv.to_str().unwrap(),
        "--f-max-hz",
        "20",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    // 0.5 .. 20 Hz by 0.05 Hz: 391 rows + header.
    assert_eq!(text.lines().count(), 392);
    let trace = dir.join("trace.csv");
    let out = torsim(&[
        "simulate",
        "paper-fig14",
        "--trace",
        trace.to_str().unwrap(),
        "--trace-dt-s",
        "0.01",
    ]);
    assert_eq!(out.status.code(), Some(0));
    let text = std::fs::read_to_string(&trace).unwrap();
    assert!(text.starts_with("time_s,motor_speed_rpm"));
    // every 20th step of ~24000 steps, plus the header and the final row
    let rows = text.lines().count() - 1;
    assert!((1150..=1250).contains(&rows), "{rows}");
}

#[test]
fn cli_paper_report_is_current() {
    // The committed reports/paper/ is exactly what `torsim paper` writes (regenerate with
    // `cargo run --release -- paper` after a change that moves any figure or number).
    let dir = scratch("paper");
    let out = torsim(&["paper", "--out", dir.to_str().unwrap(), "--json"]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let files = v["files"].as_array().unwrap();
    assert!(files.len() >= 14);
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("reports/paper");
    for f in files {
        let f = f.as_str().unwrap();
        let fresh = std::fs::read(dir.join(f)).unwrap();
        let old = std::fs::read(committed.join(f)).unwrap_or_default();
        assert!(
            fresh == old,
            "reports/paper/{f} is stale: run `cargo run --release -- paper`"
        );
    }
}

/// Exit code and stderr of `torsim args`.
fn fails(args: &[&str]) -> (Option<i32>, String) {
    let out = torsim(args);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn issue_8_io_error_prints_its_os_message_once() {
    let dir = scratch("io-once");
    // A file where the folder of the output should be.
    let blocker = dir.join("file");
    std::fs::write(&blocker, "").unwrap();
    let csv = blocker.join("x.csv");
    let (code, err) = fails(&["frf", "paper-fig15", "--csv", csv.to_str().unwrap()]);
    assert_eq!(code, Some(1), "{err}");
    let os = err.matches("(os error").count();
    assert_eq!(os, 1, "the OS message once: {err}");
}

#[test]
fn issue_8_merge_report_sensitivity_refuse_a_folder_that_is_not_a_study() {
    let dir = scratch("not-a-study");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = empty.to_str().unwrap();
    let missing = dir.join("missing");
    let m = missing.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["merge", e, "--out", o],
            "is not a torsim study folder: no manifest.json",
        ),
        (
            &["merge", m, "--out", o],
            "is not a torsim study folder: no such folder",
        ),
        (
            &["report", e],
            "is not a torsim study folder: no manifest.json",
        ),
        (
            &["report", m],
            "is not a torsim study folder: no such folder",
        ),
        (
            &["sensitivity", "--from", e],
            "is not a torsim study folder: no samples.parquet",
        ),
    ];
    for (args, msg) in cases {
        let (code, err) = fails(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(msg), "{args:?}: `{msg}` not in {err}");
    }
    // A mistyped report folder is not created.
    assert!(!missing.exists());
}

#[test]
fn issue_8_simulate_a_folder_exits_2() {
    let dir = scratch("sim-folder");
    let (code, err) = fails(&["simulate", dir.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("is a folder, not a scenario"),
        "message: {err}"
    );
    assert_eq!(err.matches("error").count(), 1, "one message: {err}");
}

#[test]
fn issue_8_bad_study_entry_is_named_by_index_and_key() {
    let dir = scratch("vary-key");
    let f = dir.join("v.toml");
    std::fs::write(
        &f,
        "name = \"v\"\n[study]\nsamples = 10\n\
         [[study.vary]]\nkey = \"train.motor_inertia_kgm2\"\ndist = \"normal\"\nrel_sd = 0.01\n\
         [[study.vary]]\nkey = \"train.compressor_inertia_kgm2\"\ndist = \"uniform\"\nrel_lo = 2.0\nrel_hi = 1.0\n",
    )
    .unwrap();
    let out = dir.join("o");
    let (code, err) = fails(&[
        "study",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("study.vary[1].lo (key = \"train.compressor_inertia_kgm2\")"),
        "message: {err}"
    );
}

#[test]
fn issue_8_bad_fleet_override_names_the_full_column() {
    let dir = scratch("fleet-column");
    let cases = [
        (
            "unit_id,scenario,absorber.compressor.stiffness_scale\nA,paper-fig15,abc\n",
            "column absorber.compressor.stiffness_scale",
        ),
        (
            "unit_id,scenario,train.motor_inertia_kgm2\nA,paper-fig15,-100\n",
            "column train.motor_inertia_kgm2",
        ),
        (
            "unit_id,scenario,coupling.rubber_stiffness_scale,train.motor_inertia\nA,paper-fig15,1.1,100\n",
            "column train.motor_inertia",
        ),
    ];
    for (i, (body, msg)) in cases.iter().enumerate() {
        let f = dir.join(format!("f{i}.csv"));
        std::fs::write(&f, body).unwrap();
        let out = dir.join("o");
        let (code, err) = fails(&[
            "fleet",
            f.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cpu",
        ]);
        assert_eq!(code, Some(2), "case {i}: {err}");
        assert!(err.contains(msg), "case {i}: `{msg}` not in {err}");
    }
}

#[test]
fn issue_8_no_xdg_runtime_dir_warning_on_a_headless_gpu_run() {
    // Without XDG_RUNTIME_DIR Mesa's drivers used to print a warning twice per run; torsim now
    // points the variable at a private folder before the first wgpu instance. (Without a GPU
    // adapter `auto` runs on the CPU and the check holds trivially.)
    let out = Command::new(env!("CARGO_BIN_EXE_torsim"))
        .args([
            "crosscheck",
            "paper-fig15",
            "--samples",
            "2",
            "--backend",
            "auto",
        ])
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
}

/// An induction motor on the paper's train, for the event cases below.
const INDUCTION_MOTOR: &str = concat!(
    "[motor]\nmodel = \"induction\"\nrated_apparent_power_va = 2.3e6\n",
    "rated_voltage_v = 6600.0\nstator_resistance_ohm = 0.11\nstator_leakage_h = 0.0068\n",
    "magnetising_h = 0.30\nrotor_resistance_ohm = 0.75\nrotor_leakage_h = 0.0035\n",
    "[simulation]\nt_end_s = 2.0\n",
);

/// A synchronous motor (standard parameters) on the paper's train.
const SYNCHRONOUS_MOTOR: &str = concat!(
    "[motor]\nmodel = \"synchronous\"\nrated_apparent_power_va = 2.5e6\n",
    "rated_voltage_v = 6600.0\nx_d = 1.8\nx_q = 1.2\nx_l = 0.15\nx_d_t = 0.3\n",
    "x_d_st = 0.2\nx_q_st = 0.25\nT_d0_t_s = 5.0\nT_d0_st_s = 0.03\n",
    "T_q0_st_s = 0.05\nr_s = 0.005\n[simulation]\nt_end_s = 2.0\n",
);

#[test]
fn cli_bad_events_exit_2_naming_the_key_and_write_nothing() {
    // SPEC.md 9.3 and issue 21's bad-input list: each case's message names the key, the
    // value and the allowed range; --trace writes no file.
    let dip = |extra: &str| {
        format!("[[event]]\nname = \"dip\"\nkind = \"voltage_dip\"\nt_s = 0.5\n{extra}")
    };
    let cases: Vec<(String, &[&str])> = vec![
        (
            format!("{INDUCTION_MOTOR}[[event]]\nname = \"x\"\nkind = \"brownout\"\nt_s = 0.5\n"),
            &["event.x.kind", "brownout", "\"voltage_dip\""],
        ),
        (
            format!("{INDUCTION_MOTOR}{}", dip("duration_s = 0.1\nretained = 0.5\n").replace("t_s = 0.5", "t_s = 2.5")),
            &["event.dip.t_s", "2.5", "(0, t_end_s = 2) s"],
        ),
        (
            format!("{INDUCTION_MOTOR}{}", dip("duration_s = 1.6\nretained = 0.5\n")),
            &["event.dip.duration_s", "1.6", "t_end_s - t_s = 1.5"],
        ),
        (
            format!(
                "{INDUCTION_MOTOR}{}[[event]]\nname = \"transfer\"\nkind = \"interruption\"\nt_s = 0.6\nduration_s = 0.1\n",
                dip("duration_s = 0.3\nretained = 0.5\n")
            ),
            &["event.transfer.t_s", "0.6", "do not overlap"],
        ),
        (
            format!("{SYNCHRONOUS_MOTOR}[[event]]\nname = \"sd\"\nkind = \"star_delta\"\nt_s = 0.5\nduration_s = 0.05\n"),
            &["event.sd.kind", "star_delta", "synchronous or reluctance machine is not"],
        ),
        (
            format!("{INDUCTION_MOTOR}[[event]]\nname = \"sd\"\nkind = \"star_delta\"\nt_s = 0.3\nduration_s = 0.05\n[[event]]\nname = \"sd2\"\nkind = \"star_delta\"\nt_s = 0.6\nduration_s = 0.05\n"),
            &["event.sd2.kind", "star_delta", "one star-delta change per run"],
        ),
        (
            format!("{INDUCTION_MOTOR}[[event]]\nname = \"sd\"\nkind = \"star_delta\"\nt_s = 0.3\n"),
            &["event.sd.duration_s", "missing"],
        ),
        (
            format!("{INDUCTION_MOTOR}[[event]]\nname = \"f\"\nkind = \"short_circuit\"\nphases = \"ab\"\nt_s = 0.5\nduration_s = 0.1\n"),
            &["event.f.phases", "\"ab\"", "\"abc\" (three-phase) or \"bc\" (line to line)"],
        ),
        (
            format!("{INDUCTION_MOTOR}[[event]]\nname = \"f\"\nkind = \"short_circuit\"\nfault_resistance_ohm = -1.0\nt_s = 0.5\nduration_s = 0.1\n"),
            &["event.f.fault_resistance_ohm", "-1"],
        ),
        (
            format!("{INDUCTION_MOTOR}[supply]\nshort_circuit_mva = 60.0\nx_over_r = 10.0\n[[event]]\nname = \"f\"\nkind = \"short_circuit\"\nphases = \"bc\"\nfault_resistance_ohm = 5000.0\nt_s = 0.5\nduration_s = 0.1\n"),
            &["event.f.fault_resistance_ohm", "5000", "ohm at simulation.dt_s", "faster than the step resolves"],
        ),
        (
            format!("{INDUCTION_MOTOR}[[event]]\nname = \"f\"\nkind = \"short_circuit\"\nphases = \"bc\"\nt_s = 0.2\nduration_s = 0.05\nreconnect = true\n[[event]]\nname = \"sd\"\nkind = \"star_delta\"\nt_s = 0.6\nduration_s = 0.05\n"),
            &["event.f.t_s", "0.2", ">= the star-delta change at 0.6 s", "phases = \"abc\""],
        ),
        (
            format!("{INDUCTION_MOTOR}[[event]]\nname = \"f\"\nkind = \"field_apply\"\nt_s = 0.5\n"),
            &["event.f.kind", "field_apply", "synchronous machine"],
        ),
        (
            format!("{INDUCTION_MOTOR}{}", dip("duration_s = 0.1\nretained = 0.5\nreconnect = true\n")),
            &["event.dip.reconnect", "not read by kind = \"voltage_dip\""],
        ),
        (
            format!("{INDUCTION_MOTOR}{}", dip("duration_s = 0.1\n")),
            &["event.dip.retained", "missing", "[0, 1)"],
        ),
        (
            format!("{INDUCTION_MOTOR}{}", dip("duration_s = 0.1\nretained = 1.2\n")),
            &["event.dip.retained", "1.2", "[0, 1)"],
        ),
        (
            dip("duration_s = 0.1\nretained = 0.5\n"),
            &["event.dip", "only with a motor modelled by its windings"],
        ),
        (
            INDUCTION_MOTOR.replace("[simulation]\n", "[simulation]\nstart = \"sideways\"\n"),
            &["simulation.start", "\"sideways\"", "\"rest\" or \"running\""],
        ),
        (
            INDUCTION_MOTOR.replace("[simulation]\n", "[simulation]\nintegrator = \"gauss2\"\n"),
            &["simulation.integrator", "\"gauss2\"", "\"newmark\", \"newmark4\" or \"rk4\""],
        ),
        (
            INDUCTION_MOTOR.replace("[simulation]\n", "[simulation]\nintegrator = \"rk4\"\n"),
            &["simulation.integrator", "\"rk4\"", "its flux equations need the implicit step"],
        ),
        (
            "[simulation]\nintegrator = \"rk4\"\nstep_control = \"adaptive\"\n".to_string(),
            &["simulation.integrator", "\"rk4\"", "fixed steps only"],
        ),
        (
            "[simulation]\nintegrator = \"rk4\"\ndt_s = 3e-3\n".to_string(),
            &["simulation.dt_s", "0.003", "(0, 0.0025] s", "at least 4 steps a cycle"],
        ),
        (
            // The 2-casing gearbox's highest mode is 1,823 Hz: w dt = 22.9 at 2 ms.
            std::fs::read_to_string(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/scenarios/general-gearbox-2casing.toml"
            ))
            .unwrap()
            .replace(
                "step_control = \"adaptive\"",
                "step_control = \"fixed\"\nintegrator = \"rk4\"\ndt_s = 2e-3",
            ),
            &["simulation.dt_s", "0.002", "(0, 8.729e-5] s", "highest mode, 1823.2 Hz"],
        ),
        (
            "[simulation]\nintegrator = \"newmark4\"\nstep_control = \"adaptive\"\n".to_string(),
            &["simulation.integrator", "\"newmark4\"", "fixed steps only"],
        ),
        (
            format!(
                "{}{}",
                INDUCTION_MOTOR.replace("[simulation]\n", "[simulation]\nintegrator = \"newmark4\"\n"),
                dip("duration_s = 0.1\nretained = 0.5\n")
            ),
            &["simulation.integrator", "\"newmark\" with event `dip`"],
        ),
        (
            "[simulation]\nstart = \"running\"\n".to_string(),
            &["simulation.start", "\"rest\" for a motor modelled by its torque curves"],
        ),
        (
            format!(
                "{}[[event]]\nname = \"sd\"\nkind = \"star_delta\"\nt_s = 0.3\nduration_s = 0.05\n",
                INDUCTION_MOTOR.replace("[simulation]\n", "[simulation]\nstart = \"running\"\n")
            ),
            &["simulation.start", "event `sd` (a star-delta change)"],
        ),
        (
            SYNCHRONOUS_MOTOR
                .replace("[simulation]\n", "[simulation]\nstart = \"running\"\n")
                .replace("[motor]\n", "[motor]\nload_torque_scale = 10.0\n"),
            &["motor.load_torque_scale", "largest steady torque there"],
        ),
        (
            format!(
                "{INDUCTION_MOTOR}{}{}",
                dip("duration_s = 0.1\nretained = 0.5\n"),
                dip("duration_s = 0.1\nretained = 0.5\n").replace("t_s = 0.5", "t_s = 1.0")
            ),
            &["event[1].name", "\"dip\"", "no other event has"],
        ),
    ];
    let dir = scratch("bad-events");
    for (i, (body, fragments)) in cases.iter().enumerate() {
        let path = dir.join(format!("case{i:02}.toml"));
        let trace = dir.join(format!("case{i:02}.csv"));
        std::fs::write(&path, body).unwrap();
        let out = torsim(&[
            "simulate",
            path.to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "case {i} ({body:?}): stderr {err}"
        );
        assert_eq!(
            err.trim().lines().count(),
            1,
            "case {i}: one message, got {err}"
        );
        for f in *fragments {
            assert!(err.contains(f), "case {i}: message lacks {f:?}: {err}");
        }
        assert!(!trace.exists(), "case {i}: nothing written");
    }
}

/// `torsim bench --rounds`: out of 1 to 100 exits 2 naming the key; with three rounds each
/// result's rate is its samples over the median of the three walls it lists (computed here),
/// and `paper-fig15`'s share of itself is 1.
#[test]
fn bench_integrator_and_step_apply_to_every_preset_and_are_checked() {
    // The paper's Newmark at 0.5 ms against the preset's own explicit step at 2 ms: the same
    // start-ups, a quarter of the step, so four times the steps (within the few steps by
    // which the run ends differ).
    let steps = |extra: &[&str]| -> (f64, serde_json::Value) {
        let mut args = vec![
            "bench",
            "--samples",
            "2",
            "--backend",
            "cpu-scalar",
            "--preset",
            "paper-fig15",
        ];
        args.extend_from_slice(extra);
        let out = torsim(&args);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (v["backends"][0]["results"][0]["steps"].as_f64().unwrap(), v)
    };
    let (own, v) = steps(&[]);
    assert_eq!(v["integrator"], serde_json::Value::Null);
    let (newmark, v) = steps(&["--integrator", "newmark", "--dt-s", "5e-4"]);
    assert_eq!(v["integrator"], "newmark");
    assert_eq!(v["dt_s"], 5e-4);
    let r = newmark / own;
    assert!((r - 4.0).abs() < 0.02, "{newmark} steps against {own}: {r}");
    for (extra, key) in [
        (["--integrator", "euler"], "simulation.integrator"),
        (["--dt-s", "0"], "simulation.dt_s"),
    ] {
        let mut args = vec!["bench", "--samples", "2", "--backend", "cpu-scalar"];
        args.extend_from_slice(&extra);
        let out = torsim(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(key), "{extra:?}: {err}");
    }
}

#[test]
fn bench_rounds_report_the_median_and_the_share() {
    let out = torsim(&["bench", "--rounds", "0", "--samples", "2"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("rounds") && err.contains("1 to 100"), "{err}");
    let out = torsim(&[
        "bench",
        "--rounds",
        "3",
        "--samples",
        "2",
        "--backend",
        "cpu-scalar",
        "--preset",
        "paper-fig15",
        "--preset",
        "sync-fault-bc",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let results = v["backends"][0]["results"].as_array().unwrap();
    let rate = |r: &serde_json::Value| {
        let mut w: Vec<f64> = r["wall_s_rounds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(w.len(), 3);
        w.sort_by(f64::total_cmp);
        2.0 / w[1]
    };
    for r in results {
        let want = rate(r);
        let got = r["startups_per_s"].as_f64().unwrap();
        assert!((got - want).abs() <= 1e-12 * want, "{got} against {want}");
    }
    let paper = rate(&results[0]);
    assert_eq!(results[0]["share_of_paper_fig15"].as_f64(), Some(1.0));
    let share = results[1]["share_of_paper_fig15"].as_f64().unwrap();
    assert!((share - rate(&results[1]) / paper).abs() <= 1e-12 * share);
}
