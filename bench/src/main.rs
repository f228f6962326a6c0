//! `bench`: times the built WheelsetBogie library through the FMI 2.0 C ABI, loaded at
//! run time with `dlopen` exactly as an importer loads an FMU's binary.
//!
//! Usage: `bench --lib PATH/libwheelset_bogie.so --description modelDescription.xml.in
//! [--tsv OUT.tsv] [--reference OUT.f64]`; `cargo xtask bench` builds and passes both.
//!
//! For every item of the description's `Solver` enumeration and several tolerances it
//! runs the DefaultExperiment (communication step = its stepSize) and reports the median
//! wall time of several runs, the internal steps and right-hand-side evaluations (parsed
//! from the FMU's `logSolver` line, switched on for the last step only so that logging
//! costs nothing measurable), and the maximum error in x at the communication points
//! against a run of the exact solver at rtol = 1e-13. It also times one `fmi2DoStep` at
//! H = 1 ms. The figures are printed and, with `--tsv`, written for `python/wheelsetbogie/bench.py`,
//! which adds scipy and fmpy and prints the combined table. No figure is asserted.

use std::collections::HashMap;
use std::ffi::{c_void, CString};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

use fmi_sys::fmi2::*;

/// Tolerances of the sweep.
const TOLERANCES: [f64; 5] = [1e-6, 1e-8, 1e-9, 1e-10, 1e-12];
/// Tolerance of the reference run (exact solver).
const REFERENCE_TOLERANCE: f64 = 1e-13;
/// A coarser communication step for the exact solver, a multiple of the
/// DefaultExperiment's, and the tolerances tried with it.
const COARSE_H: f64 = 0.05;
const COARSE_TOLERANCES: [f64; 3] = [1e-8, 1e-9, 1e-10];
/// Communication step for the per-step cost.
const STEP_COST_H: f64 = 1e-3;
/// Timed runs per configuration: at least this many ...
const MIN_RUNS: usize = 5;
/// ... and more until this much time has been spent, up to [`MAX_RUNS`].
const MIN_SECONDS: f64 = 0.3;
/// At most this many timed runs per configuration.
const MAX_RUNS: usize = 21;

type Result<T> = std::result::Result<T, String>;

/// What the bench needs from the model description.
#[derive(Debug)]
struct Experiment {
    guid: String,
    model_identifier: String,
    value_references: HashMap<String, u32>,
    /// Items of the `Solver` enumeration: (name, value), in declaration order.
    solvers: Vec<(String, i32)>,
    start: f64,
    stop: f64,
    step: f64,
}

impl Experiment {
    fn vr(&self, name: &str) -> Result<u32> {
        self.value_references
            .get(name)
            .copied()
            .ok_or_else(|| format!("no variable {name:?} in the model description"))
    }
}

/// Reads the description (the template or the packaged file; the template's GUID is
/// the hash of its text, as `cargo xtask fmu` writes it in).
fn experiment(text: &str) -> Result<Experiment> {
    let d = fmi_codegen::Description::parse(text).map_err(|e| e.to_string())?;
    let x = &d.default_experiment;
    let e = Experiment {
        value_references: d
            .variables
            .iter()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect(),
        solvers: d
            .simple_type("Solver")
            .map(|t| t.items.iter().map(|i| (i.name.clone(), i.value)).collect())
            .unwrap_or_default(),
        start: x.start_time.unwrap_or(0.0),
        stop: x.stop_time.unwrap_or(0.0),
        step: x.step_size.unwrap_or(0.0),
        guid: d.guid,
        model_identifier: d.model_identifier,
    };
    if e.solvers.is_empty() || e.step <= 0.0 || e.stop <= e.start {
        return Err("the description has no Solver items or no usable DefaultExperiment".into());
    }
    Ok(e)
}

/// Messages the FMU logged since the last [`take_log`], collected by [`Capture`].
static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// fmi-sys's C logger formats the printf-style message and hands it to the `log` crate;
/// this collects it.
struct Capture;

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, record: &log::Record) {
        if let Ok(mut l) = LOG.lock() {
            l.push(record.args().to_string());
        }
    }
    fn flush(&self) {}
}

static CAPTURE: Capture = Capture;

fn take_log() -> Vec<String> {
    LOG.lock()
        .map(|mut l| std::mem::take(&mut *l))
        .unwrap_or_default()
}

