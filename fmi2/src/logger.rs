//! The host's logger: declared categories, status-to-category mapping, `%` escaping.

use std::ffi::{c_int, CString};

use crate::types::{CallbackFunctions, ComponentEnvironment, LoggerFn, Status};

/// Log categories, declared in every modelDescription from this list.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Model events: phase-branch switches and slack/taut changes, saturation changes, contacts and latches",
    ),
    (
        "logStatusWarning",
        "Messages with status fmi2Warning (always delivered)",
    ),
    (
        "logStatusDiscard",
        "Messages with status fmi2Discard (always delivered)",
    ),
    (
        "logStatusError",
        "Messages with status fmi2Error (always delivered)",
    ),
    (
        "logStatusFatal",
        "Messages with status fmi2Fatal (always delivered)",
    ),
    ("logAll", "All of the above"),
];
pub const CAT_EVENTS: usize = 0;
const CAT_ALL: usize = 5;

fn category_of(status: Status) -> usize {
    match status {
        Status::Warning => 1,
        Status::Discard => 2,
        Status::Error => 3,
        Status::Fatal => 4,
        _ => CAT_ALL,
    }
}

pub struct Logger {
    callback: Option<LoggerFn>,
    env: ComponentEnvironment,
    name: CString,
    on: bool,
    categories: u32,
}

impl Logger {
    pub fn new(callbacks: Option<&CallbackFunctions>, name: &str, on: bool) -> Self {
        Logger {
            callback: callbacks.and_then(|c| c.logger),
            env: callbacks
                .map(|c| c.component_environment)
                .unwrap_or(std::ptr::null_mut()),
            name: to_cstring(name),
            on,
            categories: if on { u32::MAX } else { 0 },
        }
    }

    pub fn enabled(&self, category: usize) -> bool {
        self.callback.is_some()
            && self.on
            && (self.categories & (1 << category) != 0 || self.categories & (1 << CAT_ALL) != 0)
    }

    /// Warnings, discards, errors and fatals are always delivered: they tell the user
    /// what went wrong. Model events (fmi2OK) only when their category is enabled.
    /// `%` is escaped because the host treats the message as a printf format.
    pub fn log(&self, status: Status, category: usize, message: &str) {
        let Some(cb) = self.callback else { return };
        if status < Status::Warning && !self.enabled(category) {
            return;
        }
        let msg = to_cstring(&message.replace('%', "%%"));
        let cat = to_cstring(LOG_CATEGORIES[category].0);
        // SAFETY: the host gave us this callback; all strings are valid NUL-terminated.
        // A logger that calls back into this instance is refused by the registry's busy flag.
        unsafe {
            cb(
                self.env,
                self.name.as_ptr(),
                status as c_int,
                cat.as_ptr(),
                msg.as_ptr(),
            )
        };
    }

    /// Log with the category that belongs to the status.
    pub fn status(&self, status: Status, message: &str) {
        self.log(status, category_of(status), message)
    }

    pub fn set(&mut self, on: bool, names: &[&str]) -> Result<(), String> {
        let mut bits = 0u32;
        for n in names {
            match LOG_CATEGORIES.iter().position(|(c, _)| c == n) {
                Some(i) => bits |= 1 << i,
                None => {
                    let known: Vec<&str> = LOG_CATEGORIES.iter().map(|c| c.0).collect();
                    return Err(format!(
                        "unknown log category \"{n}\" (declared: {})",
                        known.join(", ")
                    ));
                }
            }
        }
        self.on = on;
        self.categories = if names.is_empty() { u32::MAX } else { bits };
        Ok(())
    }
}

pub fn to_cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).expect("NULs were replaced")
}
