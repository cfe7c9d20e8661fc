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
        ("glsl/lighting.glsl", 358, "return ka * rvec3(LIGHT_LA(L))"),
        ("glsl/lighting.glsl", 369, "l = -rvec3(LIGHT_DIRECTION(L))"),
        (
            "glsl/lighting.glsl",
            389,
            "att = real(1) / max(q, ATTENUATION_FLOOR)",
        ),
        (
            "glsl/lighting.glsl",
            395,
            "real cos_phi = dot(rvec3(LIGHT_SPOT_AXIS(L)), -l)",
        ),
        ("glsl/lighting.glsl", 397, "pow_pos(cos_phi"),
        ("glsl/lighting.glsl", 402, "real nl = dot(n, l)"),
        ("glsl/lighting.glsl", 415, "scaled_for_dot(l + v)"),
        ("glsl/lighting.glsl", 420, "normalize_or_zero(l + v)"),
        ("glsl/lighting.glsl", 423, "real(2) * nl * n - l"),
        ("glsl/lighting.glsl", 426, "spec_pow(rv_arg, m)"),
        ("glsl/lighting.glsl", 404, "ka * LIGHT_LA_OF(L)"),
        (
            "glsl/lighting.glsl",
            410,
            "kd_nl = rvec3(m.kd.rgb) * max(nl, real(0))",
        ),
        (
            "glsl/lighting.glsl",
            427,
            "ks_spec = rvec3(m.ks_shininess.rgb) * spec",
        ),
        ("glsl/lighting.comp", 314, "shade_light(batch[i]"),
        ("glsl/lighting.comp", 240, "shade_light(L, m, p, n, v)"),
        ("glsl/gbuffer.vert", 56, "normal_matrix * in_normal"),
        ("glsl/gbuffer.vert", 69, "shade_light(lights[i]"),
        (
            "src/lighting.rs",
            45,
            "((a.a * d + a.b) * d + a.c).max(ATTENUATION_FLOOR)",
        ),
        ("src/lighting.rs", 181, "m.ka * *intensity"),
        ("src/lighting.rs", 206, "direction.dot(-l)"),
        ("src/lighting.rs", 214, "Light::Directional"),
        ("src/lighting.rs", 216, "n.dot(l)"),
        ("src/lighting.rs", 218, "(2.0 * nl * n - l).dot(v)"),
        ("src/lighting.rs", 219, "normalize_or_zero(l + v)"),
        ("src/lighting.rs", 223, "pow_pos(cos_phi, e)"),
        ("src/lighting.rs", 228, "powf(m.shininess)"),
        ("src/lighting.rs", 232, "m.ka * color.ambient"),
        ("src/lighting.rs", 233, "m.kd * nl.max(0.0)"),
        ("src/lighting.rs", 234, "m.ks * spec"),
    ];
    // And the README's table quotes exactly these lines: every number in its GLSL and f64
    // columns is one checked above, and every line checked above is quoted there.
    let readme =
        std::fs::read_to_string(format!("{}/README.md", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let table: Vec<&str> = readme
        .lines()
        .skip_while(|l| !l.starts_with("| seed equation |"))
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert!(table.len() > 5, "equation table not found in README");
    let numbers = |cell: &str| -> Vec<usize> {
        // Line numbers only: skip the `backticked` code and file names.
        let plain: String = cell.split('`').step_by(2).collect::<Vec<_>>().join(" ");
        let mut out = Vec::new();
        let mut digits = String::new();
        for c in plain.chars().chain([' ']) {
            if c.is_ascii_digit() {
                digits.push(c);
            } else if !digits.is_empty() {
                out.push(digits.parse().unwrap());
                digits.clear();
            }
        }
        // "lines 78-79" is a range of two.
        out
    };
    for (column, file) in [(2, "glsl/lighting.glsl"), (3, "src/lighting.rs")] {
        let quoted: std::collections::BTreeSet<usize> = table[2..]
            .iter()
            .filter_map(|row| row.split(" | ").nth(column - 1))
            .filter(|cell| cell.starts_with("line"))
            .flat_map(numbers)
            .collect();
        let checked: std::collections::BTreeSet<usize> =
            expect.iter().filter(|e| e.0 == file).map(|e| e.1).collect();
        assert_eq!(quoted, checked, "README table column for {file}");
    }
    for (file, n, text) in expect {
        let got = line(file, n);
        assert!(
            got.contains(text),
            "{file}:{n} is `{}`, README expects `{text}`",
            got.trim()
        );
    }
}
