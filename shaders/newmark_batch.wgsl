// One invocation (a lane) integrates one start-up of any tree at a time: Newmark average
// acceleration with Newton on the full residual, the same algorithm as engine/src/solver/newmark.rs
// (read its docs for the equations and the leaf-to-root elimination), streaming the metrics of
// engine/src/metrics/ into the sample's State. Each dispatch advances every lane's sample by at most
// ctrl.steps_per_dispatch step attempts, so no dispatch runs long; the state lives in the
// storage buffer between dispatches. A lane whose sample has ended takes the chunk's next
// sample at the start of the next dispatch (lane refill: `lane_sample`, `sched`).
//
// The tree's structure is the pipeline's (override constants N_NODES, N_TRAIN, N_FATIGUE, MAIN,
// topo(i), fatigue_node(f) in params.wgsl): every loop below runs over the nodes with a bound
// and parent indices that are constants once the pipeline is built, so the driver unrolls it
// and keeps the per-node arrays (sized MAX_NODES) in registers. Arrays are indexed by node;
// per-element values by the element's child node.
//
// f32 rules (SPEC.md section 4): no absolute angle is carried (twists, speeds, and the phase
// wrapped to [-pi, pi)); twists and speeds are accumulated in split high/low parts folded
// every FOLD_STEPS steps; the fatigue damage is summed with Kahan compensation.

@group(0) @binding(0) var<storage, read> params: array<Params>;
@group(0) @binding(1) var<storage, read_write> states: array<State>;
@group(0) @binding(2) var<uniform> ctrl: Control;
// Reversals of the elastic torque in p.u. found in the current slice, ctrl.rev_cap slots per
// lane and fatigue slot (index ((lane * N_FATIGUE) + slot) * rev_cap + k): the
// integration kernel (`main`) only extracts reversals; the `rainflow` kernel, dispatched after
// it, counts them. Keeping the residual stack and its three-point loop out of the step loop
// keeps the integrator's SIMD lanes in step (on lavapipe the divergent counting code cost a
// third of the run time).
@group(0) @binding(3) var<storage, read_write> revs: array<real>;
@group(0) @binding(4) var<storage, read_write> counters: array<Rainflow>;
// The schedule: [SCHED_DONE] samples finished so far (each invocation whose sample ends in a
// dispatch adds one, so the host knows when a chunk is done), [SCHED_NEXT] the next sample a
// lane takes.
@group(0) @binding(5) var<storage, read_write> sched: array<atomic<u32>, 2>;
// Lane refill: the sample each lane integrates (ctrl.n_lanes entries, NO_SAMPLE once the
// chunk has none left for it). A lane whose sample has ended takes the next one at the start
// of the next dispatch, so the reversal buffer of a slice belongs to one sample and a chunk
// does not run at the pace of its longest start-up.
@group(0) @binding(6) var<storage, read_write> lane_sample: array<u32>;

// The sample's parameters and per-run constants, copied once per dispatch.
var<private> P: Params;
var<private> K: Consts;
var<private> rev_base: u32;
// A drive's motor torque over the evaluation at hand, T_m = DRV.x - DRV.y w_rigid (`drv` in
// engine/src/solver/step.rs, `drive_at`): set before each evaluate of a DRIVE pipeline.
var<private> DRV: vec2<real>;

fn parent_of(i: u32) -> u32 { return topo(i) & TOPO_PARENT_MASK; }
fn has(i: u32, bit: u32) -> bool { return (topo(i) & bit) != 0u; }
fn slot_of(i: u32) -> u32 { return (topo(i) >> TOPO_SLOT_SHIFT) & 3u; }

// Per-run constants of the Newton iteration (`Consts` in engine/src/solver/newmark.rs).
struct Consts {
    inv_wsyn: real,
    b: real,
    g: real,
    // Constant part of each linear element's Newton stiffness K' b + C' g.
    k_lin: array<real, MAX_NODES>,
    // Linear rubber: series stiffness and the rubber's share of the twist, per slot.
    k_eq: array<real, MAX_COUPLINGS>,
    rubber_share: array<real, MAX_COUPLINGS>,
    // Fixed (constant-row) nodes: 1/d_i and k_i/d_i; per node, the fixed children's part of
    // the condensed diagonal.
    inv_d_fixed: array<real, MAX_NODES>,
    f_fixed: array<real, MAX_NODES>,
    d_fixed: array<real, MAX_NODES>,
}

struct Eval {
    dx: array<real, MAX_NODES>,
    d: array<real, MAX_COUPLINGS>,
    t_s: array<real, MAX_NODES>,
    // Elastic stiffness dT_s/dq and total damping dT/dq' of each element.
    ks: array<real, MAX_NODES>,
    c: array<real, MAX_NODES>,
    // The damping coefficient's slopes in the element's own twist and in the motor speed
    // (the total torque's rate has a term (dc/dt) q').
    c_q: array<real, MAX_NODES>,
    c_w: array<real, MAX_NODES>,
    // Motor torque slopes in the motor speed and in the phase.
    tm_w: real,
    tm_th: real,
    // Slopes of the forces in the accelerations x (`Eval::extrapolate`).
    kt: array<real, MAX_NODES>,
    m: array<real, MAX_NODES>,
    tl_x: array<real, MAX_NODES>,
    dtm_dx0: real,
    dwexc_dx0: real,
    t: array<real, MAX_NODES>,
    t_l: array<real, MAX_NODES>,
    t_m: real,
    w_exc: real,
}

// Value and derivative of a degree-8 polynomial, descending coefficients, Estrin's scheme.
fn poly_d(c: array<real, 9>, x: real) -> vec2<real> {
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let p = ((c[8] + c[7] * x) + (c[6] + c[5] * x) * x2)
        + ((c[4] + c[3] * x) + (c[2] + c[1] * x) * x2) * x4 + c[0] * x8;
    let dp = ((c[7] + 2.0 * c[6] * x) + (3.0 * c[5] + 4.0 * c[4] * x) * x2)
        + ((5.0 * c[3] + 6.0 * c[2] * x) + (7.0 * c[1] + 8.0 * c[0] * x) * x2) * x4;
    return vec2<real>(p, dp);
}

// Value, first and second derivative.
fn poly_dd(c: array<real, 9>, x: real) -> vec3<real> {
    let x2 = x * x;
    let x4 = x2 * x2;
    let pd = poly_d(c, x);
    let ddp = ((2.0 * c[6] + 6.0 * c[5] * x) + (12.0 * c[4] + 20.0 * c[3] * x) * x2)
        + ((30.0 * c[2] + 42.0 * c[1] * x) + 56.0 * c[0] * x2) * x4;
    return vec3<real>(pd.x, pd.y, ddp);
}

fn clip_pu(n: real) -> vec2<real> {
    if (n < 0.0) { return vec2<real>(0.0, 0.0); }
    if (n > 1.1) { return vec2<real>(1.1, 0.0); }
    return vec2<real>(n, 1.0);
}

// Vulkan has no 64-bit transcendental built-ins: tanh and the Basquin power go through f32
// in the f64 variant (tanh only shapes the load in the first ~50 ms; the damage terms are
// summed in `real`). In the f32 variant the casts are no-ops.
fn tanh_sat(x: real) -> real {
    if (abs(x) > 20.0) { return sign(x); }
    return real(tanh(f32(x)));
}

fn pow_pos(x: real, y: real) -> real {
    return real(exp2(f32(y) * log2(f32(x))));
}

// Torque curve in its shifted variable (engine/src/model/curves.rs, Shifted): value, d/dn.
fn curve_d(c: array<real, 9>, n: real) -> vec2<real> {
    let ih = P.curve_inv_half_width;
    let r = poly_d(c, (n - P.curve_center) * ih);
    return vec2<real>(r.x, r.y * ih);
}

// Odd polynomial rubber of coupling slot s: torque, tangent, derivative of the tangent at
// deflection d [rad].
fn rubber_torque(s: u32, d: real) -> vec3<real> {
    let ih = P.rubber_inv_half_width[s];
    let q = poly_dd(P.rubber_poly[s], (abs(d) * R2D - P.rubber_center[s]) * ih);
    let r = vec3<real>(q.x, q.y * ih, q.z * ih * ih);
    var sg: real = 1.0;
    if (d < 0.0) { sg = -1.0; }
    return vec3<real>(sg * r.x, r.y * R2D, sg * r.z * R2D * R2D);
}

// The series solve d + T_R(d)/K_G = delta of slot s (engine/src/model/coupling.rs): (d, T, k, dk).
fn series_solve(s: u32, delta: real, d0: real) -> vec4<real> {
    let kg = P.gear_stiffness[s];
    var d = d0;
    var out = rubber_torque(s, d);
    var t = out.x;
    var k = out.y;
    var dk = out.z;
    for (var i = 0u; i < 16u; i++) {
        let g = d + t / kg - delta;
        let dd = g / (1.0 + k / kg);
        d = d - dd;
        if (abs(dd) <= SQRT_EPS * abs(d) + 1e-15) {
            t = t - k * dd;
            k = k - dk * dd;
            break;
        }
        out = rubber_torque(s, d);
        t = out.x;
        k = out.y;
        dk = out.z;
    }
    return vec4<real>(d, t, k, dk);
}

