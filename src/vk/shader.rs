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
