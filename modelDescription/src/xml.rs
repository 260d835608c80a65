//! The typed FMI 2.0 modelDescription, field order = XSD element order, written and read
//! with serde + quick-xml.

use serde::{Deserialize, Serialize, Serializer};

use crate::table::{Causality, Initial, ModelInfo, VarMeta, VarType};

/// Shortest round-trip text for a double (`{:?}` keeps the exponent form for tiny values).
fn ser_real<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => s.serialize_str(&fmt_real(*x)),
        None => s.serialize_none(),
    }
}

pub fn fmt_real(x: f64) -> String {
    // xs:double's lexical forms of the special values (Rust writes inf, -inf, NaN)
    if x.is_infinite() {
        return if x > 0.0 { "INF" } else { "-INF" }.to_owned();
    }
    if x.is_nan() {
        return "NaN".to_owned();
    }
    let t = format!("{x:?}");
    t.strip_suffix(".0").map(str::to_owned).unwrap_or(t)
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(rename = "fmiModelDescription")]
pub struct FmiModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@guid")]
    pub guid: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(rename = "@author", default, skip_serializing_if = "Option::is_none")]
    pub author: Option<String>,
    #[serde(rename = "@version", default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    #[serde(
        rename = "@generationTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_tool: Option<String>,
    #[serde(
        rename = "@variableNamingConvention",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variable_naming_convention: Option<String>,
    #[serde(
        rename = "@numberOfEventIndicators",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub number_of_event_indicators: Option<u32>,
    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<ModelExchange>,
    #[serde(rename = "CoSimulation")]
    pub co_simulation: CoSimulation,
    #[serde(
        rename = "UnitDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub unit_definitions: Option<UnitDefinitions>,
    #[serde(
        rename = "LogCategories",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub log_categories: Option<LogCategories>,
    #[serde(
        rename = "DefaultExperiment",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub default_experiment: Option<XDefaultExperiment>,
    #[serde(rename = "ModelVariables")]
    pub model_variables: ModelVariables,
    #[serde(rename = "ModelStructure", default)]
    pub model_structure: ModelStructure,
}

