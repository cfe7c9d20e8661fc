//! OBJ/MTL meshes through tobj. MTL Ka/Kd/Ks/Ns become k_a/k_d/k_s/alpha.

use std::path::Path;

use glam::DVec3;

use super::{Material, Mesh};
use crate::error::{Error, Result};

/// One model of an OBJ file, with its MTL material when it names one.
pub struct ObjPart {
    pub name: String,
    pub mesh: Mesh,
    pub material: Option<Material>,
}

pub fn load_obj(path: &Path) -> Result<Vec<ObjPart>> {
    let mesh_err = |message: String| Error::Mesh {
        path: path.to_path_buf(),
        message,
    };
    if !path.is_file() {
        return Err(Error::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "mesh file not found"),
        });
    }
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    check_mtl_files(path)?;
    // tobj is trusted to return errors, but a parser bug must not take the caller down: a
    // panic inside it becomes an error naming the file (the fuzz test found one, for colour
    // lines with fewer than three numbers, which `check_mtl_files` now refuses first).
    let loaded = std::panic::catch_unwind(|| tobj::load_obj(path, &options)).map_err(|_| {
        mesh_err("the OBJ/MTL parser (tobj) failed on this file: it is malformed".into())
    })?;
    let (models, materials) = loaded.map_err(|e| {
        mesh_err(match first_bad_line(path) {
            Some((line, text)) => format!("line {line}: {e} (`{text}`)"),
            None => e.to_string(),
        })
    })?;
    let materials = materials.map_err(|e| mesh_err(format!("its MTL file: {e}")))?;
    if models.is_empty() {
        return Err(mesh_err("no geometry (no `f` lines)".into()));
    }
    let mut parts = Vec::new();
    for (k, m) in models.into_iter().enumerate() {
        let mesh = &m.mesh;
        if mesh.positions.len() % 3 != 0 || mesh.indices.len() % 3 != 0 {
            return Err(mesh_err(format!("model {:?}: ragged arrays", m.name)));
        }
        let positions: Vec<DVec3> = mesh
            .positions
            .chunks_exact(3)
            .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
            .collect();
        let n = positions.len() as u32;
        let mut triangles = Vec::with_capacity(mesh.indices.len() / 3);
        for (t, tri) in mesh.indices.chunks_exact(3).enumerate() {
            if tri.iter().any(|&i| i >= n) {
                return Err(mesh_err(format!(
                    "model {:?}: face {t} indexes a vertex that does not exist",
                    m.name
                )));
            }
            triangles.push([tri[0], tri[1], tri[2]]);
        }
        if let Some(bad) = positions.iter().position(|p| !p.is_finite()) {
            return Err(mesh_err(format!(
                "model {:?}: vertex {bad} is NaN or Inf",
                m.name
            )));
        }
        let material = match mesh.material_id {
            Some(id) => {
                let mtl = materials.get(id).ok_or_else(|| {
                    mesh_err(format!("model {:?}: material id {id} missing", m.name))
                })?;
                let rgb = |c: Option<[f32; 3]>, d: f64| {
                    c.map_or(DVec3::splat(d), |c| {
                        DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64)
                    })
                };
                Some(Material {
                    name: mtl.name.clone(),
                    ka: rgb(mtl.ambient, 0.0),
                    kd: rgb(mtl.diffuse, 0.8),
                    ks: rgb(mtl.specular, 0.0),
                    shininess: mtl.shininess.map_or(1.0, |s| s as f64),
                })
            }
            None => None,
        };
        let name = if m.name.is_empty() {
            format!("model{k}")
        } else {
            m.name
        };
        parts.push(ObjPart {
            name,
            mesh: Mesh {
                positions,
                triangles,
            },
            material,
        });
    }
    Ok(parts)
}

/// Colour lines (`Ka`, `Kd`, `Ks`, `Ke`, `Tf`) of every MTL file the OBJ names must carry three
/// numbers: tobj 4 panics on fewer. Refuse them here with the file and line.
fn check_mtl_files(obj: &Path) -> Result<()> {
    let Ok(text) = std::fs::read_to_string(obj) else {
        return Ok(()); // tobj reports the unreadable file itself.
    };
    let dir = obj.parent().unwrap_or(Path::new(""));
    for line in text.lines() {
        let mut words = line.split_whitespace();
        if words.next() != Some("mtllib") {
            continue;
        }
        for name in words {
            let mtl = dir.join(name);
            let Ok(mtl_text) = std::fs::read_to_string(&mtl) else {
                continue; // a missing MTL is tobj's error to report
            };
            for (i, l) in mtl_text.lines().enumerate() {
                let mut w = l.split_whitespace();
                if let Some(key @ ("Ka" | "Kd" | "Ks" | "Ke" | "Tf")) = w.next() {
                    if w.count() < 3 {
                        return Err(Error::Mesh {
                            path: mtl,
                            message: format!(
                                "line {}: `{key}` needs three numbers (`{}`)",
                                i + 1,
                                l.trim()
                            ),
                        });
                    }
                }
            }
        }
    }
    Ok(())
}

/// tobj's errors say what failed but not where: find the first `v`/`f` line that does not parse.
fn first_bad_line(path: &Path) -> Option<(usize, String)> {
    let text = std::fs::read_to_string(path).ok()?;
    for (i, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        let ok = match it.next() {
            Some("v") | Some("vn") | Some("vt") => it.all(|w| w.parse::<f32>().is_ok()),
            Some("f") => {
                let words: Vec<&str> = it.collect();
                words.len() >= 3
                    && words.iter().all(|w| {
                        w.split('/')
                            .all(|p| p.is_empty() || p.parse::<i64>().is_ok_and(|v| v != 0))
                    })
            }
            _ => true,
        };
        if !ok {
            return Some((i + 1, line.trim().to_string()));
        }
    }
    None
}
