//! The WGSL, checked without a GPU: `shaders/params.wgsl` is the text generated from the Rust
//! layout (`torsim_engine::gpu::layout::params_wgsl`), naga parses and validates every shader, and
//! the structs that cross to the device (`Params`, `State`, `Rainflow`, `Windings`, `WindState`, `Control`) have exactly
//! the members, byte offsets and sizes of their `#[repr(C)]` Rust mirrors in
//! `torsim_engine::gpu::layout`.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use torsim_engine::gpu::layout::{
    params_wgsl, Control, GpuParams, GpuRainflow, GpuState, GpuWindState, GpuWindings, RF_STACK,
    WORKGROUP_SIZE,
};
use torsim_engine::gpu::{shader_source, Precision};

#[test]
fn shaders_params_wgsl_is_generated() {
    // The committed mirror is the generated one; TORSIM_BLESS=1 rewrites a stale copy.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shaders/params.wgsl");
    let want = params_wgsl(Precision::F32);
    let have = std::fs::read_to_string(path).unwrap_or_default();
    if have == want {
        return;
    }
    if std::env::var("TORSIM_BLESS").is_ok_and(|v| v == "1") {
        std::fs::write(path, &want).expect("write shaders/params.wgsl");
        eprintln!("rewrote {path} (rebuild: the kernel includes it)");
        return;
    }
    let line = have
        .lines()
        .zip(want.lines())
        .position(|(a, b)| a != b)
        .unwrap_or(have.lines().count().min(want.lines().count()));
    panic!(
        "shaders/params.wgsl differs from the text generated from engine/src/gpu/layout.rs (first at \
         line {}); regenerate it with\n  TORSIM_BLESS=1 cargo test --release -p torsim-engine-tests \
         --test engine shaders_params_wgsl_is_generated\nand rebuild",
        line + 1
    );
}

fn module_for(p: Precision) -> (naga::Module, String) {
    let src = shader_source(p);
    let m =
        naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    (m, src)
}

fn module() -> naga::Module {
    module_for(Precision::F32).0
}

#[test]
fn shaders_parse_and_validate() {
    // f32 needs no capability; the f64 variant needs FLOAT64 (wgpu's SHADER_F64) only.
    let (m64, src64) = module_for(Precision::F64);
    Validator::new(ValidationFlags::all(), Capabilities::FLOAT64)
        .validate(&m64)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src64)));
    let (m, src) = module_for(Precision::F32);
    Validator::new(ValidationFlags::all(), Capabilities::empty())
        .validate(&m)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    let ep = m
        .entry_points
        .iter()
        .find(|e| e.name == "main")
        .expect("entry point main");
    assert_eq!(ep.workgroup_size, [WORKGROUP_SIZE, 1, 1]);
}

fn check_struct(m: &naga::Module, name: &str, rust: Vec<(&'static str, usize)>, rust_size: usize) {
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("WGSL struct {name} missing"));
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        panic!("{name} is not a struct")
    };
    let wgsl: Vec<(String, usize)> = members
        .iter()
        .map(|mm| (mm.name.clone().unwrap_or_default(), mm.offset as usize))
        .collect();
    let rust: Vec<(String, usize)> = rust.into_iter().map(|(n, o)| (n.to_string(), o)).collect();
    assert_eq!(
        wgsl, rust,
        "{name}: member names and offsets must match the Rust mirror"
    );
    assert_eq!(*span as usize, rust_size, "{name}: size");
}