/// Work counters parsed from a logSolver line: the numbers before " steps" and before
/// " rhs evaluations" (None when the solver's line does not carry them).
fn parse_counters(line: &str) -> (Option<u64>, Option<u64>) {
    let before = |marker: &str| -> Option<u64> {
        let head = &line[..line.find(marker)?];
        let digits: String = head
            .chars()
            .rev()
            .skip_while(|c| c.is_whitespace())
            .take_while(char::is_ascii_digit)
            .collect();
        digits.chars().rev().collect::<String>().parse().ok()
    };
    (before(" steps"), before(" rhs evaluations"))
}

/// The loaded library and what an importer keeps around for it.
struct Importer {
    lib: Fmi2Binding,
    d: Experiment,
    callbacks: Box<fmi2CallbackFunctions>,
    name: CString,
    guid: CString,
    resources: CString,
}

/// One simulated run.
struct Run {
    seconds: f64,
    steps: Option<u64>,
    rhs_evals: Option<u64>,
}

fn status(s: fmi2Status, what: &str) -> Result<()> {
    if s == fmi2Status_fmi2OK {
        Ok(())
    } else {
        let log = take_log();
        Err(format!(
            "{what} returned status {s}: {}",
            log.last().map(String::as_str).unwrap_or("(no log message)")
        ))
    }
}

impl Importer {
    fn load(lib: &PathBuf, d: Experiment) -> Result<Importer> {
        // SAFETY: loading the FMU's binary runs no initialisers beyond Rust's own.
        let lib = unsafe { Fmi2Binding::new(lib) }
            .map_err(|e| format!("cannot load {}: {e}", lib.display()))?;
        let _ = log::set_logger(&CAPTURE);
        log::set_max_level(log::LevelFilter::Trace);
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut::<c_void>(),
        });
        Ok(Importer {
            lib,
            guid: CString::new(d.guid.clone()).map_err(|e| e.to_string())?,
            name: CString::new(d.model_identifier.clone()).map_err(|e| e.to_string())?,
            resources: CString::new("file:///tmp/").map_err(|e| e.to_string())?,
            d,
            callbacks,
        })
    }

    /// Runs start..stop with communication step `h`, recording x after initialization
    /// and after every step into `x` (cleared first). The time covers instantiation to
    /// the last fmi2GetReal.
    fn run(&self, solver: i32, rtol: f64, h: f64, x: &mut Vec<f64>) -> Result<Run> {
        self.run_with(solver, rtol, h, self.d.stop, false, x)
    }

    /// [`Importer::run`] to `stop`; with `set_m`, M is set to a new value (1500 N·m
    /// plus i·1 µN·m) before step i, as a coupled master sets an input.
    fn run_with(
        &self,
        solver: i32,
        rtol: f64,
        h: f64,
        stop: f64,
        set_m: bool,
        x: &mut Vec<f64>,
    ) -> Result<Run> {
        let d = &self.d;
        let (vr_x, vr_solver, vr_m) = (d.vr("x")?, d.vr("solver")?, d.vr("M")?);
        let n = ((stop - d.start) / h).round() as usize;
        x.clear();
        x.reserve(n + 1);
        let log_solver = CString::new("logSolver").map_err(|e| e.to_string())?;
        take_log();
        let lib = &self.lib;
        let started = Instant::now();
        // SAFETY: the arguments follow fmi2Functions.h; the component is used only
        // between instantiate and free.
        unsafe {
            let c = lib.fmi2Instantiate(
                self.name.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                self.guid.as_ptr(),
                self.resources.as_ptr(),
                &*self.callbacks,
                0,
                0,
            );
            if c.is_null() {
                return Err(format!("fmi2Instantiate failed: {:?}", take_log()));
            }
            let result = (|| -> Result<Run> {
                status(
                    lib.fmi2SetupExperiment(c, 1, rtol, d.start, 1, stop),
                    "fmi2SetupExperiment",
                )?;
                status(
                    lib.fmi2SetInteger(c, &vr_solver, 1, &solver),
                    &format!("fmi2SetInteger(solver = {solver})"),
                )?;
                status(
                    lib.fmi2EnterInitializationMode(c),
                    "fmi2EnterInitializationMode",
                )?;
                status(
                    lib.fmi2ExitInitializationMode(c),
                    "fmi2ExitInitializationMode",
                )?;
                let mut value = 0.0;
                status(lib.fmi2GetReal(c, &vr_x, 1, &mut value), "fmi2GetReal")?;
                x.push(value);
                for i in 0..n {
                    if i + 1 == n {
                        let cats = [log_solver.as_ptr()];
                        status(
                            lib.fmi2SetDebugLogging(c, 1, 1, cats.as_ptr()),
                            "fmi2SetDebugLogging",
                        )?;
                    }
                    let t = d.start + i as f64 * h;
                    if set_m {
                        let m = 1500.0 + i as f64 * 1e-6;
                        status(lib.fmi2SetReal(c, &vr_m, 1, &m), "fmi2SetReal(M)")?;
                    }
                    status(lib.fmi2DoStep(c, t, h, 1), "fmi2DoStep")?;
                    status(lib.fmi2GetReal(c, &vr_x, 1, &mut value), "fmi2GetReal")?;
                    x.push(value);
                }
                let seconds = started.elapsed().as_secs_f64();
                let line = take_log()
                    .into_iter()
                    .rev()
                    .find(|l| l.contains("steps"))
                    .unwrap_or_default();
                let (steps, rhs_evals) = parse_counters(&line);
                Ok(Run {
                    seconds,
                    steps,
                    rhs_evals,
                })
            })();
            lib.fmi2Terminate(c);
            lib.fmi2FreeInstance(c);
            result
        }
    }

    /// Median wall time of several runs (the counters of the last one).
    fn timed(&self, solver: i32, rtol: f64, h: f64, x: &mut Vec<f64>) -> Result<(Run, usize)> {
        let mut times = Vec::new();
        let mut last = self.run(solver, rtol, h, x)?; // warm-up, not timed
        let mut spent = 0.0;
        while times.len() < MIN_RUNS || (spent < MIN_SECONDS && times.len() < MAX_RUNS) {
            last = self.run(solver, rtol, h, x)?;
            spent += last.seconds;
            times.push(last.seconds);
        }
        times.sort_by(f64::total_cmp);
        last.seconds = times[times.len() / 2];
        Ok((last, times.len()))
    }
}

