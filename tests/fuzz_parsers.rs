//! Bounded fuzzing of the scene parser and the OBJ/MTL loader: seeded mutations of the shipped
//! scenes and meshes (deleted, repeated and swapped spans, stray punctuation, numbers replaced by
//! extreme values). Every input must give either a scene that validates and prepares into a
//! finite frame, or an error that names where; never a panic. Fixed seeds and iteration counts
//! keep it reproducible and to a few seconds on two cores.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};

use common::{scenes_dir, temp_dir};
use deferred_phong::frame::Frame;
use deferred_phong::rng::SeededRng;
use deferred_phong::scene::parse_scene;

/// Values that probe every edge: zero and signed zero, denormals, f32 and f64 limits, NaN and
/// Inf, negative, huge integers, non-numbers.
const EXTREMES: &[&str] = &[
    "0",
    "-0",
    "1e-320",
    "1e-45",
    "1.2e-38",
    "3.4e38",
    "3.5e38",
    "1e39",
    "1e300",
    "-1",
    "-1e300",
    "nan",
    "inf",
    "-inf",
    "4294967296",
    "18446744073709551616",
    "-2147483649",
    "1e-7",
    "179.9",
    "90.000001",
    "\"x\"",
    "[]",
    "[1, 2]",
    "true",
];
const PUNCTUATION: &[&str] = &[
    "[", "]", "=", "\"", ",", "\n", "#", "{", "}", ".", "-", "[[", "e",
];

fn pick<'a>(rng: &mut SeededRng, items: &[&'a str]) -> &'a str {
    items[(rng.unit() * items.len() as f64) as usize % items.len()]
}

fn index(rng: &mut SeededRng, len: usize) -> usize {
    ((rng.unit() * (len + 1) as f64) as usize).min(len)
}

/// Char-boundary-safe byte positions of `s`.
fn boundary(s: &str, rng: &mut SeededRng) -> usize {
    let mut i = index(rng, s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Where the numbers are: (start, end) of each run of number characters.
fn number_spans(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b"+-.".contains(&b[i])) {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// One to three random edits of `text`.
fn mutate(text: &str, rng: &mut SeededRng) -> String {
    let mut s = text.to_string();
    let edits = 1 + (rng.unit() * 3.0) as usize;
    for _ in 0..edits {
        let op = (rng.unit() * 6.0) as usize;
        match op {
            // A number becomes an extreme value (the most productive mutation: twice as likely).
            0 | 1 => {
                let spans = number_spans(&s);
                if let Some(&(a, b)) = spans.get(index(rng, spans.len().saturating_sub(1))) {
                    s.replace_range(a..b, pick(rng, EXTREMES));
                }
            }
            2 => {
                let a = boundary(&s, rng);
                let b = boundary(&s, rng);
                let (a, b) = (a.min(b), a.max(b));
                s.replace_range(a..b.min(a + 40), "");
            }
            3 => {
                let a = boundary(&s, rng);
                s.insert_str(a, pick(rng, PUNCTUATION));
            }
            4 => {
                let a = boundary(&s, rng);
                let b = boundary(&s, rng);
                let (a, b) = (a.min(b), a.max(b));
                let chunk = s[a..b.min(a + 80)].to_string();
                let at = boundary(&s, rng);
                s.insert_str(at, &chunk);
            }
            _ => {
                let mut lines: Vec<&str> = s.lines().collect();
                if lines.len() > 1 {
                    let i = index(rng, lines.len() - 1);
                    let j = index(rng, lines.len() - 1);
                    lines.swap(i, j);
                }
                s = lines.join("\n");
            }
        }
    }
    s
}

#[test]
fn mutated_scene_files_give_a_scene_or_a_located_error() {
    let base = std::fs::read_to_string(scenes_dir().join("all_features.toml")).unwrap();
    let mut rng = SeededRng::new(20261213);
    let (mut ok, mut refused) = (0, 0);
    for case in 0..3000 {
        let text = mutate(&base, &mut rng);
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            parse_scene(&text, "fuzz.toml", scenes_dir()).map(|s| {
                // An accepted scene prepares into a frame with finite matrices.
                let f = Frame::new(&s);
                let finite = f.view.to_cols_array().iter().all(|x| x.is_finite())
                    && f.projection.to_cols_array().iter().all(|x| x.is_finite());
                (s.validate("again").is_ok(), finite)
            })
        }));
        match outcome {
            Err(_) => panic!("case {case} panicked on:\n{text}"),
            Ok(Ok((valid, finite))) => {
                assert!(valid, "case {case}: accepted but invalid:\n{text}");
                assert!(finite, "case {case}: non-finite camera matrices:\n{text}");
                ok += 1;
            }
            Ok(Err(e)) => {
                let m = e.to_string();
                assert!(
                    m.starts_with("fuzz.toml") || m.contains("pyramid"),
                    "case {case}: error does not say where: {m}"
                );
                assert!(
                    m.len() < 600,
                    "case {case}: message runs to {} chars: {m}",
                    m.len()
                );
                refused += 1;
            }
        }
    }
    println!("accepted {ok}, refused {refused}");
    // Both outcomes must really occur, or the fuzzer tests nothing.
    assert!(ok > 30 && refused > 30, "accepted {ok}, refused {refused}");
}

#[test]
fn mutated_obj_and_mtl_files_give_meshes_or_errors_naming_the_file() {
    let obj = std::fs::read_to_string(scenes_dir().join("pyramid.obj")).unwrap();
    let mtl = std::fs::read_to_string(scenes_dir().join("pyramid.mtl")).unwrap();
    let dir = temp_dir("fuzz-obj");
    let scene = "[[object]]\nmesh = \"m.obj\"\n";
    let mut rng = SeededRng::new(7);
    let (mut ok, mut refused) = (0, 0);
    for case in 0..1000 {
        let (o, m) = if case % 3 == 2 {
            (obj.clone(), mutate(&mtl, &mut rng))
        } else {
            (mutate(&obj, &mut rng), mtl.clone())
        };
        // The OBJ names pyramid.mtl; the mutated copy is written under that name.
        std::fs::write(dir.path().join("m.obj"), &o).unwrap();
        std::fs::write(dir.path().join("pyramid.mtl"), &m).unwrap();
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            parse_scene(scene, "fuzz.toml", dir.path()).map(|s| {
                let f = Frame::new(&s);
                f.objects
                    .iter()
                    .all(|o| o.vertices.iter().all(|v| v.normal.is_finite()))
            })
        }));
        match outcome {
            Err(_) => panic!("case {case} panicked on OBJ:\n{o}\nMTL:\n{m}"),
            Ok(Ok(finite)) => {
                assert!(finite, "case {case}: non-finite normals from:\n{o}");
                ok += 1;
            }
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("m.obj")
                        || msg.contains("pyramid.mtl")
                        || msg.contains("fuzz.toml"),
                    "case {case}: error does not name the file: {msg}"
                );
                refused += 1;
            }
        }
    }
    println!("accepted {ok}, refused {refused}");
    assert!(ok > 10 && refused > 10, "accepted {ok}, refused {refused}");
}
