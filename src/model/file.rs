//! Model files (TOML): bodies, linear springs and dampers, amplitude-sensitive mounts and forces,
//! turned into a [`System`] for the one HBM engine (SPEC section 7).
//!
//! Parsing is pure: [`ModelFile::from_toml_str`] takes the text, and [`ModelFile::build`] takes a
//! resolver that returns a mount table's text for the path written in the file. Reading files is
//! the caller's business (`app::model_file` resolves paths against the model file's folder), so
//! that tests, the compiled-in models and users' files all go through the same code.
//!
//! Coordinates: each body's translation `z` (m), named by the body, and with `inertia_kg_m2` its
//! pitch (rad, small angles), named `body.pitch`; a point `x_m` along a body moves
//! `z + x_m * pitch`. Every mount adds one internal force variable `mount.f` with the row
//! `D_i(X_i) f_i = N_i(X_i) b_i . q`, and `X_i = 2 |b_i . q|` sets that row's coefficients.

use crate::model::mount::{Constraint, QuasiLinearMount, Transfer};
use crate::model::poly::Poly;
use crate::model::system::{matrices, MountAmplitude, Response, System, Variable, VariableKind};
use crate::model::table::MountTable;
use serde::Deserialize;

/// A model file as a person writes it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    pub name: String,
    pub body: Vec<BodySpec>,
    #[serde(default)]
    pub spring: Vec<SpringSpec>,
    #[serde(default)]
    pub mount: Vec<MountSpec>,
    #[serde(default)]
    pub force: Vec<ForceSpec>,
    /// Moments about an axis (6-DOF bodies only).
    #[serde(default)]
    pub moment: Vec<MomentSpec>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    pub name: String,
    pub mass_kg: f64,
    /// A number: the pitch inertia about the body's reference point, which adds the coordinate
    /// `name.pitch`. A 3x3 tensor about the CG (vehicle frame): the body moves in six degrees
    /// of freedom (`name.x .. name.rz`, see [`crate::model::space`]).
    pub inertia_kg_m2: Option<Inertia>,
    /// 6-DOF bodies: the centre of gravity in the vehicle frame at rest, m (default the origin).
    pub cg_m: Option<Vec<f64>>,
    /// 6-DOF bodies: the size of the box that draws the body, m (default: from the inertia).
    pub size_m: Option<Vec<f64>>,
}

/// A body's inertia: a pitch inertia, or the tensor of a 6-DOF body.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum Inertia {
    Pitch(f64),
    Tensor(Vec<Vec<f64>>),
}

impl BodySpec {
    /// The pitch inertia of a planar body.
    pub fn pitch_inertia(&self) -> Option<f64> {
        match self.inertia_kg_m2 {
            Some(Inertia::Pitch(j)) => Some(j),
            _ => None,
        }
    }

    /// Whether the body moves in six degrees of freedom (its inertia is a tensor).
    pub fn is_spatial(&self) -> bool {
        matches!(self.inertia_kg_m2, Some(Inertia::Tensor(_)))
    }
}

/// A body's translation (its name), `"ground"`, or a point along a body.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum Endpoint {
    Name(String),
    Point(PointSpec),
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    pub body: String,
    /// Planar bodies: the position along the body, m.
    pub x_m: Option<f64>,
    /// 6-DOF bodies: the point in the vehicle frame at rest, m.
    pub at_m: Option<Vec<f64>>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringSpec {
    /// Two endpoints (first minus second); read as a list so that a third is an error that
    /// names the field rather than silently dropped.
    pub between: Vec<Endpoint>,
    #[serde(default)]
    pub k_n_per_m: f64,
    #[serde(default)]
    pub c_n_s_per_m: f64,
}

/// A mount: a parameter table (`table`, `order`) or a Kelvin-Voigt element (`k_n_per_m`,
/// `c_n_s_per_m`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountSpec {
    pub name: String,
    /// Two endpoints, as a spring's.
    pub between: Vec<Endpoint>,
    pub table: Option<String>,
    pub order: Option<usize>,
    pub k_n_per_m: Option<KelvinVoigtValue>,
    pub c_n_s_per_m: Option<KelvinVoigtValue>,
    /// 6-DOF models: the local axes u, v, w as rows (orthonormal, right-handed).
    pub axes: Option<Vec<Vec<f64>>>,
    /// 6-DOF models: the law along each local axis (an axis left out carries no force).
    pub u: Option<AxisSpec>,
    pub v: Option<AxisSpec>,
    pub w: Option<AxisSpec>,
}

