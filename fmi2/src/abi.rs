//! The 44 FMI 2.0 functions as generic Rust functions over a [`Model`]. The
//! `export_fmu!` macro gives each one its C name. Every body runs under
//! `catch_unwind`; every pointer is checked before use; every call is checked
//! against the state machine.

use std::any::Any;
use std::ffi::{c_char, c_int, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use model_description::VarType;

use crate::instance::{mask, Instance, Logger, Phase, Value, INSTANCE_MAGIC};
use crate::model::Model;
use crate::state::Snapshot;
use crate::types::*;

fn panic_text(p: &Box<dyn Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// SAFETY (caller): `c` is NULL or a pointer returned by `instantiate::<M>`.
unsafe fn instance<'a, M: Model>(c: Component) -> Option<&'a mut Instance<M>> {
    if c.is_null() {
        return None;
    }
    let inst = &mut *(c as *mut Instance<M>);
    // A freed or foreign pointer usually fails this check instead of corrupting memory.
    (inst.magic == INSTANCE_MAGIC).then_some(inst)
}

/// Run `f` on the instance if `fname` may be called in its current state, under
/// catch_unwind, and apply FMI status escalation: fmi2Error moves the instance to the
/// error state, a panic becomes fmi2Fatal.
unsafe fn with<M: Model>(
    c: Component,
    fname: &str,
    allowed: u32,
    f: impl FnOnce(&mut Instance<M>) -> Status,
) -> c_int {
    let Some(inst) = instance::<M>(c) else {
        return Status::Error as c_int; // no instance, so no logger to tell
    };
    if inst.phase == Phase::Fatal {
        inst.log.status(
            Status::Fatal,
            &format!("{fname}: the instance is unusable after an earlier fmi2Fatal"),
        );
        return Status::Fatal as c_int;
    }
    if allowed & inst.phase as u32 == 0 {
        inst.log.status(
            Status::Error,
            &format!(
                "{fname}: illegal call sequence: not allowed in state {}",
                inst.phase.name()
            ),
        );
        inst.phase = Phase::Error;
        return Status::Error as c_int;
    }
    let status = match catch_unwind(AssertUnwindSafe(|| f(&mut *inst))) {
        Ok(s) => s,
        Err(p) => {
            inst.phase = Phase::Fatal;
            inst.log.status(
                Status::Fatal,
                &format!("{fname}: internal error: {}", panic_text(&p)),
            );
            return Status::Fatal as c_int;
        }
    };
    if status == Status::Error {
        inst.phase = Phase::Error;
    }
    status as c_int
}

/// A slice from a C array, or None when the pointer is NULL with n > 0.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts(p, n))
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts_mut(p, n))
    }
}

unsafe fn str_arg<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        Some(CStr::from_ptr(p).to_str().unwrap_or("<invalid UTF-8>"))
    }
}

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// fmi2Instantiate. Returns NULL (with the reason logged when a logger was given) for
/// Model Exchange, a wrong GUID or missing arguments.
#[allow(clippy::too_many_arguments)] // fmi2Instantiate's seven C arguments plus the GUID
pub unsafe fn instantiate<M: Model>(
    guid: fn() -> &'static str,
    name: FmiString,
    fmu_type: c_int,
    fmu_guid: FmiString,
    _resource_location: FmiString,
    functions: *const CallbackFunctions,
    _visible: Boolean,
    logging_on: Boolean,
) -> Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        // the GUID is computed (once) here, under catch_unwind like everything else
        let guid = guid();
        let callbacks = functions.as_ref();
        let inst_name = str_arg(name).unwrap_or("");
        let log = Logger::new(
            callbacks,
            if inst_name.is_empty() {
                M::INFO.model_identifier
            } else {
                inst_name
            },
            true,
        );
        if callbacks.is_none() {
            return ptr::null_mut();
        }
        if name.is_null() || inst_name.is_empty() {
            log.status(
                Status::Error,
                "fmi2Instantiate: instanceName must be a non-empty string",
            );
            return ptr::null_mut();
        }
        if fmu_type != FMI2_CO_SIMULATION {
            log.status(Status::Error,
                &format!("fmi2Instantiate: fmuType {fmu_type} is not supported; this FMU is Co-Simulation only (fmi2CoSimulation = 1)"),
            );
            return ptr::null_mut();
        }
        match str_arg(fmu_guid) {
            Some(g) if g == guid => {}
            g => {
                log.status(
                    Status::Error,
                    &format!(
                        "fmi2Instantiate: GUID {:?} does not match this binary's {guid}",
                        g.unwrap_or("<NULL>")
                    ),
                );
                return ptr::null_mut();
            }
        }
        // The resource location is not needed (no resources): NULL, "", file:/ ... all accepted.
        let inst = Box::new(Instance::<M>::new(
            inst_name,
            callbacks,
            logging_on != 0,
            guid,
        ));
        Box::into_raw(inst) as Component
    }));
    r.unwrap_or(ptr::null_mut())
}