// The series solve of coupling slot s at the referred twists q, when its rubber is polynomial.
fn series_slot(s: u32, q: array<real, MAX_NODES>, d_guess: array<real, MAX_COUPLINGS>) -> vec4<real> {
    // A topology constant: a linear rubber's train has none of the solve's code.
    let i = coupling_node(s);
    if (!has(i, TOPO_POLY)) { return vec4<real>(0.0); }
    return series_solve(s, P.ratio[i] * q[i], d_guess[s]);
}

// K for the Newmark parameters b = beta dt^2, g = gamma dt (b = g = 0: the bare inertia
// matrix of the initial accelerations).
fn make_consts(b: real, g: real) {
    var c: Consts;
    c.inv_wsyn = 1.0 / P.w_syn;
    c.b = b;
    c.g = g;
    for (var i = 1u; i < N_NODES; i++) {
        c.k_lin[i] = P.stiffness[i] * b + P.damping[i] * g;
    }
    for (var j = 1u; j < N_NODES; j++) {
        let i = N_NODES - j;
        if (has(i, TOPO_FIXED)) {
            let pa = parent_of(i);
            let inv = 1.0 / (P.inertia[i] + c.k_lin[i] + c.d_fixed[i]);
            let f = c.k_lin[i] * inv;
            c.inv_d_fixed[i] = inv;
            c.f_fixed[i] = f;
            c.d_fixed[pa] = c.d_fixed[pa] + (c.k_lin[i] - c.k_lin[i] * f);
        }
        if (has(i, TOPO_COUPLING)) {
            let s = slot_of(i);
            if (!has(i, TOPO_POLY)) {
                let kg = P.gear_stiffness[s];
                let kr = P.rubber_stiffness[s];
                c.k_eq[s] = kg * kr / (kg + kr);
                c.rubber_share[s] = kg / (kg + kr);
            }
        }
    }
    K = c;
}

// The damping frequency w_d = max(|w_exc|, floor) and its slope in the motor speed.
fn damping_frequency(w_exc: real, floor: real, dwexc_dw0: real) -> vec2<real> {
    if (abs(w_exc) > floor) { return vec2<real>(abs(w_exc), sign(w_exc) * dwexc_dw0); }
    return vec2<real>(floor, 0.0);
}

// Residual at q, v (generalised), x (generalised accelerations), the excitation phase given by
// its sine and cosine, and the Newton update J^-1 R by leaf-to-root elimination
// (`evaluate` in engine/src/solver/newmark.rs, line by line).
fn evaluate(q: array<real, MAX_NODES>, v: array<real, MAX_NODES>, x: array<real, MAX_NODES>,
            s_th: real, c_th: real, d_guess: array<real, MAX_COUPLINGS>) -> Eval {
    var e: Eval;
    let b = K.b;
    let g = K.g;
    // Node speeds and accelerations, root to leaves.
    var w: array<real, MAX_NODES>;
    var acc: array<real, MAX_NODES>;
    w[0] = v[0];
    acc[0] = x[0];
    for (var i = 1u; i < N_NODES; i++) {
        let pa = parent_of(i);
        w[i] = w[pa] - v[i];
        acc[i] = acc[pa] - x[i];
    }
    // Motor torque: the curves', or the windings' air-gap torque at the fluxes this iterate
    // gives (windings.wgsl).
    let w0 = v[0];
    var dtm_dx0: real;
    if (WINDINGS != 0u) {
        let te = wind_torque(w0, vec2<real>(s_th, c_th), P.phase_k * b, g);
        e.t_m = te.x;
        e.tm_w = 0.0;
        e.tm_th = 0.0;
        dtm_dx0 = te.y;
    } else if (DRIVE != 0u) {
        // A drive's speed loop and pulsating torques, c_0 - sigma w_rigid with c_0, sigma fixed
        // over the step; Newton's motor row takes the loop's slope in the motor's own speed.
        e.t_m = DRV.x - DRV.y * rigid_speed(v);
        e.tm_w = -DRV.y;
        e.tm_th = 0.0;
        dtm_dx0 = -DRV.y * g;
    } else {
        let n0 = clip_pu(w0 * K.inv_wsyn);
        let avg = curve_d(P.torque_avg, n0.x);
        let osc = curve_d(P.torque_osc, n0.x);
        e.t_m = avg.x + osc.x * s_th;
        let tm_w = (avg.y + osc.y * s_th) * K.inv_wsyn * n0.y;
        let tm_th = osc.x * c_th;
        e.tm_w = tm_w;
        e.tm_th = tm_th;
        dtm_dx0 = tm_w * g - tm_th * P.poles * b;
    }
    e.dtm_dx0 = dtm_dx0;
    // Excitation frequency: every frequency-dependent damping reads it.
    e.w_exc = P.two_w_line * (1.0 - w0 * K.inv_wsyn);
    let dwexc_dw0 = -P.two_w_line * K.inv_wsyn;
    e.dwexc_dx0 = dwexc_dw0 * g;
    // Polynomial rubbers: the series solves, slot by slot (kept out of the node loop so that
    // its body stays straight-line code).
    var series: array<vec4<real>, MAX_COUPLINGS>;
    for (var c = 0u; c < N_COUPLINGS; c++) { series[c] = series_slot(c, q, d_guess); }
    // Diagonal d, dense motor column u, residual r, link stiffness kt per node.
    var d = K.d_fixed;
    var u: array<real, MAX_NODES>;
    var r: array<real, MAX_NODES>;
    var kt: array<real, MAX_NODES>;
    d[0] = d[0] + P.inertia[0] - dtm_dx0;
    r[0] = P.inertia[0] * acc[0] - e.t_m;
    for (var i = 1u; i < N_NODES; i++) {
        // Loads.
        var tl_w: real = 0.0;
        if (has(i, TOPO_LOADED)) {
            let wi = w[i];
            let ni = clip_pu(wi * K.inv_wsyn);
            let ld = curve_d(P.torque_load, ni.x);
            let th = tanh_sat(wi * INV_TANH_SPEED);
            let sh = P.load_share[i];
            e.t_l[i] = sh * ld.x * th;
            tl_w = sh * (ld.y * K.inv_wsyn * ni.y * th + ld.x * (1.0 - th * th) * INV_TANH_SPEED);
        }
        // Element into node i.
        var t_i: real;
        var ts_i: real;
        var k_i: real;
        var m_i: real;
        if (has(i, TOPO_COUPLING)) {
            let s = slot_of(i);
            let nr = P.ratio[i];
            let delta = nr * q[i];
            let rate = nr * v[i];
            var dr: real;
            var t_s: real;
            var k_s: real;
            var k_r: real;
            var dk_r_ddelta: real = 0.0;
            if (has(i, TOPO_POLY)) {
                let ss = series[s];
                let kg = P.gear_stiffness[s];
                let dd = kg / (kg + ss.z);
                dr = ss.x;
                t_s = ss.y;
                k_r = ss.z;
                k_s = ss.z * dd;
                dk_r_ddelta = ss.w * dd;
            } else {
                dr = delta * K.rubber_share[s];
                t_s = K.k_eq[s] * delta;
                k_s = K.k_eq[s];
                k_r = P.rubber_stiffness[s];
            }
            // Rubber damping C_R = k_R / (M w_d), in series with the gear damper.
            let wd = damping_frequency(e.w_exc, P.damping_floor_rad_s[i], dwexc_dw0);
            let inv_wd = 1.0 / wd.x;
            let c_r = k_r * P.inv_magnifier[s] * inv_wd;
            var c_eq = c_r;
            var dceq_dcr: real = 1.0;
            if (P.gear_damping_inv[s] > 0.0) {
                c_eq = 1.0 / (1.0 / c_r + P.gear_damping_inv[s]);
                dceq_dcr = (c_eq / c_r) * (c_eq / c_r);
            }
            let dceq_ddelta = dceq_dcr * dk_r_ddelta * P.inv_magnifier[s] * inv_wd;
            let dceq_dw0 = -dceq_dcr * c_r * inv_wd * wd.y;
            e.d[s] = dr;
            ts_i = nr * t_s;
            e.ks[i] = nr * nr * k_s;
            e.c[i] = nr * nr * c_eq + P.damping[i];
            e.c_q[i] = nr * nr * nr * dceq_ddelta;
            e.c_w[i] = nr * nr * dceq_dw0;
            t_i = nr * (t_s + c_eq * rate) + P.damping[i] * v[i];
            k_i = nr * nr * ((k_s + dceq_ddelta * rate) * b + c_eq * g) + P.damping[i] * g;
            m_i = nr * dceq_dw0 * rate * g;
        } else {
            var c_law: real = 0.0;
            var dc_dw0: real = 0.0;
            if (has(i, TOPO_MAGNIFIER)) {
                let wd = damping_frequency(e.w_exc, P.damping_floor_rad_s[i], dwexc_dw0);
                c_law = P.magnifier_stiffness[i] / wd.x;
                dc_dw0 = -c_law / wd.x * wd.y;
            }
            ts_i = P.stiffness[i] * q[i];
            e.ks[i] = P.stiffness[i];
            e.c[i] = P.damping[i] + c_law;
            e.c_q[i] = 0.0;
            e.c_w[i] = dc_dw0;
            t_i = ts_i + (P.damping[i] + c_law) * v[i];
            k_i = K.k_lin[i] + c_law * g;
            m_i = dc_dw0 * v[i] * g;
        }
        e.t[i] = t_i;
        e.t_s[i] = ts_i;
        kt[i] = k_i;
        e.kt[i] = k_i;
        e.m[i] = m_i;
        e.tl_x[i] = tl_w * g;
        let pa = parent_of(i);
        if (!has(i, TOPO_FIXED)) {
            d[i] = d[i] + P.inertia[i] + k_i + tl_w * g;
            d[pa] = d[pa] + k_i;
            u[i] = u[i] - m_i;
            u[pa] = u[pa] + m_i;
        }
        r[i] = r[i] + P.inertia[i] * acc[i] - t_i + e.t_l[i];
        r[pa] = r[pa] + t_i;
    }
    // Leaf-to-root elimination, then root-to-leaf recovery.
    var inv_d: array<real, MAX_NODES>;
    for (var j = 1u; j < N_NODES; j++) {
        let i = N_NODES - j;
        let pa = parent_of(i);
        if (has(i, TOPO_FIXED)) {
            inv_d[i] = K.inv_d_fixed[i];
            r[pa] = r[pa] + K.f_fixed[i] * r[i];
        } else {
            inv_d[i] = 1.0 / d[i];
            let f = kt[i] * inv_d[i];
            d[pa] = d[pa] - kt[i] * f;
            r[pa] = r[pa] + f * r[i];
            u[pa] = u[pa] + f * u[i];
        }
    }
    var dy: array<real, MAX_NODES>;
    dy[0] = r[0] / (d[0] + u[0]);
    e.dx[0] = dy[0];
    for (var i = 1u; i < N_NODES; i++) {
        let pa = parent_of(i);
        dy[i] = (r[i] + kt[i] * dy[pa] - u[i] * dy[0]) * inv_d[i];
        e.dx[i] = dy[pa] - dy[i];
    }
    return e;
}

