//! `cargo xtask <command>`: the project's automation, in Rust instead of shell scripts.
//!
//! - `fmu`: build the release libraries and package every FMU of the repository:
//!   `target/fmu/TractionDrive.fmu`, `TractionControl.fmu`, `WheelsetBogie.fmu` (one path
//!   a line, WheelsetBogie's last), then each `ssp/<Name>/SystemStructure.ssd` with the
//!   FMUs it references as `target/fmu/<Name>.ssp` (the coupled system, WheelsetDrive,
//!   and its falling-branch configuration, WheelsetDriveSlip)
//! - `demo`: the main job: build the FMU, simulate through fmpy, write the report
//!   (`results/index.html` with its plots and CSV, the adhesion answer beside the allowed
//!   GPE), print a summary; refreshes the pictures in `docs/` that the README and the
//!   FMU's documentation show
//! - `bench`: time the FMU in-process through the C ABI (the `bench` crate), scipy's
//!   solve_ivp and fmpy (`python -m wheelsetbogie.bench`); prints one table
//! - `study --vehicle FILE.toml [--out DIR]`: the allowed-GPE study of any vehicle
//!   (`python -m wheelsetbogie.study`); exits with the study's status (2: bad input)
//! - `fuzz`: a bounded libFuzzer campaign (`fuzz/`, cargo-fuzz) on each of the six fuzz
//!   targets; prints executions, corpus size and the distinct crashes
//! - `test`: everything the README's test command promises: install what is missing,
//!   run the Rust tests, package the FMU, run the Python tests in real importers
//!
//! Prerequisites are installed on demand (libclang for bindgen, a Python venv from the
//! pinned `python/requirements.txt`), so both README commands work on a fresh machine.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use fmi_codegen::guid;

mod crosscheck;
mod instructions;
mod platforms;
#[cfg(test)]
mod tidy;
use platforms::Platform;

const MODEL: &str = "WheelsetBogie";

/// One FMU of the repository: what building and packaging it needs.
struct FmuModel {
    /// modelIdentifier: the archive's and the binary's name.
    id: &'static str,
    /// Cargo package.
    package: &'static str,
    /// The crate's library name (`lib<name>.a` is its staticlib).
    crate_name: &'static str,
    /// The crate's directory (relative to the root), holding `modelDescription.xml.in`,
    /// `docs/index.html` (with the pictures it shows) and the `Cargo.toml` with its version.
    dir: &'static str,
}

/// Every FMU that `cargo xtask fmu` packages, in packaging order: WheelsetBogie last, so
/// the last line of the command's output stays its path.
const MODELS: &[FmuModel] = &[
    FmuModel {
        id: "TractionDrive",
        package: "traction-drive",
        crate_name: "traction_drive",
        dir: "crates/traction-drive",
    },
    FmuModel {
        id: "TractionControl",
        package: "traction-control",
        crate_name: "traction_control",
        dir: "crates/traction-control",
    },
    FmuModel {
        id: MODEL,
        package: "wheelset-bogie",
        crate_name: "wheelset_bogie",
        dir: "",
    },
];

type Result<T = ()> = std::result::Result<T, String>;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let r = match args.first().map(String::as_str) {
        Some("fmu") => fmus().map(|ps| ps.iter().for_each(|p| println!("{}", p.display()))),
        Some("demo") => demo(&args[1..]),
        Some("bench") => bench(),
        Some("coupled") => coupled(&args[1..]),
        Some("study") => return study(&args[1..]),
        Some("test") => test(),
        Some("fuzz") => fuzz(&args[1..]),
        Some("prereqs") => match args.get(1).map(String::as_str) {
            None => prerequisites(),
            Some("--win64") => ensure_win64(),
            Some(other) => Err(format!("prereqs: unknown option {other} (only --win64)")),
        },
        _ => Err("usage: cargo xtask <fmu|demo|coupled|study|bench|test|prereqs>\n  fmu    build and package target/fmu/{TractionDrive,TractionControl,WheelsetBogie}.fmu\n  demo   build, simulate, write the report results/index.html (plots, CSV) and print a summary\n  coupled  the coupled system (wheelset + drive + controller): run-up scenario and convergence table\n  study  --vehicle FILE.toml [--out DIR]: the allowed-GPE study of any vehicle\n  bench  time the FMU through the C ABI, scipy and fmpy; print one table\n  test   install what is missing, run all Rust and Python tests\n  fuzz   [--seconds N] [--targets a,b] [--update-seeds]: a bounded libFuzzer campaign on every fuzz target\n  prereqs  install libclang, the Python environment and the win64 cross toolchain with Wine\n  prereqs --win64  install the win64 cross toolchain and Wine only".into()),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| if p.is_absolute() { p } else { root().join(p) })
        .unwrap_or_else(|| root().join("target"))
}

fn run(cmd: &mut Command) -> Result {
    eprintln!("xtask: running {}", shown(cmd));
    let status = cmd
        .status()
        .map_err(|e| format!("cannot start {cmd:?}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{cmd:?} failed with {status}"))
    }
}

