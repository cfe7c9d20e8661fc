//! GLSL to SPIR-V at run time with glslang (through `shaderc`).
//!
//! The sources in `glsl/` are embedded into the binary, so the program runs from any folder;
//! `#include "x.glsl"` resolves against the same table. Scene-dependent choices reach the
//! shaders as `#define`s, so each scene compiles only the code it needs.

use crate::error::{Error, Result};

/// Every GLSL file, by the name shaders and errors use.
pub const SOURCES: &[(&str, &str)] = &[
    ("common.glsl", include_str!("../../glsl/common.glsl")),
    ("real.glsl", include_str!("../../glsl/real.glsl")),
    ("math64.glsl", include_str!("../../glsl/math64.glsl")),
    ("powers.glsl", include_str!("../../glsl/powers.glsl")),
    ("vectors.glsl", include_str!("../../glsl/vectors.glsl")),
    ("lighting.glsl", include_str!("../../glsl/lighting.glsl")),
    ("gbuffer.glsl", include_str!("../../glsl/gbuffer.glsl")),
    ("surface64.glsl", include_str!("../../glsl/surface64.glsl")),
    ("far_field.glsl", include_str!("../../glsl/far_field.glsl")),
    ("far_bounds.glsl", include_str!("../../glsl/far_bounds.glsl")),
    (
        "light_bounds.glsl",
        include_str!("../../glsl/light_bounds.glsl"),
    ),
    ("pixel_cut.glsl", include_str!("../../glsl/pixel_cut.glsl")),
    (
        "cull_records.glsl",
        include_str!("../../glsl/cull_records.glsl"),
    ),
    (
        "cull_bounds.glsl",
        include_str!("../../glsl/cull_bounds.glsl"),
    ),
    ("cull_far.glsl", include_str!("../../glsl/cull_far.glsl")),
    ("cull_shared.glsl", include_str!("../../glsl/cull_shared.glsl")),
    ("cull_tile.glsl", include_str!("../../glsl/cull_tile.glsl")),
    ("cull_cut.glsl", include_str!("../../glsl/cull_cut.glsl")),
    (
        "cull_hierarchy.glsl",
        include_str!("../../glsl/cull_hierarchy.glsl"),
    ),
    ("cull_tests.glsl", include_str!("../../glsl/cull_tests.glsl")),
    (
        "cull_lists.glsl",
        include_str!("../../glsl/cull_lists.glsl"),
    ),
    ("gbuffer.vert", include_str!("../../glsl/gbuffer.vert")),
    ("gbuffer.frag", include_str!("../../glsl/gbuffer.frag")),
    ("light_groups.glsl", include_str!("../../glsl/light_groups.glsl")),
    ("lighting.comp", include_str!("../../glsl/lighting.comp")),
    ("lighting_f64.comp", include_str!("../../glsl/lighting_f64.comp")),
    (
        "lighting_culled.comp",
        include_str!("../../glsl/lighting_culled.comp"),
    ),
    ("cull.comp", include_str!("../../glsl/cull.comp")),
];

fn source(name: &str) -> Option<&'static str> {
    SOURCES.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// Compile one of [`SOURCES`] with the given `#define`s.
pub fn compile(file: &str, defines: &[(String, String)]) -> Result<Vec<u32>> {
    let text = source(file).ok_or_else(|| Error::ShaderCompile {
        file: file.into(),
        message: "no such GLSL file".into(),
    })?;
    compile_source(file, text, defines)
}

/// Variants the process keeps compiled ([`compiled`]): more than any frame or plan uses at
/// once, few enough to stay a few megabytes.
pub const PROCESS_CACHE_VARIANTS: usize = 64;