/// One axis of a 6-DOF model's mount: a table (`table`, `order`) or Kelvin-Voigt
/// (`k_n_per_m`, `c_n_s_per_m`), in this axis's own amplitude `X`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    pub table: Option<String>,
    pub order: Option<usize>,
    pub k_n_per_m: Option<KelvinVoigtValue>,
    pub c_n_s_per_m: Option<KelvinVoigtValue>,
}

impl MountSpec {
    /// The planar mount's law, as an axis's.
    fn law(&self) -> AxisSpec {
        AxisSpec {
            table: self.table.clone(),
            order: self.order,
            k_n_per_m: self.k_n_per_m.clone(),
            c_n_s_per_m: self.c_n_s_per_m.clone(),
        }
    }
}

/// A Kelvin-Voigt mount's stiffness or damping: a constant, or a polynomial in the mount's own
/// amplitude `[a0, a1, ...]`, X in mm p-p as in the tables (`k(X) = a0 + a1 X + ...`).
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum KelvinVoigtValue {
    Constant(f64),
    Polynomial(Vec<f64>),
}

impl KelvinVoigtValue {
    /// The polynomial in X (m p-p), SI coefficients.
    pub(crate) fn poly(&self) -> Poly {
        match self {
            KelvinVoigtValue::Constant(v) => Poly::constant(*v),
            KelvinVoigtValue::Polynomial(a) => {
                Poly::new(a.iter().enumerate().map(|(i, c)| c * 1e3f64.powi(i as i32)).collect())
            }
        }
    }

