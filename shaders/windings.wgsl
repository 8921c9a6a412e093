// A motor modelled by its windings, in the train's step (SPEC.md 9.1, 9.4): the same algorithm
// as engine/src/solver/windings.rs, function by function and operation by operation (read its
// docs for the flux solve, the stator's connections and the switchings), and the
// events' switchings, the field's application and the pull-in rule of
// `windings_after_step` in engine/src/solver/step.rs. Only a pipeline with WINDINGS = 1 reads
// any of it (every use in newmark_batch.wgsl is under that constant).
//
// f32 (SPEC.md 4): the fluxes are integrated as they are (they stay of the order of the rated
// flux, they are not accumulated angles); the supply's phase and its angle from the rotor's d
// axis are wrapped to [-pi, pi) every step.

@group(0) @binding(7) var<storage, read> wparams: array<Windings>;
@group(0) @binding(8) var<storage, read_write> wstates: array<WindState>;

// The sample's winding numbers and state, copied once per dispatch.
var<private> W: Windings;
var<private> WS: WindState;
// The flux solve's constants for the step and the stator's connection in use (`WindConsts`).
var<private> WK: WindConsts;
// The part of the flux solve that the step's start fixes (`Pre`).
var<private> WPRE: WindPre;

struct WindConsts {
    // L^-1 of the connection (with or without the source inductance), row-major.
    l_inv_d: array<real, 9>,
    l_inv_q: array<real, 9>,
    // A_d^-1, A_q^-1, row-major.
    ad_inv: array<real, 9>,
    aq_inv: array<real, 9>,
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
    // 1 where the stator rows are flux equations, 0 for the open stator's constraint.
    closed: real,
    // The line current from the state's (rotation cos, sin and scale) and the terminal
    // voltage's scale: a star stage's, else 1, 0, 1.
    i_c: real,
    i_s: real,
    v_scale: real,
}

