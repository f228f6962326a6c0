//! A thin importer written for the tests: it calls the library's exported `fmi2*`
//! functions through their C signatures, exactly as an FMI importer would, and captures
//! what the FMU logs.
#![allow(dead_code)]

use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::Mutex;

use fmi_sys::fmi2::*;
use wheelset_bogie as fmu;
use wheelset_bogie::wheelset::variables::{vr, GUID};

/// One log call as the importer saw it.
#[derive(Clone, Debug)]
pub struct LogLine {
    pub status: fmi2Status,
    pub category: String,
    pub message: String,
    pub instance: String,
}

/// What the logger collects, reached through componentEnvironment.
#[derive(Default)]
pub struct Env {
    pub lines: Mutex<Vec<LogLine>>,
}

/// The logger is variadic in the header; Rust cannot define a variadic function, so this
/// one takes the single argument the FMU passes after `"%s"`. On x86-64 and AArch64 Linux
/// the first variadic pointer argument travels exactly like a fixed one.
unsafe extern "C" fn logger(
    env: fmi2ComponentEnvironment,
    instance: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
    arg: *const c_char,
) {
    assert!(!env.is_null(), "componentEnvironment not passed back");
    assert!(!category.is_null(), "NULL category");
    let fmt = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    assert_eq!(fmt, "%s", "the message must go through \"%s\"");
    let env = unsafe { &*(env as *const Env) };
    env.lines.lock().unwrap().push(LogLine {
        status,
        category: unsafe { CStr::from_ptr(category) }
            .to_string_lossy()
            .into_owned(),
        message: unsafe { CStr::from_ptr(arg) }
            .to_string_lossy()
            .into_owned(),
        instance: unsafe { CStr::from_ptr(instance) }
            .to_string_lossy()
            .into_owned(),
    });
}

pub fn logger_fn() -> fmi2CallbackLogger {
    type Fixed = unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        *const c_char,
    );
    let f: Fixed = logger;
    // SAFETY: see `logger`: the FMU always calls it with exactly one variadic argument.
    Some(unsafe {
        std::mem::transmute::<
            Fixed,
            unsafe extern "C" fn(
                fmi2ComponentEnvironment,
                fmi2String,
                fmi2Status,
                fmi2String,
                fmi2String,
                ...
            ),
        >(f)
    })
}

pub const OK: fmi2Status = fmi2Status_fmi2OK;
pub const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
pub const ERROR: fmi2Status = fmi2Status_fmi2Error;

/// An instance plus its log.
pub struct Fmu {
    pub c: fmi2Component,
    pub env: Box<Env>,
    _callbacks: Box<fmi2CallbackFunctions>,
}

unsafe impl Send for Fmu {}

