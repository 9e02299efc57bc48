//! Model files in space (SPEC section 8): rigid bodies in six degrees of freedom on mounts with
//! three local axes, forces at points and moments about axes, built into a [`System`] for the
//! one HBM engine.
//!
//! Coordinates: per body its CG translation `NAME.x, .y, .z` (m) and small rotation
//! `NAME.rx, .ry, .rz` (rad) about the vehicle axes (x fore, y left, z up); a point `at_m` moves
//! `x + theta x r`, `r = at_m - cg_m`. The mass matrix is `diag(m, m, m, J)`, `J` the inertia
//! tensor about the CG. A mount's relative displacement (first endpoint minus second) is read
//! along its axes `u, v, w` (rows of `axes`); each axis is its own element:
//!
//! - an amplitude-sensitive axis (a table, or a Kelvin-Voigt polynomial in X) gets a force
//!   variable `MOUNT.AXIS.f` with the row `D f = N b . q`, and its own amplitude `X = 2 |b . q|`;
//! - an axis of constant Kelvin-Voigt law is condensed into the coordinates (`k b b^T`,
//!   `c b b^T`, a [`LinearAxis`]): it sets no amplitude, so a model with one hydraulic axis is a
//!   one-mount system for the level set. The target axis always gets a force variable (a model
//!   with no amplitude-sensitive axis: its first axis), so every model has one.
//!
//! The planar model of section 7 is the special case of bounce and pitch: a planar body's
//! `pitch` is `-ry` of its 3-D twin when its points lie along x.

use crate::model::file::{
    add_mount_row, add_to, check_forces_act, check_held, check_mount_name, check_nonnegative, coordinate_responses,
    mount_transfer, two_endpoints, Endpoint, FileMount, Inertia, Model, ModelFile, ModelFileError, TableResolver,
};
use crate::model::geometry::{Geometry, SpaceBody, SpaceMount};
use crate::model::mount::{Constraint, Transfer};
use crate::model::poly::Poly;
use crate::model::system::{matrices, LinearAxis, MountAmplitude, Response, System, Variable, VariableKind};
use crate::model::table::MountTable;

type Bad<'a> = dyn Fn(String, String) -> ModelFileError + 'a;

/// The coordinate suffixes of a 6-DOF body, in order.
pub const COORDINATES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];
/// The axis keys of a mount, in order.
pub const AXES: [&str; 3] = ["u", "v", "w"];

/// Whether a coordinate's name is a rotation's (`.pitch` of a planar body, `.rx .. .rz`).
pub fn is_rotation(name: &str) -> bool {
    [".pitch", ".rx", ".ry", ".rz"].iter().any(|s| name.ends_with(s))
}

fn vec3(v: &[f64], field: &str, what: &str, bad: &Bad) -> Result<[f64; 3], ModelFileError> {
    match v {
        [a, b, c] if v.iter().all(|x| x.is_finite()) => Ok([*a, *b, *c]),
        [_, _, _] => Err(bad(field.into(), format!("{v:?}: {what} must be finite"))),
        _ => Err(bad(field.into(), format!("{} numbers: {what} takes three, [x, y, z]", v.len()))),
    }
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn unit(v: [f64; 3], field: &str, bad: &Bad) -> Result<[f64; 3], ModelFileError> {
    let n = norm(v);
    if n == 0.0 {
        return Err(bad(field.into(), "a zero vector has no direction: give a nonzero [x, y, z]".into()));
    }
    Ok(v.map(|x| x / n))
}

/// A 3x3 tensor, checked symmetric positive definite.
fn inertia(rows: &[Vec<f64>], field: &str, body: &str, bad: &Bad) -> Result<[[f64; 3]; 3], ModelFileError> {
    if rows.len() != 3 || rows.iter().any(|r| r.len() != 3) {
        return Err(bad(field.into(), format!("the inertia tensor of `{body}` must be 3x3: [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] (kg m^2)")));
    }
    let mut j = [[0.0; 3]; 3];
    for (r, row) in rows.iter().enumerate() {
        for (c, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(bad(
                    field.into(),
                    format!("entry [{r}][{c}] = {v}: the inertia of `{body}` must be finite"),
                ));
            }
            j[r][c] = v;
        }
    }
    let scale = j.iter().flatten().fold(0.0_f64, |a, v| a.max(v.abs()));
    for (r, c) in [(0, 1), (0, 2), (1, 2)] {
        if (j[r][c] - j[c][r]).abs() > 1e-9 * scale {
            return Err(bad(
                field.into(),
                format!("entries [{r}][{c}] = {} and [{c}][{r}] = {} differ: the inertia tensor of `{body}` must be symmetric", j[r][c], j[c][r]),
            ));
        }
    }
    let m = nalgebra::Matrix3::from_fn(|r, c| j[r][c]);
    let eig = nalgebra::SymmetricEigen::new(m);
    let smallest = eig.eigenvalues.iter().copied().fold(f64::INFINITY, f64::min);
    if !(smallest > 1e-12 * scale) {
        return Err(bad(
            field.into(),
            format!(
                "principal inertias {:?} kg m^2: the inertia tensor of `{body}` must be positive definite",
                eig.eigenvalues.as_slice()
            ),
        ));
    }
    Ok(j)
}

