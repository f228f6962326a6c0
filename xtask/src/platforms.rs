//! The FMUs' binaries, one per FMI 2.0 platform: which platforms this host can build,
//! how each binary is built and linked, and what it exports.
//!
//! On a Linux host every FMU carries `binaries/linux64/<id>.so` and, when the cross
//! toolchain is installed (`cargo xtask prereqs --win64`), `binaries/win64/<id>.dll`.
//! Both are linked here from the crate's `staticlib` with an export list of exactly the
//! functions of `fmi2Functions.h`: rustc's own list for a `cdylib` holds every
//! `#[no_mangle]` function of the crate graph (fmi-sys's `callback_log` among them), and
//! the linkers merge a second list with it instead of narrowing it.
//!
//! On a Windows or macOS host the xtask packages that host's own `cdylib` as `win64` or
//! `darwin64` (written for completeness, untested: see the README).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::{cargo, run, target_dir, FmuModel, Result};

/// A platform of FMI 2.0 (§2.1.8) that an FMU carries a binary for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Platform {
    /// The folder under `binaries/`.
    pub folder: &'static str,
    /// The Rust target triple.
    pub triple: &'static str,
    /// The shared library's extension.
    pub ext: &'static str,
}

/// linux64: the host of this repository's CI.
pub const LINUX64: Platform = Platform {
    folder: "linux64",
    triple: "x86_64-unknown-linux-gnu",
    ext: "so",
};

/// win64, cross-built with MinGW-w64 (the `-gnu` target: no MSVC needed, and the DLL
/// imports only system DLLs).
pub const WIN64: Platform = Platform {
    folder: "win64",
    triple: "x86_64-pc-windows-gnu",
    ext: "dll",
};

/// The cross linker of [`WIN64`], from Debian's `gcc-mingw-w64-x86-64`.
pub const MINGW_GCC: &str = "x86_64-w64-mingw32-gcc";

/// Debian packages that cross-build and run win64: the linker and Wine.
pub const WIN64_PACKAGES: &[&str] = &["gcc-mingw-w64-x86-64", "wine64"];

/// Wine's 64-bit loader as Debian installs it (not on PATH without the `wine` package).
pub fn wine64() -> PathBuf {
    ["/usr/lib/wine/wine64", "/usr/bin/wine64"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
        .unwrap_or_else(|| PathBuf::from("wine64"))
}

/// How this host builds win64's Rust code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Win64Route {
    /// The running toolchain has Rust's std for the target (`rustup target add`): the
    /// supported route.
    Rustup,
    /// Where rustup cannot download targets: Debian's `rustc-web` and `cargo-web` with
    /// `rust-web-src`, the std sources of exactly that compiler, built for the target by
    /// `-Zbuild-std` (`RUSTC_BOOTSTRAP=1`) in a target directory of their own.
    DebianBuildStd,
}

/// Debian's compiler, cargo and std sources for [`Win64Route::DebianBuildStd`].
const DEBIAN_RUSTC: &str = "/usr/bin/rustc";
const DEBIAN_CARGO: &str = "/usr/bin/cargo";
const DEBIAN_RUST_SRC: &str = "/usr/lib/rustlib/src/rust";
/// Debian packages of [`Win64Route::DebianBuildStd`] (bookworm-security).
pub const DEBIAN_RUST_PACKAGES: &[&str] = &["rustc-web", "cargo-web", "rust-web-src"];

/// The route to win64 on this host, if any: MinGW's gcc, and Rust's std for the target
/// or Debian's sources to build it from. `XTASK_WIN64_ROUTE=debian` prefers the latter
/// (to test it where rustup works).
pub fn win64_route() -> Option<Win64Route> {
    let gcc = Command::new(MINGW_GCC)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !gcc {
        return None;
    }
    let prefer_debian = std::env::var("XTASK_WIN64_ROUTE").is_ok_and(|v| v == "debian");
    if prefer_debian && debian_build_std_available() {
        Some(Win64Route::DebianBuildStd)
    } else if rust_std_installed(WIN64.triple) {
        Some(Win64Route::Rustup)
    } else if debian_build_std_available() {
        Some(Win64Route::DebianBuildStd)
    } else {
        None
    }
}