impl Fmu {
    pub fn try_new(name: &str, guid: &str, with_logger: bool) -> Option<Fmu> {
        let env = Box::new(Env::default());
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: if with_logger { logger_fn() } else { None },
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*env as *const Env as *mut c_void,
        });
        let name = CString::new(name).unwrap();
        let guid = CString::new(guid).unwrap();
        let c = unsafe {
            fmu::fmi2Instantiate(
                name.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                c"file:///tmp/WheelsetBogie/resources".as_ptr(),
                &*callbacks,
                0,
                0,
            )
        };
        if c.is_null() {
            None
        } else {
            Some(Fmu {
                c,
                env,
                _callbacks: callbacks,
            })
        }
    }

    pub fn new() -> Fmu {
        Fmu::try_new("wheelset", GUID, true).expect("instantiate")
    }

    pub fn logs(&self) -> Vec<LogLine> {
        self.env.lines.lock().unwrap().clone()
    }

    pub fn last_error(&self) -> String {
        self.logs()
            .last()
            .map(|l| l.message.clone())
            .unwrap_or_default()
    }

    pub fn clear_logs(&self) {
        self.env.lines.lock().unwrap().clear();
    }

    pub fn setup(&self, tol: Option<f64>) -> fmi2Status {
        unsafe {
            fmu::fmi2SetupExperiment(
                self.c,
                tol.is_some() as i32,
                tol.unwrap_or(0.0),
                0.0,
                0,
                0.0,
            )
        }
    }
    pub fn enter_init(&self) -> fmi2Status {
        unsafe { fmu::fmi2EnterInitializationMode(self.c) }
    }
    pub fn exit_init(&self) -> fmi2Status {
        unsafe { fmu::fmi2ExitInitializationMode(self.c) }
    }
    /// setup, enter, exit: ready to step.
    pub fn start(&self) {
        assert_eq!(self.setup(None), OK);
        assert_eq!(self.enter_init(), OK);
        assert_eq!(self.exit_init(), OK);
    }
    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { fmu::fmi2DoStep(self.c, t, h, 1) }
    }
    pub fn get(&self, vrs: &[u32]) -> Vec<f64> {
        let mut out = vec![0.0; vrs.len()];
        let s = unsafe { fmu::fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        assert_eq!(s, OK, "{}", self.last_error());
        out
    }
    pub fn get1(&self, v: u32) -> f64 {
        self.get(&[v])[0]
    }
    pub fn set(&self, vrs: &[u32], values: &[f64]) -> fmi2Status {
        assert_eq!(vrs.len(), values.len());
        unsafe { fmu::fmi2SetReal(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }
    pub fn set_int(&self, vrs: &[u32], values: &[i32]) -> fmi2Status {
        unsafe { fmu::fmi2SetInteger(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }
    pub fn terminate(&self) -> fmi2Status {
        unsafe { fmu::fmi2Terminate(self.c) }
    }
    pub fn reset(&self) -> fmi2Status {
        unsafe { fmu::fmi2Reset(self.c) }
    }
    pub fn get_state(&self) -> fmi2FMUstate {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(unsafe { fmu::fmi2GetFMUstate(self.c, &mut s) }, OK);
        s
    }
    pub fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        unsafe { fmu::fmi2SetFMUstate(self.c, s) }
    }
    pub fn free_state(&self, mut s: fmi2FMUstate) {
        assert_eq!(unsafe { fmu::fmi2FreeFMUstate(self.c, &mut s) }, OK);
        assert!(s.is_null());
    }
    pub fn serialize(&self, s: fmi2FMUstate) -> Vec<u8> {
        let mut n = 0usize;
        assert_eq!(
            unsafe { fmu::fmi2SerializedFMUstateSize(self.c, s, &mut n) },
            OK
        );
        let mut buf = vec![0u8; n];
        assert_eq!(
            unsafe { fmu::fmi2SerializeFMUstate(self.c, s, buf.as_mut_ptr() as *mut c_char, n) },
            OK
        );
        buf
    }
    pub fn deserialize(&self, bytes: &[u8]) -> Result<fmi2FMUstate, fmi2Status> {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let st = unsafe {
            fmu::fmi2DeSerializeFMUstate(
                self.c,
                bytes.as_ptr() as *const c_char,
                bytes.len(),
                &mut s,
            )
        };
        if st == OK {
            Ok(s)
        } else {
            assert!(
                s.is_null(),
                "a refused deserialization must not hand out a state"
            );
            Err(st)
        }
    }
    pub fn last_successful_time(&self) -> f64 {
        let mut t = f64::NAN;
        assert_eq!(
            unsafe {
                fmu::fmi2GetRealStatus(self.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t)
            },
            OK
        );
        t
    }

    /// Steps n times with step h from communication point k0·h (points computed as
    /// k·h, as fmpy does, so that runs compared bit for bit share their time points);
    /// returns the outputs after each step.
    pub fn run(&self, k0: usize, h: f64, n: usize) -> Vec<Vec<f64>> {
        (k0..k0 + n)
            .map(|k| {
                let t = k as f64 * h;
                assert_eq!(self.step(t, h), OK, "step at {t}: {}", self.last_error());
                self.get(&OUTPUTS)
            })
            .collect()
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmu::fmi2FreeInstance(self.c) };
    }
}

pub const OUTPUTS: [u32; 11] = [
    vr::x,
    vr::x_dot,
    vr::F,
    vr::x1,
    vr::v1,
    vr::x2,
    vr::v2,
    vr::wheel_speed,
    vr::x_amplitude,
    vr::F_amplitude,
    vr::v_fund,
];

/// Bitwise equality of two runs (NaN-safe and sign-of-zero exact).
pub fn bits(v: &[Vec<f64>]) -> Vec<Vec<u64>> {
    v.iter()
        .map(|r| r.iter().map(|x| x.to_bits()).collect())
        .collect()
}