pub unsafe fn free_instance<M: Model>(c: Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if instance::<M>(c).is_some() {
            drop(Box::from_raw(c as *mut Instance<M>));
        }
    }));
}

pub unsafe fn set_debug_logging<M: Model>(
    c: Component,
    on: Boolean,
    n: usize,
    categories: *const FmiString,
) -> c_int {
    with::<M>(c, "fmi2SetDebugLogging", mask::ANY_BUT_FATAL, |inst| {
        let Some(cats) = slice(categories, n) else {
            return inst.error("fmi2SetDebugLogging: categories is NULL but nCategories > 0");
        };
        let mut names = Vec::with_capacity(n);
        for &p in cats {
            match str_arg(p) {
                Some(s) => names.push(s),
                None => return inst.error("fmi2SetDebugLogging: a category name is NULL"),
            }
        }
        match inst.log.set(on != 0, &names) {
            Ok(()) => Status::Ok,
            Err(e) => inst.error(&format!("fmi2SetDebugLogging: {e}")),
        }
    })
}

pub unsafe fn setup_experiment<M: Model>(
    c: Component,
    tol_defined: Boolean,
    tol: f64,
    start: f64,
    stop_defined: Boolean,
    stop: f64,
) -> c_int {
    with::<M>(c, "fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |inst| {
        inst.setup_experiment(
            start,
            (stop_defined != 0).then_some(stop),
            (tol_defined != 0).then_some(tol),
        )
    })
}

pub unsafe fn enter_initialization_mode<M: Model>(c: Component) -> c_int {
    with::<M>(c, "fmi2EnterInitializationMode", mask::ENTER_INIT, |i| {
        i.enter_initialization_mode()
    })
}

pub unsafe fn exit_initialization_mode<M: Model>(c: Component) -> c_int {
    with::<M>(c, "fmi2ExitInitializationMode", mask::EXIT_INIT, |i| {
        i.exit_initialization_mode()
    })
}

pub unsafe fn terminate<M: Model>(c: Component) -> c_int {
    with::<M>(c, "fmi2Terminate", mask::TERMINATE, |i| i.terminate())
}

pub unsafe fn reset<M: Model>(c: Component) -> c_int {
    with::<M>(c, "fmi2Reset", mask::FREE_RESET, |i| i.reset())
}

unsafe fn get_values<M: Model, T>(
    c: Component,
    fname: &str,
    ty: VarType,
    vr: *const ValueReference,
    n: usize,
    out: *mut T,
    conv: impl Fn(Value) -> T,
) -> c_int {
    with::<M>(c, fname, mask::GET, |inst| {
        let (Some(vrs), Some(out)) = (slice(vr, n), slice_mut(out, n)) else {
            return inst.error(&format!("{fname}: vr[] or value[] is NULL with nvr = {n}"));
        };
        for (i, &r) in vrs.iter().enumerate() {
            match inst.get(r, ty, fname) {
                Ok(v) => out[i] = conv(v),
                Err(e) => return inst.error(&e),
            }
        }
        Status::Ok
    })
}

