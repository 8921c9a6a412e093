// A motor modelled by its windings, in the train's step (SPEC.md 9.1, 9.4): the same algorithm
// as engine/src/solver/windings.rs, function by function and operation by operation (read its
// docs for the flux solve, the stator's connections and the switchings), and the
// events' switchings, the field's application and the pull-in rule of
// `windings_after_step` in engine/src/solver/step.rs. Only a pipeline with WINDINGS = 1 reads
// any of it (every use in newmark_batch.wgsl is under that constant).
//
// The connections and events a pipeline's start-ups can reach are constants too (WIND_FAULT,
// WIND_STAR, WIND_SWITCHES: `gpu::layout::Topology`): the code of the others is not compiled
// in. A CPU adapter (lavapipe) runs both sides of every branch under a mask, so a fault's
// code left in cost every step of a start-up without one (sync-dol-start: 41 % more steps/s
// with the fault's code out, 61 % with the three, examples/shader_ab).
//
// f32 (SPEC.md 4): the fluxes advance by increments formed from small terms only (A^-1 - I
// kept apart, `ed`, `eq`) and are accumulated split, as the speeds are (engine/src/solver/
// windings.rs, "The fluxes' increments"); the supply's phase and its angle from the rotor's d
// axis advance split too and are wrapped to [-pi, pi) (`advance_phase`).

@group(0) @binding(7) var<storage, read> wparams: array<Windings>;
@group(0) @binding(8) var<storage, read_write> wstates: array<WindState>;

// The sample's winding numbers and state, copied once per dispatch.
var<private> W: Windings;
var<private> WS: WindState;
// The flux solve's constants for the step and the stator's connection in use (`WindConsts`).
var<private> WK: WindConsts;
// The part of the flux solve that the step's start fixes (`Pre`).
var<private> WPRE: WindPre;
// A switching found at a step's end and taken after the dispatch's steps
// (`wind_take_switch`): the field's state before it and how late the field was applied.
var<private> WSW_OLD_FIELD: u32;
var<private> WSW_LATE: real;

struct WindConsts {
    // L^-1 of the connection (with or without the source inductance), row-major.
    l_inv_d: array<real, 9>,
    l_inv_q: array<real, 9>,
    // A_d^-1, A_q^-1, row-major.
    ad_inv: array<real, 9>,
    aq_inv: array<real, 9>,
    // A_d^-1 - I, A_q^-1 - I, row-major, formed as -A^-1 (A - I).
    ed: array<real, 9>,
    eq: array<real, 9>,
    // The resistances in use.
    r_d: array<real, 3>,
    r_q: array<real, 3>,
    // Row 0 of L^-1 A^-1 per axis: the stator current of a right-hand side.
    rho_d: array<real, 3>,
    rho_q: array<real, 3>,
    h: real,
    // The source voltage at supply angle 0, and h times it (zero unless supplied).
    vr: real,
    vi: real,
    hvr: real,
    hvi: real,
    // The source impedance in the circuit (zero unless supplied).
    r_src: real,
    l_src: real,
    // 1 where the stator rows are flux equations, 0 for the open stator's constraint or the
    // faulted stator's.
    closed: real,
    // 1 where the stator carries current (supplied, shorted, faulted), 0 where open.
    live: real,
    // 1 with a fault fed by the source: the stator rows in the stationary frame.
    fault: real,
    // The faulted stator's constants of the axes alpha and beta (FX_*).
    fa: array<real, FX_N>,
    fb: array<real, FX_N>,
    // 1 where alpha is supplied through the source (line to line), its R and L.
    sup_a: real,
    r_sa: real,
    l_sa: real,
    // The source voltage's phasor at supply phase 0 in a faulted connection.
    er: real,
    ei: real,
    // The line current from the state's (rotation cos, sin and scale) and the terminal
    // voltage's scale: a star stage's, else 1, 0, 1.
    i_c: real,
    i_s: real,
    v_scale: real,
}

struct WindPre {
    a: array<real, 3>,
    b: array<real, 3>,
    // a - psi_d0, b - psi_q0: the increments, formed from small terms only.
    da: array<real, 3>,
    db: array<real, 3>,
    id: real,
    iq: real,
    // The faulted stator's part (`FaultPre`), where WK.fault: (sin, cos) of the supply phase
    // at the step's end, R_alpha and R_beta, (p, q) of (alpha, d), (alpha, q), (beta, d),
    // (beta, q), n_d and n_q, the source voltage at both ends, the stator current at the start.
    on: bool,
    ts1: vec2<real>,
    r: vec2<real>,
    ad: vec2<real>,
    aq: vec2<real>,
    bd: vec2<real>,
    bq: vec2<real>,
    n: vec2<real>,
    e0: vec2<real>,
    e1: vec2<real>,
    i0: vec2<real>,
}

// The faulted stator's fluxes (`fault_stator`).
struct FaultStator {
    pd: real,
    pq: real,
    th: vec2<real>,
    inv: real,
}

// What the observer reads of the windings at a step's end (`WindOut`).
struct WindOut {
    te: real,
    te_rate: real,
    id: real,
    iq: real,
    vd: real,
    vq: real,
}

struct WindStator {
    pd: real,
    pq: real,
    id: real,
    iq: real,
    cw: real,
    inv_det: real,
    hvd: real,
    hvq: real,
}

struct WindRates {
    f: array<real, 6>,
    o: WindOut,
}

struct WindAccept {
    dpsi: array<real, 6>,
    f: array<real, 6>,
    o: WindOut,
    j: vec2<real>,
}

// FX constants of an axis supplied through the source (`supplied_axis`).
fn supplied_axis(h: real, rs: real, r_src: real, l_src: real) -> array<real, FX_N> {
    var c: array<real, FX_N>;
    let r = h * (rs + r_src);
    c[FX_KAPPA] = l_src + r;
    c[FX_CI] = l_src - r;
    c[FX_CE0] = h;
    c[FX_CE1] = h;
    c[FX_JN1] = 1.0;
    return c;
}