    fn values(&self) -> Vec<f64> {
        match self {
            KelvinVoigtValue::Constant(v) => vec![*v],
            KelvinVoigtValue::Polynomial(a) => a.clone(),
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSpec {
    pub on: Endpoint,
    /// 6-DOF models: the force's direction (normalised by the program).
    pub direction: Option<Vec<f64>>,
    /// 0-p, the force is `F cos(wt + phase)`.
    pub amplitude_n: f64,
    #[serde(default)]
    pub phase_deg: f64,
}

/// A moment `M cos(wt + phase)` about `axis` on a 6-DOF body.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MomentSpec {
    pub on: String,
    pub axis: Vec<f64>,
    pub amplitude_n_m: f64,
    #[serde(default)]
    pub phase_deg: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: field `{field}`: {message}")]
    Invalid { path: String, field: String, message: String },
}

/// A built model: the system, with its force normalised by the first force's amplitude (so that
/// `HbmProblem`'s force is that amplitude in N), and the mounts' models.
#[derive(Clone, Debug)]
pub struct Model {
    pub system: System,
    /// The first `[[force]]`'s amplitude, N 0-p: the force scale is `F / first_force_n`.
    pub first_force_n: f64,
    /// Per mount, in file order (6-DOF models: per amplitude-sensitive axis, `MOUNT.AXIS`).
    pub mounts: Vec<FileMount>,
    /// 6-DOF models: the bodies and mounts in space, for drawing.
    pub geometry: Option<crate::model::geometry::Geometry>,
    /// Values that are legal but probably not what was meant (a point 350 m from its body).
    pub warnings: Vec<String>,
}

/// One mount of a model file: its name, and for a table mount its model and table.
#[derive(Clone, Debug)]
pub struct FileMount {
    pub name: String,
    /// `None` for a Kelvin-Voigt mount.
    pub model: Option<(QuasiLinearMount, MountTable)>,
    /// A Kelvin-Voigt mount's amplitude-dependent `k(X)` and `c(X)`, which must stay positive
    /// (non-negative for `c`) where the branch goes: the constraints a table mount's fits give.
    pub kelvin_voigt_constraints: Vec<(String, Poly)>,
}

/// A mount table's text and the name to show in messages, for the path written in the file.
pub type TableResolver<'r> = dyn Fn(&str) -> Result<(String, String), String> + 'r;

/// The assembled pieces of a system, before names and constraints are attached.
struct Parts {
    coeffs: Vec<Vec<Poly>>,
    /// Per mount, `b_i` over all variables.
    selectors: Vec<Vec<f64>>,
    forcing: Vec<f64>,
    forcing_sin: Vec<f64>,
    target: usize,
}

/// Where a coordinate or point sits in the coordinate vector.
struct Layout {
    names: Vec<String>,
    /// Per body: index of `z` and of `pitch`.
    bodies: Vec<(String, usize, Option<usize>)>,
}

impl ModelFile {
    /// Every table mount (or 6-DOF mount axis with a table) at polynomial order `order`.
    pub fn set_table_orders(&mut self, order: usize) {
        for m in self.mount.iter_mut() {
            if m.table.is_some() {
                m.order = Some(order);
            }
            for axis in [&mut m.u, &mut m.v, &mut m.w].into_iter().flatten() {
                if axis.table.is_some() {
                    axis.order = Some(order);
                }
            }
        }
    }

    /// Parses TOML text strictly (unknown fields are errors); `path` names it in messages.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Self, ModelFileError> {
        let file: Self =
            toml::from_str(text).map_err(|e| ModelFileError::Parse { path: path.into(), message: e.to_string() })?;
        file.check_names(path)?;
        Ok(file)
    }

    /// Every name the outputs carry (the model's, each body's and mount's) printable on one
    /// line: a name goes into CSV headers, record comments, terminal tables and the viewer's
    /// entity paths, where a newline or another control character would split or garble it
    /// (a stepped record's comment line would end inside it).
    fn check_names(&self, path: &str) -> Result<(), ModelFileError> {
        let named = std::iter::once(("name".to_string(), &self.name))
            .chain(self.body.iter().enumerate().map(|(i, b)| (format!("body[{i}].name"), &b.name)))
            .chain(self.mount.iter().enumerate().map(|(i, m)| (format!("mount[{i}].name"), &m.name)));
        for (field, name) in named {
            if let Some(c) = name.chars().find(|c| c.is_control()) {
                return Err(ModelFileError::Invalid {
                    path: path.into(),
                    field,
                    message: format!(
                        "{name:?} holds the control character {:?}: names go into CSV headers, record comments and the viewer's paths on one line; use letters, digits, spaces and punctuation",
                        c
                    ),
                });
            }
        }
        Ok(())
    }

    /// The mount tables the file names, as written (planar mounts and the axes of 6-DOF ones).
    pub fn table_paths(&self) -> Vec<&str> {
        let laws = self.mount.iter().flat_map(|m| {
            let axes = [&m.u, &m.v, &m.w].into_iter().flatten().filter_map(|a| a.table.as_deref());
            m.table.as_deref().into_iter().chain(axes)
        });
        laws.collect()
    }

    /// The planar model of SPEC section 7 (bounce, and pitch with `inertia_kg_m2 = number`).
    pub(crate) fn build_planar(
        &self,
        target: Option<&str>,
        resolve: &TableResolver,
        tables: &[Option<MountTable>],
        bad: &dyn Fn(String, String) -> ModelFileError,
    ) -> Result<Model, ModelFileError> {
        let layout = self.layout(bad)?;
        if self.mount.is_empty() {
            return Err(bad("mount".into(), "the model has no [[mount]]: give at least one".into()));
        }
        let nc = layout.names.len();
        let (transfers, mounts) = self.mount_laws(resolve, tables, bad)?;
        let n = nc + self.mount.len();
        let orders = transfers.iter().map(|t| t.num.len().max(t.den.len())).max().unwrap_or(0).max(3);
        let mut a = matrices(n, orders);
        for (b, body) in self.body.iter().zip(&layout.bodies) {
            a[2][body.1 * n + body.1] = Poly::constant(b.mass_kg);
            if let (Some(p), Some(inertia)) = (body.2, b.pitch_inertia()) {
                a[2][p * n + p] = Poly::constant(inertia);
            }
        }
        for (i, s) in self.spring.iter().enumerate() {
            let b = layout.relative(&s.between, &format!("spring[{i}].between"), bad, "a spring")?;
            check_nonnegative(s.k_n_per_m, &format!("spring[{i}].k_n_per_m"), bad)?;
            check_nonnegative(s.c_n_s_per_m, &format!("spring[{i}].c_n_s_per_m"), bad)?;
            for r in 0..nc {
                for c in 0..nc {
                    let bb = b[r] * b[c];
                    if bb != 0.0 {
                        add_to(&mut a[0][r * n + c], s.k_n_per_m * bb);
                        add_to(&mut a[1][r * n + c], s.c_n_s_per_m * bb);
                    }
                }
            }
        }
        let mut selectors = Vec::new();
        for (i, (m, t)) in self.mount.iter().zip(&transfers).enumerate() {
            let b = layout.relative(&m.between, &format!("mount[{i}].between"), bad, "a mount")?;
            selectors.push(add_mount_row(&mut a, nc + i, &b, t));
        }
        let (forcing, forcing_sin, first_force_n) = self.forcing(&layout, n, bad)?;
        let target_index = match target {
            None => 0,
            Some(name) => self.mount.iter().position(|m| m.name == name).ok_or_else(|| {
                let names: Vec<&str> = self.mount.iter().map(|m| m.name.as_str()).collect();
                bad("mount".into(), format!("no mount named `{name}` (the file has {})", names.join(", ")))
            })?,
        };
        let parts = Parts { coeffs: a, selectors, forcing, forcing_sin, target: target_index };
        let system = self.assemble(&layout, parts, &mounts);
        check_held(&system, nc, &layout.names, bad)?;
        Ok(Model { system, first_force_n, mounts, geometry: None, warnings: Vec::new() })
    }

    /// Every planar mount's transfer `K(s, X)` and what the outputs know of it, in file order
    /// (mount `i`'s table replaced by `tables[i]` where given).
    fn mount_laws(
        &self,
        resolve: &TableResolver,
        tables: &[Option<MountTable>],
        bad: &dyn Fn(String, String) -> ModelFileError,
    ) -> Result<(Vec<Transfer>, Vec<FileMount>), ModelFileError> {
        let mut transfers = Vec::new();
        let mut mounts = Vec::new();
        for (i, m) in self.mount.iter().enumerate() {
            check_mount_name(&self.mount, i, bad)?;
            let given = tables.get(i).and_then(Option::as_ref);
            let (t, model) = mount_transfer(&m.law(), (&format!("mount[{i}]"), &m.name, given), resolve, bad)?;
            let kelvin_voigt_constraints = if model.is_none() && t.is_amplitude_dependent() {
                vec![("k(X)".to_string(), t.num[0].clone()), ("c(X)".to_string(), t.num[1].clone())]
            } else {
                Vec::new()
            };
            transfers.push(t);
            mounts.push(FileMount { name: m.name.clone(), model, kelvin_voigt_constraints });
        }
        Ok((transfers, mounts))
    }

    /// The keys of 6-DOF models in a planar one: an error that says what makes a body 6-DOF.
    pub(crate) fn refuse_spatial_keys(
        &self,
        bad: &dyn Fn(String, String) -> ModelFileError,
    ) -> Result<(), ModelFileError> {
        let spatial = "belongs to 6-DOF models: give every body a 3x3 `inertia_kg_m2` (the tensor about its CG) to make the model three-dimensional";
        for (i, b) in self.body.iter().enumerate() {
            for (key, given) in [("cg_m", b.cg_m.is_some()), ("size_m", b.size_m.is_some())] {
                if given {
                    return Err(bad(format!("body[{i}].{key}"), format!("`{key}` {spatial}")));
                }
            }
        }
        for (i, m) in self.mount.iter().enumerate() {
            let keys = [("axes", m.axes.is_some()), ("u", m.u.is_some()), ("v", m.v.is_some()), ("w", m.w.is_some())];
            if let Some((key, _)) = keys.iter().find(|k| k.1) {
                return Err(bad(format!("mount[{i}].{key}"), format!("`{key}` {spatial}")));
            }
        }
        for (i, f) in self.force.iter().enumerate() {
            if f.direction.is_some() {
                return Err(bad(format!("force[{i}].direction"), format!("`direction` {spatial}")));
            }
        }
        if !self.moment.is_empty() {
            return Err(bad("moment".into(), format!("[[moment]] {spatial}")));
        }
        Ok(())
    }

    /// Coordinates and bodies, with the bodies' masses checked.
    fn layout(&self, bad: &dyn Fn(String, String) -> ModelFileError) -> Result<Layout, ModelFileError> {
        if self.body.is_empty() {
            return Err(bad("body".into(), "the model has no [[body]]: give at least one".into()));
        }
        let mut names = Vec::new();
        let mut bodies: Vec<(String, usize, Option<usize>)> = Vec::new();
        for (i, b) in self.body.iter().enumerate() {
            if b.name == "ground" || b.name.is_empty() || bodies.iter().any(|x| x.0 == b.name) {
                return Err(bad(
                    format!("body[{i}].name"),
                    format!("`{}`: body names must be unique, not empty and not `ground`", b.name),
                ));
            }
            if !(b.mass_kg.is_finite() && b.mass_kg > 0.0) {
                return Err(bad(
                    format!("body[{i}].mass_kg"),
                    format!("{} kg: the mass of `{}` must be positive", b.mass_kg, b.name),
                ));
            }
            if let Some(j) = b.pitch_inertia() {
                if !(j.is_finite() && j > 0.0) {
                    return Err(bad(
                        format!("body[{i}].inertia_kg_m2"),
                        format!("{j} kg m^2: the inertia of `{}` must be positive (or leave it out)", b.name),
                    ));
                }
            }
            let z = names.len();
            names.push(b.name.clone());
            let pitch = b.pitch_inertia().map(|_| {
                names.push(format!("{}.pitch", b.name));
                z + 1
            });
            bodies.push((b.name.clone(), z, pitch));
        }
        Ok(Layout { names, bodies })
    }

    /// `forcing`, `forcing_sin` (normalised by the first force's amplitude) and that amplitude.
    fn forcing(
        &self,
        layout: &Layout,
        n: usize,
        bad: &dyn Fn(String, String) -> ModelFileError,
    ) -> Result<(Vec<f64>, Vec<f64>, f64), ModelFileError> {
        let Some(first) = self.force.first() else {
            return Err(bad("force".into(), "the model has no [[force]]: give at least one".into()));
        };
        let mut cos = vec![0.0; n];
        let mut sin = vec![0.0; n];
        let mut scale = 0.0;
        for (i, f) in self.force.iter().enumerate() {
            if !(f.amplitude_n.is_finite() && f.amplitude_n > 0.0) {
                return Err(bad(
                    format!("force[{i}].amplitude_n"),
                    format!("{} N: a force amplitude must be positive (0-p)", f.amplitude_n),
                ));
            }
            let e = layout.point(&f.on, &format!("force[{i}].on"), bad)?;
            let e = e.ok_or_else(|| bad(format!("force[{i}].on"), "a force cannot act on the ground".into()))?;
            if !f.phase_deg.is_finite() {
                return Err(bad(
                    format!("force[{i}].phase_deg"),
                    format!("{}: give a finite phase in degrees", f.phase_deg),
                ));
            }
            let ratio = f.amplitude_n / first.amplitude_n;
            let phase = f.phase_deg.to_radians();
            scale += ratio * e.iter().map(|x| x.abs()).sum::<f64>();
            for (r, &er) in e.iter().enumerate() {
                if er != 0.0 {
                    cos[r] += ratio * phase.cos() * er;
                    let s = -ratio * phase.sin() * er;
                    if s != 0.0 {
                        sin[r] += s;
                    }
                }
            }
        }
        check_forces_act(&cos, &sin, scale, bad)?;
        Ok((cos, sin, first.amplitude_n))
    }

    /// The `System` from its assembled matrices.
    fn assemble(&self, layout: &Layout, parts: Parts, mounts: &[FileMount]) -> System {
        let Parts { coeffs, selectors, forcing, forcing_sin, target } = parts;
        let nc = layout.names.len();
        let n = nc + selectors.len();
        let mut variables: Vec<Variable> = layout
            .names
            .iter()
            .map(|name| Variable {
                name: name.clone(),
                kind: if name.ends_with(".pitch") { VariableKind::Rotation } else { VariableKind::Displacement },
            })
            .collect();
        let mut responses = coordinate_responses(&layout.names, n);
        let mut constraints = Vec::new();
        let mut row_mount = vec![0; n];
        let mut amplitudes = Vec::new();
        let several = mounts.len() > 1;
        for (i, (FileMount { name, model, kelvin_voigt_constraints }, selector)) in
            mounts.iter().zip(&selectors).enumerate()
        {
            let model = model.as_ref().map(|(m, _)| m);
            variables.push(Variable { name: format!("{name}.f"), kind: VariableKind::Force });
            responses.push(Response { name: name.clone(), label: format!("X {name}"), selector: selector.clone() });
            row_mount[nc + i] = i;
            if let Some(m) = model {
                for c in m.constraints() {
                    let label = if several { format!("{name}: {}", c.name) } else { c.name };
                    constraints.push(Constraint { name: label, poly: c.poly, mount: i });
                }
            }
            for (what, poly) in kelvin_voigt_constraints {
                let label = if several { format!("{name}: {what}") } else { what.clone() };
                constraints.push(Constraint { name: label, poly: poly.clone(), mount: i });
            }
            amplitudes.push(MountAmplitude {
                name: name.clone(),
                selector: selector.clone(),
                data_range_pp_m: model.map(|m| m.data_range_pp_m),
            });
        }
        System {
            name: self.name.clone(),
            variables,
            coeffs,
            amplitude: selectors[target].clone(),
            data_range_pp_m: amplitudes[target].data_range_pp_m,
            mounts: amplitudes,
            row_mount,
            forcing,
            forcing_sin,
            responses,
            constraints,
            linear_axes: Vec::new(),
        }
    }
}

impl Layout {
    /// The coordinate weights of an endpoint; `None` for the ground.
    fn point(
        &self,
        e: &Endpoint,
        field: &str,
        bad: &dyn Fn(String, String) -> ModelFileError,
    ) -> Result<Option<Vec<f64>>, ModelFileError> {
        let (body, x_m) = match e {
            Endpoint::Name(name) if name == "ground" => return Ok(None),
            Endpoint::Name(name) => (name.as_str(), 0.0),
            Endpoint::Point(p) => match (p.x_m, &p.at_m) {
                (Some(x), None) => (p.body.as_str(), x),
                (_, Some(_)) => {
                    return Err(bad(
                        field.into(),
                        format!("`at_m` is a point of a 6-DOF body: give `{}` a 3x3 inertia_kg_m2, or give a planar body's point as x_m", p.body),
                    ))
                }
                (None, None) => return Err(bad(field.into(), format!("a point on `{}` needs its x_m (m along the body)", p.body))),
            },
        };
        let Some(&(_, z, pitch)) = self.bodies.iter().find(|b| b.0 == body) else {
            let names: Vec<&str> = self.bodies.iter().map(|b| b.0.as_str()).collect();
            return Err(bad(
                field.into(),
                format!("unknown body `{body}` (the bodies are {}, or \"ground\")", names.join(", ")),
            ));
        };
        if !x_m.is_finite() {
            return Err(bad(field.into(), format!("x_m = {x_m}: give a finite position in m")));
        }
        let mut v = vec![0.0; self.names.len()];
        v[z] = 1.0;
        match pitch {
            Some(p) => v[p] = x_m,
            None if x_m != 0.0 => {
                return Err(bad(
                    field.into(),
                    format!("a point x_m = {x_m} m on `{body}` needs its pitch: give the body `inertia_kg_m2`"),
                ))
            }
            None => {}
        }
        Ok(Some(v))
    }