pub unsafe fn get_real<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    v: *mut f64,
) -> c_int {
    get_values::<M, f64>(c, "fmi2GetReal", VarType::Real, vr, n, v, |x| match x {
        Value::Real(r) => r,
        _ => f64::NAN,
    })
}

pub unsafe fn get_integer<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    v: *mut Integer,
) -> c_int {
    get_values::<M, Integer>(
        c,
        "fmi2GetInteger",
        VarType::Integer,
        vr,
        n,
        v,
        |x| match x {
            Value::Integer(i) => i,
            _ => 0,
        },
    )
}

pub unsafe fn get_boolean<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    v: *mut Boolean,
) -> c_int {
    get_values::<M, Boolean>(
        c,
        "fmi2GetBoolean",
        VarType::Boolean,
        vr,
        n,
        v,
        |x| match x {
            Value::Boolean(b) => b as Boolean,
            _ => 0,
        },
    )
}

/// No String variables: nvr = 0 is fine, any value reference is unknown.
pub unsafe fn get_string<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    v: *mut FmiString,
) -> c_int {
    with::<M>(c, "fmi2GetString", mask::GET, |inst| {
        if slice(vr, n).is_none() || slice_mut(v, n).is_none() {
            return inst.error(&format!(
                "fmi2GetString: vr[] or value[] is NULL with nvr = {n}"
            ));
        }
        if n > 0 {
            return inst.error(&format!(
                "fmi2GetString: unknown value reference {} (this FMU has no String variables)",
                *vr
            ));
        }
        Status::Ok
    })
}

unsafe fn set_values<M: Model, T: Copy>(
    c: Component,
    fname: &str,
    vr: *const ValueReference,
    n: usize,
    vals: *const T,
    conv: impl Fn(T) -> Value,
) -> c_int {
    with::<M>(c, fname, mask::SET, |inst| {
        let (Some(vrs), Some(vals)) = (slice(vr, n), slice(vals, n)) else {
            return inst.error(&format!("{fname}: vr[] or value[] is NULL with nvr = {n}"));
        };
        inst.set(vrs, |i| conv(vals[i]), fname)
    })
}

pub unsafe fn set_real<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    v: *const f64,
) -> c_int {
    set_values::<M, f64>(c, "fmi2SetReal", vr, n, v, Value::Real)
}

pub unsafe fn set_integer<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    v: *const Integer,
) -> c_int {
    set_values::<M, Integer>(c, "fmi2SetInteger", vr, n, v, Value::Integer)
}

pub unsafe fn set_boolean<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    v: *const Boolean,
) -> c_int {
    set_values::<M, Boolean>(c, "fmi2SetBoolean", vr, n, v, |b| Value::Boolean(b != 0))
}

pub unsafe fn set_string<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    v: *const FmiString,
) -> c_int {
    with::<M>(c, "fmi2SetString", mask::SET, |inst| {
        if slice(vr, n).is_none() || slice(v, n).is_none() {
            return inst.error(&format!(
                "fmi2SetString: vr[] or value[] is NULL with nvr = {n}"
            ));
        }
        if n > 0 {
            return inst.error(&format!(
                "fmi2SetString: unknown value reference {} (this FMU has no String variables)",
                *vr
            ));
        }
        Status::Ok
    })
}

pub unsafe fn get_fmu_state<M: Model>(c: Component, state: *mut FmuStatePtr) -> c_int {
    with::<M>(c, "fmi2GetFMUstate", mask::GET_FMU_STATE, |inst| {
        if state.is_null() {
            return inst.error("fmi2GetFMUstate: FMUstate is NULL");
        }
        let snap = inst.snapshot();
        let p = *state as *mut Snapshot<M>;
        if p.is_null() {
            let p = Box::into_raw(Box::new(snap));
            inst.states.push(p);
            *state = p as FmuStatePtr;
        } else if inst.owns(p) {
            *p = snap; // update a state this instance handed out earlier
        } else {
            return inst
                .error("fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this instance");
        }
        Status::Ok
    })
}