/// One of [`SOURCES`] with `defines`, compiled once: SPIR-V depends on the embedded
/// sources and the defines alone, so every renderer of the process (the planner's anchor
/// and probe, a host's second renderer, a test's many) shares it, and every later process
/// reads it from the cache folder (`crate::output::cache_dir`, `spirv/`; each file holds
/// its whole key, so a changed source or define is a miss). Returns the SPIR-V and whether
/// glslang ran now. The process keeps at most [`PROCESS_CACHE_VARIANTS`], the folder
/// [`DISK_CACHE_BYTES`], the least recently used dropped first.
pub fn compiled(
    file: &str,
    defines: &[(String, String)],
) -> Result<(std::sync::Arc<Vec<u32>>, bool)> {
    use std::collections::VecDeque;
    use std::sync::{Arc, Mutex, OnceLock};
    type Key = (String, Vec<(String, String)>);
    type Entries = VecDeque<(Key, Arc<Vec<u32>>)>;
    static CACHE: OnceLock<Mutex<Entries>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(VecDeque::new()));
    let key: Key = (file.to_string(), defines.to_vec());
    // A poisoned lock only means another thread panicked while holding it: the entries are
    // whole either way.
    let found = {
        let c = cache.lock().unwrap_or_else(|p| p.into_inner());
        c.iter().find(|(k, _)| *k == key).map(|(_, v)| v.clone())
    };
    if let Some(code) = found {
        return Ok((code, false));
    }
    // Compiled outside the lock: two threads may both compile one variant, never wait on
    // each other's. Another process may have compiled it already (the disk cache).
    let key_text = disk_key(file, defines);
    let (code, compiled) = match read_disk(&key_text) {
        Some(code) => (Arc::new(code), false),
        None => {
            let code = compile(file, defines)?;
            write_disk(&key_text, &code);
            (Arc::new(code), true)
        }
    };
    let mut c = cache.lock().unwrap_or_else(|p| p.into_inner());
    if !c.iter().any(|(k, _)| *k == key) {
        if c.len() >= PROCESS_CACHE_VARIANTS {
            c.pop_front();
        }
        c.push_back((key, code.clone()));
    }
    Ok((code, compiled))
}

/// Bytes the disk cache keeps at most (the least recently used files go first). Variants
/// carry scene constants among their defines (shared light intensities, batch sizes), so a
/// test suite or a sweep compiles hundreds: its own suite writes 567 (44 MB). Mesa's own
/// shader cache defaults to 1 GiB.
pub const DISK_CACHE_BYTES: u64 = 256 << 20;

/// What a compiled variant depends on, as text: the crate's version, every GLSL source (a
/// change to any include changes it), the file and its defines. The disk cache stores it in
/// each file and compares it whole on reading, so a hash collision cannot return another
/// variant's SPIR-V.
fn disk_key(file: &str, defines: &[(String, String)]) -> String {
    let mut sources = 0xcbf2_9ce4_8422_2325u64;
    for (name, text) in SOURCES {
        sources = fnv1a(sources, name.as_bytes());
        sources = fnv1a(sources, text.as_bytes());
    }
    let d: Vec<String> = defines.iter().map(|(k, v)| format!("{k}={v}")).collect();
    format!(
        "deferred-phong {} glsl {sources:016x} {file} {}",
        env!("CARGO_PKG_VERSION"),
        d.join(" ")
    )
}

/// 64-bit FNV-1a, continued from `h`: stable across processes and Rust versions (the disk
/// cache's file names).
fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The disk cache's file for `key` (`None` without a cache folder).
fn disk_path(key: &str) -> Option<std::path::PathBuf> {
    let h = fnv1a(0xcbf2_9ce4_8422_2325, key.as_bytes());
    Some(
        crate::output::cache_dir()?
            .join("spirv")
            .join(format!("{h:016x}.spv")),
    )
}

const DISK_MAGIC: &[u8] = b"deferred-phong SPIR-V 1\n";