// The forces at the accepted iterate x - dx, to first order in the last update dx
// (`Eval::extrapolate` in engine/src/solver/newmark.rs).
fn extrapolate(e: ptr<function, Eval>, b: real) {
    var dacc: array<real, MAX_NODES>;
    let dx0 = (*e).dx[0];
    dacc[0] = -dx0;
    for (var i = 1u; i < N_NODES; i++) {
        let pa = parent_of(i);
        let dxi = (*e).dx[i];
        dacc[i] = dacc[pa] + dxi;
        (*e).t_s[i] = (*e).t_s[i] - (*e).ks[i] * b * dxi;
        (*e).t[i] = (*e).t[i] - (*e).kt[i] * dxi - (*e).m[i] * dx0;
        (*e).t_l[i] = (*e).t_l[i] + (*e).tl_x[i] * dacc[i];
    }
    (*e).t_m = (*e).t_m - (*e).dtm_dx0 * dx0;
    (*e).w_exc = (*e).w_exc - (*e).dwexc_dx0 * dx0;
}

// sin and cos to about 1 ulp for |x| < 8 (`sin_cos` in engine/src/model/lanes.rs, the same
// algorithm on the CPU: Cody-Waite reduction by pi/2, Taylor polynomials SIN_C*, COS_C* on
// [-pi/4, pi/4]). The built-ins are only required to an absolute error of 2^-11 by Vulkan,
// which biases the oscillating torque by up to 4e-4 p.u. and the run-up with it.
fn sin_cos(x: real) -> vec2<real> {
    let k = round(x * 0.6366197723675814);
    // Cody-Waite: pi/2 = PIO2_HI + PIO2_LO with PIO2_HI exact in the working precision.
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let r2 = r * r;
    let sr = r + r * r2 * (SIN_C0 + r2 * (SIN_C1 + r2 * (SIN_C2 + r2 * (SIN_C3 + r2 * (SIN_C4
        + r2 * (SIN_C5 + r2 * (SIN_C6 + r2 * SIN_C7)))))));
    let cr = 1.0 - 0.5 * r2 + r2 * r2 * (COS_C0 + r2 * (COS_C1 + r2 * (COS_C2 + r2 * (COS_C3
        + r2 * (COS_C4 + r2 * (COS_C5 + r2 * (COS_C6 + r2 * COS_C7)))))));
    let q = i32(k) & 3;
    if (q == 0) { return vec2<real>(sr, cr); }
    if (q == 1) { return vec2<real>(cr, -sr); }
    if (q == 2) { return vec2<real>(-sr, -cr); }
    return vec2<real>(-cr, sr);
}

// sin and cos of theta + eps from those of theta, for a small Newton correction eps.
fn rotate(sc: vec2<real>, eps: real) -> vec2<real> {
    let e2 = eps * eps;
    let ce = 1.0 - e2 * 0.5 * (1.0 - e2 * (1.0 / 12.0));
    let se = eps * (1.0 - e2 * (1.0 / 6.0) * (1.0 - e2 * 0.05));
    return vec2<real>(sc.x * ce + sc.y * se, sc.y * ce - sc.x * se);
}

// The phase split as hi + lo advanced by inc: (hi, lo, the phase wrapped to [-pi, pi))
// (`advance_phase` in engine/src/solver/step.rs: lo folded into hi once beyond PHASE_FOLD, hi
// kept in [-pi, pi) by whole turns of TAU_HI, the remainder TAU_LO going to lo).
fn advance_phase(hi: real, lo: real, inc: real) -> vec3<real> {
    let l = lo + inc;
    if (!(abs(l) > PHASE_FOLD)) { return vec3<real>(hi, l, wrap_phase(hi + l)); }
    let t = hi + l;
    var r = l - (t - hi);
    var th = t;
    if (t >= PI) {
        th = t - TAU_HI;
        r = r - TAU_LO;
    } else if (t < -PI) {
        th = t + TAU_HI;
        r = r + TAU_LO;
    }
    return vec3<real>(th, r, wrap_phase(th + r));
}

// A phase that is not finite is returned as it is (the loops would not end on an infinite
// one); the lane then ends as non-finite.
fn wrap_phase(th: real) -> real {
    if (!finite(th)) { return th; }
    // A diverged run's phase (subtracting 2 pi from a huge one changes nothing): a value
    // beyond finite()'s bound, so the lane ends as non-finite (step::wrap_phase returns NaN).
    if (abs(th) > PHASE_WRAP_LIMIT) { return 3.3e38; }
    var t = th;
    while (t >= PI) { t = t - TWO_PI; }
    while (t < -PI) { t = t + TWO_PI; }
    return t;
}

// ---- streaming metrics (engine/src/metrics/mod.rs, engine/src/metrics/rainflow.rs) ----

// An extremum y of element i's twist (a maximum when is_max) through the turning-point gate
// (`Turns::turn` in engine/src/metrics/mod.rs): a turning point once the twist has come back
// from it by at least `gate`; the pending one is counted at readback (engine/src/gpu/mod.rs).
fn twist_turn(s: ptr<function, State>, i: u32, y: real, is_max: bool, gate: real) {
    let d = (*s).turn_dir[i];
    let c = (*s).turn_cand[i];
    if (d == 0) {
        (*s).turn_cand[i] = y;
        (*s).turn_dir[i] = select(-1, 1, is_max);
        return;
    }
    if ((d == 1 && y > c) || (d == -1 && y < c)) {
        (*s).turn_cand[i] = y;
        return;
    }
    if (abs(c - y) >= gate) {
        if ((*s).has_turn[i] != 0u) {
            (*s).max_pp[i] = max((*s).max_pp[i], abs(c - (*s).last_turn[i]));
        }
        (*s).last_turn[i] = c;
        (*s).has_turn[i] = 1u;
        (*s).turn_dir[i] = -d;
        (*s).turn_cand[i] = y;
    }
}

// A reversal of fatigue slot f found by the integration kernel: stored for the `rainflow`
// kernel. The buffer has 2 steps_per_dispatch + 1 slots per fatigue slot, one more than the
// reversals a slice can produce (two values per step attempt: `rev_cap` in engine/src/gpu/mod.rs).
fn emit_reversal(s: ptr<function, State>, f: u32, x: real) {
    revs[rev_base + f * ctrl.rev_cap + (*s).rev_n[f]] = x;
    (*s).rev_n[f] = (*s).rev_n[f] + 1u;
}

// Reversal extraction with the hysteresis gate (Rainflow::push in engine/src/metrics/rainflow.rs),
// the same decisions written as selects: only the store of a reversal is a branch, so the
// SIMD lanes stay in step (the nested branches cost a fifth of the lavapipe step).
// Not started: the first value is a reversal and the candidate. Direction 0: a move of at
// least the gate from the last reversal sets the direction and the candidate. Direction +-1:
// a move on in the direction extends the candidate; a move back by the gate makes the
// candidate a reversal and turns the direction.
fn rf_push(s: ptr<function, State>, f: u32, x: real) {
    let started = (*s).rf_started[f] != 0u;
    let dir = (*s).rf_dir[f];
    let cand = (*s).rf_cand[f];
    let last = (*s).rf_last_rev[f];
    let fdir = real(dir);
    let ext = started && dir != 0 && fdir * (x - cand) > 0.0;
    let turn = started && dir != 0 && !ext && fdir * (cand - x) >= RF_GATE_PU;
    let init = started && dir == 0 && abs(x - last) >= RF_GATE_PU;
    var up: i32 = -1;
    if (x > last) { up = 1; }
    (*s).rf_cand[f] = select(cand, x, ext || turn || init || !started);
    (*s).rf_last_rev[f] = select(select(last, cand, turn), x, !started);
    (*s).rf_dir[f] = select(select(dir, up, init), -dir, turn);
    (*s).rf_started[f] = 1u;
    if (turn || !started) { emit_reversal(s, f, select(cand, x, !started)); }
}