#[test]
fn shaders_struct_layouts_match_rust_f64() {
    let m = module_for(Precision::F64).0;
    check_struct(
        &m,
        "Params",
        GpuParams::<f64>::field_offsets(),
        std::mem::size_of::<GpuParams<f64>>(),
    );
    check_struct(
        &m,
        "State",
        GpuState::<f64>::field_offsets(),
        std::mem::size_of::<GpuState<f64>>(),
    );
    check_struct(
        &m,
        "Rainflow",
        GpuRainflow::<f64>::field_offsets(),
        std::mem::size_of::<GpuRainflow<f64>>(),
    );
    check_struct(
        &m,
        "Windings",
        GpuWindings::<f64>::field_offsets(),
        std::mem::size_of::<GpuWindings<f64>>(),
    );
    check_struct(
        &m,
        "WindState",
        GpuWindState::<f64>::field_offsets(),
        std::mem::size_of::<GpuWindState<f64>>(),
    );
    check_struct(
        &m,
        "Control",
        Control::field_offsets(),
        std::mem::size_of::<Control>(),
    );
}

#[test]
fn shaders_struct_layouts_match_rust() {
    let m = module();
    check_struct(
        &m,
        "Params",
        GpuParams::<f32>::field_offsets(),
        std::mem::size_of::<GpuParams<f32>>(),
    );
    check_struct(
        &m,
        "State",
        GpuState::<f32>::field_offsets(),
        std::mem::size_of::<GpuState<f32>>(),
    );
    check_struct(
        &m,
        "Rainflow",
        GpuRainflow::<f32>::field_offsets(),
        std::mem::size_of::<GpuRainflow<f32>>(),
    );
    check_struct(
        &m,
        "Windings",
        GpuWindings::<f32>::field_offsets(),
        std::mem::size_of::<GpuWindings<f32>>(),
    );
    check_struct(
        &m,
        "WindState",
        GpuWindState::<f32>::field_offsets(),
        std::mem::size_of::<GpuWindState<f32>>(),
    );
    check_struct(
        &m,
        "Control",
        Control::field_offsets(),
        std::mem::size_of::<Control>(),
    );
}

#[test]
fn shaders_constants_match_rust() {
    // RF_STACK and the stack array length are defined once in Rust and mirrored in WGSL.
    let m = module();
    let c = m
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some("RF_STACK"))
        .expect("RF_STACK");
    match &m.global_expressions[c.1.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => assert_eq!(*v as usize, RF_STACK),
        other => panic!("RF_STACK is {other:?}"),
    }
    assert_eq!(std::mem::size_of::<GpuState<f32>>() % 4, 0);
    assert_eq!(std::mem::size_of::<GpuParams<f32>>() % 4, 0);
}

#[test]
fn shaders_specialised_sources_validate() {
    // The per-topology source (tree loops unrolled in the text, gpu::specialise) is valid WGSL
    // for the paper's trains, a winding model's train and a general tree, in both precisions, and holds no loop over
    // the tree any more.
    use torsim_engine::gpu::layout::Topology;
    use torsim_engine::gpu::specialise::unroll;
    use torsim_engine::model::SolverParams;
    use torsim_engine::scenario::Scenario;
    let general = Scenario::from_toml_str(include_str!("../gpu_8node.toml"), "gpu_8node.toml")
        .unwrap()
        .resolve()
        .unwrap();
    let trains = [
        Scenario::preset("paper-fig08").unwrap().resolve().unwrap(),
        Scenario::preset("paper-fig17").unwrap().resolve().unwrap(),
        Scenario::preset("sync-fault-abc")
            .unwrap()
            .resolve()
            .unwrap(),
        general,
    ];
    for train in &trains {
        let topo = Topology::of(&SolverParams::<f64>::from_train(train));
        for (precision, caps) in [
            (Precision::F32, Capabilities::empty()),
            (Precision::F64, Capabilities::FLOAT64),
        ] {
            let src = unroll(&shader_source(precision), &topo);
            for bound in ["N_NODES", "N_TRAIN", "N_COUPLINGS", "N_FATIGUE"] {
                assert!(
                    !src.contains(&format!("< {bound}; ")),
                    "a loop to {bound} is left"
                );
            }
            let m = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
            Validator::new(ValidationFlags::all(), caps)
                .validate(&m)
                .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
        }
    }
}