/// The SPIR-V of `key` from the disk cache, if a file holds exactly that key and whole
/// SPIR-V (its magic number); anything else is a miss, never an error.
fn read_disk(key: &str) -> Option<Vec<u32>> {
    let bytes = std::fs::read(disk_path(key)?).ok()?;
    let rest = bytes.strip_prefix(DISK_MAGIC)?;
    let n = u32::from_le_bytes(rest.get(..4)?.try_into().ok()?) as usize;
    let (stored, code) = (rest.get(4..4 + n)?, rest.get(4 + n..)?);
    if stored != key.as_bytes() || code.len() % 4 != 0 || code.len() < 20 {
        return None;
    }
    let words: Vec<u32> = code
        .chunks_exact(4)
        .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
        .collect();
    // SPIR-V's magic number: a truncated or foreign file is a miss.
    if words[0] != 0x0723_0203 {
        return None;
    }
    // A hit is a use: the eviction in `write_disk` drops the least recently used files.
    if let Ok(f) = std::fs::File::options().append(true).open(disk_path(key)?) {
        let _ = f.set_modified(std::time::SystemTime::now());
    }
    Some(words)
}

/// Keep `code` for `key` on disk (written whole or not at all), the least recently used
/// files dropped beyond [`DISK_CACHE_BYTES`]. A folder that cannot be written only costs the next
/// process a compile.
fn write_disk(key: &str, code: &[u32]) {
    let Some(path) = disk_path(key) else { return };
    let mut bytes = DISK_MAGIC.to_vec();
    bytes.extend_from_slice(&(key.len() as u32).to_le_bytes());
    bytes.extend_from_slice(key.as_bytes());
    for w in code {
        bytes.extend_from_slice(&w.to_le_bytes());
    }
    if let Err(e) = crate::output::write_atomically(&path, &bytes) {
        log::debug!("SPIR-V not cached on disk: {e}");
        return;
    }
    if let Some(dir) = path.parent() {
        evict(dir, DISK_CACHE_BYTES);
    }
}

/// Drop the least recently used `.spv` files of `dir` until at most `limit` bytes remain
/// (a file another process removes first only counts as gone).
fn evict(dir: &std::path::Path, limit: u64) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut files: Vec<(std::time::SystemTime, u64, std::path::PathBuf)> = entries
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "spv"))
        .filter_map(|e| {
            let m = e.metadata().ok()?;
            Some((m.modified().ok()?, m.len(), e.path()))
        })
        .collect();
    let mut total: u64 = files.iter().map(|f| f.1).sum();
    files.sort();
    for (_, len, p) in &files {
        if total <= limit {
            break;
        }
        let _ = std::fs::remove_file(p);
        total -= len;
    }
}

/// The stage of a GLSL file, from its extension.
fn stage_of(file: &str) -> Option<shaderc::ShaderKind> {
    match file.rsplit('.').next() {
        Some("vert") => Some(shaderc::ShaderKind::Vertex),
        Some("frag") => Some(shaderc::ShaderKind::Fragment),
        Some("comp") => Some(shaderc::ShaderKind::Compute),
        _ => None,
    }
}

/// glslang and the options every compile uses: Vulkan 1.2, optimized, with debug names,
/// `defines`, and `#include` over [`SOURCES`].
fn compiler_with(
    file: &str,
    defines: &[(String, String)],
) -> Result<(shaderc::Compiler, shaderc::CompileOptions<'static>)> {
    let fail = |message: String| Error::ShaderCompile {
        file: file.into(),
        message,
    };
    let compiler = shaderc::Compiler::new()
        .map_err(|e| fail(format!("cannot initialise glslang (shaderc): {e}")))?;
    let mut options = shaderc::CompileOptions::new()
        .map_err(|e| fail(format!("cannot create compile options: {e}")))?;
    options.set_target_env(
        shaderc::TargetEnv::Vulkan,
        shaderc::EnvVersion::Vulkan1_2 as u32,
    );
    options.set_optimization_level(shaderc::OptimizationLevel::Performance);
    options.set_generate_debug_info();
    for (k, v) in defines {
        options.add_macro_definition(k, Some(v));
    }
    options.set_include_callback(|requested, _kind, _from, _depth| {
        source(requested)
            .map(|content| shaderc::ResolvedInclude {
                resolved_name: requested.to_string(),
                content: content.to_string(),
            })
            .ok_or_else(|| format!("no GLSL file named {requested:?} in glsl/"))
    });
    Ok((compiler, options))
}