// The step's cubic Hermite interpolant (`Hermite` in engine/src/solver/newmark.rs): y(s) on [0, 1]
// from the values y0, y1 and the slopes d0, d1 (in units of s) at the ends.
fn hermite_at(y0: real, y1: real, d0: real, d1: real, s: real) -> real {
    let dy = y1 - y0;
    let c2 = 3.0 * dy - (d0 + d0) - d1;
    let c3 = d0 + d1 - (dy + dy);
    return y0 + s * (d0 + s * (c2 + s * c3));
}

fn hermite_slope(y0: real, y1: real, d0: real, d1: real, s: real) -> real {
    let dy = y1 - y0;
    let c2 = 3.0 * dy - (d0 + d0) - d1;
    let c3 = d0 + d1 - (dy + dy);
    return d0 + s * (2.0 * c2 + s * 3.0 * c3);
}

// `turning_point` in engine/src/solver/newmark.rs: (found, s, y(s)) of the interior turning point,
// where the slope changes sign between the ends: the root of the slope's chord refined by one
// Newton step (kept when it stays in [0, 1]). Written with selects, not an early return: the
// same numbers (a step without a turning point discards them), and lavapipe, which runs every
// branch under masks, ran the paper presets' explicit step 1.2 to 1.3 times as fast
// (examples/shader_ab, 4,096 fig15 start-ups, four runs; every outcome bit-identical).
fn turning(y0: real, y1: real, d0: real, d1: real) -> vec3<real> {
    let found = (d0 > 0.0 && d1 <= 0.0) || (d0 < 0.0 && d1 >= 0.0);
    let dy = y1 - y0;
    let c2 = 3.0 * dy - (d0 + d0) - d1;
    let c3 = d0 + d1 - (dy + dy);
    let b = 2.0 * c2;
    let a = 3.0 * c3;
    let s0 = d0 / (d0 - d1);
    let p = d0 + s0 * (b + s0 * a);
    let dp = b + 2.0 * a * s0;
    let s1 = select(s0, s0 - p / dp, dp != 0.0);
    let s = select(s0, s1, s1 >= 0.0 && s1 <= 1.0);
    return select(vec3<real>(0.0), vec3<real>(1.0, s, y0 + s * (d0 + s * (c2 + s * c3))), found);
}

// Substep k's length as a fraction of a composed step (STEP_STAGES = 5, Suzuki's fractal,
// `substep` in engine/src/solver/step.rs): G1, G1, G3, G1, G1.
fn substep_factor(k: u32) -> real {
    if (k == 2u) { return COMPOSE_G3; }
    return COMPOSE_G1;
}

// The step's constants at dt: the train's (b = dt^2/4, g = dt/2), a winding model's flux
// constants for the connection in use.
fn set_step(dt: real) {
    // The explicit step solves the bare inertia matrix (b = g = 0).
    if (STEP_EXPLICIT != 0u) {
        make_consts(0.0, 0.0);
        return;
    }
    make_consts(0.25 * dt * dt, 0.5 * dt);
    if (WINDINGS != 0u) { make_wind_consts(0.5 * dt); }
}

// `Hermite::crossing`: where y(s) = level for a rising crossing (linear guess, three Newton
// steps, kept in [0, 1]).
fn hermite_crossing(y0: real, y1: real, d0: real, d1: real, level: real) -> real {
    var s: real = 1.0;
    if (y1 != y0) { s = clamp((level - y0) / (y1 - y0), 0.0, 1.0); }
    for (var k = 0; k < 3; k++) {
        let d = hermite_slope(y0, y1, d0, d1, s);
        if (d > 0.0) { s = clamp(s - (hermite_at(y0, y1, d0, d1, s) - level) / d, 0.0, 1.0); }
    }
    return s;
}

fn hit_transient(s: ptr<function, State>, t: real) {
    if ((*s).first_transient < 0.0) { (*s).first_transient = t; }
    (*s).last_transient = t;
}

// MetricsObserver::step: per-element extremes at the step's end and at its interior turning
// points, ring deflections, the main coupling's transient window, the crossing time, the fit
// range, and the reversals of every fatigue slot. `x` holds the accelerations, `dt` the step
// just taken (0 at step 0); a winding model's electrical part from `wo` (its air-gap torque at
// the accepted fluxes is the motor torque) and the supply angle `delta` from the d axis.
fn observe(s: ptr<function, State>, step: u32, t: real, dt: real, x: array<real, MAX_NODES>, e: Eval,
           wo: WindOut, delta: real) {
    let first = step == 0u;
    let t0 = (*s).prev_t;
    let thr = P.transient_threshold;
    let inv_tr = 1.0 / P.rated_torque;
    // Loads beyond each element: sums over the subtrees, leaves to root.
    var sub = e.t_l;
    for (var j = 1u; j < N_TRAIN; j++) {
        let i = N_TRAIN - j;
        let pa = parent_of(i);
        sub[pa] = sub[pa] + sub[i];
    }
    let load_tot = sub[0];
    var tm = e.t_m;
    var tm_rate = e.tm_w * x[0] + e.tm_th * P.poles * (P.w_syn - (*s).v[0]);
    if (WINDINGS != 0u) {
        tm = wo.te;
        tm_rate = wo.te_rate;
    }
    // Each element's largest total torque in this step (a winding model's event windows).
    var step_t: array<real, MAX_NODES>;
    for (var i = 1u; i < N_TRAIN; i++) {
        let q = (*s).q[i];
        let v = (*s).v[i];
        let ts = e.t_s[i];
        let dts = e.ks[i] * v;
        let tt = e.t[i];
        let dtt = dts + e.c[i] * x[i] + (e.c_q[i] * v + e.c_w[i] * x[0]) * v;
        let frac = P.sub_inertia_fraction[i];
        let lpart = sub[i] - frac * load_tot;
        let dy = ts - (frac * tm + lpart);
        var dyn_found = false;
        var dyn_s: real = 0.0;
        var dyn_y: real = 0.0;
        if (!first) {
            let tp = turning((*s).prev_twist[i], q, (*s).prev_v[i] * dt, v * dt);
            if (tp.x != 0.0) {
                twist_turn(s, i, tp.z, (*s).prev_v[i] > 0.0, PP_GATE_PU * P.rated_torque / P.stiffness[i]);
                (*s).max_abs[i] = max((*s).max_abs[i], abs(tp.z));
                let tsx = hermite_at((*s).prev_ts[i], ts, (*s).prev_dts[i] * dt, dts * dt, tp.y);
                (*s).max_ts[i] = max((*s).max_ts[i], abs(tsx));
                for (var f = 0u; f < N_FATIGUE; f++) {
                    if (fatigue_node(f) == i) { rf_push(s, f, tsx * inv_tr); }
                }
            }
            let tq = turning((*s).prev_tt[i], tt, (*s).prev_dtt[i] * dt, dtt * dt);
            if (tq.x != 0.0) {
                (*s).max_t[i] = max((*s).max_t[i], abs(tq.z));
                if (WINDINGS != 0u) { step_t[i] = max(step_t[i], abs(tq.z)); }
            }
            let chord = lpart - (*s).prev_lpart[i];
            let d0 = ((*s).prev_dts[i] - frac * (*s).prev_tm_rate) * dt - chord;
            let d1 = (dts - frac * tm_rate) * dt - chord;
            let td = turning((*s).prev_dy[i], dy, d0, d1);
            if (td.x != 0.0) {
                (*s).max_dyn[i] = max((*s).max_dyn[i], abs(td.z));
                dyn_found = true;
                dyn_s = td.y;
                dyn_y = abs(td.z);
            }
        }
        (*s).max_abs[i] = max((*s).max_abs[i], abs(q));
        (*s).max_t[i] = max((*s).max_t[i], abs(tt));
        if (WINDINGS != 0u) { step_t[i] = max(step_t[i], abs(tt)); }
        (*s).max_ts[i] = max((*s).max_ts[i], abs(ts));
        (*s).max_dyn[i] = max((*s).max_dyn[i], abs(dy));
        for (var f = 0u; f < N_FATIGUE; f++) {
            if (fatigue_node(f) == i) { rf_push(s, f, ts * inv_tr); }
        }
        if (i == MAIN) {
            let y0 = abs((*s).prev_dy[i]);
            let y1 = abs(dy);
            if (first) {
                if (y1 >= thr) { hit_transient(s, t); }
            } else if (y0 < thr && y1 >= thr) {
                hit_transient(s, t0 + dt * (thr - y0) / (y1 - y0));
                hit_transient(s, t);
            } else if (y0 >= thr && y1 >= thr) {
                hit_transient(s, t);
            } else if (y0 >= thr && y1 < thr) {
                hit_transient(s, t0 + dt * (y0 - thr) / (y0 - y1));
            } else if (dyn_found && dyn_y >= thr) {
                hit_transient(s, t0 + dyn_s * dt);
            }
        }
        (*s).prev_twist[i] = q;
        (*s).prev_v[i] = v;
        (*s).prev_ts[i] = ts;
        (*s).prev_dts[i] = dts;
        (*s).prev_tt[i] = tt;
        (*s).prev_dtt[i] = dtt;
        (*s).prev_dy[i] = dy;
        (*s).prev_lpart[i] = lpart;
        if (has(i, TOPO_COUPLING)) {
            let sl = slot_of(i);
            if (has(i, TOPO_POLY) && abs(e.d[sl]) > P.fit_range_rad) {
                (*s).left_fit = 1u;
            }
        }
    }
    for (var i = N_TRAIN; i < N_NODES; i++) {
        let q = (*s).q[i];
        let v = (*s).v[i];
        if (!first) {
            let tp = turning((*s).prev_twist[i], q, (*s).prev_v[i] * dt, v * dt);
            if (tp.x != 0.0) { (*s).max_abs[i] = max((*s).max_abs[i], abs(tp.z)); }
        }
        (*s).max_abs[i] = max((*s).max_abs[i], abs(q));
        (*s).prev_twist[i] = q;
        (*s).prev_v[i] = v;
    }
    let w0 = (*s).v[0];
    let a0 = x[0];
    // A rising crossing from below (`first_crossing`; a running start begins above it).
    if ((*s).t_cross < 0.0 && !first && (*s).prev_w0 < P.w_cross && w0 >= P.w_cross) {
        let sc = hermite_crossing((*s).prev_w0, w0, (*s).prev_a0 * dt, a0 * dt, P.w_cross);
        (*s).t_cross = t0 + sc * dt;
    }
    (*s).prev_w0 = w0;
    (*s).prev_a0 = a0;
    if (WINDINGS != 0u) { observe_windings(t, dt, first, (*s).prev_tm_rate, wo, delta, step_t); }
    (*s).prev_tm_rate = tm_rate;
    (*s).prev_t = t;
}

