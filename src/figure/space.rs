//! A 6-DOF model in space as plain data for the sinks: its bodies as boxes, its mounts with
//! their axes, the ground, and the operating deflection shape (ODS) of the connected branch at
//! every frequency — each body's complex translation and rotation, each mount's amplitude over
//! its largest — with the magnification the drawing uses, and the decoupling table.

use crate::analysis::decoupling::DecouplingTable;
use crate::model::geometry::Geometry;
use crate::model::space::COORDINATES;
use crate::model::system::System;
use crate::solve::continuation::Sweep;
use serde::Serialize;

/// A body: its box at rest.
#[derive(Clone, Debug, Serialize)]
pub struct BodyBox {
    pub name: String,
    pub cg_m: [f64; 3],
    pub half_size_m: [f64; 3],
}

/// A mount: where it sits, its axes, and the selectors of its axes (by name).
#[derive(Clone, Debug, Serialize)]
pub struct MountMark {
    pub name: String,
    pub at_m: [f64; 3],
    pub axes: [[f64; 3]; 3],
    pub axis_names: Vec<String>,
    /// Index of the body whose point it is, and the point relative to that body's CG.
    pub body: Option<(usize, [f64; 3])>,
}

/// The ODS at one frequency: per body `[x, y, z, rx, ry, rz]` as `(cos, sin)` parts of
/// `q(t) = c cos wt + s sin wt` (m, rad), and per mount its largest axis amplitude over that
/// axis's largest on the branch (0..1).
#[derive(Clone, Debug, Serialize)]
pub struct OdsFrame {
    pub freq_hz: f64,
    pub bodies: Vec<[[f64; 2]; 6]>,
    pub mount_ratio: Vec<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SpaceFigure {
    pub title: String,
    pub bodies: Vec<BodyBox>,
    pub mounts: Vec<MountMark>,
    /// The ground plane's height (below every mount), m.
    pub ground_z_m: f64,
    pub frames: Vec<OdsFrame>,
    /// Displacements are drawn this many times their size.
    pub magnification: f64,
    /// The frame at the target axis's largest amplitude (the cycle animation's frequency).
    pub peak_frame: usize,
    pub decoupling: Option<DecouplingTable>,
}

/// Where a point of a body goes at phase `phase` (rad) of frame `f`, magnified.
pub fn displaced(fig: &SpaceFigure, f: &OdsFrame, body: usize, r: [f64; 3], phase: f64) -> [f64; 3] {
    let q: Vec<f64> =
        f.bodies[body].iter().map(|[c, s]| fig.magnification * (c * phase.cos() + s * phase.sin())).collect();
    let cg = fig.bodies[body].cg_m;
    let (t, th) = ([q[0], q[1], q[2]], [q[3], q[4], q[5]]);
    let rot = [th[1] * r[2] - th[2] * r[1], th[2] * r[0] - th[0] * r[2], th[0] * r[1] - th[1] * r[0]];
    [cg[0] + r[0] + t[0] + rot[0], cg[1] + r[1] + t[1] + rot[1], cg[2] + r[2] + t[2] + rot[2]]
}

impl SpaceFigure {
    /// The figure of `geometry` with the ODS of `sweep` (solved on `system` at `force` N).
    pub fn new(
        title: &str,
        geometry: &Geometry,
        system: &System,
        sweep: &Sweep,
        decoupling: Option<DecouplingTable>,
    ) -> SpaceFigure {
        let bodies: Vec<BodyBox> = geometry
            .bodies
            .iter()
            .map(|b| BodyBox { name: b.name.clone(), cg_m: b.cg_m, half_size_m: b.size_m.map(|s| s / 2.0) })
            .collect();
        let index = |name: &str| system.variables.iter().position(|v| v.name == name);
        let coordinate_index: Vec<[Option<usize>; 6]> = geometry
            .bodies
            .iter()
            .map(|b| std::array::from_fn(|k| index(&format!("{}.{}", b.name, COORDINATES[k]))))
            .collect();
        let mounts = mount_marks(geometry);
        let selector_of = |name: &str| -> Option<&Vec<f64>> {
            system
                .mounts
                .iter()
                .find(|m| m.name == name)
                .map(|m| &m.selector)
                .or_else(|| system.linear_axes.iter().find(|a| a.name == name).map(|a| &a.selector))
        };
        let amplitude = |xi: &nalgebra::DVector<f64>, sel: &[f64]| {
            let (mut s, mut c) = (0.0, 0.0);
            for (j, &b) in sel.iter().enumerate() {
                s += b * xi[3 * j + 1];
                c += b * xi[3 * j + 2];
            }
            2.0 * s.hypot(c)
        };
        let axes: Vec<Vec<&Vec<f64>>> =
            mounts.iter().map(|m| m.axis_names.iter().filter_map(|a| selector_of(a)).collect()).collect();
        let largest: Vec<Vec<f64>> = axes
            .iter()
            .map(|sels| {
                sels.iter().map(|sel| sweep.points.iter().map(|p| amplitude(&p.xi, sel)).fold(0.0, f64::max)).collect()
            })
            .collect();
        let frames: Vec<OdsFrame> = sweep
            .points
            .iter()
            .map(|p| OdsFrame {
                freq_hz: p.freq_hz(),
                bodies: coordinate_index
                    .iter()
                    .map(|ix| std::array::from_fn(|k| ix[k].map_or([0.0; 2], |j| [p.xi[3 * j + 2], p.xi[3 * j + 1]])))
                    .collect(),
                mount_ratio: axes
                    .iter()
                    .zip(&largest)
                    .map(|(sels, big)| {
                        sels.iter()
                            .zip(big)
                            .map(|(sel, b)| if *b > 0.0 { amplitude(&p.xi, sel) / b } else { 0.0 })
                            .fold(0.0, f64::max)
                    })
                    .collect(),
            })
            .collect();
        let peak_frame =
            sweep.points.iter().enumerate().max_by(|a, b| a.1.x_pp_m.total_cmp(&b.1.x_pp_m)).map_or(0, |(i, _)| i);
        let magnification = magnification(&bodies, &frames);
        let lowest = mounts
            .iter()
            .map(|m| m.at_m[2])
            .chain(bodies.iter().map(|b| b.cg_m[2] - b.half_size_m[2]))
            .fold(f64::INFINITY, f64::min);
        SpaceFigure {
            title: title.to_string(),
            bodies,
            mounts,
            ground_z_m: lowest - 0.1,
            frames,
            magnification,
            peak_frame,
            decoupling,
        }
    }
}

/// Each mount with the body whose CG is nearest its point (the point it moves with).
fn mount_marks(geometry: &Geometry) -> Vec<MountMark> {
    geometry
        .mounts
        .iter()
        .map(|m| {
            // The body whose box holds the mount's point nearest (for drawing it moving).
            let body = geometry
                .bodies
                .iter()
                .enumerate()
                .min_by(|a, b| dist(a.1.cg_m, m.at_m).total_cmp(&dist(b.1.cg_m, m.at_m)))
                .map(|(i, b)| (i, [m.at_m[0] - b.cg_m[0], m.at_m[1] - b.cg_m[1], m.at_m[2] - b.cg_m[2]]));
            MountMark { name: m.name.clone(), at_m: m.at_m, axes: m.axes, axis_names: m.axis_names.clone(), body }
        })
        .collect()
}

/// The factor that draws the largest motion of any box corner as 15 % of the largest side.
fn magnification(bodies: &[BodyBox], frames: &[OdsFrame]) -> f64 {
    let biggest_side = bodies.iter().flat_map(|b| b.half_size_m).fold(0.0, f64::max) * 2.0;
    let mut largest_motion: f64 = 0.0;
    let probe = SpaceFigure {
        title: String::new(),
        bodies: bodies.to_vec(),
        mounts: Vec::new(),
        ground_z_m: 0.0,
        frames: Vec::new(),
        magnification: 1.0,
        peak_frame: 0,
        decoupling: None,
    };
    for f in frames {
        for (i, b) in bodies.iter().enumerate() {
            for corner in corners(b.half_size_m) {
                for phase in [0.0, std::f64::consts::FRAC_PI_2] {
                    let at = displaced(&probe, f, i, corner, phase);
                    let rest = [b.cg_m[0] + corner[0], b.cg_m[1] + corner[1], b.cg_m[2] + corner[2]];
                    largest_motion = largest_motion.max(dist(at, rest));
                }
            }
        }
    }
    if largest_motion > 0.0 {
        round_nice(0.15 * biggest_side / largest_motion)
    } else {
        1.0
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The eight corners of a box of half sizes `h`, about its centre.
pub fn corners(h: [f64; 3]) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(8);
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                out.push([sx * h[0], sy * h[1], sz * h[2]]);
            }
        }
    }
    out
}

/// 1, 2 or 5 times a power of ten, at most `v`.
fn round_nice(v: f64) -> f64 {
    let p = 10f64.powf(v.log10().floor());
    [5.0, 2.0, 1.0].into_iter().map(|m| m * p).find(|&c| c <= v).unwrap_or(p)
}
