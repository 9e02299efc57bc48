//! Building a model file into a [`crate::model::file::Model`]: a planar file (bounce and pitch,
//! [`ModelFile::build_planar`]) or one with 6-DOF bodies ([`crate::model::space::build`]),
//! told apart by its bodies' inertia (a 3x3 tensor makes a body 6-DOF).

use crate::model::file::{BodySpec, Model, ModelFile, ModelFileError, TableResolver};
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
        if self.body.iter().any(BodySpec::is_spatial) {
            return space::build(self, target, resolve, tables, &bad);
        }
        self.refuse_spatial_keys(&bad)?;
        self.build_planar(target, resolve, tables, &bad)
    }
}