/// Whether the cross toolchain for [`WIN64`] is here.
pub fn win64_available() -> bool {
    win64_route().is_some()
}

/// Debian's rustc with the std sources of its own version (a mismatched std source does
/// not build).
fn debian_build_std_available() -> bool {
    let Ok(out) = Command::new(DEBIAN_RUSTC).arg("-V").output() else {
        return false;
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let Some(version) = text.split_whitespace().nth(1) else {
        return false;
    };
    let src = std::fs::canonicalize(DEBIAN_RUST_SRC).unwrap_or_default();
    Path::new(DEBIAN_CARGO).exists()
        && src.join("library").join("std").exists()
        && src.to_string_lossy().ends_with(&format!("rustc-{version}"))
}

/// Where win64's artifacts go: the usual `<target>/x86_64-pc-windows-gnu` with rustup;
/// with Debian's compiler a directory of their own, since neither compiler can use the
/// other's artifacts.
pub fn win64_dir(route: Win64Route) -> PathBuf {
    match route {
        Win64Route::Rustup => target_dir(),
        Win64Route::DebianBuildStd => target_dir().join("win64-debian"),
    }
    .join(WIN64.triple)
}

/// `cargo <args> --target x86_64-pc-windows-gnu`, by the route's compiler.
pub fn win64_cargo(route: Win64Route, args: &[&str]) -> Command {
    let mut c = match route {
        Win64Route::Rustup => cargo(),
        Win64Route::DebianBuildStd => {
            // rustup's proxies come first on PATH: name Debian's tools explicitly.
            let mut c = Command::new(DEBIAN_CARGO);
            c.current_dir(crate::root())
                .env("RUSTC", DEBIAN_RUSTC)
                .env("RUSTDOC", "/usr/bin/rustdoc")
                .env("RUSTC_BOOTSTRAP", "1")
                .env("CARGO_TARGET_DIR", target_dir().join("win64-debian"))
                .env_remove("RUSTUP_TOOLCHAIN");
            c
        }
    };
    c.args(args).args(["--target", WIN64.triple]);
    if route == Win64Route::DebianBuildStd {
        c.arg("-Zbuild-std=std,panic_unwind");
    }
    cross_env(&mut c);
    c
}

fn rust_std_installed(triple: &str) -> bool {
    let Ok(out) = Command::new(rustc())
        .args(["--print", "target-libdir", "--target", triple])
        .output()
    else {
        return false;
    };
    let dir = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    std::fs::read_dir(dir).is_ok_and(|mut d| {
        d.any(|e| {
            e.is_ok_and(|e| {
                let n = e.file_name();
                let n = n.to_string_lossy();
                n.starts_with("libstd-") && n.ends_with(".rlib")
            })
        })
    })
}

fn rustc() -> String {
    std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into())
}

/// Installs Rust's std for [`WIN64`] with rustup, or where that fails Debian's
/// compiler and std sources (`install` runs apt-get).
pub fn install_win64_rust_std(install: impl Fn(&[&str], &str) -> Result) -> Result {
    if rust_std_installed(WIN64.triple) || debian_build_std_available() {
        return Ok(());
    }
    match run(Command::new("rustup").args(["target", "add", WIN64.triple])) {
        Ok(()) => Ok(()),
        Err(e) => {
            eprintln!("xtask: {e}; building std for win64 from Debian's sources instead");
            install(
                DEBIAN_RUST_PACKAGES,
                "Debian's Rust compiler and std sources (win64 by -Zbuild-std)",
            )
        }
    }
}