    /// First endpoint minus second; both on one body is an error.
    fn relative(
        &self,
        between: &[Endpoint],
        list: &str,
        bad: &dyn Fn(String, String) -> ModelFileError,
        what: &str,
    ) -> Result<Vec<f64>, ModelFileError> {
        let between = two_endpoints(between, list, bad)?;
        let field = |k: usize| format!("{list}[{k}]");
        let body_of = |e: &Endpoint| match e {
            Endpoint::Name(n) => n.clone(),
            Endpoint::Point(p) => p.body.clone(),
        };
        let (b1, b2) = (body_of(&between[0]), body_of(&between[1]));
        if b1 == b2 {
            return Err(bad(
                field(1),
                format!("{what} between two points of `{b1}` connects the body to itself: connect two bodies, or a body and \"ground\""),
            ));
        }
        let p1 = self.point(&between[0], &field(0), bad)?;
        let p2 = self.point(&between[1], &field(1), bad)?;
        let mut b = p1.unwrap_or_else(|| vec![0.0; self.names.len()]);
        if let Some(p2) = p2 {
            for (x, y) in b.iter_mut().zip(p2) {
                *x -= y;
            }
        }
        Ok(b)
    }
}

/// Mount `f`'s force variable: `+f` in the rows of its relative displacement `b . q` (over the
/// coordinates), and its own row `D f - N b . q = 0`; returns `b` over all variables.
pub(crate) fn add_mount_row(a: &mut [Vec<Poly>], f: usize, b: &[f64], t: &Transfer) -> Vec<f64> {
    let n = (a[0].len() as f64).sqrt().round() as usize;
    for (r, &br) in b.iter().enumerate() {
        if br != 0.0 {
            add_to(&mut a[0][r * n + f], br);
            for (k, p) in t.num.iter().enumerate() {
                a[k][f * n + r] = p.scale(-br);
            }
        }
    }
    for (k, p) in t.den.iter().enumerate() {
        a[k][f * n + f] = p.clone();
    }
    let mut selector = b.to_vec();
    selector.resize(n, 0.0);
    selector
}

/// A connection's two endpoints; `field` (`mount[0].between`) names the list in messages.
pub(crate) fn two_endpoints<'e>(
    between: &'e [Endpoint],
    field: &str,
    bad: &dyn Fn(String, String) -> ModelFileError,
) -> Result<&'e [Endpoint; 2], ModelFileError> {
    between.try_into().map_err(|_| {
        bad(
            field.into(),
            format!(
                "{} endpoints: a connection has two, `between = [first, second]` (first minus second)",
                between.len()
            ),
        )
    })
}

