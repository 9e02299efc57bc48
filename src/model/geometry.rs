//! Where a 6-DOF model's bodies and mounts are in space, as built from its file: what the
//! sinks draw (boxes at the CG, mounts with their axes), apart from the system the solvers see.

/// A 6-DOF body as built: where its coordinates start, its CG and inertia.
#[derive(Clone, Debug)]
pub struct SpaceBody {
    pub name: String,
    /// Index of `NAME.x` in the coordinates (`.y` .. `.rz` follow).
    pub first: usize,
    pub cg_m: [f64; 3],
    pub mass_kg: f64,
    pub inertia_kg_m2: [[f64; 3]; 3],
    /// The box that draws it (given, or the box of uniform density with its principal inertia).
    pub size_m: [f64; 3],
}

/// A mount of a 6-DOF model as placed: its endpoints and axes, for drawing.
#[derive(Clone, Debug)]
pub struct SpaceMount {
    pub name: String,
    /// The first endpoint's point (vehicle frame at rest).
    pub at_m: [f64; 3],
    /// Rows: the local axes u, v, w.
    pub axes: [[f64; 3]; 3],
    /// The axes given (`MOUNT.u` ..), in order.
    pub axis_names: Vec<String>,
}

/// What a 6-DOF model has beyond its [`System`]: the bodies and mounts in space.
#[derive(Clone, Debug, Default)]
pub struct Geometry {
    pub bodies: Vec<SpaceBody>,
    pub mounts: Vec<SpaceMount>,
}