// The series solve's guess at twists q: the rubber takes almost all of a twist change from
// the last solve (`series_guess` in engine/src/solver/step.rs).
fn series_guess(s: ptr<function, State>, q: array<real, MAX_NODES>) -> array<real, MAX_COUPLINGS> {
    var guess: array<real, MAX_COUPLINGS>;
    for (var j = 1u; j < N_NODES; j++) {
        if (has(j, TOPO_COUPLING)) {
            let sl = slot_of(j);
            guess[sl] = (*s).d_prev[sl] + P.ratio[j] * (q[j] - (*s).q_prev[sl]);
        }
    }
    return guess;
}

fn series_remember(s: ptr<function, State>, q: array<real, MAX_NODES>, e: Eval) {
    (*s).d_prev = e.d;
    for (var j = 1u; j < N_NODES; j++) {
        if (has(j, TOPO_COUPLING)) { (*s).q_prev[slot_of(j)] = q[j]; }
    }
}

struct Stage {
    v: array<real, MAX_NODES>,
    a: array<real, MAX_NODES>,
    slip: real,
}

// One stage of the explicit step at c seconds after the step's start, along the previous
// stage's rates (v, a) and slip (`rk4_stage` in engine/src/solver/step.rs).
fn rk4_stage(s: ptr<function, State>, c: real, v: array<real, MAX_NODES>, a: array<real, MAX_NODES>,
             slip: real) -> Stage {
    var st: Stage;
    var q: array<real, MAX_NODES>;
    for (var j = 0u; j < N_NODES; j++) {
        if (j > 0u) { q[j] = (*s).q[j] + c * v[j]; }
        st.v[j] = (*s).v[j] + c * a[j];
    }
    let sc = sin_cos((*s).theta + P.phase_k * c * slip);
    var zero: array<real, MAX_NODES>;
    let e = evaluate(q, st.v, zero, sc.x, sc.y, series_guess(s, q));
    series_remember(s, q, e);
    for (var j = 0u; j < N_NODES; j++) { st.a[j] = -e.dx[j]; }
    let slip0 = (P.phase_w - (*s).v_hi[0]) - (*s).v_lo[0];
    st.slip = slip0 - c * a[0];
    return st;
}

fn finite(x: real) -> bool {
    // NaN fails both comparisons; +-inf fails the bound.
    return abs(x) <= 3.0e38;
}

// ---- a drive's ramp ([drive.ramp]; DriveParams in engine/src/model/params.rs, the drive's
// functions of engine/src/solver/step.rs line by line) ----

// The rigid speed sum J_i w_i / J: the motor's speed less each twist rate times the share of
// the inertia beyond it (`rigid_speed`).
fn rigid_speed(v: array<real, MAX_NODES>) -> real {
    var w = v[0];
    for (var i = 1u; i < N_NODES; i++) { w = w - P.sub_inertia_fraction[i] * v[i]; }
    return w;
}

// The time at the start of the lane's step (a composed step: of its substep) [s]
// (`Run::drive_time`).
fn drive_time(s: ptr<function, State>) -> real {
    var t = real((*s).ticks) * P.dt_min;
    if (STEP_STAGES > 1u) {
        for (var j = 0u; j < (*s).sub; j++) { t = t + substep_factor(j) * P.dt; }
    }
    return t;
}

// The reference speed at t [rad/s] (`DriveParams::w_ref`).
fn drive_w_ref(t: real) -> real {
    return P.drive_w_from + P.drive_alpha * min(max(t, 0.0), P.drive_t_ramp);
}

// Component c's amplitude at reference speed w [N m] (`DriveParams::amplitude`).
fn drive_amplitude(c: u32, w: real) -> real {
    let n = P.drive_n_pts[c];
    if (n <= 1u || w <= P.drive_amp_w[c][0]) { return P.drive_amp_nm[c][0]; }
    for (var k = 1u; k < n; k++) {
        let x1 = P.drive_amp_w[c][k];
        if (w <= x1) {
            let x0 = P.drive_amp_w[c][k - 1u];
            let y0 = P.drive_amp_nm[c][k - 1u];
            let y1 = P.drive_amp_nm[c][k];
            return y0 + (y1 - y0) * (w - x0) / (x1 - x0);
        }
    }
    return P.drive_amp_nm[c][n - 1u];
}

// Component c's phase advance over the h seconds from t0 on which the reference is linear
// (`DriveParams::linear_advance`).
fn drive_linear_advance(c: u32, t0: real, h: real) -> real {
    let g0 = P.drive_a[c] + P.drive_b[c] * drive_w_ref(t0);
    let g1 = P.drive_a[c] + P.drive_b[c] * drive_w_ref(t0 + h);
    if (g0 * g1 >= 0.0) { return h * 0.5 * (abs(g0) + abs(g1)); }
    // The line folds inside: two triangles.
    return h * 0.5 * (g0 * g0 + g1 * g1) / abs(g0 - g1);
}

// Component c's phase advance over the h seconds from t0, split where the ramp ends
// (`DriveParams::phase_advance`).
fn drive_phase_advance(c: u32, t0: real, h: real) -> real {
    let tr = P.drive_t_ramp;
    if ((t0 - tr) * (t0 + h - tr) < 0.0) {
        let h1 = tr - t0;
        return drive_linear_advance(c, t0, h1) + drive_linear_advance(c, tr, h - h1);
    }
    return drive_linear_advance(c, t0, h);
}

// The drive's pulsating torque h seconds after the step's start t0, from the phases at t0
// [N m] (`Run::drive_force`).
fn drive_force(s: ptr<function, State>, t0: real, h: real) -> real {
    let w = drive_w_ref(t0 + h);
    var f: real = 0.0;
    for (var c = 0u; c < DRIVE; c++) {
        let ph = ((*s).drive_hi[c] + (*s).drive_lo[c]) + drive_phase_advance(c, t0, h);
        f = f + drive_amplitude(c, w) * sin_cos(ph).x;
    }
    return f;
}