// FX constants of an axis with a fault path of resistance rf beside the source (`fault_axis`).
fn fault_axis(h: real, rs: real, rf: real, r_src: real, l_src: real) -> array<real, FX_N> {
    var c: array<real, FX_N>;
    if (rf == 0.0) {
        c[FX_KAPPA] = h * rs;
        c[FX_CI] = -(h * rs);
        return c;
    }
    if (l_src > 0.0) {
        let d = 1.0 / (l_src + h * (r_src + rf));
        c[FX_JS] = (l_src - h * (r_src + rf)) * d;
        c[FX_JT0] = h * d;
        c[FX_JT1] = h * d;
        c[FX_JN0] = h * rf * d;
        c[FX_JN1] = h * rf * d;
    } else {
        let d = 1.0 / (r_src + rf);
        c[FX_JT1] = d;
        c[FX_JN1] = rf * d;
    }
    c[FX_KAPPA] = h * (rs + rf * (1.0 - c[FX_JN1]));
    c[FX_CI] = h * (rf * c[FX_JN0] - rs - rf);
    c[FX_CJ] = h * rf * (1.0 + c[FX_JS]);
    c[FX_CE0] = h * rf * c[FX_JT0];
    c[FX_CE1] = h * rf * c[FX_JT1];
    c[FX_RF] = rf;
    return c;
}

// The inverse of the row-major 3x3 matrix m, by cofactors (`inv3`).
fn inv3(m: array<real, 9>) -> array<real, 9> {
    var cof: array<real, 9>;
    cof[0] = m[4] * m[8] - m[5] * m[7];
    cof[1] = m[5] * m[6] - m[3] * m[8];
    cof[2] = m[3] * m[7] - m[4] * m[6];
    cof[3] = m[2] * m[7] - m[1] * m[8];
    cof[4] = m[0] * m[8] - m[2] * m[6];
    cof[5] = m[1] * m[6] - m[0] * m[7];
    cof[6] = m[1] * m[5] - m[2] * m[4];
    cof[7] = m[2] * m[3] - m[0] * m[5];
    cof[8] = m[0] * m[4] - m[1] * m[3];
    let det = m[0] * cof[0] + m[1] * cof[1] + m[2] * cof[2];
    let inv = 1.0 / det;
    // The inverse is the adjugate (the transposed cofactors) over the determinant.
    var out: array<real, 9>;
    out[0] = cof[0] * inv;
    out[1] = cof[3] * inv;
    out[2] = cof[6] * inv;
    out[3] = cof[1] * inv;
    out[4] = cof[4] * inv;
    out[5] = cof[7] * inv;
    out[6] = cof[2] * inv;
    out[7] = cof[5] * inv;
    out[8] = cof[8] * inv;
    return out;
}

fn mul3(m: array<real, 9>, x: array<real, 3>) -> array<real, 3> {
    var y: array<real, 3>;
    y[0] = m[0] * x[0] + m[1] * x[1] + m[2] * x[2];
    y[1] = m[3] * x[0] + m[4] * x[1] + m[5] * x[2];
    y[2] = m[6] * x[0] + m[7] * x[1] + m[8] * x[2];
    return y;
}

fn dot3(r0: real, r1: real, r2: real, x: array<real, 3>) -> real {
    return r0 * x[0] + r1 * x[1] + r2 * x[2];
}

// One axis's A = I + h R L^-1, its stator row L^-1's row 0 when the stator is open, the unit
// row when faulted.
fn wind_a(r: array<real, 3>, l_inv: array<real, 9>, h: real, closed: bool, faulted: bool)
    -> array<real, 9> {
    var a: array<real, 9>;
    for (var k = 0u; k < 9u; k++) {
        let i = k / 3u;
        if (i == 0u && faulted) {
            a[k] = 0.0;
            if (k == 0u) { a[k] = 1.0; }
        } else if (i == 0u && !closed) {
            a[k] = l_inv[k];
        } else {
            var id: real = 0.0;
            if (i == k % 3u) { id = 1.0; }
            a[k] = id + h * r[i] * l_inv[k];
        }
    }
    return a;
}

// A^-1 - I = -A^-1 (A - I) of the axis whose A wind_a gives, with A - I formed entry by entry
// (never as A minus one: `WindConsts::new`).
fn wind_e(r: array<real, 3>, l_inv: array<real, 9>, a_inv: array<real, 9>, h: real, closed: bool,
    faulted: bool) -> array<real, 9> {
    var d: array<real, 9>;
    for (var k = 0u; k < 9u; k++) {
        let i = k / 3u;
        if (i == 0u && faulted) {
            d[k] = 0.0;
        } else if (i == 0u && !closed) {
            d[k] = l_inv[k];
            if (k == 0u) { d[k] = l_inv[k] - 1.0; }
        } else {
            d[k] = h * r[i] * l_inv[k];
        }
    }
    var e: array<real, 9>;
    for (var k = 0u; k < 9u; k++) {
        let i = k / 3u;
        let j = k % 3u;
        e[k] = -(a_inv[i * 3u] * d[j] + a_inv[i * 3u + 1u] * d[3u + j] + a_inv[i * 3u + 2u] * d[6u + j]);
    }
    return e;
}