/// The box of uniform density with `J`'s principal inertias (its sides along the vehicle axes,
/// for drawing): `I_x = m (ly^2 + lz^2) / 12` and so on.
fn box_of(mass: f64, j: &[[f64; 3]; 3]) -> [f64; 3] {
    let (ix, iy, iz) = (j[0][0], j[1][1], j[2][2]);
    let side = |a: f64, b: f64, c: f64| (6.0 * (a + b - c) / mass).max(1e-6).sqrt();
    [side(iy, iz, ix), side(ix, iz, iy), side(ix, iy, iz)]
}

struct Layout<'a> {
    bodies: Vec<SpaceBody>,
    names: Vec<String>,
    bad: &'a Bad<'a>,
}

impl Layout<'_> {
    /// The 3 x nc rows that give an endpoint's displacement; `None` for the ground.
    fn point(&self, e: &Endpoint, field: &str) -> Result<Option<[Vec<f64>; 3]>, ModelFileError> {
        let (body, at) = match e {
            Endpoint::Name(name) if name == "ground" => return Ok(None),
            Endpoint::Name(name) => (name.as_str(), None),
            Endpoint::Point(p) => {
                if p.x_m.is_some() {
                    return Err((self.bad)(
                        format!("{field}.x_m"),
                        format!(
                            "a point of the 6-DOF body `{}` is `at_m = [x, y, z]` (m, vehicle frame at rest), not x_m",
                            p.body
                        ),
                    ));
                }
                let at = p.at_m.as_ref().ok_or_else(|| {
                    (self.bad)(field.into(), format!("a point on `{}` needs its `at_m = [x, y, z]` (m)", p.body))
                })?;
                (p.body.as_str(), Some(vec3(at, &format!("{field}.at_m"), "a point", self.bad)?))
            }
        };
        let Some(b) = self.bodies.iter().find(|b| b.name == body) else {
            let names: Vec<&str> = self.bodies.iter().map(|b| b.name.as_str()).collect();
            return Err((self.bad)(
                field.into(),
                format!("unknown body `{body}` (the bodies are {}, or \"ground\")", names.join(", ")),
            ));
        };
        let r = at.map_or([0.0; 3], |p| [p[0] - b.cg_m[0], p[1] - b.cg_m[1], p[2] - b.cg_m[2]]);
        // x + theta x r = x - [r]x theta: the rotation block of row i is -( [r]x )_i.
        let skew = [[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]];
        let nc = self.names.len();
        let rows = std::array::from_fn(|i| {
            let mut row = vec![0.0; nc];
            row[b.first + i] = 1.0;
            for k in 0..3 {
                row[b.first + 3 + k] = -skew[i][k];
            }
            row
        });
        Ok(Some(rows))
    }

    /// First endpoint minus second, 3 x nc, and the first endpoint's point.
    fn relative(&self, between: &[Endpoint], prefix: &str) -> Result<([Vec<f64>; 3], [f64; 3]), ModelFileError> {
        let between = two_endpoints(between, &format!("{prefix}.between"), self.bad)?;
        let body_of = |e: &Endpoint| match e {
            Endpoint::Name(n) => n.clone(),
            Endpoint::Point(p) => p.body.clone(),
        };
        if body_of(&between[0]) == body_of(&between[1]) {
            return Err((self.bad)(
                format!("{prefix}.between"),
                format!("both ends on `{}`: connect two bodies, or a body and \"ground\"", body_of(&between[0])),
            ));
        }
        let p1 = self.point(&between[0], &format!("{prefix}.between[0]"))?;
        let p2 = self.point(&between[1], &format!("{prefix}.between[1]"))?;
        let nc = self.names.len();
        let mut d: [Vec<f64>; 3] = p1.unwrap_or_else(|| std::array::from_fn(|_| vec![0.0; nc]));
        if let Some(p2) = p2 {
            for (row, other) in d.iter_mut().zip(p2) {
                row.iter_mut().zip(other).for_each(|(a, b)| *a -= b);
            }
        }
        let at = self.point_position(&between[0]).or_else(|| self.point_position(&between[1])).unwrap_or([0.0; 3]);
        Ok((d, at))
    }

    fn point_position(&self, e: &Endpoint) -> Option<[f64; 3]> {
        match e {
            Endpoint::Name(n) => self.bodies.iter().find(|b| &b.name == n).map(|b| b.cg_m),
            Endpoint::Point(p) => p.at_m.as_ref().and_then(|a| <[f64; 3]>::try_from(a.as_slice()).ok()),
        }
    }
}