/// One row of the results.
struct Row {
    solver: String,
    rtol: f64,
    run: Run,
    runs: usize,
    max_error_x: f64,
}

fn fmt_count(c: Option<u64>) -> String {
    c.map_or_else(|| "n/a".into(), |v| v.to_string())
}

/// Command-line arguments.
struct Args {
    lib: PathBuf,
    description: PathBuf,
    tsv: Option<PathBuf>,
    reference: Option<PathBuf>,
    /// `--profile SOLVER`: one run of the default experiment with that solver at rtol
    /// 1e-8 and nothing else, for `valgrind --tool=callgrind`; `--step H`, `--stop T`,
    /// `--rtol R` change the run, `--set-m` sets M anew before every step.
    profile: Option<String>,
    profile_step: Option<f64>,
    profile_stop: Option<f64>,
    profile_rtol: Option<f64>,
    set_m: bool,
}

fn parse_args() -> Result<Args> {
    let mut args = std::env::args().skip(1);
    let (mut lib, mut desc, mut tsv, mut reference, mut profile) = (None, None, None, None, None);
    let (mut profile_step, mut profile_stop, mut profile_rtol, mut set_m) =
        (None, None, None, false);
    while let Some(a) = args.next() {
        let mut value = || {
            args.next()
                .map(PathBuf::from)
                .ok_or(format!("{a} needs a value"))
        };
        match a.as_str() {
            "--lib" => lib = Some(value()?),
            "--description" => desc = Some(value()?),
            "--tsv" => tsv = Some(value()?),
            "--reference" => reference = Some(value()?),
            "--profile" => profile = Some(value()?.to_string_lossy().into_owned()),
            "--step" | "--stop" | "--rtol" => {
                let v = value()?;
                let v: f64 = v
                    .to_string_lossy()
                    .parse()
                    .map_err(|e| format!("{a}: {e}"))?;
                match a.as_str() {
                    "--step" => profile_step = Some(v),
                    "--stop" => profile_stop = Some(v),
                    _ => profile_rtol = Some(v),
                }
            }
            "--set-m" => set_m = true,
            _ => return Err(format!("unknown argument {a}")),
        }
    }
    let usage = "usage: bench --lib LIB.so --description modelDescription.xml[.in] [--tsv OUT] [--reference OUT] [--profile SOLVER [--step H] [--stop T] [--rtol R] [--set-m]]";
    Ok(Args {
        lib: lib.ok_or(usage)?,
        description: desc.ok_or(usage)?,
        tsv,
        reference,
        profile,
        profile_step,
        profile_stop,
        profile_rtol,
        set_m,
    })
}