// WK for h = dt/2 and the connection in WS (`WindConsts::new`).
fn make_wind_consts(h: real) {
    var c: WindConsts;
    let base = WS.mode & SWITCH_BASE;
    let stage_star = WIND_STAR != 0u && (WS.mode & SWITCH_STAR_STAGE) != 0u;
    let supplied = base == SWITCH_SUPPLIED;
    let star = supplied && stage_star;
    let faulted = base == SWITCH_FAULTED_ABC || base == SWITCH_FAULTED_BC;
    let closed = supplied || base == SWITCH_SHORTED;
    var r_d = W.r_d;
    var r_q = W.r_q;
    // The source impedance in the circuit: a third of it in a star stage.
    if (star) {
        c.r_src = STAR_IMPEDANCE_SCALE * W.source_resistance;
        c.l_src = STAR_IMPEDANCE_SCALE * W.source_inductance;
    } else if (supplied) {
        c.r_src = W.source_resistance;
        c.l_src = W.source_inductance;
    }
    if (star) {
        r_d[0] = r_d[0] - W.source_resistance + c.r_src;
        r_q[0] = r_q[0] - W.source_resistance + c.r_src;
        c.l_inv_d = W.l_inv_sd;
        c.l_inv_q = W.l_inv_sq;
    } else if (supplied) {
        c.l_inv_d = W.l_inv_d;
        c.l_inv_q = W.l_inv_q;
    } else {
        r_d[0] = r_d[0] - W.source_resistance;
        r_q[0] = r_q[0] - W.source_resistance;
        c.l_inv_d = W.l_inv_md;
        c.l_inv_q = W.l_inv_mq;
    }
    if (W.has_field != 0u && WS.field_on != 0u) { r_d[1] = W.field_resistance; }
    c.ad_inv = inv3(wind_a(r_d, c.l_inv_d, h, closed, faulted));
    c.aq_inv = inv3(wind_a(r_q, c.l_inv_q, h, closed, faulted));
    c.ed = wind_e(r_d, c.l_inv_d, c.ad_inv, h, closed, faulted);
    c.eq = wind_e(r_q, c.l_inv_q, c.aq_inv, h, closed, faulted);
    for (var j = 0u; j < 3u; j++) {
        c.rho_d[j] = c.l_inv_d[0] * c.ad_inv[j] + c.l_inv_d[1] * c.ad_inv[3u + j]
            + c.l_inv_d[2] * c.ad_inv[6u + j];
        c.rho_q[j] = c.l_inv_q[0] * c.aq_inv[j] + c.l_inv_q[1] * c.aq_inv[3u + j]
            + c.l_inv_q[2] * c.aq_inv[6u + j];
    }
    c.r_d = r_d;
    c.r_q = r_q;
    c.h = h;
    if (star) {
        let v = W.source_voltage * WS.scale * STAR_VOLTAGE_SCALE;
        let sj = sin_cos(WS.jump + STAR_PHASE_SHIFT);
        c.vr = v * sj.y;
        c.vi = v * sj.x;
    } else if (supplied) {
        let v = W.source_voltage * WS.scale;
        let sj = sin_cos(WS.jump);
        c.vr = v * sj.y;
        c.vi = v * sj.x;
    }
    // The faulted stator's axes: three-phase, both with the fault path per phase; line to
    // line, alpha supplied and beta across the fault at half its resistance.
    let rs = r_d[0];
    if (WIND_FAULT != 0u && base == SWITCH_FAULTED_ABC) {
        c.fa = fault_axis(h, rs, WS.rf, W.source_resistance, W.source_inductance);
        c.fb = fault_axis(h, rs, WS.rf, W.source_resistance, W.source_inductance);
    } else if (WIND_FAULT != 0u && base == SWITCH_FAULTED_BC) {
        c.fa = supplied_axis(h, rs, W.source_resistance, W.source_inductance);
        c.fb = fault_axis(h, rs, 0.5 * WS.rf, W.source_resistance, W.source_inductance);
        c.sup_a = 1.0;
        c.r_sa = W.source_resistance;
        c.l_sa = W.source_inductance;
    }
    if (WIND_FAULT != 0u && faulted) {
        let v = W.source_voltage * WS.scale;
        let sj = sin_cos(WS.jump);
        c.er = v * sj.y;
        c.ei = v * sj.x;
    }
    if (stage_star) {
        // The line current: 1/sqrt(3) of the state's, 30 deg ahead.
        let sc = sin_cos(-STAR_PHASE_SHIFT);
        c.i_c = STAR_VOLTAGE_SCALE * sc.y;
        c.i_s = STAR_VOLTAGE_SCALE * sc.x;
        c.v_scale = 1.0 / STAR_VOLTAGE_SCALE;
    } else {
        c.i_c = 1.0;
        c.v_scale = 1.0;
    }
    c.hvr = h * c.vr;
    c.hvi = h * c.vi;
    if (closed) { c.closed = 1.0; }
    if (closed || faulted) { c.live = 1.0; }
    if (faulted) { c.fault = 1.0; }
    WK = c;
}

// (x_alpha, x_beta) of (x_d, x_q) at the rotor angle's (sin, cos) th (`to_ab`).
fn to_ab(th: vec2<real>, x: vec2<real>) -> vec2<real> {
    return vec2<real>(th.y * x.x - th.x * x.y, th.x * x.x + th.y * x.y);
}

// The source's voltage (e_alpha, e_beta) at the supply phase's (sin, cos) ts (`source_ab`).
fn source_ab(ts: vec2<real>) -> vec2<real> {
    return vec2<real>(WK.er * ts.y - WK.ei * ts.x, WK.er * ts.x + WK.ei * ts.y);
}

// The rotor angle's (sin, cos) from the supply phase's ts and the supply angle's sd
// (`rotor_angle`).
fn rotor_angle(ts: vec2<real>, sd: vec2<real>) -> vec2<real> {
    return vec2<real>(ts.x * sd.y - ts.y * sd.x, ts.y * sd.y + ts.x * sd.x);
}