/// Compile GLSL text named `file` (its extension picks the stage).
pub fn compile_source(file: &str, text: &str, defines: &[(String, String)]) -> Result<Vec<u32>> {
    let fail = |message: String| Error::ShaderCompile {
        file: file.into(),
        message,
    };
    let kind = stage_of(file)
        .ok_or_else(|| fail("unknown shader stage (want .vert, .frag or .comp)".into()))?;
    let (compiler, options) = compiler_with(file, defines)?;
    let artifact = compiler
        .compile_into_spirv(text, kind, file, "main", Some(&options))
        .map_err(|e| fail(e.to_string()))?;
    Ok(artifact.as_binary().to_vec())
}

/// One of [`SOURCES`] with `defines` after glslang's preprocessor: every `#include`
/// expanded, every `#if` decided, every macro replaced and the comments gone, so exactly the
/// code [`compile`] compiles (`deferred-phong plan --dump-glsl`). `#line` directives are
/// dropped and blank lines squeezed, so the text reads top to bottom.
#[cfg(feature = "lab")]
pub fn preprocess(file: &str, defines: &[(String, String)]) -> Result<String> {
    let fail = |message: String| Error::ShaderCompile {
        file: file.into(),
        message,
    };
    let text = source(file).ok_or_else(|| fail("no such GLSL file".into()))?;
    let (compiler, options) = compiler_with(file, defines)?;
    let artifact = compiler
        .preprocess(text, file, "main", Some(&options))
        .map_err(|e| fail(e.to_string()))?;
    let mut out = String::new();
    let mut blank = false;
    for line in artifact.as_text().lines() {
        if line.trim_start().starts_with("#line") {
            continue;
        }
        let empty = line.trim().is_empty();
        if !(empty && blank) {
            out.push_str(line.trim_end());
            out.push('\n');
        }
        blank = empty;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compile_error_names_file_and_line() {
        let src =
            "#version 450\nlayout(local_size_x = 1) in;\nvoid main() {\n  undefined_thing();\n}\n";
        let e = compile_source("broken.comp", src, &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("broken.comp:4"), "{e}");
    }

    #[test]
    fn the_disk_cache_drops_the_least_recently_used_first() {
        let dir = tempfile::tempdir().unwrap();
        let t0 = std::time::SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1 << 30);
        // written in the order a, b, c; then a read (a hit refreshes its time)
        for (i, name) in ["a", "b", "c"].iter().enumerate() {
            let p = dir.path().join(format!("{name}.spv"));
            std::fs::write(&p, [0u8; 100]).unwrap();
            let f = std::fs::File::options().append(true).open(&p).unwrap();
            f.set_modified(t0 + std::time::Duration::from_secs(i as u64))
                .unwrap();
        }
        let f = std::fs::File::options()
            .append(true)
            .open(dir.path().join("a.spv"))
            .unwrap();
        f.set_modified(t0 + std::time::Duration::from_secs(10))
            .unwrap();
        std::fs::write(dir.path().join("calibration.json"), [0u8; 1000]).unwrap();
        evict(dir.path(), 300);
        let left = |n: &str| dir.path().join(n).exists();
        assert!(left("a.spv") && left("b.spv") && left("c.spv"));
        evict(dir.path(), 200);
        assert!(left("a.spv") && !left("b.spv") && left("c.spv"));
        evict(dir.path(), 0);
        assert!(!left("a.spv") && !left("c.spv") && left("calibration.json"));
    }

    #[test]
    fn missing_include_is_an_error() {
        let src = "#version 450\n#extension GL_GOOGLE_include_directive : require\n#include \"nope.glsl\"\nlayout(local_size_x = 1) in;\nvoid main() {}\n";
        let e = compile_source("inc.comp", src, &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope.glsl"), "{e}");
    }
}
