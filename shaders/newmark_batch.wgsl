// One invocation integrates one start-up: Newmark average acceleration with Newton on the
// full residual, the same algorithm as src/solver/newmark.rs (read its docs for the
// equations), streaming the metrics of src/metrics/ into the sample's State. Each dispatch
// advances every unfinished sample by at most ctrl.steps_per_dispatch steps, so no dispatch
// runs long; the state lives in the storage buffer between dispatches.
//
// f32 rules (SPEC.md section 4): no absolute angle is carried (twists, speeds, and the phase
// wrapped to [-pi, pi)); the fatigue damage is summed with Kahan compensation.

@group(0) @binding(0) var<storage, read> params: array<Params>;
@group(0) @binding(1) var<storage, read_write> states: array<State>;
@group(0) @binding(2) var<uniform> ctrl: Control;
// Reversals of T_s/T_r found in the current slice, ctrl.rev_cap slots per sample: the
// integration kernel (`main`) only extracts reversals; the `rainflow` kernel, dispatched after
// it, counts them. Keeping the residual stack and its three-point loop out of the step loop
// keeps the integrator's SIMD lanes in step (on lavapipe the divergent counting code cost a
// third of the run time).
@group(0) @binding(3) var<storage, read_write> revs: array<real>;

var<private> rev_base: u32;

const PI: real = 3.141592653589793;
const TWO_PI: real = 6.283185307179586;
const INV_TANH_SPEED: real = 10.0;      // 1 / (0.1 rad/s)
const FLAG_RING_M: u32 = 1u;
const FLAG_RING_C: u32 = 2u;
const FLAG_POLY: u32 = 4u;
const STATUS_RUNNING: u32 = 0u;
const STATUS_OK: u32 = 1u;
const STATUS_NEWTON: u32 = 2u;
const STATUS_NON_FINITE: u32 = 3u;
const R2D: real = 57.29577951308232;
const FOLD_STEPS: u32 = 256u;

struct Consts {
    inv_wsyn: real,
    b: real,
    g: real,
    k_eq: real,
    rubber_share: real,
    ring_kf_m: real,
    ring_kf_c: real,
    ring_kjf_m: real,
    ring_kjf_c: real,
    ring_f_m: real,
    ring_f_c: real,
    ring_jf_m: real,
    ring_jf_c: real,
}

