//! Checks that `include/augur_plugin.h` is the same ABI as `src/abi.rs`: a generated C program
//! prints the `sizeof`, alignment, field offsets and field sizes of every struct, plus every
//! constant, and each number is compared with Rust's. Also proves that the header is clean C99
//! (and C++), and that the example C plugin builds warning-free. Needs a C compiler (`$CC`, else
//! `cc`); loading the example plugin is tested by the host.

use augur_plugin::abi::*;
use core::mem::{align_of, offset_of, size_of};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const HEADER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/include/augur_plugin.h");
const INCLUDE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/include");
const POINTMASS_C: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/c-pointmass/pointmass.c");

/// A fresh directory under the system temp dir, removed on drop (kept if `AUGUR_KEEP_TEST_DIR`
/// is set, for debugging).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let nanos =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
        let dir = std::env::temp_dir().join(format!("augur-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("AUGUR_KEEP_TEST_DIR").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// `$VAR` split on whitespace (so `CC="ccache cc"` works), else `default`.
fn compiler(var: &str, default: &str) -> Command {
    let value = std::env::var(var).ok().filter(|v| !v.trim().is_empty()).unwrap_or_else(|| default.to_string());
    let mut parts = value.split_whitespace();
    let mut cmd = Command::new(parts.next().unwrap());
    cmd.args(parts);
    cmd
}

/// Runs a compiler command; panics with its output on failure (warnings fail under -Werror).
fn run_compiler(mut cmd: Command, what: &str) {
    let shown = format!("{cmd:?}");
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run the C compiler ({shown}): {e}; set CC to a C compiler"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{shown}\n--- stdout ---\n{}\n--- stderr ---\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Size of a field, given a projection closure (`|s: &T| &s.field`).
fn field_size<T, F>(_: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

/// Each ABI struct and its fields, in order. Expands to the C program's printf lines and the Rust
/// values they must equal, both keyed `size T`, `align T`, `offset T.f`, `fsize T.f`.
macro_rules! layouts {
    ($($ty:ident { $($field:ident),* $(,)? })*) => {
        fn layout_c_lines() -> String {
            let mut c = String::new();
            $(
                c.push_str(&format!("    P(\"size {0}\", sizeof({0}));\n    P(\"align {0}\", offsetof(struct align_{0}, t));\n", stringify!($ty)));
                $(
                    c.push_str(&format!(
                        "    P(\"offset {0}.{1}\", offsetof({0}, {1}));\n    P(\"fsize {0}.{1}\", sizeof(((const {0}*)0)->{1}));\n",
                        stringify!($ty), stringify!($field)
                    ));
                )*
            )*
            c
        }

        fn layout_c_align_structs() -> String {
            let mut c = String::new();
            $( c.push_str(&format!("struct align_{0} {{ char c; {0} t; }};\n", stringify!($ty))); )*
            c
        }

        fn layout_rust() -> Vec<(String, u64)> {
            let mut v: Vec<(String, u64)> = Vec::new();
            $(
                v.push((format!("size {}", stringify!($ty)), size_of::<$ty>() as u64));
                v.push((format!("align {}", stringify!($ty)), align_of::<$ty>() as u64));
                $(
                    v.push((format!("offset {}.{}", stringify!($ty), stringify!($field)), offset_of!($ty, $field) as u64));
                    v.push((format!("fsize {}.{}", stringify!($ty), stringify!($field)), field_size(|s: &$ty| &s.$field) as u64));
                )*
            )*
            v
        }
    };
}

layouts! {
    AugurStr { ptr, len }
    AugurBytes { ptr, len }
    AugurF32View { ptr, len }
    AugurF32Mut { ptr, len }
    AugurWriter { ctx, write }
    AugurReader { ctx, read }
    AugurTensor { dtype, ndim, shape, data, byte_len }
    AugurNamedTensor { name, tensor }
    AugurTensorSink { ctx, put }
    AugurMetricSink { ctx, put }
    AugurOverlayPoint { x, y, z, kind }
    AugurStepResult { reward, terminated, truncated }
    AugurEnvVtable { struct_size, destroy, spec, reset, step, step_batch, set_goal, get_goal, get_state, set_state, render_text }
    AugurModelVtable { struct_size, destroy, describe, train_step, act, predict, save, load }
    AugurEnvFactory { struct_size, id, version, description, user_data, create, demonstrator }
    AugurDemonstratorVtable { struct_size, destroy, describe, plan, begin, act, observe, end_episode }
    AugurDemonstratorFactory { struct_size, offer, user_data, create }
    AugurModelFactory { struct_size, id, version, description, user_data, create }
    AugurPluginDescriptor { abi_major, abi_minor, struct_size, name, version, env_factories, env_factory_count, model_factories, model_factory_count }
    // Scalar typedefs (no fields).
    AugurStatus {}
    AugurDType {}
    AugurOverlayKind {}
    AugurInstance {}
    AugurEnvCreateFn {}
    AugurModelCreateFn {}
    AugurDemonstratorCreateFn {}
    AugurEntryFn {}
}

/// Integer constants: (C macro, Rust value).
fn constants() -> Vec<(&'static str, i64)> {
    vec![
        ("AUGUR_ABI_MAJOR", AUGUR_ABI_MAJOR as i64),
        ("AUGUR_ABI_MINOR", AUGUR_ABI_MINOR as i64),
        ("AUGUR_STATUS_OK", AugurStatus::OK.0 as i64),
        ("AUGUR_STATUS_ERROR", AugurStatus::ERROR.0 as i64),
        ("AUGUR_STATUS_INVALID_ARGUMENT", AugurStatus::INVALID_ARGUMENT.0 as i64),
        ("AUGUR_STATUS_PANIC", AugurStatus::PANIC.0 as i64),
        ("AUGUR_STATUS_POISONED", AugurStatus::POISONED.0 as i64),
        ("AUGUR_STATUS_UNSUPPORTED", AugurStatus::UNSUPPORTED.0 as i64),
        ("AUGUR_STATUS_CRASHED", AugurStatus::CRASHED.0 as i64),
        ("AUGUR_STATUS_DIVERGED", AugurStatus::DIVERGED.0 as i64),
        ("AUGUR_DTYPE_F32", AugurDType::F32.0 as i64),
        ("AUGUR_DTYPE_I64", AugurDType::I64.0 as i64),
        ("AUGUR_DTYPE_BOOL", AugurDType::BOOL.0 as i64),
        ("AUGUR_OVERLAY_PREDICTED", AugurOverlayKind::PREDICTED.0 as i64),
        ("AUGUR_OVERLAY_TRAIL", AugurOverlayKind::TRAIL.0 as i64),
        ("AUGUR_OVERLAY_GOAL", AugurOverlayKind::GOAL.0 as i64),
        ("AUGUR_OVERLAY_CURSOR", AugurOverlayKind::CURSOR.0 as i64),
        ("AUGUR_DEMO_NEW_GOAL", AUGUR_DEMO_NEW_GOAL as i64),
        ("AUGUR_DEMO_EPISODE_OVER", AUGUR_DEMO_EPISODE_OVER as i64),
    ]
}

/// Whether the integer inside a Rust newtype is signed, given its projection (`|s: T| s.0`).
fn inner_signed<T, I: TryFrom<i8>>(_: fn(T) -> I) -> bool {
    I::try_from(-1i8).is_ok()
}

/// Signedness of the scalar typedefs: (C type, Rust's inner integer is signed).
fn signedness() -> Vec<(&'static str, bool)> {
    vec![
        ("AugurStatus", inner_signed(|s: AugurStatus| s.0)),
        ("AugurDType", inner_signed(|s: AugurDType| s.0)),
        ("AugurOverlayKind", inner_signed(|s: AugurOverlayKind| s.0)),
    ]
}

fn c_program() -> String {
    let mut c = String::new();
    c.push_str("#include \"augur_plugin.h\"\n#include <stdio.h>\n#include <stddef.h>\n\n");
    c.push_str("static void P(const char* key, size_t v) { printf(\"%s %llu\\n\", key, (unsigned long long)v); }\n");
    c.push_str("static void I(const char* key, long long v) { printf(\"%s %lld\\n\", key, v); }\n\n");
    c.push_str(&layout_c_align_structs());
    c.push_str("\nint main(void) {\n");
    c.push_str(&layout_c_lines());
    for (name, _) in constants() {
        c.push_str(&format!("    I(\"const {name}\", (long long)({name}));\n"));
    }
    for (ty, _) in signedness() {
        c.push_str(&format!("    I(\"signed {ty}\", (long long)({ty})-1 < 0);\n"));
    }
    c.push_str("    printf(\"str AUGUR_ENTRY_SYMBOL %s\\n\", AUGUR_ENTRY_SYMBOL);\n");
    // The helper and the literal macro behave.
    c.push_str(
        "    { AugurStr s = augur_str(\"abc\"); AugurStr n = augur_str(NULL); AugurStr l = AUGUR_STR_LIT(\"hello\");\n",
    );
    c.push_str("      P(\"helper augur_str.len\", s.len); P(\"helper augur_str_null.len\", n.len + (n.ptr != NULL)); P(\"helper lit.len\", l.len); }\n");
    c.push_str("    return 0;\n}\n");
    c
}

fn compile_and_run_layout_probe(dir: &Path) -> String {
    let src = dir.join("layout_probe.c");
    let exe = dir.join(if cfg!(windows) { "layout_probe.exe" } else { "layout_probe" });
    std::fs::write(&src, c_program()).unwrap();
    let mut cmd = compiler("CC", "cc");
    cmd.args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wstrict-prototypes", "-I", INCLUDE_DIR]);
    cmd.arg(&src).arg("-o").arg(&exe);
    run_compiler(cmd, "compiling the layout probe (augur_plugin.h must be warning-free C99)");
    let out = Command::new(&exe).output().unwrap_or_else(|e| panic!("cannot run {}: {e}", exe.display()));
    assert!(out.status.success(), "layout probe exited with {}: {}", out.status, String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("layout probe printed non-UTF-8")
}

/// Parses `key value` lines (the key may contain one space: `size AugurStr`).
fn parse_probe(output: &str) -> BTreeMap<String, String> {
    output
        .lines()
        .filter_map(|l| {
            let (key, value) = l.rsplit_once(' ')?;
            Some((key.to_string(), value.to_string()))
        })
        .collect()
}

#[test]
fn header_layout_matches_abi_rs() {
    assert!(Path::new(HEADER).is_file(), "missing {HEADER}");
    let dir = TempDir::new("c-header-layout");
    let c = parse_probe(&compile_and_run_layout_probe(&dir.0));

    let mut expected: Vec<(String, String)> = layout_rust().into_iter().map(|(k, v)| (k, v.to_string())).collect();
    expected.extend(constants().into_iter().map(|(k, v)| (format!("const {k}"), v.to_string())));
    expected.extend(signedness().into_iter().map(|(k, v)| (format!("signed {k}"), (v as i64).to_string())));
    expected.push(("str AUGUR_ENTRY_SYMBOL".into(), AUGUR_ENTRY_SYMBOL.into()));
    expected.push(("helper augur_str.len".into(), "3".into()));
    expected.push(("helper augur_str_null.len".into(), "0".into()));
    expected.push(("helper lit.len".into(), "5".into()));

    let mut mismatches = Vec::new();
    for (key, rust) in &expected {
        match c.get(key) {
            None => mismatches.push(format!("{key}: missing from the C probe's output")),
            Some(cv) if cv != rust => {
                let (what, name) = key.split_once(' ').unwrap_or(("", key));
                mismatches.push(format!("{name}: {what} is {cv} in augur_plugin.h but {rust} in abi.rs"));
            }
            Some(_) => {}
        }
    }
    assert!(mismatches.is_empty(), "augur_plugin.h disagrees with abi.rs:\n  {}", mismatches.join("\n  "));
    // Sanity: the probe really checked every struct and field.
    assert!(expected.len() > 150, "only {} checks", expected.len());
}

#[test]
fn header_compiles_as_cpp() {
    let dir = TempDir::new("c-header-cpp");
    let src = dir.0.join("probe.cpp");
    std::fs::write(
        &src,
        "#include \"augur_plugin.h\"\n\
         static_assert(sizeof(AugurPluginDescriptor) > 0, \"\");\n\
         extern \"C\" const AugurPluginDescriptor* augur_plugin_entry(void) { return nullptr; }\n\
         int main() { AugurStr s = augur_str(\"x\"); AugurEntryFn f = &augur_plugin_entry; return (int)s.len - 1 + (f() != nullptr); }\n",
    )
    .unwrap();
    let mut cmd = compiler("CXX", "c++");
    cmd.args(["-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fsyntax-only", "-I", INCLUDE_DIR]).arg(&src);
    match cmd.output() {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            eprintln!("skipping: no C++ compiler (set CXX to check the header as C++)");
        }
        Err(e) => panic!("cannot run the C++ compiler: {e}"),
        Ok(out) => assert!(
            out.status.success(),
            "augur_plugin.h does not compile as C++11:\n{}",
            String::from_utf8_lossy(&out.stderr)
        ),
    }
}

#[test]
fn pointmass_example_builds_warning_free() {
    assert!(Path::new(POINTMASS_C).is_file(), "missing {POINTMASS_C}");
    let dir = TempDir::new("c-pointmass-build");
    let lib = dir.0.join(if cfg!(target_os = "macos") {
        "libaugur_c_pointmass.dylib"
    } else if cfg!(windows) {
        "augur_c_pointmass.dll"
    } else {
        "libaugur_c_pointmass.so"
    });
    let mut cmd = compiler("CC", "cc");
    cmd.args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC", "-I", INCLUDE_DIR]);
    cmd.arg(POINTMASS_C).arg("-o").arg(&lib).arg("-lm");
    run_compiler(cmd, "building plugins/examples/c-pointmass/pointmass.c");
    let size = std::fs::metadata(&lib).map(|m| m.len()).unwrap_or(0);
    assert!(size > 0, "the compiler produced no library at {}", lib.display());
}
