//! Bad input gets a clear error that says where, and nothing already written is lost.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

use common::{cli, scenes_dir, temp_dir};

use deferred_phong::scene::{load_scene, parse_scene};

fn err(text: &str) -> String {
    match parse_scene(text, "bad.toml", scenes_dir()) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const OK_OBJECT: &str = "[[object]]\nprimitive = \"cube\"\n";

#[test]
fn syntax_error_names_line_and_column() {
    let e = err("[render]\nwidth = 64\nheight = = 3\n");
    assert!(e.starts_with("bad.toml:3:"), "{e}");
}

#[test]
fn unknown_field_is_refused() {
    let e = err("[render]\nwidht = 64\n");
    assert!(e.contains("bad.toml:2") && e.contains("widht"), "{e}");
}

#[test]
fn out_of_range_values_name_the_field() {
    let cases = [
        ("[[material]]\nname = \"m\"\nshininess = -1\n", "material[0] (m).shininess"),
        ("[[material]]\nname = \"m\"\nkd = [0.5, nan, 0.5]\n", "material[0] (m).kd"),
        ("[[light]]\ntype = \"spot\"\nposition = [0,1,0]\ndirection = [0,-1,0]\ncutoff_deg = 120\n", "light[0].cutoff_deg"),
        ("[[light]]\ntype = \"point\"\nposition = [0,1,0]\nattenuation = [0, 0, 0]\n", "light[0].attenuation"),
        ("[[light]]\ntype = \"point\"\n", "light[0].position"),
        ("[[light]]\ntype = \"directional\"\ndirection = [0, 0, 0]\n", "light[0].direction"),
        ("[[light]]\ntype = \"ambient\"\nintensity = 1\nposition = [0,0,0]\n", "light[0].type"),
        ("[render]\nwidth = 100000\n", "render.width"),
        ("[camera]\nposition = [0,1,0]\ntarget = [0,0,0]\nup = [0,1,0]\n", "camera.up"),
        ("[camera]\nposition = [0,0,5]\ntarget = [0,0,0]\nnear = 2\nfar = 1\n", "camera.near"),
        ("[[object]]\nprimitive = \"cube\"\nmaterial = \"nope\"\n", "object[0].material"),
        ("[[object]]\nprimitive = \"cube\"\nscale = [1, 0, 1]\n", "object[0].scale"),
        ("[[object]]\nprimitive = \"cube\"\nmesh = \"pyramid.obj\"\n", "object[0].mesh"),
        ("[[object]]\nprimitive = \"cube\"\nmatrix = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[1,0,0,1]]\n", "object[0]"),
        ("[camera]\nposition = [0,0,5]\ntarget = [0,0,0]\nnear = 1e-40\n", "camera.near"),
        ("[animation]\nframes = 0\n", "animation.frames"),
        ("[animation]\nlight_radius = -1\n", "animation.light_radius"),
        ("[animation]\norbit_deg = nan\n", "animation.orbit_deg"),
        ("[animation]\nframez = 3\n", "framez"),
        ("[[light_cloud]]\ncount = 10000000\nbounds_min = [0,0,0]\nbounds_max = [1,1,1]\n", "light_cloud[0].count"),
        ("[render]\nlight_error_relative = -0.1\n", "light_error_relative"),
        ("[render]\nlight_error_relative = nan\n", "light_error_relative"),
        ("[render]\nlight_cutoff = 0.01\nlight_error_relative = 0.02\n", "bad.toml:3"),
        ("[[light]]\ntype = \"point\"\nposition = [0,1,0]\nrange = 0\n", "light[0].range"),
        ("[[material]]\nname = \"m\"\n[[material]]\nname = \"m\"\n", "material[1].name"),
        ("[[object]]\nprimitive = \"plane\"\nsegments = [2, 3]\n", "object[0].segments"),
        ("[[object]]\nprimitive = \"torus\"\nminor_radius = 0\n", "object[0].minor_radius"),
    ];
    for (text, field) in cases {
        let e = err(&format!("{text}\n{OK_OBJECT}"));
        assert!(e.contains(field), "expected {field:?} in: {e}");
    }
}

#[test]
fn mesh_errors_name_the_file_and_line() {
    let dir = temp_dir("bad-mesh");
    std::fs::write(
        dir.path().join("bad.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n",
    )
    .unwrap();
    let scene = "[[object]]\nmesh = \"bad.obj\"\n";
    let e = parse_scene(scene, "s.toml", dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.obj") && e.contains("line 4"), "{e}");
    let e = parse_scene("[[object]]\nmesh = \"missing.obj\"\n", "s.toml", dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.obj"), "{e}");
}

#[test]
fn missing_scene_file_is_an_io_error_with_its_path() {
    let e = load_scene(Path::new("/no/such/scene.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/no/such/scene.toml"), "{e}");
}

#[test]
fn cli_reports_one_clear_error_and_keeps_existing_output() {
    let dir = temp_dir("cli");
    let out = dir.path().join("keep.png");
    std::fs::write(&out, b"earlier image").unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[render]\nwidth = -3\n").unwrap();
    let run = cli()
        .args(["render"])
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.starts_with("deferred-phong: error: ") && stderr.contains("bad.toml:2"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"earlier image");
    // An unknown output type is refused before any work.
    let run = cli()
        .args(["render", "--out"])
        .arg(dir.path().join("x.jpg"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains(".png or .exr"));
}

#[test]
fn missing_driver_names_what_to_install() {
    let run = cli()
        .args(["render", "--out", "/tmp/never-written.png"])
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("mesa-vulkan-drivers"), "{stderr}");
}

#[test]
fn unknown_device_lists_the_available_ones() {
    let run = cli()
        .args([
            "check",
            "--device",
            "no-such-gpu",
            "--width",
            "8",
            "--height",
            "8",
        ])
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("no-such-gpu") && stderr.contains("available:"),
        "{stderr}"
    );
}

#[test]
fn messages_are_short_and_give_the_true_reason() {
    // Numbers in shortest round-trip form, not hundreds of digits.
    let e = err(&format!(
        "[[light]]\ntype = \"directional\"\ndirection = [1e-320, nan, 0]\n{OK_OBJECT}"
    ));
    assert!(e.contains("1e-320") && e.len() < 200, "{e}");
    // A product of scales that leaves f64 is not "a zero scale".
    let e = err("[[object]]\nprimitive = \"cube\"\nscale = [1e-120, 1e-120, 1e-120]\n");
    assert!(e.contains("underflows") && e.contains("1e-120"), "{e}");
    let e = err("[[object]]\nprimitive = \"cube\"\nscale = [1e120, 1e120, 1e120]\n");
    assert!(e.contains("does not fit f32") && e.contains("1e120"), "{e}");
    let e = err("[[object]]\nprimitive = \"cube\"\nscale = [1, 0, 1]\n");
    assert!(e.contains("zero y axis"), "{e}");
    let e = err(
        "[[object]]\nprimitive = \"cube\"\nmatrix = [[1,1,0,0],[1,1,0,0],[0,0,1,0],[0,0,0,1]]\n",
    );
    assert!(e.contains("linearly dependent"), "{e}");
    let e = err(&format!(
        "[camera]\nposition = [0, 0, 5]\ntarget = [0, 0, 5]\n{OK_OBJECT}"
    ));
    assert!(e.contains("camera.target") && e.len() < 200, "{e}");
}

#[test]
fn tiny_but_valid_directions_and_camera_offsets_are_accepted() {
    let s = parse_scene(
        &format!(
            "[camera]\nposition = [0, 1e-200, 1e-200]\ntarget = [0, 0, 0]\n\
             [[light]]\ntype = \"directional\"\ndirection = [1e-320, -1e-320, 0]\n{OK_OBJECT}"
        ),
        "tiny.toml",
        scenes_dir(),
    )
    .unwrap();
    let deferred_phong::scene::Light::Directional { direction, .. } = &s.lights[0] else {
        panic!("not directional")
    };
    assert!((direction.length() - 1.0).abs() < 1e-12, "{direction}");
    let frame = deferred_phong::frame::Frame::new(&s);
    assert!(frame.view.to_cols_array().iter().all(|x| x.is_finite()));
}

#[test]
fn values_beyond_f32_are_refused_naming_the_field() {
    let cases = [
        ("[[material]]\nname = \"m\"\nkd = [0.5, 1e39, 0.5]\n", "material[0] (m).kd"),
        ("[[material]]\nname = \"m\"\nshininess = 1e39\n", "material[0] (m).shininess"),
        ("[[light]]\ntype = \"point\"\nposition = [0, 1, 0]\ndiffuse = 3.5e38\n", "light[0].diffuse"),
        ("[[light]]\ntype = \"point\"\nposition = [0, 1e39, 0]\n", "light[0].position"),
        ("[[light]]\ntype = \"point\"\nposition = [0, 1, 0]\nattenuation = [1e39, 0, 1]\n", "light[0].attenuation"),
        ("[[light]]\ntype = \"spot\"\nposition = [0,1,0]\ndirection = [0,-1,0]\ncutoff_deg = 30\nexponent = 1e39\n", "light[0].exponent"),
        ("[[light]]\ntype = \"ambient\"\nintensity = 1e39\n", "light[0].intensity"),
    ];
    for (text, field) in cases {
        let e = err(&format!("{text}\n{OK_OBJECT}"));
        assert!(
            e.contains(field) && e.contains("does not fit f32"),
            "expected {field:?}: {e}"
        );
    }
    let e = err(&format!(
        "[[light]]\ntype = \"point\"\nposition = [0, 1, 0]\nattenuation = [0, 0, 1e-320]\n{OK_OBJECT}"
    ));
    assert!(
        e.contains("light[0].attenuation") && e.contains("smallest normal"),
        "{e}"
    );
    let e = err("[[object]]\nprimitive = \"cube\"\nscale = 1e39\n");
    assert!(
        e.contains("object[0]") && e.contains("does not fit f32"),
        "{e}"
    );
    // Just inside f32 is accepted.
    parse_scene(
        &format!("[[light]]\ntype = \"ambient\"\nintensity = 3.4e38\n{OK_OBJECT}"),
        "ok.toml",
        scenes_dir(),
    )
    .unwrap();
}