/// Mount `i`'s name: not empty and not that of an earlier mount (a second one would replace
/// the first in every output keyed by name).
pub(crate) fn check_mount_name(
    mounts: &[MountSpec],
    i: usize,
    bad: &dyn Fn(String, String) -> ModelFileError,
) -> Result<(), ModelFileError> {
    let name = &mounts[i].name;
    if name.is_empty() || mounts[..i].iter().any(|m| &m.name == name) {
        return Err(bad(format!("mount[{i}].name"), format!("`{name}`: mount names must be unique and not empty")));
    }
    Ok(())
}

/// Forces that cancel leave nothing to respond to (and the normalisation by the first force's
/// amplitude would pretend a 1 N excitation): `cos`, `sin` must not vanish against `scale`, the
/// sum of the magnitudes that went into them.
pub(crate) fn check_forces_act(
    cos: &[f64],
    sin: &[f64],
    scale: f64,
    bad: &dyn Fn(String, String) -> ModelFileError,
) -> Result<(), ModelFileError> {
    let largest = cos.iter().chain(sin).fold(0.0_f64, |a, v| a.max(v.abs()));
    if largest <= 1e-12 * scale {
        return Err(bad(
            "force".into(),
            "the forces cancel: their sum is zero on every coordinate (the forcing vector is zero), so nothing is excited; change an amplitude, a phase or where a force acts".into(),
        ));
    }
    Ok(())
}