fn bench() -> Result<()> {
    let Args {
        lib,
        description,
        tsv,
        reference: reference_out,
        profile,
        profile_step,
        profile_stop,
        profile_rtol,
        set_m,
    } = parse_args()?;
    let text = std::fs::read_to_string(&description)
        .map_err(|e| format!("{}: {e}", description.display()))?;
    let d = experiment(&text)?;
    let importer = Importer::load(&lib, d)?;
    let d = &importer.d;
    if let Some(name) = profile {
        let &(_, value) = d
            .solvers
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| format!("no solver {name:?}"))?;
        let (h, stop) = (
            profile_step.unwrap_or(d.step),
            profile_stop.unwrap_or(d.stop),
        );
        let mut x = Vec::new();
        let run = importer.run_with(value, profile_rtol.unwrap_or(1e-8), h, stop, set_m, &mut x)?;
        if let Some(path) = &reference_out {
            // With --profile, --reference OUT writes this run's x at every point.
            let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
            std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        }
        println!(
            "{name}: {:.2} ms, {} steps, {} rhs evaluations, x(stop) = {:e} m",
            run.seconds * 1e3,
            fmt_count(run.steps),
            fmt_count(run.rhs_evals),
            x.last().copied().unwrap_or(f64::NAN)
        );
        return Ok(());
    }
    let exact = d
        .solvers
        .iter()
        .find(|(n, _)| n == "exact")
        .map(|&(_, v)| v)
        .ok_or("no `exact` item in the Solver enumeration")?;

    let mut reference = Vec::new();
    let r = importer.run(exact, REFERENCE_TOLERANCE, d.step, &mut reference)?;
    eprintln!(
        "bench: reference: exact solver at rtol {REFERENCE_TOLERANCE:e}, {} steps, {:.1} ms",
        fmt_count(r.steps),
        r.seconds * 1e3
    );
    if let Some(path) = &reference_out {
        let bytes: Vec<u8> = reference.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    }

    let mut rows = Vec::new();
    let mut notes = Vec::new();
    let mut x = Vec::new();
    // Every solver at the DefaultExperiment's communication step; then the exact solver
    // at a coarser one, to show what the step count is when H does not bound it.
    let mut configurations: Vec<(String, i32, f64, &[f64])> = d
        .solvers
        .iter()
        .map(|(name, value)| (name.clone(), *value, d.step, &TOLERANCES[..]))
        .collect();
    configurations.push((
        format!("exact, H = {COARSE_H} s"),
        exact,
        COARSE_H,
        &COARSE_TOLERANCES[..],
    ));
    for (name, value, h, tolerances) in configurations {
        // x at the communication points against the reference at the same instants.
        let stride = (h / d.step).round() as usize;
        for &rtol in tolerances {
            match importer.timed(value, rtol, h, &mut x) {
                Ok((run, runs)) => {
                    let max_error_x = x
                        .iter()
                        .zip(reference.iter().step_by(stride))
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    rows.push(Row {
                        solver: name.clone(),
                        rtol,
                        run,
                        runs,
                        max_error_x,
                    });
                }
                Err(e) => {
                    notes.push(format!("solver {name} at rtol {rtol:e} skipped: {e}"));
                    break;
                }
            }
        }
    }

    // Per-step cost at H = 1 ms (exact solver, DefaultExperiment tolerance 1e-8).
    let (step_run, _) = importer.timed(exact, 1e-8, STEP_COST_H, &mut x)?;
    let n_steps = ((d.stop - d.start) / STEP_COST_H).round();
    let per_step_us = step_run.seconds / n_steps * 1e6;

    println!(
        "In-process through the C ABI: DefaultExperiment {}..{} s, H = {} s, median of >= {MIN_RUNS} runs",
        d.start, d.stop, d.step
    );
    println!(
        "{:<26} {:>8} {:>10} {:>9} {:>10} {:>14}",
        "solver", "rtol", "time [ms]", "steps", "rhs evals", "max|err x| [m]"
    );
    for r in &rows {
        println!(
            "{:<26} {:>8.0e} {:>10.2} {:>9} {:>10} {:>14.2e}",
            r.solver,
            r.rtol,
            r.run.seconds * 1e3,
            fmt_count(r.run.steps),
            fmt_count(r.run.rhs_evals),
            r.max_error_x
        );
    }
    println!(
        "fmi2DoStep at H = {STEP_COST_H} s (exact, rtol 1e-8, incl. one fmi2GetReal): {per_step_us:.3} us per step ({} internal steps in {n_steps} communication steps)",
        fmt_count(step_run.steps)
    );
    for n in &notes {
        println!("note: {n}");
    }
    maths_cost();

    if let Some(path) = tsv {
        let mut out =
            String::from("kind\tsolver\trtol\tseconds\truns\tsteps\trhs_evals\tmax_error_x\n");
        for r in &rows {
            out.push_str(&format!(
                "fmu\t{}\t{:e}\t{:e}\t{}\t{}\t{}\t{:e}\n",
                r.solver,
                r.rtol,
                r.run.seconds,
                r.runs,
                fmt_count(r.run.steps),
                fmt_count(r.run.rhs_evals),
                r.max_error_x
            ));
        }
        out.push_str(&format!(
            "step_cost\texact\t1e-8\t{:e}\t1\t{}\t{}\tnan\n",
            per_step_us * 1e-6,
            fmt_count(step_run.steps),
            fmt_count(step_run.rhs_evals)
        ));
        for n in &notes {
            out.push_str(&format!(
                "note\t{}\t\t\t\t\t\t\n",
                n.replace(['\t', '\n'], " ")
            ));
        }
        std::fs::write(&path, out).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}