// The faulted part of WPRE from WS at the step's start with the supply angle delta0
// (`fault_pre`).
fn wind_fault_pre(delta0: real) {
    let ts0 = sin_cos(WS.theta_s);
    let ts1 = sin_cos(WS.theta_s + W.w_supply * (WK.h + WK.h));
    let th0 = sin_cos(WS.theta_s - delta0);
    var pd: array<real, 3>;
    var pq: array<real, 3>;
    for (var i = 0u; i < 3u; i++) {
        pd[i] = WS.psi[i];
        pq[i] = WS.psi[3u + i];
    }
    let i0 = to_ab(th0, vec2<real>(dot3(WK.l_inv_d[0], WK.l_inv_d[1], WK.l_inv_d[2], pd),
        dot3(WK.l_inv_q[0], WK.l_inv_q[1], WK.l_inv_q[2], pq)));
    let psi0 = to_ab(th0, vec2<real>(pd[0], pq[0]));
    let e0 = source_ab(ts0);
    let e1 = source_ab(ts1);
    let ra = psi0.x + WK.fa[FX_CI] * i0.x + WK.fa[FX_CJ] * WS.j[0] + WK.fa[FX_CE0] * e0.x
        + WK.fa[FX_CE1] * e1.x;
    let rb = psi0.y + WK.fb[FX_CI] * i0.y + WK.fb[FX_CJ] * WS.j[1] + WK.fb[FX_CE0] * e0.y
        + WK.fb[FX_CE1] * e1.y;
    let ka = WK.fa[FX_KAPPA];
    let kb = WK.fb[FX_KAPPA];
    let n = vec2<real>(WK.rho_d[0], WK.rho_q[0]);
    WPRE.on = true;
    WPRE.ts1 = ts1;
    WPRE.r = vec2<real>(ra, rb);
    WPRE.ad = vec2<real>(ka * WPRE.id, 1.0 + ka * n.x);
    WPRE.aq = vec2<real>(ka * WPRE.iq, 1.0 + ka * n.y);
    WPRE.bd = vec2<real>(kb * WPRE.id, 1.0 + kb * n.x);
    WPRE.bq = vec2<real>(kb * WPRE.iq, 1.0 + kb * n.y);
    WPRE.n = n;
    WPRE.e0 = e0;
    WPRE.e1 = e1;
    WPRE.i0 = i0;
}

// The faulted stator's fluxes at the step's end for the supply angle sc (`fault_stator`).
fn fault_stator(sc: vec2<real>) -> FaultStator {
    var o: FaultStator;
    let th = rotor_angle(WPRE.ts1, sc);
    let s = th.x;
    let c = th.y;
    let r1 = WPRE.r.x - c * WPRE.ad.x + s * WPRE.aq.x;
    let r2 = WPRE.r.y - s * WPRE.bd.x - c * WPRE.bq.x;
    let inv = 1.0 / (c * c * WPRE.ad.y * WPRE.bq.y + s * s * WPRE.aq.y * WPRE.bd.y);
    o.pd = (c * WPRE.bq.y * r1 + s * WPRE.aq.y * r2) * inv;
    o.pq = (c * WPRE.ad.y * r2 - s * WPRE.bd.y * r1) * inv;
    o.th = th;
    o.inv = inv;
    return o;
}

// The faulted stator's air-gap torque and its derivative in x_0 (`fault_torque`).
fn fault_torque(sc: vec2<real>, pb: real) -> vec2<real> {
    let st = fault_stator(sc);
    let s = st.th.x;
    let c = st.th.y;
    let k_te = 1.5 * W.pole_pairs;
    let id = WPRE.id + WPRE.n.x * st.pd;
    let iq = WPRE.iq + WPRE.n.y * st.pq;
    let te = k_te * (st.pd * iq - st.pq * id);
    let dc = -(s * pb);
    let ds = c * pb;
    let y1 = -(dc * WPRE.ad.x) + ds * WPRE.aq.x
        - (dc * WPRE.ad.y * st.pd - ds * WPRE.aq.y * st.pq);
    let y2 = -(ds * WPRE.bd.x) - dc * WPRE.bq.x
        - (ds * WPRE.bd.y * st.pd + dc * WPRE.bq.y * st.pq);
    let dpd = (c * WPRE.bq.y * y1 + s * WPRE.aq.y * y2) * st.inv;
    let dpq = (c * WPRE.ad.y * y2 - s * WPRE.bd.y * y1) * st.inv;
    let did = WPRE.n.x * dpd;
    let diq = WPRE.n.y * dpq;
    let dte = k_te * (dpd * iq + st.pd * diq - dpq * id - st.pq * did);
    return vec2<real>(te, dte);
}

// WPRE of the state WS with the constants WK (`pre`; `fault_pre` too where faulted, with the
// step's start supply angle delta0).
fn wind_pre(delta0: real) {
    let h = WK.h;
    // The right-hand sides' parts beyond the fluxes, rhs - psi_0 (the open or faulted stator's
    // row 0: -psi_0, its right-hand side zero).
    let open = WK.closed - 1.0;
    var cd: array<real, 3>;
    var cq: array<real, 3>;
    for (var i = 0u; i < 3u; i++) {
        cd[i] = h * WS.f[i];
        cq[i] = h * WS.f[3u + i];
    }
    cd[0] = cd[0] * WK.closed + open * WS.psi[0];
    cd[1] = cd[1] + h * WS.v_f;
    cq[0] = cq[0] * WK.closed + open * WS.psi[3];
    var bd: array<real, 3>;
    var bq: array<real, 3>;
    for (var i = 0u; i < 3u; i++) {
        bd[i] = WS.psi[i] + cd[i];
        bq[i] = WS.psi[3u + i] + cq[i];
    }
    // A^-1 rhs - psi_0 = (rhs - psi_0) + (A^-1 - I) rhs.
    let ed = mul3(WK.ed, bd);
    let eq = mul3(WK.eq, bq);
    for (var i = 0u; i < 3u; i++) {
        WPRE.da[i] = cd[i] + ed[i];
        WPRE.db[i] = cq[i] + eq[i];
        WPRE.a[i] = WS.psi[i] + WPRE.da[i];
        WPRE.b[i] = WS.psi[3u + i] + WPRE.db[i];
    }
    WPRE.id = dot3(WK.rho_d[0], WK.rho_d[1], WK.rho_d[2], bd);
    WPRE.iq = dot3(WK.rho_q[0], WK.rho_q[1], WK.rho_q[2], bq);
    WPRE.on = false;
    if (WIND_FAULT != 0u && WK.fault != 0.0) { wind_fault_pre(delta0); }
}