/// The platforms this host builds: its own, and on Linux win64 when the cross toolchain
/// is installed (else `None` in the second place, with the reason).
pub fn buildable() -> (Vec<Platform>, Option<String>) {
    if cfg!(target_os = "windows") {
        return (vec![WIN64], None);
    }
    if cfg!(target_os = "macos") {
        return (vec![DARWIN64], None);
    }
    if win64_available() {
        (vec![LINUX64, WIN64], None)
    } else {
        (
            vec![LINUX64],
            Some(format!(
                "xtask: left out win64 (no {MINGW_GCC}, or no Rust std for {}); install it with `cargo xtask prereqs --win64`",
                WIN64.triple
            )),
        )
    }
}

/// darwin64, built natively on a macOS host only (untested).
pub const DARWIN64: Platform = Platform {
    folder: "darwin64",
    triple: "x86_64-apple-darwin",
    ext: "dylib",
};

/// The functions of the standard's `fmi2Functions.h` (every `#define fmi2X
/// fmi2FullName(fmi2X)`), read from the header that fmi-sys ships: the export list.
pub fn fmi2_functions() -> Result<Vec<String>> {
    let header = fmi2_header_dir()?.join("fmi2Functions.h");
    let text =
        std::fs::read_to_string(&header).map_err(|e| format!("{}: {e}", header.display()))?;
    let names: Vec<String> = text
        .lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            (w.next() == Some("#define")).then_some(())?;
            let name = w.next()?;
            let value = w.next()?;
            (name.starts_with("fmi2") && value == format!("fmi2FullName({name})"))
                .then(|| name.to_string())
        })
        .collect();
    if names.len() != 44 {
        return Err(format!(
            "{}: expected the 44 functions of FMI 2.0, found {}",
            header.display(),
            names.len()
        ));
    }
    Ok(names)
}

/// The standard's FMI 2.0 headers as fmi-sys ships them, found through `cargo metadata`.
pub fn fmi2_header_dir() -> Result<PathBuf> {
    let out = cargo()
        .args(["metadata", "--format-version", "1"])
        .output()
        .map_err(|e| format!("cargo metadata: {e}"))?;
    let json = String::from_utf8_lossy(&out.stdout);
    json.split("\"manifest_path\":\"")
        .skip(1)
        .filter_map(|rest| rest.split('"').next())
        .find(|p| p.contains("/fmi-sys-"))
        .map(|p| Path::new(p).with_file_name("fmi-standard2").join("headers"))
        .ok_or_else(|| "cargo metadata does not list fmi-sys".into())
}

/// Where the binary of `m` for `p` is linked: `target/fmu-binaries/<folder>/<id>.<ext>`.
pub fn binary_path(p: &Platform, m: &FmuModel) -> PathBuf {
    target_dir()
        .join("fmu-binaries")
        .join(p.folder)
        .join(format!("{}.{}", m.id, p.ext))
}

/// Builds the binaries of every model for `p`; their paths in `models` order.
pub fn build(p: &Platform, models: &[FmuModel]) -> Result<Vec<PathBuf>> {
    // Linking with our own export list is written for Linux hosts (cc, MinGW).
    if !cfg!(target_os = "linux") {
        return build_native_cdylib(p, models);
    }
    let exports = fmi2_functions()?;
    let dir = target_dir().join("fmu-binaries").join(p.folder);
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let list = if *p == WIN64 {
        let def = dir.join("exports.def");
        let text = format!("EXPORTS\n{}\n", exports.join("\n"));
        std::fs::write(&def, text).map_err(|e| e.to_string())?;
        def
    } else {
        let map = dir.join("exports.map");
        let text = format!(
            "{{\n  global:\n    {};\n  local: *;\n}};\n",
            exports.join(";\n    ")
        );
        std::fs::write(&map, text).map_err(|e| e.to_string())?;
        map
    };
    let mut paths = Vec::new();
    for m in models {
        let args = ["rustc", "--release", "--lib", "--package", m.package];
        let (mut c, release) = if *p == WIN64 {
            let route = win64_route().ok_or("no win64 toolchain")?;
            (win64_cargo(route, &args), win64_dir(route).join("release"))
        } else {
            let mut c = cargo();
            c.args(args);
            (c, target_dir().join("release"))
        };
        c.args(["--crate-type", "staticlib"]);
        run(&mut c)?;
        let staticlib = release.join(format!("lib{}.a", m.crate_name));
        let out = binary_path(p, m);
        link(p, &staticlib, &list, &exports, &out)?;
        paths.push(out);
    }
    Ok(paths)
}