/// A command as the log shows it: in full, unless it is a linker line of dozens of
/// symbols, which is cut after its first arguments (a failure still prints it whole).
fn shown(cmd: &Command) -> String {
    const MOST: usize = 12;
    let args: Vec<_> = cmd.get_args().collect();
    if args.len() <= MOST {
        return format!("{cmd:?}");
    }
    let head: Vec<String> = args[..MOST].iter().map(|a| format!("{a:?}")).collect();
    format!(
        "{:?} {} … ({} more arguments)",
        cmd.get_program(),
        head.join(" "),
        args.len() - MOST
    )
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root());
    c
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

fn on_debian() -> bool {
    Path::new("/etc/debian_version").exists()
}

fn apt_install(packages: &[&str], why: &str) -> Result {
    if !(on_debian() && is_root()) {
        return Err(format!(
            "{why} is missing. Install it: on Debian/Ubuntu `sudo apt-get install {}`; on Fedora `sudo dnf install clang-devel python3`; on macOS the Xcode command line tools (libclang) and python3",
            packages.join(" ")
        ));
    }
    eprintln!("xtask: installing {} ({why})", packages.join(" "));
    run(Command::new("apt-get").args(["update", "-qq"]))?;
    run(Command::new("apt-get")
        .args(["install", "-y", "-qq", "--no-install-recommends"])
        .args(packages)
        .env("DEBIAN_FRONTEND", "noninteractive"))
}

/// bindgen (through fmi-sys) needs libclang at build time.
/// Whether a file name is one that bindgen's clang-sys loads: `libclang.so`,
/// `libclang.so.N`, `libclang-N.so`, `libclang-N.so.M` (not `libclang-cpp.so.N`, the
/// C++ library that Debian installs without the C one).
fn is_libclang(name: &str) -> bool {
    name == "libclang.so"
        || name.starts_with("libclang.so.")
        || name.strip_prefix("libclang-").is_some_and(|rest| {
            rest.starts_with(|c: char| c.is_ascii_digit()) && rest.contains(".so")
        })
}

fn ensure_libclang() -> Result {
    if std::env::var_os("LIBCLANG_PATH").is_some() {
        return Ok(());
    }
    let found = [
        "/usr/lib",
        "/usr/lib64",
        "/usr/local/lib",
        "/usr/lib/x86_64-linux-gnu",
    ]
    .iter()
    .chain(&[
        "/usr/lib/llvm-14/lib",
        "/usr/lib/llvm-15/lib",
        "/usr/lib/llvm-16/lib",
    ])
    .any(|d| {
        std::fs::read_dir(d).is_ok_and(|rd| {
            rd.flatten()
                .any(|e| is_libclang(&e.file_name().to_string_lossy()))
        })
    }) || Command::new("sh")
        .args(["-c", "ldconfig -p | grep -q 'libclang[-.0-9]*so'"])
        .status()
        .is_ok_and(|s| s.success());
    if found {
        return Ok(());
    }
    apt_install(
        &["libclang-dev"],
        "libclang (needed by bindgen to build the FMI bindings)",
    )
}

fn venv_dir() -> PathBuf {
    target_dir().join("venv")
}

fn python() -> PathBuf {
    venv_dir().join("bin").join("python")
}

/// The Python environment for the demo and the importer tests, from pinned requirements.
fn ensure_venv() -> Result {
    let req = root().join("python").join("requirements.txt");
    let wanted = std::fs::read_to_string(&req).map_err(|e| format!("{}: {e}", req.display()))?;
    let stamp = venv_dir().join("requirements.installed");
    if python().exists() && std::fs::read_to_string(&stamp).ok().as_deref() == Some(&wanted) {
        return link_python_package();
    }
    let base = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    if !python().exists() {
        let made = Command::new(&base)
            .args(["-m", "venv"])
            .arg(venv_dir())
            .status()
            .is_ok_and(|s| s.success());
        if !made {
            apt_install(
                &["python3", "python3-venv", "python3-pip"],
                "python3 with venv",
            )?;
            let _ = std::fs::remove_dir_all(venv_dir());
            run(Command::new(&base).args(["-m", "venv"]).arg(venv_dir()))?;
        }
    }
    run(Command::new(python())
        .args(["-m", "pip", "install", "--quiet", "-r"])
        .arg(&req))?;
    std::fs::write(&stamp, wanted).map_err(|e| e.to_string())?;
    link_python_package()
}

/// Puts `python/` on the venv's import path with a `.pth` file (what an editable
/// install does, without a build backend to fetch), so `python -m wheelsetbogie.study`
/// works from any directory.
fn link_python_package() -> Result {
    let out = Command::new(python())
        .args([
            "-c",
            "import sysconfig; print(sysconfig.get_paths()['purelib'])",
        ])
        .output()
        .map_err(|e| format!("cannot run the venv's python: {e}"))?;
    let site = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    let pth = site.join("wheelsetbogie.pth");
    let line = format!("{}\n", root().join("python").display());
    if std::fs::read_to_string(&pth).ok().as_deref() != Some(line.as_str()) {
        std::fs::write(&pth, line).map_err(|e| format!("{}: {e}", pth.display()))?;
    }
    Ok(())
}