// The source voltage in the rotor's frame at the supply angle's (sin, cos) sc, h times it
// with hv (`source`).
fn wind_source(sc: vec2<real>, hv: bool) -> vec2<real> {
    var vr = WK.vr;
    var vi = WK.vi;
    if (hv) {
        vr = WK.hvr;
        vi = WK.hvi;
    }
    return vec2<real>(vr * sc.y - vi * sc.x, vr * sc.x + vi * sc.y);
}

// The stator's fluxes and currents at the step's end for the motor speed w1 (`stator`).
fn wind_stator(w1: real, sc: vec2<real>) -> WindStator {
    var o: WindStator;
    let cw = WK.h * W.pole_pairs * w1 * WK.closed;
    let hv = wind_source(sc, true);
    let al = WK.ad_inv[0];
    let be = WK.aq_inv[0];
    let a0 = WPRE.a[0] + hv.x * al;
    let b0 = WPRE.b[0] + hv.y * be;
    let inv_det = 1.0 / (1.0 + cw * cw * al * be);
    o.pd = (a0 + cw * al * b0) * inv_det;
    o.pq = (b0 - cw * be * a0) * inv_det;
    o.id = WPRE.id + WK.rho_d[0] * (hv.x + cw * o.pq);
    o.iq = WPRE.iq + WK.rho_q[0] * (hv.y - cw * o.pd);
    o.cw = cw;
    o.inv_det = inv_det;
    o.hvd = hv.x;
    o.hvq = hv.y;
    return o;
}

// The air-gap torque at the fluxes that the iterate gives and its derivative in x_0 (`torque`):
// pb = phase_k b, g = gamma dt.
fn wind_torque(w1: real, sc: vec2<real>, pb: real, g: real) -> vec2<real> {
    if (WIND_FAULT != 0u && WPRE.on) { return fault_torque(sc, pb); }
    let st = wind_stator(w1, sc);
    let k_te = 1.5 * W.pole_pairs;
    let te = k_te * (st.pd * st.iq - st.pq * st.id);
    let al = WK.ad_inv[0];
    let be = WK.aq_inv[0];
    let gd = WK.rho_d[0];
    let gq = WK.rho_q[0];
    let dc = WK.h * W.pole_pairs * g * WK.closed;
    let dvd = st.hvq * pb;
    let dvq = -(st.hvd * pb);
    let u = al * dvd + dc * al * st.pq;
    let w = be * dvq - dc * be * st.pd;
    let dpd = (u + st.cw * al * w) * st.inv_det;
    let dpq = (w - st.cw * be * u) * st.inv_det;
    let did = gd * (dvd + dc * st.pq + st.cw * dpq);
    let diq = gq * (dvq - dc * st.pd - st.cw * dpd);
    let dte = k_te * (dpd * st.iq + st.pd * diq - dpq * st.id - st.pq * did);
    return vec2<real>(te, dte);
}

// A faulted stator's terminal voltage in the rotor's frame (`fault_voltage`) from the flux rates
// f0 without it, the stator currents i, the rotor's speed wr and angle th, the supply phase ts
// and the source's currents j.
fn fault_voltage(f0: array<real, 6>, i: vec2<real>, wr: real, th: vec2<real>, ts: vec2<real>,
    j: vec2<real>) -> vec2<real> {
    let s = th.x;
    let c = th.y;
    let iab = to_ab(th, i);
    let vb = WK.fb[FX_RF] * (j.y - iab.y);
    let va_fault = WK.fa[FX_RF] * (j.x - iab.x);
    let kd = WK.l_inv_d[0] * f0[0] + WK.l_inv_d[1] * f0[1] + WK.l_inv_d[2] * f0[2];
    let kq = WK.l_inv_q[0] * f0[3] + WK.l_inv_q[1] * f0[4] + WK.l_inv_q[2] * f0[5];
    let ld = WK.l_inv_d[0];
    let lq = WK.l_inv_q[0];
    let ea = source_ab(ts).x;
    let known = c * s * (ld - lq) * vb + c * kd - s * kq - wr * (c * i.y + s * i.x);
    let va_sup = (ea - WK.r_sa * iab.x - WK.l_sa * known)
        / (1.0 + WK.l_sa * (c * c * ld + s * s * lq));
    let va = WK.sup_a * va_sup + (1.0 - WK.sup_a) * va_fault;
    return vec2<real>(c * va + s * vb, c * vb - s * va);
}

