//! Logging through the importer's callback.
//!
//! Rules that importers depend on: the componentEnvironment goes back on every call; the
//! category is never NULL (OMSimulator crashes on it); the text goes through `"%s"` because
//! the callback is printf-style and a message may contain `%`; a NULL callback is fine.

use std::ffi::{CStr, CString};
use std::fmt;

use fmi_sys::fmi2::{fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Status};

/// The log categories every model declares, which the FMI layer itself writes to.
pub const ERROR: &str = "logStatusError";
/// Warnings and discards.
pub const WARNING: &str = "logStatusWarning";
/// The call trace.
pub const CALLS: &str = "logCalls";
/// Enables every category.
pub const ALL: &str = "logAll";
/// Solver statistics after each step ([`crate::Model::step_log`]), if a model declares it.
pub const SOLVER: &str = "logSolver";

/// Where log messages go, and which categories are on.
pub struct Logger {
    callback: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    categories: &'static [&'static str],
    enabled: u64,
    /// Bits of the categories checked on every call or step (0 when not declared), so
    /// that the hot path needs no search by name.
    all_bit: u64,
    calls_bit: u64,
    solver_bit: u64,
    /// [`Logger::calls_on`] and [`Logger::solver_on`], kept with `enabled`: one byte
    /// each to test on the hot paths.
    calls: bool,
    solver: bool,
}

impl Logger {
    /// A logger for one instance. Errors and warnings are on from the start (so that a
    /// failure is never silent); `logging_on` turns on every category.
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        instance_name: CString,
        categories: &'static [&'static str],
        logging_on: bool,
    ) -> Logger {
        assert!(categories.len() <= 64, "at most 64 log categories");
        let bit = |name: &str| {
            categories
                .iter()
                .position(|c| *c == name)
                .map_or(0, |i| 1u64 << i)
        };
        let mut l = Logger {
            callback,
            environment,
            instance_name,
            categories,
            enabled: 0,
            all_bit: bit(ALL),
            calls_bit: bit(CALLS),
            solver_bit: bit(SOLVER),
            calls: false,
            solver: false,
        };
        if logging_on {
            l.enabled = u64::MAX;
        } else {
            for c in [ERROR, WARNING] {
                if let Some(i) = l.index(c) {
                    l.enabled |= 1 << i;
                }
            }
        }
        l.update_flags();
        l
    }

    /// Recomputes the hot-path flags from `enabled`.
    fn update_flags(&mut self) {
        let on = |bit: u64| self.callback.is_some() && self.enabled & (bit | self.all_bit) != 0;
        (self.calls, self.solver) = (on(self.calls_bit), on(self.solver_bit));
    }

    fn index(&self, name: &str) -> Option<usize> {
        self.categories.iter().position(|c| *c == name)
    }

    /// Whether messages of this category reach the callback.
    pub fn enabled(&self, category: &str) -> bool {
        if self.callback.is_none() {
            return false;
        }
        if self.enabled & self.all_bit != 0 {
            return true;
        }
        let bit = match category {
            CALLS => self.calls_bit,
            SOLVER => self.solver_bit,
            _ => self.index(category).map_or(0, |i| 1 << i),
        };
        self.enabled & bit != 0
    }

    /// fmi2SetDebugLogging: with no categories, all are switched; otherwise each named one.
    /// An unknown name changes nothing and is reported.
    pub fn set_debug_logging(&mut self, on: bool, names: &[&CStr]) -> Result<(), String> {
        let mut mask = 0u64;
        if names.is_empty() {
            mask = u64::MAX;
        }
        for n in names {
            let n = n.to_string_lossy();
            match self.index(&n) {
                Some(i) => mask |= 1 << i,
                None => {
                    return Err(format!(
                        "unknown log category \"{n}\"; the categories are {}",
                        self.categories.join(", ")
                    ))
                }
            }
        }
        if on {
            self.enabled |= mask;
        } else {
            self.enabled &= !mask;
        }
        self.update_flags();
        Ok(())
    }

    /// Whether the call trace (logCalls) is on: one test on the hot path of every call.
    #[inline]
    pub fn calls_on(&self) -> bool {
        self.calls
    }

    /// Whether solver statistics (logSolver) are on: one test after every step.
    #[inline]
    pub fn solver_on(&self) -> bool {
        self.solver
    }

    /// Sends a message if its category is on.
    pub fn log(&self, status: fmi2Status, category: &str, args: fmt::Arguments) {
        if !self.enabled(category) {
            return;
        }
        let Some(cb) = self.callback else { return };
        let text = fmt::format(args).replace('\0', "\\0");
        let text = CString::new(text).unwrap_or_default();
        let cat = CString::new(category).unwrap_or_default();
        // SAFETY: the callback was supplied by the importer for exactly this use; every
        // pointer passed is a valid NUL-terminated string that outlives the call.
        unsafe {
            cb(
                self.environment,
                self.instance_name.as_ptr(),
                status,
                cat.as_ptr(),
                c"%s".as_ptr(),
                text.as_ptr(),
            )
        };
    }
}