fn layout<'a>(file: &ModelFile, bad: &'a Bad<'a>) -> Result<Layout<'a>, ModelFileError> {
    let mut bodies: Vec<SpaceBody> = Vec::new();
    let mut names = Vec::new();
    for (i, b) in file.body.iter().enumerate() {
        let field = |f: &str| format!("body[{i}].{f}");
        if b.name == "ground" || b.name.is_empty() || bodies.iter().any(|x| x.name == b.name) {
            return Err(bad(
                field("name"),
                format!("`{}`: body names must be unique, not empty and not `ground`", b.name),
            ));
        }
        let Some(Inertia::Tensor(rows)) = &b.inertia_kg_m2 else {
            return Err(bad(
                field("inertia_kg_m2"),
                format!("body `{}` is planar, but this model has 6-DOF bodies (a 3x3 inertia_kg_m2): give every body its 3x3 inertia tensor about its CG", b.name),
            ));
        };
        if !(b.mass_kg.is_finite() && b.mass_kg > 0.0) {
            return Err(bad(field("mass_kg"), format!("{} kg: the mass of `{}` must be positive", b.mass_kg, b.name)));
        }
        let j = inertia(rows, &field("inertia_kg_m2"), &b.name, bad)?;
        let cg_m = match &b.cg_m {
            Some(v) => vec3(v, &field("cg_m"), "the centre of gravity", bad)?,
            None => [0.0; 3],
        };
        let size_m = match &b.size_m {
            Some(v) => {
                let s = vec3(v, &field("size_m"), "a size", bad)?;
                if s.iter().any(|&x| x <= 0.0) {
                    return Err(bad(field("size_m"), format!("{s:?}: give positive sides [lx, ly, lz] in m")));
                }
                s
            }
            None => box_of(b.mass_kg, &j),
        };
        let first = names.len();
        names.extend(COORDINATES.iter().map(|c| format!("{}.{c}", b.name)));
        bodies.push(SpaceBody { name: b.name.clone(), first, cg_m, mass_kg: b.mass_kg, inertia_kg_m2: j, size_m });
    }
    Ok(Layout { bodies, names, bad })
}

