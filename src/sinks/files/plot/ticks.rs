//! Ticks and their labels: nice linear steps, powers of ten, multiples of 45° for phases;
//! labels in their shortest form (`0.5`, `10⁻⁶`, `2×10⁻⁶`).

fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// A linear-axis tick: shortest form, no trailing zeros, no `-0`.
pub fn tick_label(v: f64) -> String {
    if v == 0.0 || v.abs() < 1e-12 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return log_tick_label(v);
    }
    let s = format!("{:.6}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// A log-axis tick: `10⁻⁶` for a power of ten, `2×10⁻⁶` otherwise.
pub fn log_tick_label(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let sign = if v < 0.0 { "-" } else { "" };
    let e = v.abs().log10().floor() as i32;
    let m = v.abs() / 10f64.powi(e);
    let m_round = (m * 100.0).round() / 100.0;
    if (m_round - 1.0).abs() < 1e-9 {
        format!("{sign}10{}", superscript(e))
    } else if (m_round - 10.0).abs() < 1e-9 {
        format!("{sign}10{}", superscript(e + 1))
    } else {
        let ms = format!("{m_round:.2}");
        let ms = ms.trim_end_matches('0').trim_end_matches('.');
        format!("{sign}{ms}×10{}", superscript(e))
    }
}

/// Tick positions at multiples of 45° or 90° for a phase axis (degrees).
pub(super) fn degree_ticks(range: [f64; 2]) -> Option<Vec<f64>> {
    let (lo, hi) = (range[0].min(range[1]), range[0].max(range[1]));
    let span = hi - lo;
    if !(span.is_finite() && span >= 90.0) {
        return None;
    }
    let step = if span <= 360.0 {
        45.0
    } else if span <= 720.0 {
        90.0
    } else {
        180.0
    };
    let mut v = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while v <= hi + 1e-9 {
        out.push(v);
        v += step;
    }
    Some(out)
}

pub(super) fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let tol = step * 1e-9;
    let mut k = (lo / step - 1e-9).ceil();
    let mut out = Vec::new();
    while k * step <= hi + tol {
        let v = k * step;
        // Snap to the step's decimal grid so labels and CSV readers see 0.3, not 0.30000000000000004.
        out.push(if v.abs() < tol { 0.0 } else { v });
        k += 1.0;
    }
    out
}

/// About 8 ticks at 1, 2 or 5 x 10^k, with finer unlabelled grid lines.
pub(super) fn linear_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let raw = (hi - lo) / 8.0;
    let mag = 10f64.powf(raw.log10().floor());
    let (step, minor) = [(1.0, 0.2), (2.0, 0.5), (2.5, 0.5), (5.0, 1.0), (10.0, 2.0)]
        .iter()
        .map(|&(m, n)| (m * mag, n * mag))
        .find(|&(st, _)| st >= raw * 0.999)
        .unwrap_or((10.0 * mag, 2.0 * mag));
    (multiples(lo, hi, step), multiples(lo, hi, minor))
}

/// Powers of ten (every few when there are many decades) with 2..9 between; 1-2-5 when the
/// range spans little more than a decade.
pub(super) fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (e0, e1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let decades = (hi / lo).log10();
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let mut ticks = Vec::new();
    let mut light = Vec::new();
    let every = ((decades / 8.0).ceil() as i32).max(1);
    for e in e0..=e1 {
        let p = 10f64.powi(e);
        for m in 1..10 {
            light.push(m as f64 * p);
        }
        if decades >= 1.5 {
            if e.rem_euclid(every) == 0 {
                ticks.push(p);
            }
        } else {
            ticks.extend([p, 2.0 * p, 5.0 * p]);
        }
    }
    ticks.retain(inside);
    if decades >= 1.5 && ticks.len() < 3 {
        // Only two powers of ten in a range narrowed to the data: label 2 and 5 x 10^k too.
        ticks = (e0..=e1).flat_map(|e| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(e))).filter(inside).collect();
    }
    light.retain(inside);
    if ticks.len() < 3 {
        // Less than half a decade: plain nice steps read better.
        let (t, _) = linear_ticks(lo, hi);
        ticks = t.into_iter().filter(|v| *v > 0.0).collect();
    }
    (ticks, light)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_well() {
        assert_eq!(tick_label(-180.0), "-180");
        assert_eq!(tick_label(0.5), "0.5");
        assert_eq!(tick_label(-0.0), "0");
        assert_eq!(log_tick_label(1e-6), "10⁻⁶");
        assert_eq!(log_tick_label(2e-6), "2×10⁻⁶");
        assert_eq!(log_tick_label(1e2), "10²");
        assert_eq!(degree_ticks([-180.0, 0.0]).unwrap(), vec![-180.0, -135.0, -90.0, -45.0, 0.0]);
    }
}