fn prerequisites() -> Result {
    ensure_libclang()?;
    ensure_venv()?;
    ensure_win64()
}

/// On a Linux host: MinGW-w64 (the win64 linker), Wine (to test the DLLs) and Rust's std
/// for the win64 target (rustup).
fn ensure_win64() -> Result {
    if !cfg!(target_os = "linux") {
        return Ok(());
    }
    let have_gcc = Command::new(platforms::MINGW_GCC)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have_gcc || !platforms::wine64().exists() {
        apt_install(
            platforms::WIN64_PACKAGES,
            "the win64 cross toolchain (MinGW-w64) and Wine",
        )?;
    }
    platforms::install_win64_rust_std(apt_install)
}

fn crate_version(dir: &Path) -> Result<String> {
    let toml = std::fs::read_to_string(dir.join("Cargo.toml")).map_err(|e| e.to_string())?;
    let pkg = toml
        .split("[package]")
        .nth(1)
        .ok_or("no [package] in Cargo.toml")?;
    pkg.lines()
        .find_map(|l| l.trim().strip_prefix("version = \"")?.strip_suffix('"'))
        .map(str::to_string)
        .ok_or_else(|| "no version in Cargo.toml".into())
}

/// UTC now as `YYYY-MM-DDThh:mm:ssZ` (xs:dateTime), without a date crate.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The packaged model description: the template with its placeholders filled.
pub fn model_description(template: &str, version: &str, date: &str) -> String {
    template
        .replace("{{GUID}}", &guid::guid_of_template(template))
        .replace("{{VERSION}}", version)
        .replace("{{GENERATION_DATE_AND_TIME}}", date)
}

/// Builds and packages every FMU for the host's platform only (what the demo and the
/// coupled study need); WheelsetBogie's path.
fn fmu() -> Result<PathBuf> {
    let (platforms, _) = platforms::buildable();
    fmus_for(&platforms[..1])?
        .pop()
        .ok_or_else(|| "no FMU packaged".into())
}

/// Builds and packages every FMU for every platform this host can build; says in one
/// line which platform it left out and how to install what it needs.
fn fmus() -> Result<Vec<PathBuf>> {
    let (platforms, left_out) = platforms::buildable();
    if let Some(line) = &left_out {
        eprintln!("{line}");
    }
    fmus_for(&platforms)
}

/// Builds the binaries of all [`MODELS`] for `platforms`, packages each model as
/// `target/fmu/<modelIdentifier>.fmu` and the systems of `ssp/`; the FMUs' paths in
/// [`MODELS`] order.
fn fmus_for(platforms: &[Platform]) -> Result<Vec<PathBuf>> {
    ensure_libclang()?;
    let mut binaries: Vec<Vec<(Platform, PathBuf)>> = MODELS.iter().map(|_| Vec::new()).collect();
    for p in platforms {
        for (i, b) in platforms::build(p, MODELS)?.into_iter().enumerate() {
            binaries[i].push((*p, b));
        }
    }
    let out_dir = target_dir().join("fmu");
    std::fs::create_dir_all(&out_dir).map_err(|e| e.to_string())?;
    let date = utc_now();
    let paths = MODELS
        .iter()
        .zip(&binaries)
        .map(|(m, b)| package_model(m, b, &out_dir, &date))
        .collect::<Result<Vec<_>>>()?;
    for ssp in package_ssps(&out_dir)? {
        eprintln!("xtask: packaged {}", ssp.display());
    }
    Ok(paths)
}

/// Packages every `ssp/<Name>/SystemStructure.ssd` as `target/fmu/<Name>.ssp`: the
/// description plus each FMU that it references as `source="resources/<X>.fmu"`, taken
/// from the FMUs just packaged in `out_dir` (a reference to any other FMU is an error).
fn package_ssps(out_dir: &Path) -> Result<Vec<PathBuf>> {
    let mut made = Vec::new();
    let Ok(entries) = std::fs::read_dir(root().join("ssp")) else {
        return Ok(made);
    };
    let mut dirs: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    dirs.sort();
    for dir in dirs {
        let ssd_path = dir.join("SystemStructure.ssd");
        let Ok(ssd) = std::fs::read_to_string(&ssd_path) else {
            continue;
        };
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let path = out_dir.join(format!("{name}.ssp"));
        let file = std::fs::File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut zip = zip::ZipWriter::new(file);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        let mut add = |entry: &str, data: &[u8]| -> Result {
            zip.start_file(entry, opts).map_err(|e| e.to_string())?;
            zip.write_all(data).map_err(|e| e.to_string())
        };
        add("SystemStructure.ssd", ssd.as_bytes())?;
        for source in ssd_sources(&ssd)? {
            let fmu = source
                .strip_prefix("resources/")
                .filter(|f| f.ends_with(".fmu") && !f.contains('/'))
                .ok_or_else(|| {
                    format!(
                        "{}: source {source:?} is not resources/<X>.fmu",
                        ssd_path.display()
                    )
                })?;
            let data = std::fs::read(out_dir.join(fmu)).map_err(|e| {
                format!(
                    "{}: {fmu} is not one of the packaged FMUs: {e}",
                    ssd_path.display()
                )
            })?;
            add(&source, &data)?;
        }
        zip.finish().map_err(|e| e.to_string())?;
        made.push(path);
    }
    Ok(made)
}