/// A mount's axes (rows), checked orthonormal and right-handed.
fn axes(given: Option<&Vec<Vec<f64>>>, prefix: &str, bad: &Bad) -> Result<[[f64; 3]; 3], ModelFileError> {
    let field = format!("{prefix}.axes");
    let Some(rows) = given else { return Ok([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]) };
    if rows.len() != 3 {
        return Err(bad(field, format!("{} rows: give the three local axes u, v, w as rows", rows.len())));
    }
    let mut a = [[0.0; 3]; 3];
    for (i, r) in rows.iter().enumerate() {
        a[i] = vec3(r, &format!("{field}[{i}]"), "an axis", bad)?;
    }
    for i in 0..3 {
        for j in 0..3 {
            let want = if i == j { 1.0 } else { 0.0 };
            if (dot(a[i], a[j]) - want).abs() > 1e-6 {
                return Err(bad(
                    field,
                    format!("rows {} and {} have dot product {:.6}: the axes must be orthonormal (unit length, at right angles)", AXES[i], AXES[j], dot(a[i], a[j])),
                ));
            }
        }
    }
    if dot(cross(a[0], a[1]), a[2]) < 0.0 {
        return Err(bad(field, "u x v = -w: the axes are left-handed; reverse one of them".into()));
    }
    Ok(a)
}

/// One mount axis as parsed: its name, selector over the coordinates, transfer and model.
struct Axis {
    name: String,
    prefix: String,
    selector: Vec<f64>,
    transfer: Transfer,
    model: Option<(crate::model::mount::QuasiLinearMount, MountTable)>,
}

impl Axis {
    fn is_amplitude_sensitive(&self) -> bool {
        self.model.is_some() || self.transfer.is_amplitude_dependent()
    }
}

/// The system of a 6-DOF model file, following axis `target` (`MOUNT.AXIS`, or a mount name
/// with one amplitude-sensitive axis; `None`: the first amplitude-sensitive axis). `tables[i]`
/// replaces the table of the `i`th element (amplitude-sensitive axis, or the target axis) where given.
pub fn build(
    file: &ModelFile,
    target: Option<&str>,
    resolve: &TableResolver,
    tables: &[Option<MountTable>],
    bad: &Bad,
) -> Result<Model, ModelFileError> {
    let layout = layout(file, bad)?;
    if !file.spring.is_empty() {
        return Err(bad(
            "spring[0]".into(),
            "a [[spring]] has no direction in space: give it as a [[mount]] with `axes` and Kelvin-Voigt laws u, v, w"
                .into(),
        ));
    }
    if file.mount.is_empty() {
        return Err(bad("mount".into(), "the model has no [[mount]]: give at least one".into()));
    }
    let mut all: Vec<Axis> = Vec::new();
    let mut placed = Vec::new();
    // `tables[i]` belongs to the `i`th element: an amplitude-sensitive axis, or the target axis.
    let mut elements_so_far = 0;
    for (i, m) in file.mount.iter().enumerate() {
        let prefix = format!("mount[{i}]");
        check_mount_name(&file.mount, i, bad)?;
        for (key, given) in [
            ("table", m.table.is_some()),
            ("order", m.order.is_some()),
            ("k_n_per_m", m.k_n_per_m.is_some()),
            ("c_n_s_per_m", m.c_n_s_per_m.is_some()),
        ] {
            if given {
                return Err(bad(
                    format!("{prefix}.{key}"),
                    format!(
                        "a mount of a 6-DOF model gives its law per local axis: `w = {{ {key} = ... }}` (and u, v)"
                    ),
                ));
            }
        }
        let a = axes(m.axes.as_ref(), &prefix, bad)?;
        let (d, at) = layout.relative(&m.between, &prefix)?;
        let mut axis_names = Vec::new();
        for (k, spec) in [&m.u, &m.v, &m.w].into_iter().enumerate() {
            let Some(spec) = spec else { continue };
            let name = format!("{}.{}", m.name, AXES[k]);
            let axis_prefix = format!("{prefix}.{}", AXES[k]);
            let given = if spec.table.is_some() { tables.get(elements_so_far).and_then(Option::as_ref) } else { None };
            let (transfer, model) = mount_transfer(spec, (&axis_prefix, &name, given), resolve, bad)?;
            let selector = (0..layout.names.len()).map(|c| (0..3).map(|r| a[k][r] * d[r][c]).sum()).collect();
            let axis = Axis { name: name.clone(), prefix: axis_prefix, selector, transfer, model };
            if axis.is_amplitude_sensitive() || target == Some(name.as_str()) {
                elements_so_far += 1;
            }
            axis_names.push(name);
            all.push(axis);
        }
        if axis_names.is_empty() {
            return Err(bad(
                prefix,
                format!("mount `{}` has no axis: give its law along u, v or w (`w = {{ k_n_per_m = ..., c_n_s_per_m = ... }}`)", m.name),
            ));
        }
        placed.push(SpaceMount { name: m.name.clone(), at_m: at, axes: a, axis_names });
    }
    let target_axis = target_axis(file, &all, target, bad)?;
    let elements: Vec<usize> =
        (0..all.len()).filter(|&i| all[i].is_amplitude_sensitive() || Some(i) == target_axis).collect();
    let elements = if elements.is_empty() { vec![0] } else { elements };
    let target_index = target_axis.map_or(0, |t| elements.iter().position(|&e| e == t).unwrap_or(0));
    assemble(file, &layout, all, &elements, target_index, placed)
}