// The flux rates of the fluxes psi at speed w and supply angle sc, with the field voltage v_f,
// and the observer's values there (`rates`); a faulted stator's voltage with the supply phase
// ts and the source's currents j, where `fault`.
fn wind_rates(psi: array<real, 6>, v_f: real, w: real, sc: vec2<real>, fault: bool,
    ts: vec2<real>, j: vec2<real>) -> WindRates {
    var pd: array<real, 3>;
    var pq: array<real, 3>;
    for (var i = 0u; i < 3u; i++) {
        pd[i] = psi[i];
        pq[i] = psi[3u + i];
    }
    let i_d = mul3(WK.l_inv_d, pd);
    let i_q = mul3(WK.l_inv_q, pq);
    let wr = W.pole_pairs * w;
    var vs = wind_source(sc, false);
    var r: WindRates;
    for (var i = 0u; i < 3u; i++) {
        r.f[i] = -(WK.r_d[i] * i_d[i]);
        r.f[3u + i] = -(WK.r_q[i] * i_q[i]);
    }
    if (WIND_FAULT != 0u && fault) {
        var f0 = r.f;
        f0[0] = f0[0] + wr * pq[0];
        f0[1] = f0[1] + v_f;
        f0[3] = f0[3] - wr * pd[0];
        let vf = fault_voltage(f0, vec2<real>(i_d[0], i_q[0]), wr, rotor_angle(ts, sc), ts, j);
        vs = vs + WK.fault * vf;
    }
    r.f[0] = r.f[0] + (vs.x + wr * pq[0]);
    r.f[1] = r.f[1] + v_f;
    r.f[3] = r.f[3] + (vs.y - wr * pd[0]);
    var fd: array<real, 3>;
    var fq: array<real, 3>;
    for (var i = 0u; i < 3u; i++) {
        fd[i] = r.f[i];
        fq[i] = r.f[3u + i];
    }
    let did = dot3(WK.l_inv_d[0], WK.l_inv_d[1], WK.l_inv_d[2], fd) * WK.live;
    let diq = dot3(WK.l_inv_q[0], WK.l_inv_q[1], WK.l_inv_q[2], fq) * WK.live;
    let id = i_d[0];
    let iq = i_q[0];
    let open = 1.0 - WK.live;
    let k_te = 1.5 * W.pole_pairs;
    r.o.te = k_te * (pd[0] * iq - pq[0] * id);
    r.o.te_rate = k_te * (fd[0] * iq + pd[0] * diq - fq[0] * id - pq[0] * did) * WK.live;
    let vd = vs.x - WK.r_src * id - WK.l_src * (did - wr * iq)
        + open * (dot3(W.open_d[0], W.open_d[1], W.open_d[2], fd) - wr * pq[0]);
    let vq = vs.y - WK.r_src * iq - WK.l_src * (diq + wr * id)
        + open * (dot3(W.open_q[0], W.open_q[1], W.open_q[2], fq) + wr * pd[0]);
    r.o.id = WK.i_c * id - WK.i_s * iq;
    r.o.iq = WK.i_s * id + WK.i_c * iq;
    r.o.vd = WK.v_scale * vd;
    r.o.vq = WK.v_scale * vq;
    return r;
}

// The fluxes at the step's end for the accepted motor speed w1 and supply angle sc, with their
// rates and the observer's values (`accept`).
fn wind_accept(v_f: real, w1: real, sc: vec2<real>) -> WindAccept {
    let st = wind_stator(w1, sc);
    var psi: array<real, 6>;
    var dpsi: array<real, 6>;
    // The stator rows' forcing at the step's end, on the first columns of A^-1.
    let ud = st.hvd + st.cw * st.pq;
    let uq = st.hvq - st.cw * st.pd;
    for (var i = 0u; i < 3u; i++) {
        let al = WK.ad_inv[i * 3u];
        let be = WK.aq_inv[i * 3u];
        dpsi[i] = WPRE.da[i] + ud * al;
        dpsi[3u + i] = WPRE.db[i] + uq * be;
        psi[i] = WPRE.a[i] + ud * al;
        psi[3u + i] = WPRE.b[i] + uq * be;
    }
    var j = vec2<real>(WS.j[0], WS.j[1]);
    if (WIND_FAULT != 0u && WPRE.on) {
        let fs = fault_stator(sc);
        for (var i = 0u; i < 3u; i++) {
            let al = WK.ad_inv[i * 3u];
            let be = WK.aq_inv[i * 3u];
            psi[i] = WPRE.a[i] + fs.pd * al;
            psi[3u + i] = WPRE.b[i] + fs.pq * be;
            dpsi[i] = WPRE.da[i] + fs.pd * al;
            dpsi[3u + i] = WPRE.db[i] + fs.pq * be;
        }
        let i1 = to_ab(fs.th, vec2<real>(WPRE.id + WPRE.n.x * fs.pd, WPRE.iq + WPRE.n.y * fs.pq));
        let ja = WK.fa[FX_JS] * j.x + WK.fa[FX_JT0] * WPRE.e0.x + WK.fa[FX_JT1] * WPRE.e1.x
            + WK.fa[FX_JN0] * WPRE.i0.x + WK.fa[FX_JN1] * i1.x;
        let jb = WK.fb[FX_JS] * j.y + WK.fb[FX_JT0] * WPRE.e0.y + WK.fb[FX_JT1] * WPRE.e1.y
            + WK.fb[FX_JN0] * WPRE.i0.y + WK.fb[FX_JN1] * i1.y;
        j = vec2<real>(ja, jb);
    }
    let r = wind_rates(psi, v_f, w1, sc, WPRE.on, WPRE.ts1, j);
    var o: WindAccept;
    o.dpsi = dpsi;
    o.f = r.f;
    o.o = r.o;
    o.j = j;
    return o;
}

// WS across a switching from the constants old to WK (`switch_state`): the stator fluxes that
// keep the inductor currents continuous, then every flux rate anew at speed w, supply angle sc.
fn wind_switch(old: WindConsts, w: real, sc: vec2<real>) {
    var pd: array<real, 3>;
    var pq: array<real, 3>;
    for (var i = 0u; i < 3u; i++) {
        pd[i] = WS.psi[i];
        pq[i] = WS.psi[3u + i];
    }
    if (WK.live == 0.0) {
        WS.psi[0] = dot3(W.open_d[0], W.open_d[1], W.open_d[2], pd);
        WS.psi[3] = dot3(W.open_q[0], W.open_q[1], W.open_q[2], pq);
    } else {
        // From an open stator the current is zero and nothing changes.
        let i_d = dot3(old.l_inv_d[0], old.l_inv_d[1], old.l_inv_d[2], pd) * old.live;
        let i_q = dot3(old.l_inv_q[0], old.l_inv_q[1], old.l_inv_q[2], pq) * old.live;
        WS.psi[0] = WS.psi[0] + (WK.l_src - old.l_src) * i_d;
        WS.psi[3] = WS.psi[3] + (WK.l_src - old.l_src) * i_q;
    }
    let ts = sin_cos(WS.theta_s);
    if (WIND_FAULT != 0u && WK.fault != 0.0) {
        // The source's currents are the stator's at the fault's start.
        for (var i = 0u; i < 3u; i++) {
            pd[i] = WS.psi[i];
            pq[i] = WS.psi[3u + i];
        }
        let i = vec2<real>(dot3(WK.l_inv_d[0], WK.l_inv_d[1], WK.l_inv_d[2], pd),
            dot3(WK.l_inv_q[0], WK.l_inv_q[1], WK.l_inv_q[2], pq));
        let iab = to_ab(rotor_angle(ts, sc), i);
        WS.j[0] = iab.x;
        WS.j[1] = iab.y;
    }
    WS.f = wind_rates(WS.psi, WS.v_f, w, sc, true, ts, vec2<real>(WS.j[0], WS.j[1])).f;
    wind_set_psi();
}

