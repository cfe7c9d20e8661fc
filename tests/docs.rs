//! The documentation against the code it describes, by named anchors (never line numbers):
//! the equation markers of docs/equations.md, the generated tables of docs/architecture.md
//! (texel formats) and docs/knobs.md (the settings registry), the README's size, and every
//! relative link. `DP_BLESS_DOCS=1 cargo test --test docs` rewrites the generated tables.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

fn read(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel))
        .unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// (file, marker, text the marked line must still compute).
const EQUATIONS: [(&str, &str, &str); 43] = [
    (
        "glsl/lighting.glsl",
        "ambient-light",
        "return ka * rvec3(LIGHT_LA(L))",
    ),
    (
        "glsl/lighting.glsl",
        "directional",
        "l = -rvec3(LIGHT_DIRECTION(L))",
    ),
    (
        "glsl/lighting.glsl",
        "falloff",
        "att = real(1) / max(q, ATTENUATION_FLOOR)",
    ),
    (
        "glsl/lighting.glsl",
        "spot-cone",
        "real cos_phi = dot(rvec3(LIGHT_SPOT_AXIS(L)), -l)",
    ),
    ("glsl/lighting.glsl", "spot-falloff", "pow_pos(cos_phi"),
    ("glsl/lighting.glsl", "lambert-cos", "real nl = dot(n, l)"),
    (
        "glsl/lighting.glsl",
        "blinn-squared",
        "scaled_for_dot(l + v)",
    ),
    ("glsl/lighting.glsl", "blinn", "normalize_or_zero(l + v)"),
    ("glsl/lighting.glsl", "reflection", "real(2) * nl * n - l"),
    ("glsl/lighting.glsl", "specular-pow", "spec_pow(rv_arg, m)"),
    (
        "glsl/lighting.glsl",
        "light-ambient-term",
        "ka * LIGHT_LA_OF(L)",
    ),
    (
        "glsl/lighting.glsl",
        "lambert",
        "kd_nl = rvec3(m.kd.rgb) * max(nl, real(0))",
    ),
    (
        "glsl/lighting.glsl",
        "specular",
        "ks_spec = rvec3(m.ks_shininess.rgb) * spec",
    ),
    (
        "glsl/lighting.comp",
        "light-sum",
        "shade_light(BATCH_LIGHT(i)",
    ),
    (
        "glsl/lighting_culled.comp",
        "light-sum-culled",
        "shade_light(L, m, p, n, v)",
    ),
    (
        "glsl/gbuffer.vert",
        "normal-transform",
        "normal_matrix * in_normal",
    ),
    (
        "glsl/gbuffer.vert",
        "light-sum-vertex",
        "shade_light(lights[i]",
    ),
    (
        "src/lighting.rs",
        "falloff",
        "((a.a * d + a.b) * d + a.c).max(ATTENUATION_FLOOR)",
    ),
    ("src/lighting.rs", "ambient-light", "m.ka * intensity"),
    ("src/lighting.rs", "range-window", "1.0 - x2 * x2"),
    ("glsl/lighting.glsl", "range-window", "real(1) - x2 * x2"),
    (
        "glsl/far_field.glsl",
        "far-expansion",
        "float tx = f0 - (jxx * dx + jxy * dy + jxz * dz)",
    ),
    (
        "glsl/cull_far.glsl",
        "far-remainder",
        "float third = 3.0 * g1 * nd * d2",
    ),
    (
        "glsl/cull_far.glsl",
        "far-remainder-3",
        "float fourth = nr * d3 * delta * B + nd * d3 * rho1 * C",
    ),
    (
        "glsl/far_field.glsl",
        "far-group",
        "f += 0.5 * G[FAR_H[9u * a + 3u * j + k]] * M2[",
    ),
    (
        "glsl/cull_far.glsl",
        "far-group-remainder",
        "float k2 = (3.0 * g1 + 3.0 * g2 * r1s) * ne;",
    ),
    ("glsl/far_field.glsl", "far-group-3", "C[a] += f / 6.0;"),
    (
        "glsl/cull_far.glsl",
        "far-group-remainder-3",
        "float q3 = ne * rho1 * C;",
    ),
    (
        "glsl/pixel_cut.glsl",
        "pixel-group",
        "float f = h * (N.abs_w[ch].w * nr + dot(n, S1))",
    ),
    ("glsl/pixel_cut.glsl", "pixel-group-remainder", "k2 *= ns;"),
    (
        "glsl/light_bounds.glsl",
        "specular-floor",
        "if (!(angle < 0.5 * PI)) return 0.0;",
    ),
    (
        "glsl/light_bounds.glsl",
        "wedge-distance",
        "max(d, wedge_gap(lo, hi, t))",
    ),
    (
        "glsl/cull_lists.glsl",
        "specular-midpoint",
        "M = 0.5 * (S + lo);",
    ),
    ("src/lighting.rs", "spot-cone", "axis.dot(-l)"),
    ("src/lighting.rs", "directional", "l: -*direction"),
    ("src/lighting.rs", "lambert-cos", "n.dot(l)"),
    ("src/lighting.rs", "reflection", "(2.0 * nl * n - l).dot(v)"),
    ("src/lighting.rs", "blinn", "normalize_or_zero(l + v)"),
    ("src/lighting.rs", "spot-falloff", "pow_pos(cos_phi, e)"),
    ("src/lighting.rs", "specular-pow", "powf(m.shininess)"),
    (
        "src/lighting.rs",
        "light-ambient-term",
        "m.ka * color.ambient",
    ),
    ("src/lighting.rs", "lambert", "m.kd * nl.max(0.0)"),
    ("src/lighting.rs", "specular", "m.ks * spec"),
];

