//! Specialisation of the kernel source to one tree [`Topology`]: the loops over the tree are
//! unrolled in the WGSL text before the driver sees it.
//!
//! The kernel is written once, as loops over the nodes (`for (var i = 1u; i < N_NODES; i++)`)
//! that naga validates as they stand. For a pipeline, every such loop whose bounds are
//! topology constants (`0u`, `1u`, [`BOUNDS`]) is replaced by one block per iteration,
//! `{ let i = 1u; BODY } { let i = 2u; BODY } ...`, recursively. The loop variable is then a
//! literal in each copy, so every array index, every `topo(i)` word and every branch on it is
//! a constant, and the per-node arrays live in registers. Left to the driver (WGSL `override`
//! bounds only), lavapipe's NIR unrolls none of the large loop bodies and indexes the arrays
//! through memory, which measured 40 times slower on the paper presets.
//!
//! A loop body that holds `break` or `continue` is left alone (unrolling it would change its
//! meaning); the kernel has none in its tree loops.

use super::layout::Topology;

/// The loop bounds that are topology constants, and their values.
pub const BOUNDS: [&str; 5] = ["N_NODES", "N_TRAIN", "N_COUPLINGS", "N_FATIGUE", "DRIVE"];

fn bound_value(name: &str, topo: &Topology) -> Option<u32> {
    match name {
        "0u" => Some(0),
        "1u" => Some(1),
        "N_NODES" => Some(topo.n_nodes),
        "N_TRAIN" => Some(topo.n_train),
        "N_COUPLINGS" => Some(topo.n_couplings),
        "N_FATIGUE" => Some(topo.n_fatigue),
        "DRIVE" => Some(topo.drive),
        _ => None,
    }
}

/// A parsed `for (var NAME = START; NAME < END; NAME++) {` header: (name, start, end, length
/// of the header up to and including the `{`).
fn parse_header(s: &str) -> Option<(&str, &str, &str, usize)> {
    let rest = s.strip_prefix("for (var ")?;
    let (name, rest) = rest.split_once(" = ")?;
    let (start, rest) = rest.split_once("; ")?;
    let rest = rest.strip_prefix(name)?.strip_prefix(" < ")?;
    let (end, rest) = rest.split_once("; ")?;
    let rest = rest.strip_prefix(name)?.strip_prefix("++) {")?;
    Some((name, start, end, s.len() - rest.len()))
}

/// Index of the `}` that closes the block whose `{` ends just before `from`.
fn closing_brace(s: &str, from: usize) -> Option<usize> {
    let mut depth = 1usize;
    for (k, ch) in s[from..].char_indices() {
        match ch {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(from + k);
                }
            }
            _ => {}
        }
    }
    None
}

/// `src` with every tree loop unrolled for `topo` (see the module docs).
pub fn unroll(src: &str, topo: &Topology) -> String {
    let mut out = String::with_capacity(src.len() * 2);
    let mut pos = 0;
    while let Some(k) = src[pos..].find("for (var ") {
        let at = pos + k;
        out.push_str(&src[pos..at]);
        let header = parse_header(&src[at..]).and_then(|(name, start, end, len)| {
            let lo = bound_value(start, topo)?;
            let hi = bound_value(end, topo)?;
            let body_start = at + len;
            let close = closing_brace(src, body_start)?;
            Some((name, lo, hi, body_start, close))
        });
        match header {
            Some((name, lo, hi, body_start, close))
                if !src[body_start..close].contains("break")
                    && !src[body_start..close].contains("continue") =>
            {
                let body = unroll(&src[body_start..close], topo);
                for v in lo..hi {
                    out.push_str(&format!("{{ let {name} = {v}u;{body}}}"));
                }
                pos = close + 1;
            }
            _ => {
                out.push_str("for (var ");
                pos = at + "for (var ".len();
            }
        }
    }
    out.push_str(&src[pos..]);
    out
}