/// Links a shared library from a staticlib, exporting exactly what `list` names. The
/// flags and system libraries are those rustc uses for a `cdylib` of that target
/// (`--print link-args`, `--print native-static-libs`).
fn link(p: &Platform, staticlib: &Path, list: &Path, exports: &[String], out: &Path) -> Result {
    let mut c;
    if *p == WIN64 {
        c = Command::new(MINGW_GCC);
        c.arg("-shared").arg("-o").arg(out).arg(list).arg(staticlib);
        c.args([
            "-Wl,--gc-sections",
            "-Wl,--dynamicbase",
            "-Wl,--high-entropy-va",
            "-Wl,--nxcompat",
            "-Wl,-O1",
            "-Wl,--strip-debug",
            "-nodefaultlibs",
        ]);
        c.args([
            "-lkernel32",
            "-lntdll",
            "-luserenv",
            "-lws2_32",
            "-ldbghelp",
            "-lgcc_eh",
            "-l:libpthread.a",
            "-lmsvcrt",
            "-lmingwex",
            "-lmingw32",
            "-lgcc",
            "-lmsvcrt",
            "-lmingwex",
            "-luser32",
            "-lkernel32",
        ]);
    } else {
        c = Command::new("cc");
        c.arg("-shared").arg("-o").arg(out);
        c.arg(format!("-Wl,--version-script={}", list.display()));
        // A version script does not pull archive members in; these do.
        for f in exports {
            c.arg(format!("-Wl,--undefined={f}"));
        }
        c.arg(staticlib);
        c.args([
            "-Wl,--as-needed",
            "-Wl,-z,relro,-z,now",
            "-Wl,--gc-sections",
            "-Wl,-O1",
            "-Wl,--strip-debug",
            "-nodefaultlibs",
            "-lgcc_s",
            "-lutil",
            "-lrt",
            "-lpthread",
            "-lm",
            "-ldl",
            "-lc",
        ]);
    }
    run(&mut c)
}

/// Environment for cross-building win64: bindgen (in fmi-sys's build script) parses the
/// FMI headers for the target and needs the host libclang's own headers (`mm_malloc.h`).
pub fn cross_env(c: &mut Command) {
    let var = "BINDGEN_EXTRA_CLANG_ARGS_x86_64_pc_windows_gnu";
    if std::env::var_os(var).is_none() {
        if let Some(dir) = clang_resource_dir() {
            c.env(var, format!("-resource-dir={}", dir.display()));
        }
    }
}

/// `/usr/lib/llvm-*/lib/clang/<version>`, the newest that has `include/mm_malloc.h`.
fn clang_resource_dir() -> Option<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir("/usr/lib")
        .ok()?
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("llvm-"))
        .filter_map(|e| std::fs::read_dir(e.path().join("lib").join("clang")).ok())
        .flat_map(|d| d.flatten().map(|e| e.path()))
        .filter(|p| p.join("include").join("mm_malloc.h").exists())
        .collect();
    found.sort();
    found.pop()
}