/// Which axis a target names: `MOUNT.AXIS`, or `MOUNT` with exactly one amplitude-sensitive
/// axis; `None` without a target.
fn target_axis(
    file: &ModelFile,
    all: &[Axis],
    target: Option<&str>,
    bad: &Bad,
) -> Result<Option<usize>, ModelFileError> {
    let Some(target) = target else { return Ok(None) };
    if let Some(i) = all.iter().position(|a| a.name == target) {
        return Ok(Some(i));
    }
    let of_mount: Vec<usize> =
        (0..all.len()).filter(|&i| all[i].name.rsplit_once('.').is_some_and(|(m, _)| m == target)).collect();
    if of_mount.is_empty() {
        let names: Vec<&str> = all.iter().map(|a| a.name.as_str()).collect();
        let mounts: Vec<&str> = file.mount.iter().map(|m| m.name.as_str()).collect();
        return Err(bad(
            "mount".into(),
            format!("no mount axis `{target}` (the mounts are {}; their axes {})", mounts.join(", "), names.join(", ")),
        ));
    }
    let sensitive: Vec<usize> = of_mount.iter().copied().filter(|&i| all[i].is_amplitude_sensitive()).collect();
    match sensitive.as_slice() {
        [one] => Ok(Some(*one)),
        _ => {
            let names: Vec<&str> = of_mount.iter().map(|&i| all[i].name.as_str()).collect();
            Err(bad(
                "mount".into(),
                format!(
                    "mount `{target}` has {} amplitude-sensitive axes: name one of its axes {} (MOUNT.AXIS)",
                    sensitive.len(),
                    names.join(", ")
                ),
            ))
        }
    }
}

/// `A_k`: the bodies' masses and inertias, the constant axes condensed (returned as
/// [`LinearAxis`]), and each element's row `D f = N b . q` with its selector.
type Matrices = (Vec<Vec<Poly>>, Vec<LinearAxis>, Vec<Vec<f64>>);

fn coefficients(layout: &Layout, all: &[Axis], elements: &[usize]) -> Result<Matrices, ModelFileError> {
    let bad = layout.bad;
    let nc = layout.names.len();
    let n = nc + elements.len();
    let orders =
        elements.iter().map(|&e| all[e].transfer.num.len().max(all[e].transfer.den.len())).max().unwrap_or(0).max(3);
    let mut a = matrices(n, orders);
    for b in &layout.bodies {
        for i in 0..3 {
            a[2][(b.first + i) * n + b.first + i] = Poly::constant(b.mass_kg);
            for j in 0..3 {
                a[2][(b.first + 3 + i) * n + b.first + 3 + j] = Poly::constant(b.inertia_kg_m2[i][j]);
            }
        }
    }
    let mut linear_axes = Vec::new();
    for (i, axis) in all.iter().enumerate().filter(|(i, _)| !elements.contains(i)) {
        let k = axis.transfer.num[0].eval(0.0);
        let c = axis.transfer.num.get(1).map_or(0.0, |p| p.eval(0.0));
        check_nonnegative(k, &format!("{}.k_n_per_m", axis.prefix), bad)?;
        let b = &axis.selector;
        for r in 0..nc {
            for cc in 0..nc {
                let bb = b[r] * b[cc];
                if bb != 0.0 {
                    add_to(&mut a[0][r * n + cc], k * bb);
                    add_to(&mut a[1][r * n + cc], c * bb);
                }
            }
        }
        let mut selector = b.clone();
        selector.resize(n, 0.0);
        linear_axes.push(LinearAxis { name: all[i].name.clone(), selector, k_n_per_m: k, c_n_s_per_m: c });
    }
    let mut selectors = Vec::new();
    for (e, &i) in elements.iter().enumerate() {
        selectors.push(add_mount_row(&mut a, nc + e, &all[i].selector, &all[i].transfer));
    }
    Ok((a, linear_axes, selectors))
}

