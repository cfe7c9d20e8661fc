//! The layers of docs/architecture.md, held in the code: every `crate::`/`super::` path of
//! library code outside `#[cfg(test)]` goes to a module of a lower layer or of its own, and no
//! import circle exists (the rules of `../shared/tools/import-circles.py`, which `.ci/run` also
//! runs; this test holds them where that script is not around, and adds the layer order).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Layer of each top-level module, lowest first (docs/architecture.md's picture).
const LAYERS: [(&str, u32); 24] = [
    ("math", 0),
    ("error", 0),
    ("rng", 0),
    ("vk", 0),
    ("output", 0),
    ("settings", 1),
    ("scene", 2),
    ("geometry", 3),
    ("lighting", 3),
    ("far_field", 3),
    ("light_grid", 3),
    ("light_tree", 3),
    ("knob_error", 3),
    ("frame", 3),
    ("metrics", 3),
    ("gpu", 4),
    ("plan", 5),
    ("passes", 6),
    ("renderer", 7),
    ("reference", 8),
    ("conditioning", 8),
    ("check", 8),
    ("tools", 9),
    ("viewer", 10),
];

fn layer(module: &str) -> u32 {
    LAYERS
        .iter()
        .find(|(m, _)| *m == module)
        .map(|l| l.1)
        .unwrap_or_else(|| {
            panic!("module {module} has no layer in tests/layers.rs (and docs/architecture.md)")
        })
}

/// Source without comments and without `#[cfg(test)]` items.
fn code_of(text: &str) -> String {
    let mut out = String::new();
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            i += 2;
            while i + 1 < b.len() && !b[i..].starts_with(b"*/") {
                i += 1;
            }
            i += 2;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    // Drop `#[cfg(test)]` items: up to the end of their braces (or a `;` before any brace).
    let mut kept = String::new();
    let mut rest = out.as_str();
    while let Some(at) = rest.find("#[cfg(test)]") {
        kept.push_str(&rest[..at]);
        let after = &rest[at..];
        let brace = after.find('{');
        let semi = after.find(';');
        match (brace, semi) {
            (Some(bi), Some(si)) if si < bi => rest = &after[si + 1..],
            (Some(bi), _) => {
                let mut depth = 0;
                let mut end = after.len();
                for (k, c) in after[bi..].char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = bi + k + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                rest = &after[end..];
            }
            (None, Some(si)) => rest = &after[si + 1..],
            (None, None) => rest = "",
        }
    }
    kept.push_str(rest);
    kept
}

/// The module path a file is: `passes/culling.rs` -> [passes, culling]; `scene/mod.rs` -> [scene].
fn module_of(rel: &str) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .trim_end_matches(".rs")
        .split('/')
        .map(String::from)
        .collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts
}

fn is_ident(p: &str) -> bool {
    !p.is_empty()
        && p.chars()
            .next()
            .is_some_and(|c| c.is_ascii_lowercase() || c == '_')
        && p.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

#[test]
fn imports_run_one_way_down_the_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    let mut stack = vec![src.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                files.push(
                    p.strip_prefix(&src)
                        .unwrap()
                        .to_string_lossy()
                        .replace('\\', "/"),
                );
            }
        }
    }
    // The binary (main.rs, commands/) sits on top of everything.
    files.retain(|f| f != "main.rs" && f != "lib.rs" && !f.starts_with("commands/"));
    let mods: BTreeMap<Vec<String>, String> =
        files.iter().map(|f| (module_of(f), f.clone())).collect();
    let resolve = |parts: &[String]| -> Option<String> {
        (1..=parts.len())
            .rev()
            .find_map(|n| mods.get(&parts[..n]).cloned())
    };
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut upward = Vec::new();
    for f in &files {
        let text = code_of(&std::fs::read_to_string(src.join(f)).unwrap());
        let me = module_of(f);
        let mut targets = BTreeSet::new();
        let mut paths: Vec<Vec<String>> = Vec::new();
        for prefix in ["crate::", "super::"] {
            for (at, _) in text.match_indices(prefix) {
                let before = text[..at].chars().last();
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                    continue;
                }
                let rest = &text[at + prefix.len()..];
                let base: Vec<String> = if prefix == "super::" {
                    me[..me.len().saturating_sub(1)].to_vec()
                } else {
                    Vec::new()
                };
                if let Some(group) = rest.strip_prefix('{') {
                    let inner: String = group.chars().take_while(|c| *c != '}').collect();
                    for item in inner.split(',') {
                        let item = item.trim().split(" as ").next().unwrap_or("");
                        let mut p = base.clone();
                        p.extend(item.split("::").filter(|s| is_ident(s)).map(String::from));
                        paths.push(p);
                    }
                } else {
                    let path: String = rest
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                        .collect();
                    let mut p = base.clone();
                    p.extend(path.split("::").filter(|s| is_ident(s)).map(String::from));
                    paths.push(p);
                }
            }
        }
        for p in paths {
            if let Some(t) = resolve(&p) {
                if &t != f {
                    targets.insert(t);
                }
            }
        }
        for t in &targets {
            let (a, b) = (&me[0], &module_of(t)[0]);
            if a != b && layer(b) > layer(a) {
                upward.push(format!("{f} -> {t} (layer {} -> {})", layer(a), layer(b)));
            }
        }
        edges.insert(f.clone(), targets);
    }
    assert!(
        upward.is_empty(),
        "imports up the layers:\n{}",
        upward.join("\n")
    );
    // No circle: repeatedly remove files that import nothing left.
    let mut left = edges.clone();
    loop {
        let leaves: Vec<String> = left
            .iter()
            .filter(|(_, ts)| ts.iter().all(|t| !left.contains_key(t)))
            .map(|(f, _)| f.clone())
            .collect();
        if leaves.is_empty() {
            break;
        }
        for l in leaves {
            left.remove(&l);
        }
    }
    // What remains are the circles and what depends on them; drop the files nothing left
    // imports, so that the message names the circle.
    loop {
        let imported: BTreeSet<String> = left.values().flatten().cloned().collect();
        let sources: Vec<String> = left
            .keys()
            .filter(|f| !imported.contains(*f))
            .cloned()
            .collect();
        if sources.is_empty() {
            break;
        }
        for s in sources {
            left.remove(&s);
        }
    }
    assert!(
        left.is_empty(),
        "import circle(s) among: {:?}",
        left.keys().collect::<Vec<_>>()
    );
    assert!(edges.len() > 40, "found only {} files", edges.len());
}