/// Every capability flag defaults to false when a foreign FMU leaves it out (FMI 2.0).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default)]
    pub needs_execution_tool: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize", default)]
    pub can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@canInterpolateInputs", default)]
    pub can_interpolate_inputs: bool,
    #[serde(rename = "@maxOutputDerivativeOrder", default)]
    pub max_output_derivative_order: u32,
    #[serde(rename = "@canRunAsynchronuously", default)]
    pub can_run_asynchronuously: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess", default)]
    pub can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions", default)]
    pub can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate", default)]
    pub can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate", default)]
    pub can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative", default)]
    pub provides_directional_derivative: bool,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ModelExchange {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default)]
    pub needs_execution_tool: bool,
    /// false: the FMU re-anchors its branch memories in fmi2CompletedIntegratorStep.
    #[serde(rename = "@completedIntegratorStepNotNeeded", default)]
    pub completed_integrator_step_not_needed: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess", default)]
    pub can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions", default)]
    pub can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate", default)]
    pub can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate", default)]
    pub can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative", default)]
    pub provides_directional_derivative: bool,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct UnitDefinitions {
    #[serde(rename = "Unit", default)]
    pub units: Vec<XUnit>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct XUnit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "BaseUnit", default, skip_serializing_if = "Option::is_none")]
    pub base_unit: Option<XBaseUnit>,
    #[serde(rename = "DisplayUnit", default)]
    pub display_units: Vec<XDisplayUnit>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct XBaseUnit {
    #[serde(rename = "@kg", default, skip_serializing_if = "Option::is_none")]
    pub kg: Option<i32>,
    #[serde(rename = "@m", default, skip_serializing_if = "Option::is_none")]
    pub m: Option<i32>,
    #[serde(rename = "@s", default, skip_serializing_if = "Option::is_none")]
    pub s: Option<i32>,
    #[serde(rename = "@A", default, skip_serializing_if = "Option::is_none")]
    pub a: Option<i32>,
    #[serde(rename = "@K", default, skip_serializing_if = "Option::is_none")]
    pub k: Option<i32>,
    #[serde(rename = "@mol", default, skip_serializing_if = "Option::is_none")]
    pub mol: Option<i32>,
    #[serde(rename = "@cd", default, skip_serializing_if = "Option::is_none")]
    pub cd: Option<i32>,
    #[serde(rename = "@rad", default, skip_serializing_if = "Option::is_none")]
    pub rad: Option<i32>,
    #[serde(
        rename = "@factor",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub factor: Option<f64>,
    #[serde(
        rename = "@offset",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub offset: Option<f64>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct XDisplayUnit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@factor",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub factor: Option<f64>,
    #[serde(
        rename = "@offset",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub offset: Option<f64>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct LogCategories {
    #[serde(rename = "Category", default)]
    pub categories: Vec<XCategory>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct XCategory {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct XDefaultExperiment {
    #[serde(
        rename = "@startTime",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub start_time: Option<f64>,
    #[serde(
        rename = "@stopTime",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub stop_time: Option<f64>,
    #[serde(
        rename = "@stepSize",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub step_size: Option<f64>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    pub variables: Vec<ScalarVariable>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(
        rename = "@causality",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub causality: Option<String>,
    #[serde(
        rename = "@variability",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variability: Option<String>,
    #[serde(rename = "@initial", default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<String>,
    #[serde(rename = "Real", default, skip_serializing_if = "Option::is_none")]
    pub real: Option<XReal>,
    #[serde(rename = "Integer", default, skip_serializing_if = "Option::is_none")]
    pub integer: Option<XInteger>,
    #[serde(rename = "Boolean", default, skip_serializing_if = "Option::is_none")]
    pub boolean: Option<XBoolean>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct XReal {
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(
        rename = "@displayUnit",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub display_unit: Option<String>,
    #[serde(
        rename = "@min",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub min: Option<f64>,
    #[serde(
        rename = "@max",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub max: Option<f64>,
    #[serde(
        rename = "@nominal",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub nominal: Option<f64>,
    #[serde(
        rename = "@start",
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser_real"
    )]
    pub start: Option<f64>,
    /// The 1-based index of the state this variable is the derivative of.
    #[serde(
        rename = "@derivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivative: Option<u32>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct XInteger {
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct XBoolean {
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<bool>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ModelStructure {
    #[serde(rename = "Outputs", default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Unknowns>,
    #[serde(
        rename = "Derivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivatives: Option<Unknowns>,
    #[serde(
        rename = "InitialUnknowns",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub initial_unknowns: Option<Unknowns>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Unknowns {
    #[serde(rename = "Unknown", default)]
    pub unknowns: Vec<Unknown>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Unknown {
    #[serde(rename = "@index")]
    pub index: u32,
    #[serde(
        rename = "@dependencies",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies: Option<String>,
}

/// How a model's outputs relate to its knowns, for ModelStructure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Structure {
    /// Do outputs change when an input is set, without a doStep? (false for both our FMUs)
    pub direct_feedthrough: bool,
    /// Do the initial values of outputs depend on the inputs at initialization?
    pub initial_outputs_depend_on_inputs: bool,
}

/// What Model Exchange adds to a model's description.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeDescription {
    /// (value reference of the state, value reference of its derivative), in state order.
    pub states: Vec<(u32, u32)>,
    pub event_indicators: u32,
    pub directional: bool,
    /// The knowns (states, inputs; value references) each derivative and Real output
    /// depends on, where the model has computed them; an unknown not listed depends on
    /// every known.
    pub dependencies: Vec<(u32, Vec<u32>)>,
}

fn join(idx: &[u32]) -> String {
    idx.iter().map(u32::to_string).collect::<Vec<_>>().join(" ")
}

/// Build the modelDescription of a model from its info and its variable table.
pub fn build(
    info: &ModelInfo,
    vars: &[VarMeta],
    structure: Structure,
    me: Option<&MeDescription>,
    guid: &str,
) -> FmiModelDescription {
    let pos = |vr: u32| -> u32 {
        vars.iter()
            .position(|v| v.vr == vr)
            .unwrap_or_else(|| panic!("{}: no variable with vr {vr}", info.model_name))
            as u32
            + 1
    };
    let used = crate::units::used(vars.iter().filter_map(|v| v.unit))
        .unwrap_or_else(|e| panic!("{}: {e}", info.model_name));
    let units = used
        .iter()
        .map(|u| {
            let nz = |e: i32| (e != 0).then_some(e);
            XUnit {
                name: u.name.to_owned(),
                base_unit: Some(XBaseUnit {
                    kg: nz(u.base.kg),
                    m: nz(u.base.m),
                    s: nz(u.base.s),
                    a: nz(u.base.a),
                    k: nz(u.base.k),
                    rad: nz(u.base.rad),
                    mol: None,
                    cd: None,
                    factor: (u.base.factor != 1.0).then_some(u.base.factor),
                    offset: (u.base.offset != 0.0).then_some(u.base.offset),
                }),
                display_units: u
                    .display
                    .iter()
                    .map(|d| XDisplayUnit {
                        name: d.name.to_owned(),
                        factor: Some(d.factor),
                        offset: (d.offset != 0.0).then_some(d.offset),
                    })
                    .collect(),
            }
        })
        .collect();

    let variables = vars
        .iter()
        .map(|v| {
            let mut sv = ScalarVariable {
                name: v.name.to_owned(),
                value_reference: v.vr,
                description: Some(v.description.to_owned()),
                causality: Some(v.causality.as_str().to_owned()),
                variability: Some(v.variability.as_str().to_owned()),
                initial: v.initial.map(|i| i.as_str().to_owned()),
                real: None,
                integer: None,
                boolean: None,
            };
            match v.ty {
                VarType::Real => {
                    sv.real = Some(XReal {
                        unit: v.unit.map(str::to_owned),
                        display_unit: v.display_unit.map(str::to_owned),
                        min: v.min,
                        max: v.max,
                        nominal: v.nominal,
                        start: v.start,
                        derivative: me.and_then(|me| {
                            me.states
                                .iter()
                                .find(|(_, d)| *d == v.vr)
                                .map(|(st, _)| pos(*st))
                        }),
                    })
                }
                VarType::Integer => {
                    sv.integer = Some(XInteger {
                        min: v.min.map(|x| x as i32),
                        max: v.max.map(|x| x as i32),
                        start: v.start.map(|x| x as i32),
                    })
                }
                VarType::Boolean => {
                    sv.boolean = Some(XBoolean {
                        start: v.start.map(|x| x != 0.0),
                    })
                }
            }
            sv
        })
        .collect();

    // 1-based indices into ModelVariables.
    let index = |pred: &dyn Fn(&VarMeta) -> bool| -> Vec<u32> {
        vars.iter()
            .enumerate()
            .filter(|(_, v)| pred(v))
            .map(|(i, _)| i as u32 + 1)
            .collect()
    };
    let outputs = index(&|v| v.causality == Causality::Output);
    let inputs = index(&|v| v.causality == Causality::Input);
    let exact_params =
        index(&|v| v.causality == Causality::Parameter && v.initial == Some(Initial::Exact));
    // FMI 2.0 §2.2.8: for Co-Simulation, InitialUnknowns are the outputs with initial
    // approx/calculated and all calculated parameters, in ascending index order.
    // With Model Exchange also the continuous states and their derivatives (§3.3.3).
    let me_vrs: Vec<u32> = me
        .map(|me| me.states.iter().flat_map(|&(s, d)| [s, d]).collect())
        .unwrap_or_default();
    let derivative_vrs: Vec<u32> = me
        .map(|me| me.states.iter().map(|&(_, d)| d).collect())
        .unwrap_or_default();
    let initial_unknowns = index(&|v| {
        let calc = matches!(v.initial, Some(Initial::Approx | Initial::Calculated));
        (v.causality == Causality::Output && calc)
            || v.causality == Causality::CalculatedParameter
            || (calc && me_vrs.contains(&v.vr))
    });
    let mut init_knowns = exact_params.clone();
    if structure.initial_outputs_depend_on_inputs {
        init_knowns.extend(&inputs);
        init_knowns.sort_unstable();
    }
    let calc_params = index(&|v| v.causality == Causality::CalculatedParameter);

    FmiModelDescription {
        fmi_version: "2.0".into(),
        model_name: info.model_name.into(),
        guid: guid.into(),
        description: Some(info.description.into()),
        author: Some(info.author.into()),
        version: Some(info.version.into()),
        generation_tool: Some(format!("sma-fmu {}", env!("CARGO_PKG_VERSION"))),
        variable_naming_convention: Some("flat".into()),
        number_of_event_indicators: Some(me.map_or(0, |me| me.event_indicators)),
        model_exchange: me.map(|me| ModelExchange {
            model_identifier: info.model_identifier.into(),
            needs_execution_tool: false,
            completed_integrator_step_not_needed: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: info.capabilities.can_get_and_set_fmu_state,
            can_serialize_fmu_state: info.capabilities.can_serialize_fmu_state,
            provides_directional_derivative: me.directional,
        }),
        co_simulation: CoSimulation {
            model_identifier: info.model_identifier.into(),
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: info
                .capabilities
                .can_handle_variable_communication_step_size,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: info.capabilities.can_get_and_set_fmu_state,
            can_serialize_fmu_state: info.capabilities.can_serialize_fmu_state,
            provides_directional_derivative: me.is_some_and(|me| me.directional),
        },
        unit_definitions: Some(UnitDefinitions { units }),
        log_categories: Some(LogCategories {
            categories: info
                .log_categories
                .iter()
                .map(|(n, d)| XCategory {
                    name: (*n).into(),
                    description: Some((*d).into()),
                })
                .collect(),
        }),
        default_experiment: Some(XDefaultExperiment {
            start_time: Some(info.default_experiment.start_time),
            stop_time: Some(info.default_experiment.stop_time),
            step_size: Some(info.default_experiment.step_size),
        }),
        model_variables: ModelVariables { variables },
        model_structure: ModelStructure {
            outputs: Some(Unknowns {
                unknowns: outputs
                    .iter()
                    .map(|&i| Unknown {
                        index: i,
                        dependencies: output_dependencies(vars, i, structure, me, &pos),
                    })
                    .collect(),
            }),
            derivatives: me.filter(|me| !me.states.is_empty()).map(|me| Unknowns {
                unknowns: me
                    .states
                    .iter()
                    .map(|&(_, d)| Unknown {
                        index: pos(d),
                        dependencies: me
                            .dependencies
                            .iter()
                            .find(|(u, _)| *u == d)
                            .map(|(_, ks)| known_list(ks, &pos)),
                    })
                    .collect(),
            }),
            initial_unknowns: Some(Unknowns {
                unknowns: initial_unknowns
                    .iter()
                    .map(|&i| Unknown {
                        index: i,
                        dependencies: Some(if calc_params.contains(&i) {
                            join(&exact_params)
                        } else if derivative_vrs.contains(&vars[i as usize - 1].vr) {
                            // a derivative at the start depends on the inputs then
                            let mut k = exact_params.clone();
                            k.extend(&inputs);
                            k.sort_unstable();
                            join(&k)
                        } else {
                            join(&init_knowns)
                        }),
                    })
                    .collect(),
            }),
        },
    }
}

/// Sorted 1-based indices of the knowns with these value references.
fn known_list(vrs: &[u32], pos: &dyn Fn(u32) -> u32) -> String {
    let mut idx: Vec<u32> = vrs.iter().map(|&vr| pos(vr)).collect();
    idx.sort_unstable();
    join(&idx)
}

/// The dependencies of output `i` (1-based): without Model Exchange, none or every input
/// (`structure`); with it, the knowns the model computed for a Real output, and every
/// continuous state for a discrete one (it changes at events, as a function of them).
fn output_dependencies(
    vars: &[VarMeta],
    i: u32,
    structure: Structure,
    me: Option<&MeDescription>,
    pos: &dyn Fn(u32) -> u32,
) -> Option<String> {
    let v = &vars[i as usize - 1];
    match me {
        Some(me) if !me.states.is_empty() => {
            if let Some((_, ks)) = me.dependencies.iter().find(|(u, _)| *u == v.vr) {
                Some(known_list(ks, pos))
            } else if v.ty != VarType::Real {
                let all: Vec<u32> = me.states.iter().map(|&(s, _)| s).collect();
                Some(known_list(&all, pos))
            } else {
                None
            }
        }
        // None = "depends on all inputs"; "" = no direct feed-through.
        _ => (!structure.direct_feedthrough).then(String::new),
    }
}

pub fn to_xml(md: &FmiModelDescription) -> String {
    let mut body = String::new();
    let mut ser = quick_xml::se::Serializer::new(&mut body);
    ser.indent(' ', 2);
    md.serialize(ser).expect("modelDescription serializes");
    format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n")
}

pub fn parse(xml: &str) -> Result<FmiModelDescription, quick_xml::DeError> {
    quick_xml::de::from_str(xml)
}