/// Markers `eq:NAME` in `text`, with the line each is on.
fn markers(text: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in text.lines() {
        let mut rest = line;
        while let Some(i) = rest.find("eq:") {
            let name: String = rest[i + 3..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            let before = &rest[..i];
            // A marker is in a comment: `// eq:` or `/* eq:`.
            if before.trim_end().ends_with("//") || before.trim_end().ends_with("/*") {
                out.push((name.clone(), line.to_string()));
            }
            rest = &rest[i + 3 + name.len()..];
        }
    }
    out
}

#[test]
fn equation_markers_hold_their_equations_and_the_doc_names_each() {
    let doc = read("docs/equations.md");
    let files: std::collections::BTreeSet<&str> = EQUATIONS.iter().map(|e| e.0).collect();
    for file in &files {
        let text = read(file);
        let found = markers(&text);
        for (f, name, expect) in EQUATIONS.iter().filter(|e| e.0 == *file) {
            let lines: Vec<&String> = found
                .iter()
                .filter(|(n, _)| n == name)
                .map(|(_, l)| l)
                .collect();
            assert_eq!(
                lines.len(),
                1,
                "{f}: marker eq:{name} found {} times",
                lines.len()
            );
            assert!(
                lines[0].contains(expect),
                "{f}: the line marked eq:{name} is `{}`, docs/equations.md expects `{expect}`",
                lines[0].trim()
            );
            assert!(
                doc.contains(&format!("`eq:{name}`")),
                "docs/equations.md does not name eq:{name}"
            );
        }
        // Every marker in the file is one of the table's.
        for (name, _) in &found {
            assert!(
                EQUATIONS.iter().any(|e| e.0 == *file && e.1 == name),
                "{file}: marker eq:{name} is not in the table"
            );
        }
    }
    // And every marker the doc names exists somewhere.
    for (name, _) in markers(&doc.replace('`', " // "))
        .into_iter()
        .filter(|(n, _)| n != "NAME")
    {
        assert!(
            EQUATIONS.iter().any(|e| e.1 == name),
            "docs/equations.md names eq:{name}, which no file has"
        );
    }
}

/// The text between `<!-- NAME -->` and `<!-- /NAME -->` in `doc`.
fn between(doc: &str, name: &str) -> std::ops::Range<usize> {
    let open = format!("<!-- {name} -->\n");
    let close = format!("<!-- /{name} -->");
    let a = doc.find(&open).unwrap_or_else(|| panic!("no {open}")) + open.len();
    let b = doc.find(&close).unwrap_or_else(|| panic!("no {close}"));
    a..b
}

/// Hold a generated table against the doc, or write it there with DP_BLESS_DOCS=1.
fn generated(rel: &str, name: &str, table: &str) {
    let mut doc = read(rel);
    let range = between(&doc, name);
    if doc[range.clone()] == *table {
        return;
    }
    if std::env::var_os("DP_BLESS_DOCS").is_some() {
        doc.replace_range(range, table);
        std::fs::write(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel), doc).unwrap();
        return;
    }
    panic!("{rel}'s {name} differs from the code; rerun with DP_BLESS_DOCS=1. Expected:\n{table}");
}

#[test]
fn the_formats_table_is_the_code() {
    generated(
        "docs/architecture.md",
        "formats-table",
        &deferred_phong::gpu::formats::markdown_table(),
    );
}

#[test]
fn the_settings_table_is_the_registry() {
    generated(
        "docs/knobs.md",
        "settings-table",
        &deferred_phong::settings::markdown_table(),
    );
}

/// docs/knobs.md's table of sweep columns names exactly the CSV's columns, in their order:
/// `tools::sweep::columns`, then `share_E` and `error`.
#[test]
fn the_sweep_columns_table_is_the_column_list() {
    let doc = read("docs/knobs.md");
    let start = doc
        .find("| column | meaning |")
        .expect("knobs.md's column table");
    let named: Vec<&str> = doc[start..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with("| `"))
        .filter_map(|l| l.strip_prefix("| `")?.split('`').next())
        .collect();
    let mut want = deferred_phong::tools::sweep::columns();
    want.extend(["share_E", "error"]);
    assert_eq!(
        named, want,
        "docs/knobs.md's column table against the CSV's columns"
    );
}