pub unsafe fn set_fmu_state<M: Model>(c: Component, state: FmuStatePtr) -> c_int {
    with::<M>(c, "fmi2SetFMUstate", mask::FMU_STATE, |inst| {
        let p = state as *mut Snapshot<M>;
        if !inst.owns(p) {
            return inst
                .error("fmi2SetFMUstate: FMUstate is NULL or was not created by this instance");
        }
        let snap = (*p).clone();
        inst.restore(&snap);
        Status::Ok
    })
}

pub unsafe fn free_fmu_state<M: Model>(c: Component, state: *mut FmuStatePtr) -> c_int {
    with::<M>(c, "fmi2FreeFMUstate", mask::FMU_STATE, |inst| {
        if state.is_null() {
            return inst.error("fmi2FreeFMUstate: FMUstate is NULL");
        }
        let p = *state as *mut Snapshot<M>;
        if p.is_null() {
            return Status::Ok; // freeing nothing, like free(NULL)
        }
        let Some(i) = inst.states.iter().position(|&q| q == p) else {
            return inst.error("fmi2FreeFMUstate: the state was not created by this instance (or was freed already)");
        };
        inst.states.swap_remove(i);
        drop(Box::from_raw(p));
        *state = ptr::null_mut();
        Status::Ok
    })
}

pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Component,
    state: FmuStatePtr,
    size: *mut usize,
) -> c_int {
    with::<M>(c, "fmi2SerializedFMUstateSize", mask::FMU_STATE, |inst| {
        let p = state as *mut Snapshot<M>;
        if size.is_null() || !inst.owns(p) {
            return inst.error("fmi2SerializedFMUstateSize: size is NULL, or FMUstate is not a state of this instance");
        }
        *size = inst.serialize(&*p).len();
        Status::Ok
    })
}

pub unsafe fn serialize_fmu_state<M: Model>(
    c: Component,
    state: FmuStatePtr,
    out: *mut Byte,
    size: usize,
) -> c_int {
    with::<M>(c, "fmi2SerializeFMUstate", mask::FMU_STATE, |inst| {
        let p = state as *mut Snapshot<M>;
        if !inst.owns(p) {
            return inst.error("fmi2SerializeFMUstate: FMUstate is not a state of this instance");
        }
        let bytes = inst.serialize(&*p);
        let Some(dst) = slice_mut(out as *mut u8, size) else {
            return inst.error("fmi2SerializeFMUstate: serializedState is NULL");
        };
        if dst.len() < bytes.len() {
            return inst.error(&format!(
                "fmi2SerializeFMUstate: buffer has {} bytes, the state needs {} (see fmi2SerializedFMUstateSize)",
                dst.len(),
                bytes.len()
            ));
        }
        dst[..bytes.len()].copy_from_slice(&bytes);
        Status::Ok
    })
}

pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Component,
    bytes: *const Byte,
    size: usize,
    state: *mut FmuStatePtr,
) -> c_int {
    with::<M>(c, "fmi2DeSerializeFMUstate", mask::FMU_STATE, |inst| {
        if state.is_null() {
            return inst.error("fmi2DeSerializeFMUstate: FMUstate is NULL");
        }
        if size == 0 {
            return inst.error("fmi2DeSerializeFMUstate: the buffer is empty (size 0)");
        }
        let Some(buf) = slice(bytes as *const u8, size) else {
            return inst.error("fmi2DeSerializeFMUstate: serializedState is NULL");
        };
        let snap = match inst.deserialize(buf) {
            Ok(s) => s,
            Err(e) => return inst.error(&format!("fmi2DeSerializeFMUstate: {e}")),
        };
        let p = *state as *mut Snapshot<M>;
        if p.is_null() {
            let p = Box::into_raw(Box::new(snap));
            inst.states.push(p);
            *state = p as FmuStatePtr;
        } else if inst.owns(p) {
            *p = snap;
        } else {
            return inst.error(
                "fmi2DeSerializeFMUstate: *FMUstate is neither NULL nor a state of this instance",
            );
        }
        Status::Ok
    })
}

