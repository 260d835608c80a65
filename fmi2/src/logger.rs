//! The host's logger: declared categories, status-to-category mapping, `%` escaping.

use std::ffi::{c_char, c_int, CString};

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
        with_c_message(message, |msg| {
            with_c_message(LOG_CATEGORIES[category].0, |cat| {
                // SAFETY: the host gave us this callback; all strings are valid and
                // NUL-terminated. A logger that calls back into this instance is refused by
                // the registry's busy flag.
                unsafe { cb(self.env, self.name.as_ptr(), status as c_int, cat, msg) };
            })
        });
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

/// Messages up to this many bytes (after escaping) are built on the stack, so events and
/// warnings logged from fmi2DoStep allocate nothing; longer ones go to the heap.
const STACK_MESSAGE: usize = 1024;

/// Hand `f` the message as the host reads it: `%` doubled (the host treats it as a printf
/// format), NUL shown as `\0`, NUL-terminated.
fn with_c_message<R>(message: &str, f: impl FnOnce(*const c_char) -> R) -> R {
    let escaped = message.len() + message.bytes().filter(|&b| b == b'%' || b == 0).count();
    let mut stack = [0u8; STACK_MESSAGE];
    let mut heap = Vec::new();
    let buf: &mut [u8] = if escaped < STACK_MESSAGE {
        &mut stack[..escaped + 1]
    } else {
        heap.resize(escaped + 1, 0);
        &mut heap
    };
    let mut n = 0;
    for b in message.bytes() {
        let (first, second) = match b {
            b'%' => (b'%', Some(b'%')),
            0 => (b'\\', Some(b'0')),
            b => (b, None),
        };
        buf[n] = first;
        n += 1;
        if let Some(c) = second {
            buf[n] = c;
            n += 1;
        }
    }
    buf[n] = 0;
    f(buf.as_ptr().cast())
}

/// Text formatted into a fixed buffer (cut at its size, on a character boundary): for
/// messages composed inside fmi2DoStep without allocating.
pub struct StackText {
    buf: [u8; 512],
    len: usize,
}

impl Default for StackText {
    fn default() -> Self {
        StackText {
            buf: [0; 512],
            len: 0,
        }
    }
}

impl StackText {
    pub fn clear(&mut self) {
        self.len = 0;
    }
    pub fn as_str(&self) -> &str {
        // only whole UTF-8 characters are ever copied in
        std::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
    }
}

impl std::fmt::Write for StackText {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let room = self.buf.len() - self.len;
        let mut take = s.len().min(room);
        while !s.is_char_boundary(take) {
            take -= 1;
        }
        self.buf[self.len..self.len + take].copy_from_slice(&s.as_bytes()[..take]);
        self.len += take;
        Ok(())
    }
}

pub fn to_cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).expect("NULs were replaced")
}