#[test]
fn the_readme_is_a_front_door_and_every_link_resolves() {
    let readme = read("README.md");
    let lines = readme.lines().count();
    assert!(lines <= 300, "README.md has {lines} lines (at most 300)");
    for needle in [
        "## Two commands",
        "## Use it as a library",
        "## Known limits",
        "docs/",
    ] {
        assert!(readme.contains(needle), "README lacks {needle}");
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut pages = vec!["README.md".to_string()];
    for e in std::fs::read_dir(root.join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            pages.push(format!("docs/{}", p.file_name().unwrap().to_string_lossy()));
        }
    }
    // Every page's Rust examples run as doctests (src/lib.rs includes each page).
    let lib = read("src/lib.rs");
    for page in &pages {
        assert!(
            lib.contains(&format!("include_str!(\"../{page}\")")),
            "src/lib.rs does not run {page}'s examples as doctests"
        );
    }
    for page in &pages {
        let text = read(page);
        let dir = Path::new(page).parent().unwrap();
        for (i, _) in text.match_indices("](") {
            let target: String = text[i + 2..].chars().take_while(|c| *c != ')').collect();
            let file = target.split('#').next().unwrap();
            if file.is_empty() || file.contains("://") {
                continue;
            }
            assert!(
                root.join(dir).join(file).exists(),
                "{page}: link to {target} does not resolve"
            );
        }
    }
}

#[test]
fn the_scene_format_example_is_a_valid_scene() {
    let doc = read("docs/scene-format.md");
    let start = doc.find("```toml\n").expect("a toml block") + "```toml\n".len();
    let end = start + doc[start..].find("```").unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes");
    let scene = deferred_phong::scene::parse_scene(&doc[start..end], "docs/scene-format.md", &dir)
        .unwrap_or_else(|e| panic!("{e}"));
    // Every [render] key of the example is one of the registry's, and every key of the
    // registry is in the example.
    let example: toml::Table = toml::from_str(&doc[start..end]).unwrap();
    let render = example["render"].as_table().unwrap();
    for k in deferred_phong::settings::all() {
        let listed =
            render.contains_key(k.name) || doc[start..end].contains(&format!("# {} =", k.name));
        assert!(listed, "docs/scene-format.md's [render] lacks {}", k.name);
    }
    assert!(!scene.lights.is_empty());
}

/// docs/tutorial.md's excerpts are the source: each fenced block starts with `// PATH`, and
/// each run of its lines between `// ...` lines appears in PATH as consecutive lines.
#[test]
fn the_tutorials_excerpts_are_the_source() {
    let doc = read("docs/tutorial.md");
    let mut blocks = 0;
    let mut lines = doc.lines();
    while let Some(line) = lines.next() {
        if !(line.starts_with("```rust") || line.starts_with("```glsl")) {
            continue;
        }
        let body: Vec<&str> = lines
            .by_ref()
            .take_while(|l| !l.starts_with("```"))
            .collect();
        let path = body
            .first()
            .and_then(|l| l.strip_prefix("// "))
            .unwrap_or_else(|| panic!("an excerpt does not name its file: {body:?}"));
        let source = read(path);
        let source: Vec<&str> = source.lines().map(str::trim_end).collect();
        for chunk in body[1..].split(|l| l.trim() == "// ...") {
            let chunk: Vec<&str> = chunk.iter().map(|l| l.trim_end()).collect();
            assert!(!chunk.is_empty(), "{path}: an empty excerpt");
            assert!(
                source.windows(chunk.len()).any(|w| w == chunk.as_slice()),
                "docs/tutorial.md: this excerpt is no longer in {path}:\n{}",
                chunk.join("\n")
            );
        }
        blocks += 1;
    }
    assert!(blocks >= 8, "only {blocks} excerpts found");
}

/// docs/architecture.md's learner's path: each row's line count is its files' lines before
/// their `#[cfg(test)]` module, and the total is their sum.
#[test]
fn the_learners_path_counts_are_the_files() {
    let doc = read("docs/architecture.md");
    let start = doc.find("### The learner's path").expect("the section");
    let section = &doc[start..];
    let mut total = 0;
    let mut rows = 0;
    for line in section
        .lines()
        .skip_while(|l| !l.starts_with("| step"))
        .skip(2)
    {
        if !line.starts_with('|') {
            break;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let (files, stated) = (cells[2], cells[3]);
        let counted: usize = files
            .split('`')
            .skip(1)
            .step_by(2)
            .filter(|f| f.starts_with("src/") || f.starts_with("glsl/"))
            .map(|f| {
                read(f)
                    .lines()
                    .take_while(|l| !l.starts_with("#[cfg(test)]"))
                    .count()
            })
            .sum();
        assert_eq!(
            stated,
            counted.to_string(),
            "docs/architecture.md, row {line}"
        );
        total += counted;
        rows += 1;
    }
    assert_eq!(rows, 6, "the six steps");
    let stated_total = format!("{},{:03} lines in all", total / 1000, total % 1000);
    assert!(
        section.contains(&stated_total),
        "docs/architecture.md: the learner's path is {total} lines in all"
    );
}