/// The coordinates as variables (`.rx .. .rz` rotations) and as responses, over `n` variables.
fn coordinates(layout: &Layout, n: usize) -> (Vec<Variable>, Vec<Response>) {
    let variables: Vec<Variable> = layout
        .names
        .iter()
        .enumerate()
        .map(|(j, name)| Variable {
            name: name.clone(),
            kind: if j % 6 >= 3 { VariableKind::Rotation } else { VariableKind::Displacement },
        })
        .collect();
    (variables, coordinate_responses(&layout.names, n))
}

fn assemble(
    file: &ModelFile,
    layout: &Layout,
    all: Vec<Axis>,
    elements: &[usize],
    target: usize,
    placed: Vec<SpaceMount>,
) -> Result<Model, ModelFileError> {
    let nc = layout.names.len();
    let n = nc + elements.len();
    let (a, linear_axes, selectors) = coefficients(layout, &all, elements)?;
    let (forcing, forcing_sin, first_force_n) = forcing(file, layout, n)?;
    let mut mounts = Vec::new();
    let (mut variables, mut responses) = coordinates(layout, n);
    let mut constraints = Vec::new();
    let mut row_mount = vec![0; n];
    let mut amplitudes = Vec::new();
    let mut all: Vec<Option<Axis>> = all.into_iter().map(Some).collect();
    for (e, &i) in elements.iter().enumerate() {
        let axis = all[i].take().expect("each axis once");
        variables.push(Variable { name: format!("{}.f", axis.name), kind: VariableKind::Force });
        responses.push(Response {
            name: axis.name.clone(),
            label: format!("X {}", axis.name),
            selector: selectors[e].clone(),
        });
        row_mount[nc + e] = e;
        let mut kelvin_voigt_constraints = Vec::new();
        if let Some((m, _)) = &axis.model {
            for c in m.constraints() {
                constraints.push(Constraint { name: format!("{}: {}", axis.name, c.name), poly: c.poly, mount: e });
            }
        } else if axis.transfer.is_amplitude_dependent() {
            for (what, p) in [("k(X)", &axis.transfer.num[0]), ("c(X)", &axis.transfer.num[1])] {
                kelvin_voigt_constraints.push((what.to_string(), p.clone()));
                constraints.push(Constraint { name: format!("{}: {what}", axis.name), poly: p.clone(), mount: e });
            }
        }
        amplitudes.push(MountAmplitude {
            name: axis.name.clone(),
            selector: selectors[e].clone(),
            data_range_pp_m: axis.model.as_ref().map(|(m, _)| m.data_range_pp_m),
        });
        mounts.push(FileMount { name: axis.name, model: axis.model, kelvin_voigt_constraints });
    }
    for axis in &linear_axes {
        responses.push(Response {
            name: axis.name.clone(),
            label: format!("X {}", axis.name),
            selector: axis.selector.clone(),
        });
    }
    let system = System {
        name: file.name.clone(),
        variables,
        coeffs: a,
        amplitude: selectors[target].clone(),
        data_range_pp_m: amplitudes[target].data_range_pp_m,
        mounts: amplitudes,
        row_mount,
        forcing,
        forcing_sin,
        responses,
        constraints,
        linear_axes,
    };
    check_held(&system, nc, &layout.names, layout.bad)?;
    let geometry = Geometry { bodies: layout.bodies.clone(), mounts: placed };
    Ok(Model { system, first_force_n, mounts, geometry: Some(geometry), warnings: Vec::new() })
}

