//! The roots the level set's searches place: along a grid edge from its nodes' values
//! ([`edge_root`], Brent's method), or of any bracketed function ([`bisect_root`],
//! [`root_with_ends`]: the Illinois variant of regula falsi).

/// Root of a continuous `g` with a sign change on `[a, b]`: the Illinois variant of regula
/// falsi (superlinear, bracketed), with a bisection step whenever it stalls.
pub fn bisect_root(g: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    root_with_ends(g, a, b, g(a), g(b))
}

/// [`bisect_root`] with the end values already known.
pub fn root_with_ends(g: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64, mut ga: f64, mut gb: f64) -> f64 {
    if !(ga.is_finite() && gb.is_finite()) || ga.signum() == gb.signum() {
        // Not a clean bracket (an infinite G at a singular node): fall back to bisection.
        ga = g(a);
        gb = g(b);
    }
    if ga == 0.0 {
        return a;
    }
    if gb == 0.0 {
        return b;
    }
    let width = (b - a).abs();
    let mut side = 0;
    for _ in 0..100 {
        let mut m = (a * gb - b * ga) / (gb - ga);
        if !(m > a.min(b) && m < a.max(b)) {
            m = 0.5 * (a + b);
        }
        let gm = g(m);
        if gm == 0.0 {
            return m;
        }
        if gm.signum() == ga.signum() {
            a = m;
            ga = gm;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        } else {
            b = m;
            gb = gm;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        }
        if (b - a).abs() <= 1e-13 * width {
            break;
        }
    }
    if ga.abs() < gb.abs() {
        a
    } else {
        b
    }
}

/// The root of `g` on the edge `[0, 1]` from its known end values `g(0) = ga`, `g(1) = gb`:
/// Brent's method where they bracket a root cleanly (inverse quadratic and secant steps inside
/// the bracket, bisection where those stall, a step of the tolerance to close it), stopped
/// once the bracket is narrower than 1e-13 of the edge, as [`root_with_ends`] is; that one
/// where they do not (an infinite `G` at a singular node: it evaluates the ends again).
pub fn edge_root(g: &dyn Fn(f64) -> f64, ga: f64, gb: f64) -> f64 {
    if !(ga.is_finite() && gb.is_finite()) || ga.signum() == gb.signum() || ga == 0.0 || gb == 0.0 {
        return root_with_ends(g, 0.0, 1.0, ga, gb);
    }
    // Brent (1973) as in Numerical Recipes' zbrent: `b` the best estimate, `c` the bracket's
    // other end, `a` the previous `b`. It returns once [b, c] is within
    // 2 tol1 = TOL + 4 eps |b| <= 1e-13 (|b| <= 1).
    const TOL: f64 = 1e-13 - 4.0 * f64::EPSILON;
    let (mut a, mut b, mut c) = (0.0, 1.0, 1.0);
    let (mut fa, mut fb, mut fc) = (ga, gb, gb);
    let (mut d, mut e) = (1.0f64, 1.0f64);
    for _ in 0..200 {
        if (fb > 0.0) == (fc > 0.0) {
            (c, fc) = (a, fa);
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            (a, b, c) = (b, c, b);
            (fa, fb, fc) = (fb, fc, fb);
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * TOL;
        let xm = 0.5 * (c - b);
        if xm.abs() <= tol1 || fb == 0.0 {
            return b;
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            // Inverse quadratic interpolation (a secant step where two of the points agree).
            let s = fb / fa;
            let (mut p, mut q) = if a == c {
                (2.0 * xm * s, 1.0 - s)
            } else {
                let (qa, r) = (fa / fc, fb / fc);
                (s * (2.0 * xm * qa * (qa - r) - (b - a) * (r - 1.0)), (qa - 1.0) * (r - 1.0) * (s - 1.0))
            };
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            // Accepted if it stays inside the bracket and shrinks faster than bisection would.
            if 2.0 * p < (3.0 * xm * q - (tol1 * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        (a, fa) = (b, fb);
        b += if d.abs() > tol1 { d } else { tol1.copysign(xm) };
        fb = g(b);
    }
    b
}