struct WindPre {
    a: array<real, 3>,
    b: array<real, 3>,
    id: real,
    iq: real,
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
    psi: array<real, 6>,
    f: array<real, 6>,
    o: WindOut,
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

// One axis's A = I + h R L^-1, its stator row L^-1's row 0 when the stator is open.
fn wind_a(r: array<real, 3>, l_inv: array<real, 9>, h: real, closed: bool) -> array<real, 9> {
    var a: array<real, 9>;
    for (var k = 0u; k < 9u; k++) {
        let i = k / 3u;
        if (i == 0u && !closed) {
            a[k] = l_inv[k];
        } else {
            var id: real = 0.0;
            if (i == k % 3u) { id = 1.0; }
            a[k] = id + h * r[i] * l_inv[k];
        }
    }
    return a;
}

// WK for h = dt/2 and the connection in WS (`WindConsts::new`).
fn make_wind_consts(h: real) {
    var c: WindConsts;
    let base = WS.mode & SWITCH_BASE;
    let stage_star = (WS.mode & SWITCH_STAR_STAGE) != 0u;
    let supplied = base == SWITCH_SUPPLIED;
    let star = supplied && stage_star;
    let closed = base != SWITCH_OPEN;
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
    c.ad_inv = inv3(wind_a(r_d, c.l_inv_d, h, closed));
    c.aq_inv = inv3(wind_a(r_q, c.l_inv_q, h, closed));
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
    WK = c;
}

// WPRE of the state WS with the constants WK (`pre`).
fn wind_pre() {
    let h = WK.h;
    var bd: array<real, 3>;
    var bq: array<real, 3>;
    for (var i = 0u; i < 3u; i++) {
        bd[i] = WS.psi[i] + h * WS.f[i];
        bq[i] = WS.psi[3u + i] + h * WS.f[3u + i];
    }
    bd[0] = bd[0] * WK.closed;
    bd[1] = bd[1] + h * WS.v_f;
    bq[0] = bq[0] * WK.closed;
    WPRE.a = mul3(WK.ad_inv, bd);
    WPRE.b = mul3(WK.aq_inv, bq);
    WPRE.id = dot3(WK.rho_d[0], WK.rho_d[1], WK.rho_d[2], bd);
    WPRE.iq = dot3(WK.rho_q[0], WK.rho_q[1], WK.rho_q[2], bq);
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

// The flux rates of the fluxes psi at speed w and supply angle sc, with the field voltage v_f,
// and the observer's values there (`rates`).
fn wind_rates(psi: array<real, 6>, v_f: real, w: real, sc: vec2<real>) -> WindRates {
    var pd: array<real, 3>;
    var pq: array<real, 3>;
    for (var i = 0u; i < 3u; i++) {
        pd[i] = psi[i];
        pq[i] = psi[3u + i];
    }
    let i_d = mul3(WK.l_inv_d, pd);
    let i_q = mul3(WK.l_inv_q, pq);
    let wr = W.pole_pairs * w;
    let vs = wind_source(sc, false);
    var r: WindRates;
    for (var i = 0u; i < 3u; i++) {
        r.f[i] = -(WK.r_d[i] * i_d[i]);
        r.f[3u + i] = -(WK.r_q[i] * i_q[i]);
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
    let did = dot3(WK.l_inv_d[0], WK.l_inv_d[1], WK.l_inv_d[2], fd) * WK.closed;
    let diq = dot3(WK.l_inv_q[0], WK.l_inv_q[1], WK.l_inv_q[2], fq) * WK.closed;
    let id = i_d[0];
    let iq = i_q[0];
    let open = 1.0 - WK.closed;
    let k_te = 1.5 * W.pole_pairs;
    r.o.te = k_te * (pd[0] * iq - pq[0] * id);
    r.o.te_rate = k_te * (fd[0] * iq + pd[0] * diq - fq[0] * id - pq[0] * did) * WK.closed;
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
    for (var i = 0u; i < 3u; i++) {
        let al = WK.ad_inv[i * 3u];
        let be = WK.aq_inv[i * 3u];
        psi[i] = WPRE.a[i] + st.hvd * al + st.cw * st.pq * al;
        psi[3u + i] = WPRE.b[i] + st.hvq * be - st.cw * st.pd * be;
    }
    let r = wind_rates(psi, v_f, w1, sc);
    var o: WindAccept;
    o.psi = psi;
    o.f = r.f;
    o.o = r.o;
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
    if (WK.closed == 0.0) {
        WS.psi[0] = dot3(W.open_d[0], W.open_d[1], W.open_d[2], pd);
        WS.psi[3] = dot3(W.open_q[0], W.open_q[1], W.open_q[2], pq);
    } else {
        // From an open stator the current is zero and nothing changes.
        let i_d = dot3(old.l_inv_d[0], old.l_inv_d[1], old.l_inv_d[2], pd) * old.closed;
        let i_q = dot3(old.l_inv_q[0], old.l_inv_q[1], old.l_inv_q[2], pq) * old.closed;
        WS.psi[0] = WS.psi[0] + (WK.l_src - old.l_src) * i_d;
        WS.psi[3] = WS.psi[3] + (WK.l_src - old.l_src) * i_q;
    }
    WS.f = wind_rates(WS.psi, WS.v_f, w, sc).f;
}

// The windings at the start, at rest with no flux (`start` in engine/src/solver/step.rs): the
// supply's angle from the d axis is a_on, the stator supplied (in star with a star-delta
// starter), the field on its discharge
// resistor; WK and WPRE for b = g = 0. Returns the observer's values of step 0.
fn windings_start(s: ptr<function, State>) -> WindOut {
    let a_on = wrap_phase(W.switch_on_angle);
    (*s).theta = a_on;
    WS.theta_s = a_on;
    WS.mode = W.start_mode;
    WS.scale = 1.0;
    WS.jump = 0.0;
    WS.field_on = 0u;
    WS.next_switch = 0u;
    WS.v_f = 0.0;
    WS.sync_since = -1.0;
    WS.min_voltage = NEVER;
    make_wind_consts(0.0);
    let r = wind_rates(WS.psi, 0.0, 0.0, sin_cos(a_on));
    WS.f = r.f;
    wind_pre();
    return r.o;
}

// At an accepted step's end t (`windings_after_step` in engine/src/solver/step.rs): the
// events' switchings due by then (each at the step end nearest its time), the field's
// application at its speed, and pull-in (synchronism reached and held for 5 electrical cycles
// by a salient rotor with its field applied, SPEC.md 9.1; the run goes on after it).
fn windings_after_step(s: ptr<function, State>, t: real, dt: real) {
    let speed = (*s).v[0];
    let old_mode = WS.mode;
    let old_scale = WS.scale;
    let old_jump = WS.jump;
    let old_field = WS.field_on;
    let half = 0.5 * dt;
    while (WS.next_switch < W.n_switches && t >= W.switch_t[WS.next_switch] - half) {
        let k = WS.next_switch;
        WS.next_switch = k + 1u;
        let m = W.switch_mode[k];
        if (m == SWITCH_FIELD) {
            WS.field_on = 1u;
        } else {
            WS.mode = m;
            WS.scale = W.switch_scale[k];
            WS.jump = W.switch_jump[k];
        }
    }
    if (W.has_field != 0u && WS.field_on == 0u && speed >= W.field_apply_speed) {
        WS.field_on = 1u;
    }
    if (WS.mode != old_mode || WS.scale != old_scale || WS.jump != old_jump
        || WS.field_on != old_field) {
        if (WS.field_on != 0u && old_field == 0u) { WS.v_f = W.field_voltage; }
        let k_old = WK;
        make_wind_consts(0.5 * dt);
        wind_switch(k_old, speed, sin_cos((*s).theta));
    }
    // Pull-in (`Synchronism::update` in engine/src/model/machine.rs).
    let excited = W.has_field == 0u || WS.field_on != 0u;
    let w_syn = W.w_supply / W.pole_pairs;
    if (abs(speed / w_syn - 1.0) < 1e-3) {
        if (WS.sync_since < 0.0) { WS.sync_since = t; }
        // 5 cycles: 5 x 2 pi rounded once, as on the CPU.
        let cycles = 31.41592653589793 / W.w_supply;
        if (W.salient != 0u && excited && t - WS.sync_since >= cycles && (*s).t_pullin < 0.0) {
            (*s).t_pullin = WS.sync_since;
        }
    } else {
        WS.sync_since = -1.0;
    }
}

// The electrical part of the observer at a step's end (`MetricsObserver::step` on a winding
// model's StepState, from `fill_state`): |T_e|, the phase currents from the rotor's frame
// (phase a's axis at theta_s - delta from the d axis), the terminal voltage, and each event's
// window taking the step's largest element torques when the step ends inside it.
fn observe_windings(t: real, wo: WindOut, delta: real, step_t: array<real, MAX_NODES>) {
    for (var e = 0u; e < W.n_events; e++) {
        if (t >= W.event_from[e] && t <= W.event_to[e]) {
            for (var i = 1u; i < N_TRAIN; i++) {
                WS.event_t[e][i] = max(WS.event_t[e][i], step_t[i]);
            }
        }
    }
    WS.max_te = max(WS.max_te, abs(wo.te));
    let th_e = WS.theta_s - delta;
    let third = TWO_PI / 3.0;
    let a = sin_cos(th_e);
    let b = sin_cos(th_e - third);
    let c = sin_cos(th_e + third);
    WS.max_current = max(WS.max_current, abs(wo.id * a.y - wo.iq * a.x));
    WS.max_current = max(WS.max_current, abs(wo.id * b.y - wo.iq * b.x));
    WS.max_current = max(WS.max_current, abs(wo.id * c.y - wo.iq * c.x));
    let v = sqrt(wo.vd * wo.vd + wo.vq * wo.vq);
    if (v < WS.min_voltage) { WS.min_voltage = v; }
}
