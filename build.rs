//! Link shaderc against Debian's static glslang / SPIRV-Tools archives.
//!
//! Debian's `libshaderc.so.1` has undefined glslang symbols and `libshaderc_combined.a` lacks
//! glslang and SPIRV-Tools (see docs/PLATFORM.md), so with the `prefer-static-linking` feature of
//! the shaderc crate we add the missing archives here. rust-lld does not care about archive order.
fn main() {
    println!("cargo:rerun-if-env-changed=SHADERC_LIB_DIR");
    if std::env::var_os("CARGO_FEATURE_BUILD_SHADERC_FROM_SOURCE").is_some() {
        return;
    }
    let dir = std::env::var("SHADERC_LIB_DIR")
        .unwrap_or_else(|_| "/usr/lib/x86_64-linux-gnu".to_string());
    println!("cargo:rustc-link-search=native={dir}");
    for lib in [
        "glslang",
        "MachineIndependent",
        "GenericCodeGen",
        "OSDependent",
        "OGLCompiler",
        "SPIRV",
        "SPIRV-Tools-opt",
        "SPIRV-Tools",
        "glslang-default-resource-limits",
    ] {
        if std::path::Path::new(&dir)
            .join(format!("lib{lib}.a"))
            .exists()
        {
            println!("cargo:rustc-link-lib=static={lib}");
        }
    }
    println!("cargo:rustc-link-lib=dylib=stdc++");
}