/// A Windows or macOS host: the host's own `cdylib`, as cargo links it (untested).
fn build_native_cdylib(p: &Platform, models: &[FmuModel]) -> Result<Vec<PathBuf>> {
    let mut c = cargo();
    c.args(["build", "--release", "--lib"]);
    for m in models {
        c.args(["--package", m.package]);
    }
    run(&mut c)?;
    let prefix = if *p == WIN64 { "" } else { "lib" };
    models
        .iter()
        .map(|m| {
            let built = target_dir()
                .join("release")
                .join(format!("{prefix}{}.{}", m.crate_name, p.ext));
            let out = binary_path(p, m);
            std::fs::create_dir_all(out.parent().unwrap()).map_err(|e| e.to_string())?;
            std::fs::copy(&built, &out).map_err(|e| format!("{}: {e}", built.display()))?;
            Ok(out)
        })
        .collect()
}

/// The names a binary exports: the dynamic symbols an ELF defines (`nm -D`), or a PE's
/// export name table (`objdump -p`).
pub fn exported_names(p: &Platform, binary: &Path) -> Result<Vec<String>> {
    let (tool, args): (&str, &[&str]) = if *p == WIN64 {
        ("x86_64-w64-mingw32-objdump", &["-p"])
    } else {
        ("nm", &["-D", "--defined-only", "--format=posix"])
    };
    let out = Command::new(tool)
        .args(args)
        .arg(binary)
        .output()
        .map_err(|e| format!("{tool}: {e}"))?;
    if !out.status.success() {
        return Err(format!("{tool} {}: {}", binary.display(), out.status));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut names: Vec<String> = if *p == WIN64 {
        // "[Ordinal/Name Pointer] Table" then lines "\t[   0] name" up to a blank line.
        text.split("[Ordinal/Name Pointer] Table")
            .nth(1)
            .unwrap_or("")
            .lines()
            .skip(1)
            .take_while(|l| !l.trim().is_empty())
            .filter_map(|l| l.split(']').nth(1).map(|n| n.trim().to_string()))
            .collect()
    } else {
        text.lines()
            .filter_map(|l| l.split_whitespace().next().map(str::to_string))
            .collect()
    };
    names.sort();
    Ok(names)
}

/// DLLs of Windows 10 and later that a win64 binary may import: the system's own, so
/// that nothing else has to ship with the FMU.
pub const WINDOWS_SYSTEM_DLLS: &[&str] = &[
    "advapi32.dll",
    "api-ms-win-core-synch-l1-2-0.dll",
    "bcryptprimitives.dll",
    "dbghelp.dll",
    "kernel32.dll",
    "msvcrt.dll",
    "ntdll.dll",
    "user32.dll",
    "userenv.dll",
    "ws2_32.dll",
];

/// The DLLs a PE binary imports (`objdump -p`'s "DLL Name" lines), lower case, sorted.
pub fn imported_dlls(binary: &Path) -> Result<Vec<String>> {
    let out = Command::new("x86_64-w64-mingw32-objdump")
        .arg("-p")
        .arg(binary)
        .output()
        .map_err(|e| format!("objdump: {e}"))?;
    let mut dlls: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.trim().strip_prefix("DLL Name: "))
        .map(str::to_lowercase)
        .collect();
    dlls.sort();
    dlls.dedup();
    Ok(dlls)
}

/// Checks that every binary exports exactly the functions of `fmi2Functions.h`.
pub fn check_exports(binaries: &[(Platform, PathBuf)]) -> Result {
    let mut want = fmi2_functions()?;
    want.sort();
    for (p, b) in binaries {
        let got = exported_names(p, b)?;
        if got != want {
            let extra: Vec<_> = got.iter().filter(|n| !want.contains(n)).collect();
            let missing: Vec<_> = want.iter().filter(|n| !got.contains(n)).collect();
            return Err(format!(
                "{} exports {} names, not exactly the {} of fmi2Functions.h: extra {extra:?}, missing {missing:?}",
                b.display(),
                got.len(),
                want.len()
            ));
        }
        eprintln!(
            "xtask: {} exports exactly the {} fmi2 functions",
            b.display(),
            want.len()
        );
    }
    Ok(())
}
