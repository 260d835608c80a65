//! Checks of a model's variable table that the type system cannot make: unique names and
//! value references, a setter exactly for what a master may set, a start value for every
//! input and parameter, units from the catalog, display units of their unit.

use fmi2::{Access, Model};
use model_description::{units, Causality};

/// Panics with the first broken rule.
pub fn check<M: Model>() {
    let vars = M::variables();
    let name = M::INFO.model_name;
    for (i, v) in vars.iter().enumerate() {
        let m = &v.meta;
        for w in &vars[..i] {
            assert_ne!(
                w.meta.vr, m.vr,
                "{name}: value reference {} used twice",
                m.vr
            );
            assert_ne!(w.meta.name, m.name, "{name}: name {} used twice", m.name);
        }
        let has_setter = matches!(
            v.access,
            Access::Real(_, Some(_)) | Access::Integer(_, Some(_)) | Access::Boolean(_, Some(_))
        );
        assert_eq!(
            has_setter,
            m.is_settable(),
            "{name}: {} ({}) must have a setter exactly when a master may set it",
            m.name,
            m.causality.as_str()
        );
        if matches!(m.causality, Causality::Input | Causality::Parameter) {
            assert!(m.start.is_some(), "{name}: {} has no start value", m.name);
        }
        assert!(
            !m.description.is_empty(),
            "{name}: {} has no description",
            m.name
        );
        if let Some(u) = m.unit {
            let def = units::lookup(u)
                .unwrap_or_else(|| panic!("{name}: {}: unit {u} is not in the catalog", m.name));
            if let Some(d) = m.display_unit {
                assert!(
                    def.display.iter().any(|x| x.name == d),
                    "{name}: {}: display unit {d} is not one of {u}'s",
                    m.name
                );
            }
        } else {
            assert!(
                m.display_unit.is_none(),
                "{name}: {}: display unit without unit",
                m.name
            );
        }
        if let (Some(lo), Some(hi), Some(s)) = (m.min, m.max, m.start) {
            assert!(
                lo <= s && s <= hi,
                "{name}: {} start {s} outside [{lo}, {hi}]",
                m.name
            );
        }
    }
}