/// Each coordinate `names[i]` as a response of its own (selector `e_i` over `n` variables).
pub(crate) fn coordinate_responses(names: &[String], n: usize) -> Vec<Response> {
    names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let mut selector = vec![0.0; n];
            selector[i] = 1.0;
            Response { name: name.clone(), label: name.clone(), selector }
        })
        .collect()
}

pub(crate) fn add_to(p: &mut Poly, value: f64) {
    *p = p.add(&Poly::constant(value));
}

pub(crate) fn check_nonnegative(
    v: f64,
    field: &str,
    bad: &dyn Fn(String, String) -> ModelFileError,
) -> Result<(), ModelFileError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(field.into(), format!("{v}: stiffness and damping must be finite and not negative")))
    }
}

/// A mount's (or mount axis's) transfer `K(s, X)` and its quasi-linear model (table) or `None`
/// (Kelvin-Voigt); `prefix` names it in messages (`mount[1]`, `mount[0].w`).
pub(crate) fn mount_transfer(
    m: &AxisSpec,
    (prefix, name, given): (&str, &str, Option<&MountTable>),
    resolve: &TableResolver,
    bad: &dyn Fn(String, String) -> ModelFileError,
) -> Result<(Transfer, Option<(QuasiLinearMount, MountTable)>), ModelFileError> {
    let field = |f: &str| format!("{prefix}.{f}");
    match (&m.table, m.k_n_per_m.as_ref()) {
        (Some(path), None) => {
            if m.c_n_s_per_m.is_some() {
                return Err(bad(field("c_n_s_per_m"), "a table mount takes its damping from the table".into()));
            }
            let (table, name) = match given {
                Some(t) => (t.clone(), path.clone()),
                None => {
                    let (text, name) = resolve(path)
                        .map_err(|e| bad(field("table"), format!("cannot read the mount table `{path}`: {e}")))?;
                    (MountTable::from_toml_str(&text, &name).map_err(|e| bad(field("table"), e.to_string()))?, name)
                }
            };
            let mount = QuasiLinearMount::from_table(&table, m.order.unwrap_or(3), &name)
                .map_err(|e| bad(field("order"), e.to_string()))?;
            Ok((mount.transfer(), Some((mount, table))))
        }
        (None, Some(k)) => {
            let c = m.c_n_s_per_m.clone().unwrap_or(KelvinVoigtValue::Constant(0.0));
            // At X = 0 (the constant term) both must be physical; the polynomials' other
            // amplitudes are the constraints the sweep checks.
            for (v, name) in [(k, "k_n_per_m"), (&c, "c_n_s_per_m")] {
                let values = v.values();
                if values.is_empty() || values.iter().any(|x| !x.is_finite()) {
                    return Err(bad(
                        field(name),
                        "give a number, or polynomial coefficients [a0, a1, ...] in X (mm p-p)".into(),
                    ));
                }
                check_nonnegative(values[0], &field(name), bad)?;
            }
            if m.order.is_some() {
                return Err(bad(field("order"), "`order` belongs to a table mount".into()));
            }
            let t = Transfer { num: vec![k.poly(), c.poly()], den: vec![Poly::constant(1.0)] };
            Ok((t, None))
        }
        (Some(_), Some(_)) => {
            Err(bad(field("k_n_per_m"), "give a `table` or a Kelvin-Voigt `k_n_per_m`, not both".into()))
        }
        (None, None) => Err(bad(
            field("table"),
            format!("mount `{name}` needs a `table` (and `order`) or `k_n_per_m` (and `c_n_s_per_m`)"),
        )),
    }
}