// Advances the drive's phases over the accepted step of h seconds from t0 (`Run::drive_advance`).
fn drive_advance(s: ptr<function, State>, t0: real, h: real) {
    for (var c = 0u; c < DRIVE; c++) {
        let ph = advance_phase((*s).drive_hi[c], (*s).drive_lo[c], drive_phase_advance(c, t0, h));
        (*s).drive_hi[c] = ph.x;
        (*s).drive_lo[c] = ph.y;
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let lane = gid.x;
    if (lane >= ctrl.n_lanes) { return; }
    var i = lane_sample[lane];
    if (i == NO_SAMPLE) { return; }
    if (states[i].status != STATUS_RUNNING) {
        // The lane's sample ended in an earlier slice (its reversals are counted): refill.
        i = atomicAdd(&sched[SCHED_NEXT], 1u);
        if (i >= ctrl.n_samples) {
            lane_sample[lane] = NO_SAMPLE;
            return;
        }
        lane_sample[lane] = i;
    }
    var s = states[i];
    P = params[i];
    if (WINDINGS != 0u) {
        W = wparams[i];
        WS = wstates[i];
    }
    rev_base = lane * N_FATIGUE * ctrl.rev_cap;
    let tol = P.newton_tol;
    let noise_tol = EPS * 1.0e4;
    // The pipeline's step control (a constant: the other mode's code is not compiled in).
    let adaptive = STEP_ADAPTIVE != 0u;
    let err_coef = 1.0 / (12.0 * P.step_tol);
    if (s.started == 0u) {
        // Initial accelerations at rest: the residual is linear in x with the bare inertia
        // matrix (b = g = 0), so one Newton update from x = 0 is exact.
        s.started = 1u;
        make_consts(0.0, 0.0);
        var zero: array<real, MAX_NODES>;
        var sc0 = vec2<real>(0.0, 1.0);
        var wo0: WindOut;
        s.theta = 0.0;
        if (WINDINGS != 0u) {
            wo0 = windings_start(&s);
            sc0 = sin_cos(s.theta);
        }
        if (DRIVE != 0u) {
            // A drive's ramp starts running steadily at its first speed: the loads and the
            // ramp's acceleration torque carried by every element, the loop's integral
            // supplying them; every phase, and so the pulsating torque, zero at t = 0.
            s.v[0] = P.drive_w_from;
            s.v_hi[0] = P.drive_w_from;
            for (var j = 1u; j < N_NODES; j++) {
                s.q[j] = P.drive_init_q[j];
                s.q_hi[j] = P.drive_init_q[j];
                if (has(j, TOPO_COUPLING)) { s.q_prev[slot_of(j)] = P.drive_init_q[j]; }
            }
            s.d_prev = P.drive_init_d;
            s.drive_z = P.drive_z0;
            DRV = vec2<real>(P.drive_kp * drive_w_ref(0.0) + P.drive_ki * P.drive_z0, P.drive_kp);
        }
        s.theta_hi = s.theta;
        s.theta_lo = 0.0;
        // At rest, or a winding model's running start (`windings_start`), or a drive's ramp.
        let e0 = evaluate(s.q, s.v, zero, sc0.x, sc0.y, s.d_prev);
        for (var j = 0u; j < N_NODES; j++) { s.a[j] = -e0.dx[j]; }
        s.first_transient = -1.0;
        s.last_transient = -1.0;
        s.t_cross = -1.0;
        s.t_pullin = -1.0;
        s.level = 0u;
        if (adaptive) { s.level = min(P.level0, P.levels); }
        s.newton_c = NEVER;
        s.w_exc = e0.w_exc;
        if (WINDINGS != 0u) {
            // The flux error estimate's history: the first step's (`start` on the CPU).
            WS.f_prev = WS.f;
            WS.dt_prev = P.dt;
            if (adaptive) { WS.dt_prev = ldexp(P.dt_min, i32(s.level)); }
        }
        observe(&s, 0u, 0.0, 0.0, s.a, e0, wo0, s.theta);
    }
    // Step control (engine/src/solver/newmark.rs): steps of dt_min 2^level, time in dt_min ticks.
    var dt = P.dt;
    if (adaptive) { dt = ldexp(P.dt_min, i32(s.level)); }
    // A composed step's substep length (a dispatch now ends only at a step's end, so this is
    // the first substep's; `s.sub` and `s.w0_c`, `s.a0_c` stay in the state, as on the CPU).
    if (STEP_STAGES > 1u) { dt = P.dt * substep_factor(s.sub); }
    set_step(dt);
    // Adaptive steps: the step's constants are due anew (a rejection, a level chosen or grown,
    // a switching) and computed once, at the next attempt's start. Under lavapipe's masks each
    // set_step where the level changes ran at every attempt, three of them.
    var stale = false;
    // A switching found at a step's end, taken after the loop (`wind_take_switch`).
    var switching = false;
    var attempts = 0u;
    var w_exc = s.w_exc;
    while (attempts < ctrl.steps_per_dispatch && s.ticks < P.max_ticks) {
        // The step's solves: one, or a composed step's STEP_STAGES (its substeps, `continue`),
        // or an adaptive step's retries after a rejection (`continue`); the step's end below
        // once they are done. A CPU adapter (lavapipe) runs every branch's code whatever its
        // mask, so the step's end in the same loop as the substeps, skipped by a `continue`,
        // still cost every substep: sync-dol-start runs 2.45 times the steps/s with it out
        // of their loop (examples/shader_ab, 512 samples; outcomes bit-identical).
        var x: array<real, MAX_NODES>;
        var e: Eval;
        var wo: WindOut;
        var err: real = 0.0;
        var w0_s: real;
        var a0_s: real;
        var dt_s: real;
        var failed = false;
        loop {
            attempts = attempts + 1u;
            if (STEP_EXPLICIT != 0u) {
                // The explicit step (`step_rk4` in engine/src/solver/step.rs): the classical
                // Runge-Kutta method of order 4, the start's accelerations the first stage, an
                // evaluation at the new state the observer's forces and the next first stage.
                let w0_old = s.v[0];
                let a0_old = s.a[0];
                let slip1 = (P.phase_w - s.v_hi[0]) - s.v_lo[0];
                let v1 = s.v;
                let a1 = s.a;
                let hh = 0.5 * dt;
                // A drive: the reference and the pulsating torque at the stages' instants; the
                // loop's integral a state of the method, each stage's from the previous
                // stage's slope.
                var drv_t0: real = 0.0;
                var wr1: real = 0.0;
                var f1: real = 0.0;
                var wrh: real = 0.0;
                var fh: real = 0.0;
                var k1: real = 0.0;
                let z0 = s.drive_z;
                if (DRIVE != 0u) {
                    drv_t0 = drive_time(&s);
                    wrh = drive_w_ref(drv_t0 + hh);
                    fh = drive_force(&s, drv_t0, hh);
                    wr1 = drive_w_ref(drv_t0 + dt);
                    f1 = drive_force(&s, drv_t0, dt);
                    k1 = drive_w_ref(drv_t0) - rigid_speed(v1);
                    DRV = vec2<real>(P.drive_kp * wrh + P.drive_ki * (z0 + hh * k1) + fh, P.drive_kp);
                }
                let st2 = rk4_stage(&s, hh, v1, a1, slip1);
                var k2: real = 0.0;
                if (DRIVE != 0u) {
                    k2 = wrh - rigid_speed(st2.v);
                    DRV = vec2<real>(P.drive_kp * wrh + P.drive_ki * (z0 + hh * k2) + fh, P.drive_kp);
                }
                let st3 = rk4_stage(&s, hh, st2.v, st2.a, st2.slip);
                var k3: real = 0.0;
                if (DRIVE != 0u) {
                    k3 = wrh - rigid_speed(st3.v);
                    DRV = vec2<real>(P.drive_kp * wr1 + P.drive_ki * (z0 + dt * k3) + f1, P.drive_kp);
                }
                let st4 = rk4_stage(&s, dt, st3.v, st3.a, st3.slip);
                let sixth = dt * (1.0 / 6.0);
                if (DRIVE != 0u) {
                    let k4 = wr1 - rigid_speed(st4.v);
                    let z1 = z0 + sixth * (k1 + 2.0 * (k2 + k3) + k4);
                    s.drive_z = z1;
                    DRV = vec2<real>(P.drive_kp * wr1 + P.drive_ki * z1 + f1, P.drive_kp);
                }
                let fold_now = (s.step + 1u) % FOLD_STEPS == 0u;
                var fin = true;
                var q_new: array<real, MAX_NODES>;
                for (var j = 0u; j < N_NODES; j++) {
                    let dq = sixth * (v1[j] + 2.0 * (st2.v[j] + st3.v[j]) + st4.v[j]);
                    let dv = sixth * (a1[j] + 2.0 * (st2.a[j] + st3.a[j]) + st4.a[j]);
                    if (j > 0u) { s.q_lo[j] = s.q_lo[j] + dq; }
                    s.v_lo[j] = s.v_lo[j] + dv;
                    if (fold_now) {
                        if (j > 0u) {
                            let tq = s.q_hi[j] + s.q_lo[j];
                            s.q_lo[j] = s.q_lo[j] - (tq - s.q_hi[j]);
                            s.q_hi[j] = tq;
                        }
                        let tv = s.v_hi[j] + s.v_lo[j];
                        s.v_lo[j] = s.v_lo[j] - (tv - s.v_hi[j]);
                        s.v_hi[j] = tv;
                    }
                    if (j > 0u) { s.q[j] = s.q_hi[j] + s.q_lo[j]; }
                    s.v[j] = s.v_hi[j] + s.v_lo[j];
                    fin = fin && finite(s.q[j]) && finite(s.v[j]);
                }
                let dth = P.phase_k * sixth * (slip1 + 2.0 * (st2.slip + st3.slip) + st4.slip);
                let ph = advance_phase(s.theta_hi, s.theta_lo, dth);
                s.theta_hi = ph.x;
                s.theta_lo = ph.y;
                s.theta = ph.z;
                fin = fin && finite(s.theta);
                let sc = sin_cos(s.theta);
                var zero: array<real, MAX_NODES>;
                e = evaluate(s.q, s.v, zero, sc.x, sc.y, series_guess(&s, s.q));
                series_remember(&s, s.q, e);
                for (var j = 0u; j < N_NODES; j++) { x[j] = -e.dx[j]; }
                s.a = x;
                if (!fin) { s.status = STATUS_NON_FINITE; failed = true; break; }
                if (DRIVE != 0u) { drive_advance(&s, drv_t0, dt); }
                w0_s = w0_old;
                a0_s = a0_old;
                dt_s = dt;
                break;
            }
            if (adaptive) {
                // The largest step the excitation and the end time allow.
                var lv = s.level;
                var land = 0xffffffffu;
                if (WINDINGS != 0u) { land = wind_switch_tick(s.ticks); }
                while (lv > 0u && (ldexp(P.dt_min, i32(lv)) * abs(w_exc) > P.exc_cap
                                   || s.ticks + (1u << lv) > P.max_ticks
                                   || s.ticks + (1u << lv) > land)) {
                    lv = lv - 1u;
                }
                if (lv != s.level) {
                    s.level = lv;
                    dt = ldexp(P.dt_min, i32(lv));
                    stale = true;
                    s.calm = 0u;
                }
                if (stale) {
                    set_step(dt);
                    stale = false;
                }
            }
            let b = K.b;
            let g = K.g;
            // Predictors.
            var q_pred: array<real, MAX_NODES>;
            var v_pred: array<real, MAX_NODES>;
            for (var j = 0u; j < N_NODES; j++) {
                q_pred[j] = dt * s.v[j] + 0.25 * dt * dt * s.a[j];
                if (j > 0u) { q_pred[j] = q_pred[j] + s.q[j]; }
                v_pred[j] = s.v[j] + 0.5 * dt * s.a[j];
            }
            // Phase advance without the unknown part: phase_k (phase_w dt - dphi0_pred).
            // The slip speed from the split speed: phase_w - v_hi is exact near synchronism.
            let slip = (P.phase_w - s.v_hi[0]) - s.v_lo[0];
            let dth_pred = P.phase_k * (slip * dt - 0.25 * dt * dt * s.a[0]);
            // A drive: T_m = c_0 - sigma w_rigid at the step's end, the loop's integral by the
            // trapezoidal rule (Newmark's own rule for a twist), the pulsating torque at the
            // step's end.
            var drv_t0: real = 0.0;
            var drv_e0: real = 0.0;
            var drv_w1: real = 0.0;
            if (DRIVE != 0u) {
                drv_t0 = drive_time(&s);
                drv_w1 = drive_w_ref(drv_t0 + dt);
                drv_e0 = drive_w_ref(drv_t0) - rigid_speed(s.v);
                let f1 = drive_force(&s, drv_t0, dt);
                DRV = vec2<real>(P.drive_kp * drv_w1 + P.drive_ki * (s.drive_z + 0.5 * dt * (drv_e0 + drv_w1)) + f1,
                                 P.drive_kp + P.drive_ki * 0.5 * dt);
            }
            x = s.a;
            var converged = false;
            var iters = 0u;
            var dmax_prev: real = NEVER;
            let x0_first = x[0];
            let sc_first = sin_cos(s.theta + dth_pred - P.phase_k * b * x0_first);
            // The flux solve's part that the step's start fixes.
            if (WINDINGS != 0u) { wind_pre(s.theta); }
            var ok = true;
            while (iters < P.newton_max_iter) {
                iters = iters + 1u;
                var qi: array<real, MAX_NODES>;
                var vi: array<real, MAX_NODES>;
                for (var j = 0u; j < N_NODES; j++) {
                    qi[j] = q_pred[j] + b * x[j];
                    vi[j] = v_pred[j] + g * x[j];
                }
                let eps = -P.phase_k * b * (x[0] - x0_first);
                var sc = rotate(sc_first, eps);
                if (abs(eps) >= 1e-3) {
                    sc = sin_cos(s.theta + dth_pred - P.phase_k * b * x[0]);
                }
                // The rubber takes almost all of a twist change (K_G >> k_R): a good series-solve
                // guess.
                var guess: array<real, MAX_COUPLINGS>;
                for (var j = 1u; j < N_NODES; j++) {
                    if (has(j, TOPO_COUPLING)) {
                        let sl = slot_of(j);
                        guess[sl] = s.d_prev[sl] + P.ratio[j] * (qi[j] - s.q_prev[sl]);
                    }
                }
                e = evaluate(qi, vi, x, sc.x, sc.y, guess);
                var dmax: real = 0.0;
                var xmax: real = 0.0;
                for (var j = 0u; j < N_NODES; j++) {
                    x[j] = x[j] - e.dx[j];
                    dmax = max(dmax, abs(e.dx[j]));
                    xmax = max(xmax, abs(x[j]));
                }
                s.d_prev = e.d;
                for (var j = 1u; j < N_NODES; j++) {
                    if (has(j, TOPO_COUPLING)) { s.q_prev[slot_of(j)] = qi[j]; }
                }
                if (!(finite(dmax) && finite(xmax))) { ok = false; break; }
                let scale = xmax + P.a_ref;
                if (iters == 2u) {
                    // Newton's quadratic constant, |dx_2| = C |dx_1|^2 (engine/src/solver/newmark.rs).
                    s.newton_c = dmax / max(dmax_prev * dmax_prev, MIN_POSITIVE);
                }
                // One update is enough when the error it leaves, C |dx_1|^2, is below the tolerance
                // with a margin; every NEWTON_REFRESH-th step (by index: the lanes refresh
                // together) takes a second update.
                if (iters == 1u && ((s.step + 1u) % NEWTON_REFRESH) != 0u
                    && NEWTON_MARGIN * s.newton_c * dmax * dmax <= tol * scale) {
                    converged = true;
                    break;
                }
                // In f32 the iterate can stall on a two-point cycle at the rounding floor of the
                // residual; an update that stops shrinking while below the noise floor counts as
                // converged.
                if (dmax <= tol * scale || (iters >= 3u && dmax >= 0.5 * dmax_prev && dmax <= noise_tol * scale)) {
                    converged = true;
                    break;
                }
                dmax_prev = dmax;
            }
            s.iters_max = max(s.iters_max, iters);
            err = 0.0;
            if (adaptive) {
                // Zienkiewicz-Xie local error, dt^2/12 |x_i - a_i| on each coordinate's scale.
                for (var j = 0u; j < N_NODES; j++) {
                    err = max(err, abs(x[j] - s.a[j]) * P.err_inv_scale[j]);
                }
                err = err * dt * dt * err_coef;
                if (WINDINGS != 0u) {
                    // The fluxes' own estimate at the converged iterate (`flux_error`).
                    let tr = wind_accept(WS.v_f, v_pred[0] + g * x[0],
                        sin_cos(s.theta + dth_pred - P.phase_k * b * x[0]));
                    err = max(err, wind_flux_error(tr.f, dt));
                }
                let good = converged && ok && finite(err);
                if ((!good || err > 1.0) && s.level > 0u) {
                    s.rejected = s.rejected + 1u;
                    var r = err;
                    if (!good) { r = 1.0e30; }
                    while (r > 1.0 && s.level > 0u) {
                        s.level = s.level - 1u;
                        r = r * 0.125;
                    }
                    dt = ldexp(P.dt_min, i32(s.level));
                    stale = true;
                    s.calm = 0u;
                    continue;
                }
            }
            extrapolate(&e, b);
            let w0_old = s.v[0];
            let a0_old = s.a[0];
            let fold_now = (s.step + 1u) % FOLD_STEPS == 0u;
            var fin = true;
            for (var j = 0u; j < N_NODES; j++) {
                // Increments, accumulated in split high/low parts (`fold` in engine/src/solver/newmark.rs).
                let dq = dt * s.v[j] + 0.25 * dt * dt * s.a[j] + b * x[j];
                let dv = 0.5 * dt * s.a[j] + g * x[j];
                // The motor angle itself is never accumulated (only its increment is read).
                if (j > 0u) { s.q_lo[j] = s.q_lo[j] + dq; }
                s.v_lo[j] = s.v_lo[j] + dv;
                if (fold_now) {
                    if (j > 0u) {
                        let tq = s.q_hi[j] + s.q_lo[j];
                        s.q_lo[j] = s.q_lo[j] - (tq - s.q_hi[j]);
                        s.q_hi[j] = tq;
                    }
                    let tv = s.v_hi[j] + s.v_lo[j];
                    s.v_lo[j] = s.v_lo[j] - (tv - s.v_hi[j]);
                    s.v_hi[j] = tv;
                }
                if (j > 0u) { s.q[j] = s.q_hi[j] + s.q_lo[j]; }
                s.v[j] = s.v_hi[j] + s.v_lo[j];
                fin = fin && finite(s.q[j]) && finite(s.v[j]);
            }
            s.a = x;
            if (DRIVE != 0u) {
                s.drive_z = s.drive_z + 0.5 * dt * (drv_e0 + (drv_w1 - rigid_speed(s.v)));
                drive_advance(&s, drv_t0, dt);
            }
            let ph = advance_phase(s.theta_hi, s.theta_lo, dth_pred - P.phase_k * b * x[0]);
            s.theta_hi = ph.x;
            s.theta_lo = ph.y;
            s.theta = ph.z;
            fin = fin && finite(s.theta);
            // The windings at the accepted step: the fluxes solved exactly for its motor speed and
            // supply angle, their rates (the next step's f_0), the supply's phase.
            if (WINDINGS != 0u) {
                let acc = wind_accept(WS.v_f, s.v[0], sin_cos(s.theta));
                // The fluxes accumulated split, as the speeds are.
                for (var j = 0u; j < 6u; j++) {
                    WS.psi_lo[j] = WS.psi_lo[j] + acc.dpsi[j];
                    if (fold_now) {
                        let tp = WS.psi_hi[j] + WS.psi_lo[j];
                        WS.psi_lo[j] = WS.psi_lo[j] - (tp - WS.psi_hi[j]);
                        WS.psi_hi[j] = tp;
                    }
                    WS.psi[j] = WS.psi_hi[j] + WS.psi_lo[j];
                }
                WS.f_prev = WS.f;
                WS.dt_prev = dt;
                WS.f = acc.f;
                WS.j[0] = acc.j.x;
                WS.j[1] = acc.j.y;
                wo = acc.o;
                let ps = advance_phase(WS.theta_s_hi, WS.theta_s_lo, W.w_supply * dt);
                WS.theta_s_hi = ps.x;
                WS.theta_s_lo = ps.y;
                WS.theta_s = ps.z;
            }
            if (!fin || !ok) { s.status = STATUS_NON_FINITE; failed = true; break; }
            if (!converged) { s.status = STATUS_NEWTON; failed = true; break; }
            // A composed step (engine/src/solver/step.rs): the next substep's length and constants;
            // the step's end is observed with its own length and start.
            w0_s = w0_old;
            a0_s = a0_old;
            dt_s = dt;
            if (STEP_STAGES > 1u) {
                if (s.sub == 0u) {
                    s.w0_c = w0_old;
                    s.a0_c = a0_old;
                }
                s.sub = (s.sub + 1u) % STEP_STAGES;
                dt = P.dt * substep_factor(s.sub);
                // The constants of the new length, computed anew (the CPU swaps two sets,
                // `Machine::k_alt`: the same values; a second set of private constants, swapped,
                // cost the kernel a quarter of sync-dol-start's time on lavapipe, measured with
                // examples/shader_ab).
                if (s.sub == 2u || s.sub == 3u) { set_step(dt); }
                if (s.sub != 0u) { continue; }
                w0_s = s.w0_c;
                a0_s = s.a0_c;
                dt_s = P.dt;
            }
            break;
        }
        if (failed) { break; }
        s.ticks = s.ticks + (1u << s.level);
        s.step = s.step + 1u;
        let t = real(s.ticks) * P.dt_min;
        w_exc = e.w_exc;
        s.w_exc = w_exc;
        observe(&s, s.step, t, dt_s, x, e, wo, s.theta);
        // A winding model's switchings, field and pull-in (its w_pullin is NEVER: the run
        // goes on to t_end).
        let herm = vec4<real>(w0_s, a0_s * dt_s, x[0] * dt_s, dt_s);
        if (WINDINGS != 0u && windings_after_step(&s, t, dt, herm)) {
            if (adaptive) {
                // Adaptive steps start again from the smallest after a switching.
                s.level = 0u;
                dt = P.dt_min;
                s.calm = 0u;
                WS.dt_prev = dt;
            }
            // The switching is taken after the loop, where its code runs once a dispatch:
            // under lavapipe's masks, in the loop it ran at every step (the lane waits for the
            // rest of its group's dispatch, a few per cent of a start-up's lane time for two
            // switchings). The next dispatch starts with the new constants.
            switching = true;
        }
        if (s.v[0] >= P.w_pullin) {
            // Pull-in inside the step, on the motor speed's Hermite interpolant.
            let sp = hermite_crossing(w0_s, s.v[0], a0_s * dt_s, x[0] * dt_s, P.w_pullin);
            s.t_pullin = t - dt_s + sp * dt_s;
            s.status = STATUS_OK;
            break;
        }
        if (adaptive && s.level < P.levels) {
            if (err <= GROW_BELOW) { s.calm = s.calm + 1u; } else { s.calm = 0u; }
            if (s.calm >= GROW_AFTER && ldexp(P.dt_min, i32(s.level + 1u)) * abs(w_exc) <= P.exc_cap) {
                s.level = s.level + 1u;
                dt = ldexp(P.dt_min, i32(s.level));
                stale = true;
                s.calm = 0u;
            }
        }
        if (switching) { break; }
    }
    if (WINDINGS != 0u && switching) { wind_take_switch(&s, dt); }
    if (s.status == STATUS_RUNNING && s.ticks >= P.max_ticks) { s.status = STATUS_OK; }
    if (s.status != STATUS_RUNNING) { atomicAdd(&sched[SCHED_DONE], 1u); }
    states[i] = s;
    if (WINDINGS != 0u) { wstates[i] = WS; }
}

// ---- rainflow counting: the `rainflow` kernel ----

// The sample the `rainflow` invocation counts for: its counters are worked on in the storage
// buffer itself (four residual stacks are too large for a private copy).
var<private> RI: u32;

// The cycle (n = 1) or half cycle (n = 1/2) between points a and b (Rainflow::count): its
// amplitude against the vibratory rating, and its damage at the amplitude the mean-stress
// correction makes of it (the denominator floored at MEAN_STRESS_FLOOR).
fn rf_count(f: u32, a: real, b: real, n: real) {
    counters[RI].cycles[f] = counters[RI].cycles[f] + n;
    let amp = abs(b - a) * 0.5;
    counters[RI].max_amp[f] = max(counters[RI].max_amp[f], amp);
    let vib = params[RI].vibratory_pu[f];
    if (vib > 0.0 && amp > vib) {
        counters[RI].above[f] = counters[RI].above[f] + n;
    }
    if (params[RI].has_sn[f] == 0.0) { return; }
    let r = abs(a + b) * 0.5 * params[RI].inv_ultimate_pu[f];
    let kind = params[RI].mean_stress[f];
    var amp_eq = amp;
    if (kind == 1.0) {
        amp_eq = amp / max(1.0 - r, MEAN_STRESS_FLOOR);
    } else if (kind == 2.0) {
        amp_eq = amp / max(1.0 - r * r, MEAN_STRESS_FLOOR);
    }
    let s_a = amp_eq / params[RI].reference_amplitude_pu[f];
    var term: real = 0.0;
    if (s_a > 0.0 && amp_eq >= params[RI].endurance_limit_pu[f]) {
        term = n * pow_pos(s_a, params[RI].basquin_exponent[f]) / params[RI].reference_cycles[f];
    }
    // Kahan summation of the damage.
    let y = term - counters[RI].damage_c[f];
    let t = counters[RI].damage[f] + y;
    counters[RI].damage_c[f] = (t - counters[RI].damage[f]) - y;
    counters[RI].damage[f] = t;
}

// ASTM E1049 three-point rule on the bounded residual stack of slot f.
fn rf_reversal(f: u32, x: real) {
    if (counters[RI].len[f] == RF_STACK) {
        // Bounded residual: count the oldest range as the half cycle the full algorithm would
        // count at the end, and drop the oldest point.
        rf_count(f, counters[RI].stack[f][0], counters[RI].stack[f][1], 0.5);
        for (var k = 1u; k < RF_STACK; k++) {
            counters[RI].stack[f][k - 1u] = counters[RI].stack[f][k];
        }
        counters[RI].len[f] = RF_STACK - 1u;
        counters[RI].overflow[f] = counters[RI].overflow[f] + 1u;
    }
    counters[RI].stack[f][counters[RI].len[f]] = x;
    var n = counters[RI].len[f] + 1u;
    loop {
        if (n < 3u) { break; }
        let c = counters[RI].stack[f][n - 1u];
        let b = counters[RI].stack[f][n - 2u];
        let a = counters[RI].stack[f][n - 3u];
        let xr = abs(c - b);
        let yr = abs(b - a);
        if (xr < yr) { break; }
        if (n == 3u) {
            rf_count(f, a, b, 0.5);
            counters[RI].stack[f][0] = b;
            counters[RI].stack[f][1] = c;
            n = 2u;
        } else {
            rf_count(f, a, b, 1.0);
            counters[RI].stack[f][n - 3u] = c;
            n = n - 2u;
        }
    }
    counters[RI].len[f] = n;
}

// Counts the reversals `main` stored in this slice for the lane's sample, per fatigue slot, in
// the order they were found.
@compute @workgroup_size(WORKGROUP_SIZE)
fn rainflow(@builtin(global_invocation_id) gid: vec3<u32>) {
    let lane = gid.x;
    if (lane >= ctrl.n_lanes) { return; }
    let i = lane_sample[lane];
    if (i == NO_SAMPLE) { return; }
    RI = i;
    for (var f = 0u; f < N_FATIGUE; f++) {
        let n = states[i].rev_n[f];
        let base = (lane * N_FATIGUE + f) * ctrl.rev_cap;
        for (var k = 0u; k < n; k++) {
            rf_reversal(f, revs[base + k]);
        }
        states[i].rev_n[f] = 0u;
    }
}
