//! README maps each seed equation to a line of code; this keeps those line numbers true.
//! When it fails, update the table "The equations, mapped to code" in README.md too.

#![allow(clippy::unwrap_used, clippy::expect_used)]

fn line(file: &str, n: usize) -> String {
    let path = format!("{}/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    text.lines().nth(n - 1).unwrap_or_default().to_string()
}

#[test]
fn equation_lines_quoted_in_readme_hold_those_equations() {
    let expect = [
        (
            "glsl/lighting.glsl",
            57,
            "return m.ka.rgb * L.ambient_exponent.rgb",
        ),
        ("glsl/lighting.glsl", 63, "l = -L.direction_cos.xyz"),
        ("glsl/lighting.glsl", 68, "ATTENUATION_FLOOR"),
        (
            "glsl/lighting.glsl",
            70,
            "float cos_phi = dot(L.direction_cos.xyz, -l)",
        ),
        ("glsl/lighting.glsl", 71, "pow_pos(cos_phi"),
        ("glsl/lighting.glsl", 74, "float nl = dot(n, l)"),
        ("glsl/lighting.glsl", 76, "normalize_or_zero(l + v)"),
        ("glsl/lighting.glsl", 78, "2.0 * nl * n - l"),
        ("glsl/lighting.glsl", 80, "pow(rv, m.ks_shininess.w)"),
        (
            "glsl/lighting.glsl",
            81,
            "m.ka.rgb * L.ambient_exponent.rgb",
        ),
        ("glsl/lighting.glsl", 82, "m.kd.rgb * max(nl, 0.0)"),
        ("glsl/lighting.glsl", 83, "m.ks_shininess.rgb * spec"),
        ("glsl/lighting.comp", 58, "shade_light(batch[i]"),
        ("glsl/gbuffer.vert", 52, "normal_matrix * in_normal"),
        ("glsl/gbuffer.vert", 60, "shade_light(lights[i]"),
        (
            "src/lighting.rs",
            45,
            "((a.a * d + a.b) * d + a.c).max(ATTENUATION_FLOOR)",
        ),
        ("src/lighting.rs", 166, "m.ka * *intensity"),
        ("src/lighting.rs", 190, "direction.dot(-l)"),
        ("src/lighting.rs", 198, "Light::Directional"),
        ("src/lighting.rs", 200, "n.dot(l)"),
        ("src/lighting.rs", 202, "(2.0 * nl * n - l).dot(v)"),
        ("src/lighting.rs", 203, "normalize_or_zero(l + v)"),
        ("src/lighting.rs", 207, "pow_pos(cos_phi, e)"),
        ("src/lighting.rs", 212, "powf(m.shininess)"),
        ("src/lighting.rs", 216, "m.ka * color.ambient"),
        ("src/lighting.rs", 217, "m.kd * nl.max(0.0)"),
        ("src/lighting.rs", 218, "m.ks * spec"),
    ];
    for (file, n, text) in expect {
        let got = line(file, n);
        assert!(
            got.contains(text),
            "{file}:{n} is `{}`, README expects `{text}`",
            got.trim()
        );
    }
}