struct Eval {
    dx: array<real, 4>,
    d: real,
    t_s: real,
    t_c: real,
    t_am: real,
    t_ac: real,
    t_m: real,
    t_l: real,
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

// Torque curve in its shifted variable (src/model/curves.rs, Shifted): value, d/dn.
fn curve_d(c: array<real, 9>, n: real, center: real, ih: real) -> vec2<real> {
    let r = poly_d(c, (n - center) * ih);
    return vec2<real>(r.x, r.y * ih);
}

// Odd polynomial rubber: torque, tangent, derivative of the tangent at deflection d [rad].
fn rubber_torque(c: array<real, 9>, center: real, ih: real, d: real) -> vec3<real> {
    let q = poly_dd(c, (abs(d) * R2D - center) * ih);
    let r = vec3<real>(q.x, q.y * ih, q.z * ih * ih);
    var s: real = 1.0;
    if (d < 0.0) { s = -1.0; }
    return vec3<real>(s * r.x, r.y * R2D, s * r.z * R2D * R2D);
}

// The series solve d + T_R(d)/K_G = delta (see src/model/coupling.rs): (d, T, k, dk).
fn series_solve(c: array<real, 9>, center: real, ih: real, kg: real, delta: real, d0: real) -> vec4<real> {
    let small = SQRT_EPS;
    var d = d0;
    var out = rubber_torque(c, center, ih, d);
    var t = out.x;
    var k = out.y;
    var dk = out.z;
    for (var i = 0u; i < 16u; i++) {
        let g = d + t / kg - delta;
        let dd = g / (1.0 + k / kg);
        d = d - dd;
        if (abs(dd) <= small * abs(d) + 1e-15) {
            t = t - k * dd;
            k = k - dk * dd;
            break;
        }
        out = rubber_torque(c, center, ih, d);
        t = out.x;
        k = out.y;
        dk = out.z;
    }
    return vec4<real>(d, t, k, dk);
}

fn make_consts(p: Params) -> Consts {
    var c: Consts;
    let dt = p.dt;
    c.b = 0.25 * dt * dt;
    c.g = 0.5 * dt;
    c.inv_wsyn = 1.0 / p.w_syn;
    let kg = p.gear_stiffness;
    let kr = p.rubber_stiffness;
    if ((p.flags & FLAG_POLY) == 0u) {
        c.k_eq = kg * kr / (kg + kr);
        c.rubber_share = kg / (kg + kr);
    }
    if ((p.flags & FLAG_RING_M) != 0u) {
        let j = p.inertia[2];
        let k = p.ring_stiffness[0] * c.b + p.ring_damping[0] * c.g;
        let f = 1.0 / (j + k);
        c.ring_f_m = f;
        c.ring_jf_m = j * f;
        c.ring_kf_m = k * f;
        c.ring_kjf_m = k * j * f;
    }
    if ((p.flags & FLAG_RING_C) != 0u) {
        let j = p.inertia[3];
        let k = p.ring_stiffness[1] * c.b + p.ring_damping[1] * c.g;
        let f = 1.0 / (j + k);
        c.ring_f_c = f;
        c.ring_jf_c = j * f;
        c.ring_kf_c = k * f;
        c.ring_kjf_c = k * j * f;
    }
    return c;
}

fn evaluate(p: Params, k: Consts, q: array<real, 4>, v: array<real, 4>, x: array<real, 4>,
            s_th: real, c_th: real, d_guess: real) -> Eval {
    var e: Eval;
    let b = k.b;
    let g = k.g;
    // Motor torque.
    let w1 = v[0];
    let n1 = clip_pu(w1 * k.inv_wsyn);
    let avg = curve_d(p.torque_avg, n1.x, p.curve_center, p.curve_inv_half_width);
    let osc = curve_d(p.torque_osc, n1.x, p.curve_center, p.curve_inv_half_width);
    let t_m = avg.x + osc.x * s_th;
    let tm_w = (avg.y + osc.y * s_th) * k.inv_wsyn * n1.y;
    let tm_th = osc.x * c_th;
    // Load torque.
    let w2 = v[0] - v[1];
    let n2 = clip_pu(w2 * k.inv_wsyn);
    let ld = curve_d(p.torque_load, n2.x, p.curve_center, p.curve_inv_half_width);
    let th = tanh_sat(w2 * INV_TANH_SPEED);
    let t_l = ld.x * th;
    let tl_w = ld.y * k.inv_wsyn * n2.y * th + ld.x * (1.0 - th * th) * INV_TANH_SPEED;
    // Coupling, elastic.
    let delta = q[1];
    var d: real;
    var t_s: real;
    var k_s: real;
    var k_r: real;
    var dk_r_ddelta: real = 0.0;
    if ((p.flags & FLAG_POLY) != 0u) {
        let s = series_solve(p.rubber_poly, p.rubber_center, p.rubber_inv_half_width, p.gear_stiffness, delta, d_guess);
        let kg = p.gear_stiffness;
        let dd = kg / (kg + s.z);
        d = s.x;
        t_s = s.y;
        k_r = s.z;
        k_s = s.z * dd;
        dk_r_ddelta = s.w * dd;
    } else {
        d = delta * k.rubber_share;
        t_s = k.k_eq * delta;
        k_s = k.k_eq;
        k_r = p.rubber_stiffness;
    }
    // Coupling, rubber damping in series with the gear damper.
    let w_exc = p.two_w_line * (1.0 - w1 * k.inv_wsyn);
    var w_d = p.damping_floor_rad_s;
    var dwd_dw1: real = 0.0;
    if (abs(w_exc) > p.damping_floor_rad_s) {
        w_d = abs(w_exc);
        dwd_dw1 = -sign(w_exc) * p.two_w_line * k.inv_wsyn;
    }
    let inv_wd = 1.0 / w_d;
    let c_r = k_r * p.inv_magnifier * inv_wd;
    var c_eq = c_r;
    var dceq_dcr: real = 1.0;
    if (p.gear_damping_inv > 0.0) {
        c_eq = 1.0 / (1.0 / c_r + p.gear_damping_inv);
        dceq_dcr = (c_eq / c_r) * (c_eq / c_r);
    }
    let dceq_ddelta = dceq_dcr * dk_r_ddelta * p.inv_magnifier * inv_wd;
    let dceq_dw1 = -dceq_dcr * c_r * inv_wd * dwd_dw1;
    let rate = v[1];
    let t_c = t_s + c_eq * rate;
    let dtc_dx1 = (k_s + dceq_ddelta * rate) * b + c_eq * g;
    let dtc_dx0 = dceq_dw1 * rate * g;
    // Rings.
    let t_am = p.ring_stiffness[0] * q[2] + p.ring_damping[0] * v[2];
    let t_ac = p.ring_stiffness[1] * q[3] + p.ring_damping[1] * v[3];
    let dtm_dx0 = tm_w * g - tm_th * p.poles * b;
    let j1 = p.inertia[0];
    let j2 = p.inertia[1];
    let r0 = j1 * x[0] - t_m + t_c + t_am;
    let r1 = j2 * (x[0] - x[1]) - t_c + t_l + t_ac;
    var r2: real = 0.0;
    var r3: real = 0.0;
    if ((p.flags & FLAG_RING_M) != 0u) { r2 = p.inertia[2] * (x[0] - x[2]) - t_am; }
    if ((p.flags & FLAG_RING_C) != 0u) { r3 = p.inertia[3] * (x[0] - x[1] - x[3]) - t_ac; }
    let a00 = j1 - dtm_dx0 + dtc_dx0;
    let a01 = dtc_dx1;
    let a10 = j2 - dtc_dx0 + tl_w * g;
    let a11 = -j2 - dtc_dx1 - tl_w * g;
    let b00 = a00 + k.ring_kjf_m;
    let b10 = a10 + k.ring_kjf_c;
    let b11 = a11 - k.ring_kjf_c;
    let s0 = r0 + k.ring_kf_m * r2;
    let s1 = r1 + k.ring_kf_c * r3;
    let inv_det = 1.0 / (b00 * b11 - a01 * b10);
    let d0 = (s0 * b11 - a01 * s1) * inv_det;
    let d1 = (b00 * s1 - b10 * s0) * inv_det;
    e.dx[0] = d0;
    e.dx[1] = d1;
    e.dx[2] = k.ring_jf_m * d0 - k.ring_f_m * r2;
    e.dx[3] = k.ring_jf_c * (d0 - d1) - k.ring_f_c * r3;
    e.d = d;
    e.t_s = t_s;
    e.t_c = t_c;
    e.t_am = t_am;
    e.t_ac = t_ac;
    e.t_m = t_m;
    e.t_l = t_l;
    e.w_exc = w_exc;
    return e;
}

// sin and cos to about 1 ulp for |x| < 8 (Cody-Waite reduction by pi/2, Taylor polynomials
// on [-pi/4, pi/4]). The built-ins are only required to an absolute error of 2^-11 by
// Vulkan, which biases the oscillating torque by up to 4e-4 p.u. and the run-up with it.
fn sin_cos(x: real) -> vec2<real> {
    let k = round(x * 0.6366197723675814);
    // Cody-Waite: pi/2 = PIO2_HI + PIO2_LO with PIO2_HI exact in the working precision.
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let r2 = r * r;
    // Taylor to r^17 / r^16: truncation below 5e-16 on [-pi/4, pi/4] (enough for f64).
    let sr = r + r * r2 * (-0.16666666666666666 + r2 * (0.008333333333333333
        + r2 * (-0.0001984126984126984 + r2 * (2.7557319223985893e-6 + r2 * (-2.505210838544172e-8
        + r2 * (1.6059043836821613e-10 + r2 * (-7.647163731819816e-13 + r2 * 2.8114572543455206e-15)))))));
    let cr = 1.0 - 0.5 * r2 + r2 * r2 * (0.041666666666666664 + r2 * (-0.001388888888888889
        + r2 * (2.48015873015873e-5 + r2 * (-2.755731922398589e-7 + r2 * (2.08767569878681e-9
        + r2 * (-1.1470745597729725e-11 + r2 * (4.779477332387385e-14 - r2 * 1.5619206968586225e-16)))))));
    let q = i32(k) & 3;
    if (q == 0) { return vec2<real>(sr, cr); }
    if (q == 1) { return vec2<real>(cr, -sr); }
    if (q == 2) { return vec2<real>(-sr, -cr); }
    return vec2<real>(-cr, sr);
}

fn rotate(sc: vec2<real>, eps: real) -> vec2<real> {
    let e2 = eps * eps;
    let ce = 1.0 - e2 * 0.5 * (1.0 - e2 * (1.0 / 12.0));
    let se = eps * (1.0 - e2 * (1.0 / 6.0) * (1.0 - e2 * 0.05));
    return vec2<real>(sc.x * ce + sc.y * se, sc.y * ce - sc.x * se);
}

fn wrap_phase(th: real) -> real {
    var t = th;
    while (t >= PI) { t = t - TWO_PI; }
    while (t < -PI) { t = t + TWO_PI; }
    return t;
}

// ---- streaming metrics (src/metrics/mod.rs, src/metrics/rainflow.rs) ----

fn rf_count(s: ptr<function, State>, range: real, n: real, p: Params) {
    (*s).rf_cycles = (*s).rf_cycles + n;
    let s_a = range * 0.5 / p.reference_amplitude_pu;
    var term: real = 0.0;
    if (s_a > 0.0 && range * 0.5 >= p.endurance_limit_pu) {
        term = n * pow_pos(s_a, p.basquin_exponent) / p.reference_cycles;
    }
    // Kahan summation of the damage.
    let y = term - (*s).rf_damage_c;
    let t = (*s).rf_damage + y;
    (*s).rf_damage_c = (t - (*s).rf_damage) - y;
    (*s).rf_damage = t;
}

fn rf_reversal(s: ptr<function, State>, x: real, p: Params) {
    if ((*s).rf_len == RF_STACK) {
        // Bounded residual: count the oldest range as the half cycle the full algorithm would
        // count at the end, and drop the oldest point.
        rf_count(s, abs((*s).rf_stack[1] - (*s).rf_stack[0]), 0.5, p);
        for (var i = 1u; i < RF_STACK; i++) { (*s).rf_stack[i - 1u] = (*s).rf_stack[i]; }
        (*s).rf_len = RF_STACK - 1u;
        (*s).rf_overflow = (*s).rf_overflow + 1u;
    }
    (*s).rf_stack[(*s).rf_len] = x;
    (*s).rf_len = (*s).rf_len + 1u;
    loop {
        let n = (*s).rf_len;
        if (n < 3u) { break; }
        let xr = abs((*s).rf_stack[n - 1u] - (*s).rf_stack[n - 2u]);
        let yr = abs((*s).rf_stack[n - 2u] - (*s).rf_stack[n - 3u]);
        if (xr < yr) { break; }
        if (n == 3u) {
            rf_count(s, yr, 0.5, p);
            (*s).rf_stack[0] = (*s).rf_stack[1];
            (*s).rf_stack[1] = (*s).rf_stack[2];
            (*s).rf_len = 2u;
        } else {
            rf_count(s, yr, 1.0, p);
            (*s).rf_stack[n - 3u] = (*s).rf_stack[n - 1u];
            (*s).rf_len = n - 2u;
        }
    }
}

// A reversal found by the integration kernel: stored for the `rainflow` kernel. The buffer
// has steps_per_dispatch + 1 slots, one more than the reversals a slice can produce.
fn emit_reversal(s: ptr<function, State>, x: real) {
    revs[rev_base + (*s).rev_n] = x;
    (*s).rev_n = (*s).rev_n + 1u;
}

fn rf_push(s: ptr<function, State>, x: real, p: Params) {
    let gate = p.rainflow_gate_pu;
    if ((*s).rf_started == 0u) {
        (*s).rf_started = 1u;
        (*s).rf_last_rev = x;
        (*s).rf_cand = x;
        emit_reversal(s, x);
        return;
    }
    if ((*s).rf_dir == 0) {
        if (abs(x - (*s).rf_last_rev) >= gate) {
            if (x > (*s).rf_last_rev) { (*s).rf_dir = 1; } else { (*s).rf_dir = -1; }
            (*s).rf_cand = x;
        }
    } else if ((*s).rf_dir == 1) {
        if (x > (*s).rf_cand) {
            (*s).rf_cand = x;
        } else if ((*s).rf_cand - x >= gate) {
            let r = (*s).rf_cand;
            emit_reversal(s, r);
            (*s).rf_last_rev = r;
            (*s).rf_dir = -1;
            (*s).rf_cand = x;
        }
    } else {
        if (x < (*s).rf_cand) {
            (*s).rf_cand = x;
        } else if (x - (*s).rf_cand >= gate) {
            let r = (*s).rf_cand;
            emit_reversal(s, r);
            (*s).rf_last_rev = r;
            (*s).rf_dir = 1;
            (*s).rf_cand = x;
        }
    }
}

fn observe(s: ptr<function, State>, p: Params, step: u32, t: real, e: Eval) {
    let d = (*s).q[1];
    if (step > 0u) {
        let diff = d - (*s).prev_delta;
        if (diff != 0.0) {
            var nd: i32 = -1;
            if (diff > 0.0) { nd = 1; }
            if ((*s).dir != 0 && nd != (*s).dir) {
                if ((*s).has_turn != 0u) {
                    (*s).max_pp = max((*s).max_pp, abs((*s).prev_delta - (*s).last_turn));
                }
                (*s).last_turn = (*s).prev_delta;
                (*s).has_turn = 1u;
            }
            (*s).dir = nd;
        }
    }
    (*s).prev_delta = d;
    (*s).max_abs = max((*s).max_abs, abs(d));
    (*s).max_tc = max((*s).max_tc, abs(e.t_c));
    (*s).max_ts = max((*s).max_ts, abs(e.t_s));
    let r = p.motor_side_fraction;
    let t_rigid = (1.0 - r) * e.t_m + r * e.t_l;
    let dyn_t = abs(e.t_s - t_rigid);
    (*s).max_dyn = max((*s).max_dyn, dyn_t);
    if (dyn_t >= p.transient_threshold) {
        if ((*s).first_transient < 0.0) { (*s).first_transient = t; }
        (*s).last_transient = t;
    }
    (*s).max_psi_m = max((*s).max_psi_m, abs((*s).q[2]));
    (*s).max_psi_c = max((*s).max_psi_c, abs((*s).q[3]));
    let w1 = (*s).v[0];
    if ((*s).t_cross < 0.0 && step > 0u && w1 >= p.w_cross) {
        let frac = (p.w_cross - (*s).prev_w1) / (w1 - (*s).prev_w1);
        (*s).t_cross = (*s).prev_t + frac * (t - (*s).prev_t);
    }
    (*s).prev_w1 = w1;
    (*s).prev_t = t;
    if ((p.flags & FLAG_POLY) != 0u && abs(e.d) > p.fit_range_rad) { (*s).left_fit = 1u; }
    rf_push(s, e.t_s / p.rated_torque, p);
}

fn finite(x: real) -> bool {
    // NaN fails both comparisons; +-inf fails the bound.
    return abs(x) <= 3.0e38;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= ctrl.n_samples) { return; }
    var s = states[i];
    if (s.status != STATUS_RUNNING) { return; }
    let p = params[i];
    rev_base = i * ctrl.rev_cap;
    let dt = p.dt;
    let b = 0.25 * dt * dt;
    let g = 0.5 * dt;
    let a_ref = p.rated_torque / (p.inertia[0] + p.inertia[1]);
    let tol = p.newton_tol;
    let noise_tol = EPS * 1.0e4;
    let k = make_consts(p);
    if (s.step == 0u && s.rf_started == 0u) {
        // Initial accelerations at rest: one exact update with the bare inertia matrix.
        var k0 = k;
        k0.b = 0.0;
        k0.g = 0.0;
        k0.ring_kf_m = 0.0;
        k0.ring_kf_c = 0.0;
        k0.ring_kjf_m = 0.0;
        k0.ring_kjf_c = 0.0;
        if ((p.flags & FLAG_RING_M) != 0u) { k0.ring_f_m = 1.0 / p.inertia[2]; k0.ring_jf_m = 1.0; }
        if ((p.flags & FLAG_RING_C) != 0u) { k0.ring_f_c = 1.0 / p.inertia[3]; k0.ring_jf_c = 1.0; }
        let zero4 = array<real, 4>(0.0, 0.0, 0.0, 0.0);
        let e0 = evaluate(p, k0, zero4, zero4, zero4, 0.0, 1.0, 0.0);
        for (var j = 0u; j < 4u; j++) { s.a[j] = -e0.dx[j]; }
        s.first_transient = -1.0;
        s.last_transient = -1.0;
        s.t_cross = -1.0;
        s.t_pullin = -1.0;
        observe(&s, p, 0u, 0.0, e0);
    }
    let last = min(s.step + ctrl.steps_per_dispatch, p.max_steps);
    while (s.step < last) {
        let step = s.step + 1u;
        var q_pred: array<real, 4>;
        var v_pred: array<real, 4>;
        for (var j = 0u; j < 4u; j++) {
            q_pred[j] = dt * s.v[j] + 0.25 * dt * dt * s.a[j];
            if (j > 0u) { q_pred[j] = q_pred[j] + s.q[j]; }
            v_pred[j] = s.v[j] + 0.5 * dt * s.a[j];
        }
        let dth_pred = p.poles * ((p.w_syn - s.v[0]) * dt - 0.25 * dt * dt * s.a[0]);
        var x = s.a;
        var converged = false;
        var iters = 0u;
        var e: Eval;
        var dmax_prev: real = 3.0e38;
        let x0_first = x[0];
        let th_first = s.theta + dth_pred - p.poles * b * x0_first;
        let sc_first = sin_cos(th_first);
        var ok = true;
        while (iters < p.newton_max_iter) {
            iters = iters + 1u;
            var qi: array<real, 4>;
            var vi: array<real, 4>;
            for (var j = 0u; j < 4u; j++) {
                qi[j] = q_pred[j] + b * x[j];
                vi[j] = v_pred[j] + g * x[j];
            }
            let eps = -p.poles * b * (x[0] - x0_first);
            var sc = rotate(sc_first, eps);
            if (abs(eps) >= 1e-3) {
                let th = s.theta + dth_pred - p.poles * b * x[0];
                sc = sin_cos(th);
            }
            e = evaluate(p, k, qi, vi, x, sc.x, sc.y, s.d_prev + (qi[1] - s.delta_prev));
            var dmax: real = 0.0;
            var xmax: real = 0.0;
            for (var j = 0u; j < 4u; j++) {
                x[j] = x[j] - e.dx[j];
                dmax = max(dmax, abs(e.dx[j]));
                xmax = max(xmax, abs(x[j]));
            }
            s.d_prev = e.d;
            s.delta_prev = qi[1];
            if (!(finite(dmax) && finite(xmax))) { ok = false; break; }
            let scale = xmax + a_ref;
            if (dmax <= tol * scale || (iters >= 3u && dmax >= 0.5 * dmax_prev && dmax <= noise_tol * scale)) {
                converged = true;
                break;
            }
            dmax_prev = dmax;
        }
        s.iters_max = max(s.iters_max, iters);
        let w1_old = s.v[0];
        for (var j = 0u; j < 4u; j++) {
            // Increments, accumulated in split high/low parts (`fold` in src/solver/newmark.rs).
            let dq = dt * s.v[j] + 0.25 * dt * dt * s.a[j] + b * x[j];
            let dv = 0.5 * dt * s.a[j] + g * x[j];
            s.q_lo[j] = s.q_lo[j] + dq;
            s.v_lo[j] = s.v_lo[j] + dv;
            if (step % FOLD_STEPS == 0u) {
                let tq = s.q_hi[j] + s.q_lo[j];
                s.q_lo[j] = s.q_lo[j] - (tq - s.q_hi[j]);
                s.q_hi[j] = tq;
                let tv = s.v_hi[j] + s.v_lo[j];
                s.v_lo[j] = s.v_lo[j] - (tv - s.v_hi[j]);
                s.v_hi[j] = tv;
            }
            if (j > 0u) { s.q[j] = s.q_hi[j] + s.q_lo[j]; }
            s.v[j] = s.v_hi[j] + s.v_lo[j];
        }
        s.a = x;
        s.theta = wrap_phase(s.theta + dth_pred - p.poles * b * x[0]);
        var fin = finite(s.theta);
        for (var j = 0u; j < 4u; j++) { fin = fin && finite(s.q[j]) && finite(s.v[j]); }
        if (!fin || !ok) { s.status = STATUS_NON_FINITE; break; }
        if (!converged) { s.status = STATUS_NEWTON; break; }
        s.step = step;
        let t = real(step) * dt;
        observe(&s, p, step, t, e);
        if (s.v[0] >= p.w_pullin) {
            let frac = (p.w_pullin - w1_old) / (s.v[0] - w1_old);
            s.t_pullin = t - dt + frac * dt;
            s.status = STATUS_OK;
            break;
        }
    }
    if (s.status == STATUS_RUNNING && s.step >= p.max_steps) { s.status = STATUS_OK; }
    states[i] = s;
}

// Counts the reversals `main` stored in this slice, through the bounded residual stack and the
// ASTM three-point rule (rf_reversal), in the order they were found.
@compute @workgroup_size(64)
fn rainflow(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= ctrl.n_samples) { return; }
    if (states[i].rev_n == 0u) { return; }
    var s = states[i];
    let p = params[i];
    let base = i * ctrl.rev_cap;
    for (var k = 0u; k < s.rev_n; k++) {
        rf_reversal(&s, revs[base + k], p);
    }
    s.rev_n = 0u;
    states[i] = s;
}
