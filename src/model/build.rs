//! Building a model file into a [`crate::model::file::Model`]: a planar file (bounce and pitch,
//! [`ModelFile::build_planar`]) or one with 6-DOF bodies ([`crate::model::space::build`]),
//! told apart by its bodies' inertia (a 3x3 tensor makes a body 6-DOF).

use crate::model::file::{BodySpec, Endpoint, Model, ModelFile, ModelFileError, TableResolver};
use crate::model::space;
use crate::model::table::MountTable;

impl ModelFile {
    /// The system of this file, with the force on mount `target` (`None`: the first) followed.
    pub fn build(&self, path: &str, target: Option<&str>, resolve: &TableResolver) -> Result<Model, ModelFileError> {
        self.build_with_tables(path, target, resolve, &[])
    }

    /// [`build`](Self::build) with mount `i`'s table replaced by `tables[i]` where that is
    /// given (a bootstrap sample of it); the other table mounts read theirs through `resolve`.
    pub fn build_with_tables(
        &self,
        path: &str,
        target: Option<&str>,
        resolve: &TableResolver,
        tables: &[Option<MountTable>],
    ) -> Result<Model, ModelFileError> {
        let bad = |field: String, message: String| ModelFileError::Invalid { path: path.into(), field, message };
        self.check_size(&bad)?;
        let mut model = if self.body.iter().any(BodySpec::is_spatial) {
            space::build(self, target, resolve, tables, &bad)?
        } else {
            self.refuse_spatial_keys(&bad)?;
            self.build_planar(target, resolve, tables, &bad)?
        };
        model.warnings = self.far_points();
        Ok(model)
    }

    /// Points more than [`FAR_M`] from their body's reference (CG): a length in mm written as
    /// m, most likely.
    fn far_points(&self) -> Vec<String> {
        let cg = |body: &str| {
            let b = self.body.iter().find(|b| b.name == body)?;
            Some(b.cg_m.as_ref().and_then(|c| <[f64; 3]>::try_from(c.as_slice()).ok()).unwrap_or([0.0; 3]))
        };
        let mut out = Vec::new();
        let mut check = |field: String, e: &Endpoint| {
            let Endpoint::Point(p) = e else { return };
            let distance = match (p.x_m, &p.at_m, cg(&p.body)) {
                (Some(x), _, _) => x.abs(),
                (None, Some(at), Some(c)) if at.len() == 3 => {
                    ((at[0] - c[0]).powi(2) + (at[1] - c[1]).powi(2) + (at[2] - c[2]).powi(2)).sqrt()
                }
                _ => return,
            };
            if distance > FAR_M {
                out.push(format!(
                    "{field}: a point {distance} m from the reference of `{}`: positions are in m (is it in mm?)",
                    p.body
                ));
            }
        };
        for (i, m) in self.mount.iter().enumerate() {
            for (k, e) in m.between.iter().enumerate() {
                check(format!("mount[{i}].between[{k}]"), e);
            }
        }
        for (i, sp) in self.spring.iter().enumerate() {
            for (k, e) in sp.between.iter().enumerate() {
                check(format!("spring[{i}].between[{k}]"), e);
            }
        }
        for (i, f) in self.force.iter().enumerate() {
            check(format!("force[{i}].on"), &f.on);
        }
        out
    }

    /// A model the dense solvers can hold: its variables (coordinates and mount forces) at most
    /// [`MAX_VARIABLES`]; a larger one is refused with its size before anything is built.
    fn check_size(&self, bad: &dyn Fn(String, String) -> ModelFileError) -> Result<(), ModelFileError> {
        let coordinates: usize = self
            .body
            .iter()
            .map(|b| {
                if b.is_spatial() {
                    6
                } else if b.pitch_inertia().is_some() {
                    2
                } else {
                    1
                }
            })
            .sum();
        let forces: usize =
            self.mount.iter().map(|m| [&m.u, &m.v, &m.w].iter().filter(|a| a.is_some()).count().max(1)).sum();
        let n = coordinates + forces;
        let size = 3 * n;
        if n > MAX_VARIABLES {
            return Err(bad(
                "body".into(),
                format!(
                    "{} bodies and {} mounts make {n} variables ({coordinates} coordinates, {forces} mount forces): above the {MAX_VARIABLES} the dense harmonic balance solves on this machine (each step factorises a {size} x {size} matrix); split the model or condense parts of it",
                    self.body.len(),
                    self.mount.len(),
                ),
            ));
        }
        Ok(())
    }
}

/// The most variables a model may have (its continuation Jacobian is `3 n x (3 n + 1)`, dense).
pub const MAX_VARIABLES: usize = 600;

/// A point farther than this from its body's reference is warned about, m.
pub const FAR_M: f64 = 5.0;