// The field applied `late` seconds after its instant (`field_late` in
// engine/src/solver/windings.rs): its flux corrected by what the field circuit's rate would
// have added in between; WK holds the new constants, `old` those before.
fn wind_field_late(old: WindConsts, late: real) {
    var pd: array<real, 3>;
    for (var i = 0u; i < 3u; i++) { pd[i] = WS.psi[i]; }
    let i_f = dot3(old.l_inv_d[3], old.l_inv_d[4], old.l_inv_d[5], pd);
    let df = (W.field_voltage - WS.v_f) - (WK.r_d[1] - old.r_d[1]) * i_f;
    WS.psi[1] = WS.psi[1] + late * df;
    WS.v_f = W.field_voltage;
}

// The split accumulation of the fluxes started anew from WS.psi (`WindState::set_psi`).
fn wind_set_psi() {
    WS.psi_hi = WS.psi;
    for (var j = 0u; j < 6u; j++) { WS.psi_lo[j] = 0.0; }
}

// The windings at the start (`start` in engine/src/solver/step.rs): at rest with no flux,
// the supply's angle from the d axis a_on, the stator supplied (in star with a star-delta
// starter), the field on its discharge resistor; or running on the supply. WK and WPRE for
// b = g = 0. Returns the observer's values of step 0.
fn windings_start(s: ptr<function, State>) -> WindOut {
    let a_on = wrap_phase(W.switch_on_angle);
    (*s).theta = a_on;
    WS.theta_s = a_on;
    WS.theta_s_hi = a_on;
    WS.theta_s_lo = 0.0;
    WS.mode = W.start_mode;
    WS.scale = 1.0;
    WS.jump = 0.0;
    WS.field_on = 0u;
    WS.next_switch = 0u;
    WS.v_f = 0.0;
    WS.sync_since = -1.0;
    WS.min_voltage = NEVER;
    WS.rf = 0.0;
    WS.j[0] = 0.0;
    WS.j[1] = 0.0;
    if (W.running != 0u) {
        // Running on the supply (`WindingParams::running`): the machine's fluxes, speed and
        // angle, the field on, in synchronism from t = 0; the train twisted by its steady
        // torques.
        (*s).theta = wrap_phase(W.init_delta);
        WS.psi = W.init_psi;
        WS.field_on = W.has_field;
        if (W.has_field != 0u) { WS.v_f = W.field_voltage; }
        WS.sync_since = 0.0;
        (*s).v[0] = W.init_speed;
        (*s).v_hi[0] = W.init_speed;
        for (var i = 1u; i < N_NODES; i++) {
            (*s).q[i] = W.init_q[i];
            (*s).q_hi[i] = W.init_q[i];
            if (has(i, TOPO_COUPLING)) { (*s).q_prev[slot_of(i)] = W.init_q[i]; }
        }
        (*s).d_prev = W.init_d;
    }
    wind_set_psi();
    make_wind_consts(0.0);
    let delta = (*s).theta;
    let r = wind_rates(WS.psi, WS.v_f, (*s).v[0], sin_cos(delta), false, vec2<real>(0.0, 1.0),
        vec2<real>(0.0, 0.0));
    WS.f = r.f;
    wind_pre(delta);
    return r.o;
}

// The fluxes' local error estimate of a step of dt with the trial rates f1 (`flux_error`).
fn wind_flux_error(f1: array<real, 6>, dt: real) -> real {
    var d: real = 0.0;
    for (var j = 0u; j < 6u; j++) {
        let x = (f1[j] - WS.f[j]) / dt - (WS.f[j] - WS.f_prev[j]) / WS.dt_prev;
        d = max(d, abs(x));
    }
    return d * dt * dt * dt / (dt + WS.dt_prev) * W.err_psi;
}

// The tick of the next switching (`Run::switch_tick`): the first at which it is taken, which
// a step does not pass.
fn wind_switch_tick(ticks: u32) -> u32 {
    if (WIND_SWITCHES == 0u || WS.next_switch >= W.n_switches) { return 0xffffffffu; }
    let k = u32(ceil(W.switch_t[WS.next_switch] / P.dt_min - 0.5));
    return max(k, ticks + 1u);
}