/// The static stiffness (every mount at the low end of its data) must hold every coordinate: a
/// body with no path to ground, or a pitch no connection resists, makes it singular.
pub(crate) fn check_held(
    system: &System,
    nc: usize,
    names: &[String],
    bad: &dyn Fn(String, String) -> ModelFileError,
) -> Result<(), ModelFileError> {
    let n = system.dim();
    let xs: Vec<f64> = system.mounts.iter().map(|m| m.data_range_pp_m.map_or(1e-3, |r| r.0)).collect();
    // Static mount stiffness K(0, X) = N_0 / D_0, condensed onto the coordinates.
    let mut k = nalgebra::DMatrix::<f64>::zeros(nc, nc);
    for r in 0..nc {
        for c in 0..nc {
            k[(r, c)] = system.coeffs[0][r * n + c].eval(0.0);
        }
    }
    for (i, m) in system.mounts.iter().enumerate() {
        let f = nc + i;
        let d0 = system.coeffs[0][f * n + f].eval(xs[i]);
        let ks = (0..nc).map(|j| system.coeffs[0][f * n + j].eval(xs[i])).collect::<Vec<_>>();
        // Row: d0 f = -sum ks_j q_j, so f = -(ks . q) / d0, entering rows r with weight b_r.
        for r in 0..nc {
            for (c, &kc) in ks.iter().enumerate() {
                k[(r, c)] -= m.selector[r] * kc / d0;
            }
        }
    }
    let eig = nalgebra::SymmetricEigen::new(k.clone());
    let largest = eig.eigenvalues.iter().fold(0.0_f64, |a, &v| a.max(v.abs()));
    if let Some((j, _)) = eig.eigenvalues.iter().enumerate().find(|(_, &v)| v.abs() <= 1e-9 * largest || v <= 0.0) {
        let vector = eig.eigenvectors.column(j);
        let worst = (0..nc).max_by(|&a, &b| vector[a].abs().total_cmp(&vector[b].abs())).unwrap_or(0);
        let body = names[worst].split('.').next().unwrap_or_default();
        return Err(bad(
            "body".into(),
            format!(
                "coordinate `{}` has no path to ground: nothing holds it statically (the stiffness matrix is singular); connect body `{body}` to the ground or to a held body by a spring or mount",
                names[worst]
            ),
        ));
    }
    Ok(())
}
