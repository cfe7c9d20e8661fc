//! GLSL to SPIR-V at run time with glslang (through `shaderc`).
//!
//! The sources in `glsl/` are embedded into the binary, so the program runs from any folder;
//! `#include "x.glsl"` resolves against the same table. Scene-dependent choices reach the
//! shaders as `#define`s, so each scene compiles only the code it needs.

use crate::error::{Error, Result};

/// Every GLSL file, by the name shaders and errors use.
pub const SOURCES: &[(&str, &str)] = &[
    ("common.glsl", include_str!("../../glsl/common.glsl")),
    ("lighting.glsl", include_str!("../../glsl/lighting.glsl")),
    ("gbuffer.glsl", include_str!("../../glsl/gbuffer.glsl")),
    ("surface64.glsl", include_str!("../../glsl/surface64.glsl")),
    ("far_field.glsl", include_str!("../../glsl/far_field.glsl")),
    ("gbuffer.vert", include_str!("../../glsl/gbuffer.vert")),
    ("gbuffer.frag", include_str!("../../glsl/gbuffer.frag")),
    ("lighting.comp", include_str!("../../glsl/lighting.comp")),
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

/// One of [`SOURCES`] with `defines`, compiled once per process: SPIR-V depends on the
/// embedded source and the defines alone, so every renderer of the process (the planner's
/// anchor and probe, a host's second renderer, a test's many) shares it. Returns the
/// SPIR-V and whether glslang ran now. Holds at most [`PROCESS_CACHE_VARIANTS`], the oldest
/// dropped first.
pub fn compiled(
    file: &str,
    defines: &[(String, String)],
) -> Result<(std::sync::Arc<Vec<u32>>, bool)> {
    use std::collections::VecDeque;
    use std::sync::{Arc, Mutex, OnceLock};
    type Key = (String, Vec<(String, String)>);
    static CACHE: OnceLock<Mutex<VecDeque<(Key, Arc<Vec<u32>>)>>> = OnceLock::new();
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
    // each other's.
    let code = Arc::new(compile(file, defines)?);
    let mut c = cache.lock().unwrap_or_else(|p| p.into_inner());
    if !c.iter().any(|(k, _)| *k == key) {
        if c.len() >= PROCESS_CACHE_VARIANTS {
            c.pop_front();
        }
        c.push_back((key, code.clone()));
    }
    Ok((code, true))
}

/// Compile GLSL text named `file` (its extension picks the stage).
pub fn compile_source(file: &str, text: &str, defines: &[(String, String)]) -> Result<Vec<u32>> {
    let fail = |message: String| Error::ShaderCompile {
        file: file.into(),
        message,
    };
    let kind = match file.rsplit('.').next() {
        Some("vert") => shaderc::ShaderKind::Vertex,
        Some("frag") => shaderc::ShaderKind::Fragment,
        Some("comp") => shaderc::ShaderKind::Compute,
        _ => {
            return Err(fail(
                "unknown shader stage (want .vert, .frag or .comp)".into(),
            ))
        }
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
    let artifact = compiler
        .compile_into_spirv(text, kind, file, "main", Some(&options))
        .map_err(|e| fail(e.to_string()))?;
    Ok(artifact.as_binary().to_vec())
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
    fn missing_include_is_an_error() {
        let src = "#version 450\n#extension GL_GOOGLE_include_directive : require\n#include \"nope.glsl\"\nlayout(local_size_x = 1) in;\nvoid main() {}\n";
        let e = compile_source("inc.comp", src, &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope.glsl"), "{e}");
    }
}