/// `forcing`, `forcing_sin` (normalised by the first force's amplitude, or the first moment's
/// where there is no force) and that amplitude.
fn forcing(file: &ModelFile, layout: &Layout, n: usize) -> Result<(Vec<f64>, Vec<f64>, f64), ModelFileError> {
    let bad = layout.bad;
    let first = match (file.force.first(), file.moment.first()) {
        (Some(f), _) => f.amplitude_n,
        (None, Some(m)) => m.amplitude_n_m,
        (None, None) => {
            return Err(bad("force".into(), "the model has no [[force]] or [[moment]]: give at least one".into()))
        }
    };
    let mut cos = vec![0.0; n];
    let mut sin = vec![0.0; n];
    let mut scale = 0.0;
    let mut add = |weights: &[f64], amplitude: f64, phase_deg: f64, field: &str| -> Result<(), ModelFileError> {
        if !phase_deg.is_finite() {
            return Err(bad(format!("{field}.phase_deg"), format!("{phase_deg}: give a finite phase in degrees")));
        }
        let ratio = amplitude / first;
        let phase = phase_deg.to_radians();
        scale += ratio * weights.iter().map(|x| x.abs()).sum::<f64>();
        for (r, &er) in weights.iter().enumerate() {
            if er != 0.0 {
                cos[r] += ratio * phase.cos() * er;
                sin[r] -= ratio * phase.sin() * er;
            }
        }
        Ok(())
    };
    for (i, f) in file.force.iter().enumerate() {
        let field = format!("force[{i}]");
        if !(f.amplitude_n.is_finite() && f.amplitude_n > 0.0) {
            return Err(bad(
                format!("{field}.amplitude_n"),
                format!("{} N: a force amplitude must be positive (0-p)", f.amplitude_n),
            ));
        }
        let dir = f.direction.as_ref().ok_or_else(|| {
            bad(format!("{field}.direction"), "a force on a 6-DOF body needs its `direction = [x, y, z]`".into())
        })?;
        let dir =
            unit(vec3(dir, &format!("{field}.direction"), "a direction", bad)?, &format!("{field}.direction"), bad)?;
        let rows = layout
            .point(&f.on, &format!("{field}.on"))?
            .ok_or_else(|| bad(format!("{field}.on"), "a force cannot act on the ground".into()))?;
        let weights: Vec<f64> = (0..layout.names.len()).map(|c| (0..3).map(|r| dir[r] * rows[r][c]).sum()).collect();
        add(&weights, f.amplitude_n, f.phase_deg, &field)?;
    }
    for (i, m) in file.moment.iter().enumerate() {
        let field = format!("moment[{i}]");
        if !(m.amplitude_n_m.is_finite() && m.amplitude_n_m > 0.0) {
            return Err(bad(
                format!("{field}.amplitude_n_m"),
                format!("{} N m: a moment amplitude must be positive (0-p)", m.amplitude_n_m),
            ));
        }
        let axis = unit(vec3(&m.axis, &format!("{field}.axis"), "an axis", bad)?, &format!("{field}.axis"), bad)?;
        let Some(b) = layout.bodies.iter().find(|b| b.name == m.on) else {
            let names: Vec<&str> = layout.bodies.iter().map(|b| b.name.as_str()).collect();
            return Err(bad(
                format!("{field}.on"),
                format!("unknown body `{}` (the bodies are {})", m.on, names.join(", ")),
            ));
        };
        let mut weights = vec![0.0; layout.names.len()];
        weights[b.first + 3..b.first + 6].copy_from_slice(&axis);
        add(&weights, m.amplitude_n_m, m.phase_deg, &field)?;
    }
    check_forces_act(&cos, &sin, scale, bad)?;
    Ok((cos, sin, first))
}