/// The functions this FMU does not provide: always fmi2Error with the reason.
pub unsafe fn unsupported<M: Model>(c: Component, fname: &str, allowed: u32, why: &str) -> c_int {
    with::<M>(c, fname, allowed, |inst| {
        inst.error(&format!("{fname}: not supported: {why}"))
    })
}

pub const ME_ONLY: &str = "this FMU implements FMI 2.0 Co-Simulation only, not Model Exchange";

pub unsafe fn do_step<M: Model>(c: Component, t: f64, h: f64, _no_set_prior: Boolean) -> c_int {
    with::<M>(c, "fmi2DoStep", mask::DO_STEP, |inst| inst.do_step(t, h))
}

pub unsafe fn get_status<M: Model>(c: Component, kind: c_int, value: *mut c_int) -> c_int {
    with::<M>(c, "fmi2GetStatus", mask::GET_STATUS, |inst| {
        if value.is_null() {
            return inst.error("fmi2GetStatus: value is NULL");
        }
        inst.log.status(Status::Discard,
            &format!("fmi2GetStatus: status kind {kind} is not available: fmi2DoStep never returns fmi2Pending here"),
        );
        Status::Discard
    })
}

pub unsafe fn get_real_status<M: Model>(c: Component, kind: c_int, value: *mut f64) -> c_int {
    with::<M>(c, "fmi2GetRealStatus", mask::GET_STATUS, |inst| {
        if value.is_null() {
            return inst.error("fmi2GetRealStatus: value is NULL");
        }
        if kind == FMI2_LAST_SUCCESSFUL_TIME {
            *value = inst.last_successful_time;
            return Status::Ok;
        }
        inst.log.status(
            Status::Discard,
            &format!("fmi2GetRealStatus: status kind {kind} is not a Real status"),
        );
        Status::Discard
    })
}

pub unsafe fn get_integer_status<M: Model>(c: Component, kind: c_int, value: *mut c_int) -> c_int {
    with::<M>(c, "fmi2GetIntegerStatus", mask::GET_STATUS, |inst| {
        if value.is_null() {
            return inst.error("fmi2GetIntegerStatus: value is NULL");
        }
        inst.log.status(
            Status::Discard,
            &format!("fmi2GetIntegerStatus: FMI 2.0 defines no Integer status (kind {kind})"),
        );
        Status::Discard
    })
}

pub unsafe fn get_boolean_status<M: Model>(
    c: Component,
    kind: c_int,
    value: *mut Boolean,
) -> c_int {
    with::<M>(c, "fmi2GetBooleanStatus", mask::GET_STATUS, |inst| {
        if value.is_null() {
            return inst.error("fmi2GetBooleanStatus: value is NULL");
        }
        if kind == FMI2_TERMINATED {
            // The slave never asks to end the simulation by itself.
            *value = (inst.phase == Phase::Terminated) as Boolean;
            return Status::Ok;
        }
        inst.log.status(
            Status::Discard,
            &format!("fmi2GetBooleanStatus: status kind {kind} is not a Boolean status"),
        );
        Status::Discard
    })
}

pub unsafe fn get_string_status<M: Model>(
    c: Component,
    kind: c_int,
    value: *mut FmiString,
) -> c_int {
    with::<M>(c, "fmi2GetStringStatus", mask::GET_STATUS, |inst| {
        if value.is_null() {
            return inst.error("fmi2GetStringStatus: value is NULL");
        }
        inst.log.status(Status::Discard,
            &format!("fmi2GetStringStatus: status kind {kind} is not available: no asynchronous step is pending"),
        );
        Status::Discard
    })
}