/// The `source` attributes of the `ssd:Component` elements of a system structure description.
fn ssd_sources(ssd: &str) -> Result<Vec<String>> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(ssd);
    let mut sources = Vec::new();
    loop {
        match reader.read_event().map_err(|e| e.to_string())? {
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"ssd:Component" => {
                for a in e.attributes().flatten() {
                    if a.key.as_ref() == b"source" {
                        sources.push(a.unescape_value().map_err(|e| e.to_string())?.into_owned());
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    sources.sort();
    sources.dedup();
    Ok(sources)
}

/// Packages one model with its built binaries (platform, path).
fn package_model(
    m: &FmuModel,
    binaries: &[(Platform, PathBuf)],
    out_dir: &Path,
    date: &str,
) -> Result<PathBuf> {
    let dir = root().join(m.dir);
    let template = std::fs::read_to_string(dir.join("modelDescription.xml.in"))
        .map_err(|e| format!("{}/modelDescription.xml.in: {e}", m.dir))?;
    let version = crate_version(&dir)?;
    let xml = model_description(&template, &version, date);
    let docs = dir.join("docs");
    let doc = std::fs::read_to_string(docs.join("index.html"))
        .map_err(|e| format!("{}: {e}", docs.join("index.html").display()))?
        .replace("{{VARIABLES_TABLE}}", &variables_table(&template)?)
        .replace("{{VERSION}}", &version);
    let path = out_dir.join(format!("{}.fmu", m.id));
    let binaries = binaries
        .iter()
        .map(|(p, b)| {
            let data = std::fs::read(b).map_err(|e| format!("{}: {e}", b.display()))?;
            Ok((format!("binaries/{}/{}.{}", p.folder, m.id, p.ext), data))
        })
        .collect::<Result<Vec<_>>>()?;

    let images = documentation_images(&docs)?;
    package(&path, m.id, &xml, &binaries, &doc, &images)?;
    eprintln!(
        "xtask: packaged {} (GUID {})",
        path.display(),
        guid::guid_of_template(&template)
    );
    Ok(path)
}

/// Writes the FMU archive: description, binaries (archive path, bytes), documentation (index.html plus the
/// images it shows, next to it in `documentation/`) and an empty-but-present resources
/// folder.
fn package(
    path: &Path,
    id: &str,
    xml: &str,
    binaries: &[(String, Vec<u8>)],
    doc: &str,
    images: &[(String, Vec<u8>)],
) -> Result {
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let mut add = |name: &str, data: &[u8]| -> Result {
        zip.start_file(name, opts).map_err(|e| e.to_string())?;
        zip.write_all(data).map_err(|e| e.to_string())
    };
    add("modelDescription.xml", xml.as_bytes())?;
    for (name, data) in binaries {
        add(name, data)?;
    }
    add("documentation/index.html", doc.as_bytes())?;
    for (name, data) in images {
        add(&format!("documentation/{name}"), data)?;
    }
    add(
        "resources/README.txt",
        format!("{id} needs no resources; this folder exists because some importers expect it.\n")
            .as_bytes(),
    )?;
    zip.finish().map_err(|e| e.to_string())?;
    Ok(())
}

/// Every `*.png` in `docs/` (name, bytes), sorted by name: the pictures that the FMU's
/// documentation shows (the resonance curve, written by `cargo xtask demo`).
fn documentation_images(docs: &Path) -> Result<Vec<(String, Vec<u8>)>> {
    let mut images = Vec::new();
    for entry in std::fs::read_dir(docs).map_err(|e| format!("{}: {e}", docs.display()))? {
        let path = entry.map_err(|e| e.to_string())?.path();
        if path.extension().is_some_and(|x| x == "png") {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let data = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            images.push((name, data));
        }
    }
    images.sort();
    Ok(images)
}

fn demo(args: &[String]) -> Result {
    ensure_venv()?;
    let fmu = fmu()?;
    let out = root().join("results");
    run(Command::new(python())
        .args(["-m", "wheelsetbogie.demo"])
        .arg("--fmu")
        .arg(&fmu)
        .arg("--out")
        .arg(&out)
        .arg("--docs")
        .arg(root().join("docs"))
        .args(args))
}

/// The coupled system through the scripted fmpy master (`python -m wheelsetbogie.coupled`): the run-up
/// through the GPE resonance with and without GPE, and the coupling error against H.
/// Extra arguments go to the script (`--help` lists them).
fn coupled(args: &[String]) -> Result {
    ensure_venv()?;
    let fmu = fmu()?;
    let dir = fmu.parent().ok_or("the FMU has no directory")?;
    let args: Vec<&str> = if args.is_empty() {
        vec!["--scenario", "--convergence"]
    } else {
        args.iter().map(String::as_str).collect()
    };
    run(Command::new(python())
        .args(["-m", "wheelsetbogie.coupled"])
        .arg("--fmu-dir")
        .arg(dir)
        .args(args))
}

/// The benchmark: the library through the C ABI (the `bench` binary), then scipy and
/// fmpy (`python -m wheelsetbogie.bench`), which prints the combined table. Figures only, no asserts.
fn bench() -> Result {
    ensure_venv()?;
    let fmu = fmu()?;
    run(cargo().args(["build", "--release", "--package", "bench"]))?;
    let out = target_dir().join("bench");
    std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
    let (tsv, reference) = (out.join("fmu.tsv"), out.join("reference_x.f64"));
    run(Command::new(target_dir().join("release").join("bench"))
        .arg("--lib")
        .arg(platforms::binary_path(
            &platforms::LINUX64,
            MODELS.last().unwrap(),
        ))
        .arg("--description")
        .arg(root().join("modelDescription.xml.in"))
        .arg("--tsv")
        .arg(&tsv)
        .arg("--reference")
        .arg(&reference))?;
    if instructions::have_valgrind() {
        instructions::print(
            &target_dir().join("release").join("bench"),
            &platforms::binary_path(&platforms::LINUX64, MODELS.last().unwrap()),
            &root().join("modelDescription.xml.in"),
            &out,
        )?;
    } else {
        eprintln!("xtask: valgrind is not installed: no instruction counts");
    }
    run(Command::new(python())
        .args(["-m", "wheelsetbogie.bench"])
        .arg("--fmu")
        .arg(&fmu)
        .arg("--fmu-results")
        .arg(&tsv)
        .arg("--reference")
        .arg(&reference))
}

/// The allowed-GPE study (`python -m wheelsetbogie.study`) on the freshly built FMU.
/// Relative paths are the caller's (cargo keeps the working directory); the study's
/// exit status is passed on, so a bad vehicle file exits 2.
fn study(args: &[String]) -> ExitCode {
    let fmu = match ensure_venv().and_then(|()| fmu()) {
        Ok(fmu) => fmu,
        Err(e) => {
            eprintln!("xtask: {e}");
            return ExitCode::FAILURE;
        }
    };
    let status = Command::new(python())
        .args(["-m", "wheelsetbogie.study", "--fmu"])
        .arg(&fmu)
        .args(args)
        .status();
    match status {
        Ok(s) => ExitCode::from(s.code().map_or(1, |c| c.clamp(0, 255) as u8)),
        Err(e) => {
            eprintln!("xtask: cannot start the study: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Everything the README's test command promises. The win64 part (exports, the Rust
/// tests under Wine, the C importer on both platforms) needs `prerequisites`' cross
/// toolchain, which it installs.
fn test() -> Result {
    prerequisites()?;
    run(cargo().args(["test", "--workspace", "--all-targets"]))?;
    // Every doc comment renders: a unit such as [m] read as a broken link fails here.
    run(cargo()
        .env("RUSTDOCFLAGS", "-D warnings")
        .args(["doc", "--no-deps", "--workspace"]))?;
    // Lint and type checks of all of python/, the package and its tests (seconds; the
    // caches live in target/).
    let (package, tests) = (
        root().join("python").join("wheelsetbogie"),
        root().join("python").join("tests"),
    );
    let config = root().join("python").join("pyproject.toml");
    run(Command::new(python())
        .args(["-m", "ruff", "check", "--no-cache", "--config"])
        .arg(&config)
        .arg(&package)
        .arg(&tests))?;
    run(Command::new(python())
        .args(["-m", "mypy", "--config-file"])
        .arg(&config)
        .arg("--cache-dir")
        .arg(target_dir().join("mypy_cache"))
        .arg(&package)
        .arg(&tests))?;
    let (platforms, left_out) = platforms::buildable();
    if let Some(line) = left_out {
        return Err(format!("{line} (the tests need it)"));
    }
    let fmus = fmus()?;
    let binaries: Vec<_> = platforms
        .iter()
        .flat_map(|p| MODELS.iter().map(|m| (*p, platforms::binary_path(p, m))))
        .collect();
    platforms::check_exports(&binaries)?;
    for (p, b) in &binaries {
        if *p == platforms::WIN64 {
            let dlls = platforms::imported_dlls(b)?;
            let foreign: Vec<_> = dlls
                .iter()
                .filter(|d| !platforms::WINDOWS_SYSTEM_DLLS.contains(&d.as_str()))
                .collect();
            if !foreign.is_empty() {
                return Err(format!(
                    "{} imports DLLs that Windows does not have: {foreign:?}",
                    b.display()
                ));
            }
            eprintln!(
                "xtask: {} imports system DLLs only: {}",
                b.display(),
                dlls.join(" ")
            );
        }
    }
    crosscheck::rust_tests_under_wine()?;
    crosscheck::compare_platforms(&fmus)?;
    let folders: Vec<&str> = platforms.iter().map(|p| p.folder).collect();
    run(Command::new(python())
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(root().join("python").join("tests"))
        .env("WHEELSET_FMU", fmus.last().unwrap())
        .env("FMU_PLATFORMS", folders.join(",")))
}

/// The variables of the description as an HTML table, for the FMU's documentation:
/// generated from the same file as everything else, so it cannot drift.
fn variables_table(template: &str) -> Result<String> {
    let d = fmi_codegen::Description::parse(template).map_err(|e| e.to_string())?;
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    // The numbers as the author wrote them (5e-4, not 0.0005).
    fn text(n: &Option<fmi_codegen::Number>) -> &str {
        n.as_ref().map_or("", |n| n.text.as_str())
    }
    let mut rows = String::new();
    for v in &d.variables {
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(&v.name),
            esc(v.causality.as_xml()),
            esc(v.base_type.as_xml()),
            esc(v.unit.as_deref().unwrap_or_default()),
            esc(text(&v.start)),
            esc(text(&v.min)),
            esc(text(&v.max)),
            esc(&v.description),
        ));
    }
    Ok(format!(
        "<table>\n<tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>\n{rows}</table>"
    ))
}

/// The libFuzzer targets of `fuzz/Cargo.toml`: each FMU's call sequences and its
/// mutated serialized states.
const FUZZ_TARGETS: [&str; 6] = [
    "wheelset_calls",
    "wheelset_states",
    "drive_calls",
    "drive_states",
    "control_calls",
    "control_states",
];

/// What one target's campaign did.
struct Campaign {
    target: String,
    executions: u64,
    corpus: u64,
    seconds: u64,
    crashes: Vec<(String, usize, PathBuf)>,
}

/// `cargo xtask fuzz [--seconds N] [--targets a,b] [--update-seeds]`: builds the
/// targets with cargo-fuzz (on stable through RUSTC_BOOTSTRAP=1: cargo-fuzz needs
/// `-Z` sanitizer flags), runs each for N seconds (default 20) in libFuzzer's fork mode
/// so that a crash does not end the campaign, replays every crash to name the
/// invariant it broke, and prints one table. Fails when anything crashed.
fn fuzz(args: &[String]) -> Result {
    let mut seconds = 20u64;
    let mut targets: Vec<String> = FUZZ_TARGETS.iter().map(|s| s.to_string()).collect();
    let mut update_seeds = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seconds" => {
                seconds = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .ok_or("--seconds needs a whole number of seconds")?
            }
            "--targets" => {
                targets = it
                    .next()
                    .ok_or("--targets needs a comma-separated list")?
                    .split(',')
                    .map(str::to_string)
                    .collect();
                if let Some(t) = targets.iter().find(|t| !FUZZ_TARGETS.contains(&t.as_str())) {
                    return Err(format!(
                        "unknown fuzz target {t}; the targets are {}",
                        FUZZ_TARGETS.join(", ")
                    ));
                }
            }
            "--update-seeds" => update_seeds = true,
            other => {
                return Err(format!(
                    "unknown option {other} (fuzz [--seconds N] [--targets a,b] [--update-seeds])"
                ))
            }
        }
    }
    let has_cargo_fuzz = cargo()
        .args(["fuzz", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_cargo_fuzz {
        eprintln!("xtask: cargo-fuzz is missing; installing it from crates.io");
        run(cargo().args(["install", "cargo-fuzz", "--locked"]))?;
    }
    let fuzz_dir = root().join("fuzz");
    let work = target_dir().join("fuzz");
    run(cargo()
        .current_dir(&fuzz_dir)
        .env("RUSTC_BOOTSTRAP", "1")
        .args(["fuzz", "build", "--target-dir"])
        .arg(&work))?;
    let host = String::from_utf8_lossy(
        &Command::new("rustc")
            .arg("-vV")
            .output()
            .map_err(|e| format!("rustc -vV: {e}"))?
            .stdout,
    )
    .lines()
    .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
    .ok_or("rustc -vV names no host triple")?;
    let bin_dir = work.join(&host).join("release");
    let mut results = Vec::new();
    for t in &targets {
        results.push(fuzz_one(
            &bin_dir.join(t),
            t,
            &fuzz_dir,
            &work,
            seconds,
            update_seeds,
        )?);
    }
    println!("\nfuzz campaign, {seconds} s per target (libFuzzer fork mode, AddressSanitizer + LeakSanitizer):");
    println!(
        "{:<16} {:>11} {:>7} {:>6} {:>8}",
        "target", "executions", "corpus", "time", "crashes"
    );
    let mut any = false;
    for c in &results {
        let n: usize = c.crashes.iter().map(|x| x.1).sum();
        println!(
            "{:<16} {:>11} {:>7} {:>5}s {:>8}",
            c.target, c.executions, c.corpus, c.seconds, n
        );
        for (sig, count, example) in &c.crashes {
            any = true;
            println!(
                "    {count:>3} x {sig}\n          e.g. {}",
                example.display()
            );
        }
    }
    println!(
        "replay one: {}/<target> <file>; the panic message lists the calls",
        bin_dir.display()
    );
    if any {
        Err("the fuzz campaign found failures (above)".into())
    } else {
        Ok(())
    }
}

fn fuzz_one(
    bin: &Path,
    target: &str,
    fuzz_dir: &Path,
    work: &Path,
    seconds: u64,
    update_seeds: bool,
) -> Result<Campaign> {
    let seeds = fuzz_dir.join("corpus").join(target);
    let corpus = work.join("corpus").join(target);
    let artifacts = work.join("artifacts").join(target);
    let _ = std::fs::remove_dir_all(&artifacts);
    for d in [&seeds, &corpus, &artifacts] {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    eprintln!("xtask: fuzzing {target} for {seconds} s");
    let out = Command::new(bin)
        .args([
            "-fork=1",
            "-ignore_crashes=1",
            "-ignore_timeouts=1",
            "-ignore_ooms=1",
            "-timeout=10",
            "-rss_limit_mb=2048",
            "-max_len=2048",
        ])
        .arg(format!("-max_total_time={seconds}"))
        .arg(format!("-artifact_prefix={}/", artifacts.display()))
        .arg(&corpus)
        .arg(&seeds)
        .output()
        .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
    let log = String::from_utf8_lossy(&out.stderr);
    // Fork mode's status lines: "#1234: cov: .. ft: .. corp: 56 exec/s: .. oom/timeout/crash: 0/0/3 time: 20s ..".
    let field = |line: &str, key: &str| -> Option<u64> {
        let rest = line.split(key).nth(1)?.trim_start();
        rest.split(|c: char| !c.is_ascii_digit())
            .next()?
            .parse()
            .ok()
    };
    let status = log
        .lines()
        .rev()
        .find(|l| l.starts_with('#') && l.contains("corp:"))
        .unwrap_or("");
    let executions = status
        .trim_start_matches('#')
        .split(':')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    let corpus_size = field(status, "corp:").unwrap_or(0);
    let time = field(status, "time:").unwrap_or(seconds);
    let mut crashes: Vec<(String, usize, PathBuf)> = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&artifacts)
        .map_err(|e| e.to_string())?
        .flatten()
        .map(|e| e.path())
        .collect();
    files.sort();
    for f in files.iter().take(60) {
        let sig = crash_signature(bin, f);
        match crashes.iter_mut().find(|c| c.0 == sig) {
            Some(c) => c.1 += 1,
            None => crashes.push((sig, 1, f.clone())),
        }
    }
    if update_seeds {
        // A minimal set of small inputs with the coverage of the campaign's corpus.
        let fresh = work.join("seeds-new").join(target);
        let _ = std::fs::remove_dir_all(&fresh);
        std::fs::create_dir_all(&fresh).map_err(|e| e.to_string())?;
        run(Command::new(bin)
            .args(["-merge=1", "-max_len=512"])
            .arg(&fresh)
            .arg(&corpus)
            .arg(&seeds))?;
        // Committed seeds stay small: the 32 longest inputs (the deepest programs).
        let mut kept: Vec<(u64, PathBuf)> = std::fs::read_dir(&fresh)
            .map_err(|e| e.to_string())?
            .flatten()
            .map(|e| (e.metadata().map_or(0, |m| m.len()), e.path()))
            .collect();
        kept.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        for (_, p) in kept.iter().skip(32) {
            let _ = std::fs::remove_file(p);
        }
        let _ = std::fs::remove_dir_all(&seeds);
        std::fs::rename(&fresh, &seeds).map_err(|e| e.to_string())?;
    }
    Ok(Campaign {
        target: target.to_string(),
        executions,
        corpus: corpus_size,
        seconds: time,
        crashes,
    })
}

/// What a crash input breaks, replayed once: the harness's invariant line, or the
/// sanitizer's or libFuzzer's verdict; digits dropped so that crashes group.
fn crash_signature(bin: &Path, input: &Path) -> String {
    let Ok(out) = Command::new(bin).arg("-timeout=10").arg(input).output() else {
        return "could not replay".into();
    };
    let log = String::from_utf8_lossy(&out.stderr);
    let line = log
        .lines()
        .find(|l| l.starts_with("fuzz invariant"))
        .or_else(|| log.lines().find(|l| l.contains("ERROR: LeakSanitizer")))
        .or_else(|| log.lines().find(|l| l.contains("ERROR: AddressSanitizer")))
        .or_else(|| {
            log.lines()
                .find(|l| l.contains("ALARM: working on the last Unit"))
                .map(|_| "timeout (a single input ran over 10 s)")
        })
        .unwrap_or(if out.status.success() {
            "does not reproduce"
        } else {
            "crash without a message"
        });
    line.chars()
        .filter(|c| !c.is_ascii_digit())
        .take(160)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn libclang_names() {
        for yes in [
            "libclang.so",
            "libclang.so.1",
            "libclang-14.so",
            "libclang-14.so.1",
        ] {
            assert!(is_libclang(yes), "{yes}");
        }
        for no in [
            "libclang-cpp.so.14",
            "libclang-cpp.so",
            "libclangBasic.a",
            "libclang.a",
        ] {
            assert!(!is_libclang(no), "{no}");
        }
    }

    #[test]
    fn packaged_description_carries_the_template_guid() {
        let t = std::fs::read_to_string(root().join("modelDescription.xml.in")).unwrap();
        let xml = model_description(&t, "1.2.3", "2026-01-01T00:00:00Z");
        assert!(xml.contains(&format!("guid=\"{}\"", guid::guid_of_template(&t))));
        assert!(!xml.contains("{{"), "a placeholder was left unfilled");
        let table = variables_table(&t).unwrap();
        assert!(
            table.contains("<code>wheel_speed</code>") && table.contains("<code>solver</code>")
        );
        // Any change of the interface changes the GUID.
        let changed = t.replace("name=\"M\"", "name=\"M_in\"");
        assert_ne!(guid::guid_of_template(&changed), guid::guid_of_template(&t));
    }

    /// Every picture that docs/index.html shows is packaged next to it, the resonance
    /// curve among them.
    #[test]
    fn documentation_pictures_are_packaged() {
        let docs = root().join("docs");
        let index = std::fs::read_to_string(docs.join("index.html")).unwrap();
        let shown: Vec<&str> = index
            .split("<img src=\"")
            .skip(1)
            .map(|rest| &rest[..rest.find('"').unwrap()])
            .collect();
        assert!(shown.contains(&"resonance_curve.png"), "{shown:?}");

        let images = documentation_images(&docs).unwrap();
        let path = std::env::temp_dir().join(format!("xtask-test-{}.fmu", std::process::id()));
        let binary = vec![("binaries/linux64/x.so".to_string(), b"\x7fELF".to_vec())];
        package(&path, MODEL, "<xml/>", &binary, &index, &images).unwrap();
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
        for name in &shown {
            let mut entry = zip
                .by_name(&format!("documentation/{name}"))
                .unwrap_or_else(|_| panic!("{name} is shown but not packaged"));
            let mut data = Vec::new();
            std::io::Read::read_to_end(&mut entry, &mut data).unwrap();
            assert_eq!(data, std::fs::read(docs.join(name)).unwrap(), "{name}");
        }
        assert!(zip.by_name("documentation/index.html").is_ok());
        std::fs::remove_file(&path).unwrap();
    }

    /// Each packaged model's template names it, its crate builds the library the
    /// packaging reads, and its documentation has the placeholders packaging fills.
    #[test]
    fn every_model_is_described_built_and_documented() {
        assert_eq!(
            MODELS.last().unwrap().id,
            MODEL,
            "WheelsetBogie must come last"
        );
        for m in MODELS {
            let dir = root().join(m.dir);
            let t = std::fs::read_to_string(dir.join("modelDescription.xml.in")).unwrap();
            assert!(
                t.contains(&format!("modelIdentifier=\"{}\"", m.id)),
                "{}",
                m.id
            );
            let toml = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
            assert!(
                toml.contains(&format!("name = \"{}\"", m.package)),
                "{}",
                m.id
            );
            assert!(
                toml.contains(&format!("name = \"{}\"", m.crate_name)),
                "{}",
                m.crate_name
            );
            assert!(crate_version(&dir).is_ok());
            let doc = std::fs::read_to_string(dir.join("docs").join("index.html")).unwrap();
            assert!(
                doc.contains("{{VARIABLES_TABLE}}") && doc.contains("{{VERSION}}"),
                "{}",
                m.id
            );
            assert!(!variables_table(&t).unwrap().is_empty());
        }
    }

    /// Each coupled system's SSD (WheelsetDrive, the falling branch's WheelsetDriveSlip)
    /// references exactly the repository's FMUs, as resources/.
    #[test]
    fn ssd_references_the_packaged_fmus() {
        let mut want: Vec<String> = MODELS
            .iter()
            .map(|m| format!("resources/{}.fmu", m.id))
            .collect();
        want.sort();
        for name in ["WheelsetDrive", "WheelsetDriveSlip"] {
            let path = root().join("ssp").join(name).join("SystemStructure.ssd");
            let ssd = std::fs::read_to_string(&path).unwrap();
            assert_eq!(ssd_sources(&ssd).unwrap(), want, "{}", path.display());
        }
    }

    #[test]
    fn date_format() {
        let d = utc_now();
        assert_eq!(d.len(), 20, "{d}");
        assert!(d.ends_with('Z') && d.as_bytes()[10] == b'T');
    }
}