// At an accepted step's end t (`windings_after_step` in engine/src/solver/step.rs): the
// events' switchings due by then (each at the step end nearest its time), the field's
// application at its speed, and pull-in (synchronism reached and held for 5 electrical cycles
// by a salient rotor with its field applied, SPEC.md 9.1; the run goes on after it).
// Returns whether the connection or the field changed: the new constants and the state across
// the switching are then `wind_take_switch`'s, which the caller runs before the next step.
// `herm` is the step's speed interpolant: (w0, d0, d1, its length).
fn windings_after_step(s: ptr<function, State>, t: real, dt: real, herm: vec4<real>) -> bool {
    let speed = (*s).v[0];
    // How long before t the field should have been applied (`wind_field_late`).
    var late: real = 0.0;
    let old_mode = WS.mode;
    let old_scale = WS.scale;
    let old_jump = WS.jump;
    let old_field = WS.field_on;
    let old_rf = WS.rf;
    // Each switching at the step end nearest its time: the nearest tick.
    let half = 0.5 * P.dt_min;
    while (WIND_SWITCHES != 0u && WS.next_switch < W.n_switches
           && t >= W.switch_t[WS.next_switch] - half) {
        let k = WS.next_switch;
        WS.next_switch = k + 1u;
        let m = W.switch_mode[k];
        if (m == SWITCH_FIELD) {
            if (WS.field_on == 0u) { late = t - W.switch_t[k]; }
            WS.field_on = 1u;
        } else {
            WS.mode = m;
            WS.scale = W.switch_scale[k];
            WS.jump = W.switch_jump[k];
            WS.rf = W.switch_rf[k];
        }
    }
    if (W.has_field != 0u && WS.field_on == 0u && speed >= W.field_apply_speed) {
        WS.field_on = 1u;
        // At the speed's crossing inside the step, on its Hermite interpolant.
        if (herm.x < W.field_apply_speed) {
            late = (1.0 - hermite_crossing(herm.x, speed, herm.y, herm.z, W.field_apply_speed))
                * herm.w;
        }
    }
    let switched = WS.mode != old_mode || WS.scale != old_scale || WS.jump != old_jump
        || WS.field_on != old_field || WS.rf != old_rf;
    WSW_OLD_FIELD = old_field;
    WSW_LATE = late;
    // Pull-in (`Synchronism::update` in engine/src/model/machine.rs): the band's entry and
    // exit located inside the step, on the speed's Hermite interpolant.
    let excited = W.has_field == 0u || WS.field_on != 0u;
    let w_syn = W.w_supply / W.pole_pairs;
    // 5 cycles: 5 x 2 pi rounded once, as on the CPU.
    let cycles = 31.41592653589793 / W.w_supply;
    let eligible = W.salient != 0u && excited;
    if (abs(speed / w_syn - 1.0) < 1e-3) {
        if (WS.sync_since < 0.0) { WS.sync_since = band_edge(herm, speed, t, w_syn, herm.x); }
        if (eligible && t - WS.sync_since >= cycles && (*s).t_pullin < 0.0) {
            (*s).t_pullin = WS.sync_since;
        }
    } else {
        if (WS.sync_since >= 0.0) {
            let end = band_edge(herm, speed, t, w_syn, speed);
            if (eligible && end - WS.sync_since >= cycles && (*s).t_pullin < 0.0) {
                (*s).t_pullin = WS.sync_since;
            }
        }
        WS.sync_since = -1.0;
    }
    return switched;
}

// The switching that `windings_after_step` found, taken with the next step's length dt: the
// new connection's constants, the field's late application, the state across the switching.
// WK holds the constants before it.
fn wind_take_switch(s: ptr<function, State>, dt: real) {
    let k_old = WK;
    make_wind_consts(0.5 * dt);
    if (WS.field_on != 0u && WSW_OLD_FIELD == 0u) { wind_field_late(k_old, WSW_LATE); }
    wind_switch(k_old, (*s).v[0], sin_cos((*s).theta));
}

// Where the speed passed the synchronism band's edge on the side of `side` inside the step
// ending at t with speed w1 (`crossing` in engine/src/solver/newmark.rs, rising or falling).
fn band_edge(herm: vec4<real>, w1: real, t: real, w_syn: real, side: real) -> real {
    var level = w_syn * (1.0 + 1e-3);
    if (side < w_syn) { level = w_syn * (1.0 - 1e-3); }
    // A falling crossing as the rising one of the negated values (`crossing`), by a sign
    // rather than a branch: lavapipe runs both sides of a branch under a mask.
    var sg: real = 1.0;
    if (herm.x > w1) { sg = -1.0; }
    let sx = hermite_crossing(sg * herm.x, sg * w1, sg * herm.y, sg * herm.z, sg * level);
    return t - herm.w + sx * herm.w;
}

// The electrical part of the observer at a step's end (`MetricsObserver::step` on a winding
// model's StepState, from `fill_state`): |T_e|, the phase currents from the rotor's frame
// (phase a's axis at theta_s - delta from the d axis), the terminal voltage, and each event's
// window taking the step's largest element torques when the step ends inside it.
fn observe_windings(t: real, dt: real, first: bool, prev_rate: real, wo: WindOut, delta: real,
    step_t: array<real, MAX_NODES>) {
    for (var e = 0u; e < W.n_events; e++) {
        if (t >= W.event_from[e] && t <= W.event_to[e]) {
            for (var i = 1u; i < N_TRAIN; i++) {
                WS.event_t[e][i] = max(WS.event_t[e][i], step_t[i]);
            }
        }
    }
    // T_e at its turning point inside the step, on the step's Hermite interpolant.
    if (!first) {
        let tx = turning(WS.prev_te, wo.te, prev_rate * dt, wo.te_rate * dt);
        if (tx.x != 0.0) { WS.max_te = max(WS.max_te, abs(tx.z)); }
    }
    WS.max_te = max(WS.max_te, abs(wo.te));
    WS.prev_te = wo.te;
    // Phases b and c by rotating phase a's axis by -+ 2 pi/3 (`fill_state` on the CPU).
    let a = sin_cos(WS.theta_s - delta);
    let b = vec2<real>(a.x * -0.5 - a.y * SIN_THIRD, a.y * -0.5 + a.x * SIN_THIRD);
    let c = vec2<real>(a.x * -0.5 + a.y * SIN_THIRD, a.y * -0.5 - a.x * SIN_THIRD);
    WS.max_current = max(WS.max_current, abs(wo.id * a.y - wo.iq * a.x));
    WS.max_current = max(WS.max_current, abs(wo.id * b.y - wo.iq * b.x));
    WS.max_current = max(WS.max_current, abs(wo.id * c.y - wo.iq * c.x));
    let v = sqrt(wo.vd * wo.vd + wo.vq * wo.vq);
    if (v < WS.min_voltage) { WS.min_voltage = v; }
}
