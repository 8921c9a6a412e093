//! Value checks shared by every scenario key: each names the key, the value and the allowed
//! range in its error.

use crate::error::{invalid, Result};
use crate::model::Poly8;

pub(super) fn positive(key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, v, "a finite number > 0"))
    }
}

pub(super) fn non_negative(key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, v, "a finite number >= 0"))
    }
}

pub(super) fn within(
    key: &str,
    v: f64,
    lo: f64,
    hi: f64,
    lo_open: bool,
    hi_open: bool,
) -> Result<f64> {
    let ok_lo = if lo_open { v > lo } else { v >= lo };
    let ok_hi = if hi_open { v < hi } else { v <= hi };
    if v.is_finite() && ok_lo && ok_hi {
        Ok(v)
    } else {
        let l = if lo_open { "(" } else { "[" };
        let h = if hi_open { ")" } else { "]" };
        Err(invalid(key, v, &format!("{l}{lo}, {hi}{h}")))
    }
}

pub(super) fn poly(key: &str, c: &[f64]) -> Result<Poly8> {
    if let Some(bad) = c.iter().find(|x| !x.is_finite()) {
        return Err(invalid(key, bad, "finite coefficients"));
    }
    Poly8::from_descending(c).ok_or_else(|| {
        invalid(
            key,
            format!("{} coefficients", c.len()),
            "1 to 9 coefficients",
        )
    })
}

/// A rubber curve must give a positive tangent stiffness over the fit range (0 to 2 deg).
pub(super) fn check_rubber_curve(key: &str, p: &Poly8) -> Result<()> {
    for i in 0..=200 {
        let x = crate::model::coupling::FIT_RANGE_DEG * i as f64 / 200.0;
        let (_, k) = p.eval_d(x);
        if k.is_nan() || k <= 0.0 {
            return Err(invalid(
                key,
                format!("slope {k:.4} kN m/deg at {x:.2} deg"),
                "a torque curve with positive slope from 0 to 2 deg",
            ));
        }
    }
    Ok(())
}
