//! Test-only code, kept out of the FMU libraries: the model crates use it as a
//! dev-dependency. Call-sequence fuzzing of the exported C functions against an oracle of
//! the FMI 2.0 state machine, a counting allocator, checks of a variable table, the
//! rollback of a failed step, and the exported functions of a model crate as function
//! pointers.

#![allow(clippy::missing_safety_doc)]

pub mod alloc_count;
pub mod api;
pub mod fuzz;
pub mod rollback;
pub mod table;

pub use api::Api;

use model_description::VarMeta;

/// The value reference of `name` in a variable table (tests never hard-code one).
pub fn vr<M>(vars: &[fmi2::Var<M>], name: &str) -> u32 {
    vars.iter()
        .find(|v| v.meta.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .meta
        .vr
}

/// The value references of `names`, in order.
pub fn vrs<M>(vars: &[fmi2::Var<M>], names: &[&str]) -> Vec<u32> {
    names.iter().map(|n| vr(vars, n)).collect()
}

/// The metadata column of a variable table.
pub fn metas<M>(vars: &[fmi2::Var<M>]) -> Vec<VarMeta> {
    vars.iter().map(|v| v.meta).collect()
}