/// Calls per function in [`maths_cost`].
const MATHS_CALLS: usize = 1_000_000;

/// The price of bit-identical results: each transcendental function the models call,
/// from the pure-Rust `libm` crate (what the FMUs use) against this platform's C library
/// (std's f64 methods), in ns per call over arguments in the models' ranges.
fn maths_cost() {
    use std::hint::black_box;
    type F = fn(f64) -> f64;
    let time = |f: &dyn Fn(f64) -> f64, lo: f64, hi: f64| -> f64 {
        let step = (hi - lo) / MATHS_CALLS as f64;
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t0 = Instant::now();
            let mut acc = 0.0;
            for i in 0..MATHS_CALLS {
                acc += f(black_box(lo + i as f64 * step));
            }
            black_box(acc);
            best = best.min(t0.elapsed().as_secs_f64());
        }
        best / MATHS_CALLS as f64 * 1e9
    };
    let cases: [(&str, F, F, f64, f64); 9] = [
        ("cos", libm::cos, f64::cos, 0.0, 1e4),
        (
            "sin+cos",
            |x| {
                let (s, c) = libm::sincos(x);
                s + c
            },
            |x| {
                let (s, c) = x.sin_cos();
                s + c
            },
            0.0,
            1e4,
        ),
        ("exp", libm::exp, f64::exp, -50.0, 0.0),
        ("log1p", libm::log1p, f64::ln_1p, 0.0, 10.0),
        ("tanh", libm::tanh, f64::tanh, 0.0, 20.0),
        ("sinh", libm::sinh, f64::sinh, 0.0, 20.0),
        ("atanh", libm::atanh, f64::atanh, 0.0, 0.999),
        (
            "atan2(x, 1.5)",
            |x| libm::atan2(x, 1.5),
            |x| x.atan2(1.5),
            -5.0,
            5.0,
        ),
        (
            "pow(x, 1/8)",
            |x| libm::pow(x, 0.125),
            |x| x.powf(0.125),
            1e-6,
            1e3,
        ),
    ];
    println!("Transcendental functions: pure-Rust libm (the FMUs) vs this platform's C library, ns per call (best of 5 x {MATHS_CALLS})");
    println!(
        "{:<16} {:>8} {:>8} {:>7}",
        "function", "libm", "C lib", "ratio"
    );
    for (name, ours, theirs, lo, hi) in cases {
        let (a, b) = (time(&ours, lo, hi), time(&theirs, lo, hi));
        println!("{name:<16} {a:>8.2} {b:>8.2} {:>7.2}", a / b);
    }
}

fn main() -> ExitCode {
    match bench() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_codegen::guid;

    #[test]
    fn counters_from_a_log_line() {
        let line = "t = 100: solver exact (DOP853, rtol 1e-8): 20001 steps, 0 rejected, 260013 rhs evaluations, next h 5e-3 s";
        assert_eq!(parse_counters(line), (Some(20001), Some(260013)));
        assert_eq!(parse_counters("no counters"), (None, None));
    }

    #[test]
    fn description_of_the_template() {
        let t = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../modelDescription.xml.in"
        ))
        .unwrap();
        let d = experiment(&t).unwrap();
        assert_eq!(d.vr("x").unwrap(), 20);
        assert_eq!(d.solvers[0], ("exact".to_string(), 1));
        assert_eq!((d.start, d.stop, d.step), (0.0, 100.0, 0.005));
        assert_eq!(d.guid, guid::guid_of_template(&t));
        assert_eq!(d.model_identifier, "WheelsetBogie");
    }
}
