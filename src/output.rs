//! Writing the HDR image: PNG (clamped to [0, 1], sRGB-encoded, 8 bit) or OpenEXR (linear
//! 32-bit float), chosen by the file extension.
//!
//! Every file goes to a temporary file beside its destination and is renamed over it only once
//! complete, so a failed write never destroys an earlier file; [`write_all_or_nothing`] does
//! that for several files at once. New files get the mode the umask gives (0644 under 022),
//! missing folders are created, and errors name the destination, never the temporary file.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Which format a path asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    Exr,
}

impl ImageFormat {
    /// The format `path`'s extension names (a folder is refused as a folder).
    pub fn from_path(path: &Path) -> Result<ImageFormat> {
        if path.is_dir() {
            return Err(Error::Output {
                path: path.to_path_buf(),
                message: "is a folder: name the image file (.png or .exr)".into(),
            });
        }
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(ImageFormat::Png),
            Some("exr") => Ok(ImageFormat::Exr),
            _ => Err(Error::Output {
                path: path.to_path_buf(),
                message: "unknown image type: the file name must end in .png or .exr".into(),
            }),
        }
    }
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
pub fn srgb_encode(linear: f32) -> f32 {
    let x = if linear.is_nan() {
        0.0
    } else {
        linear.clamp(0.0, 1.0)
    };
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// A pixel as the PNG holds it: each channel clamped to [0, 1] (NaN as 0), sRGB-encoded, 8 bit.
pub fn srgb8(linear: [f32; 4]) -> [u8; 3] {
    let e = |c: f32| (srgb_encode(c) * 255.0 + 0.5) as u8;
    [e(linear[0]), e(linear[1]), e(linear[2])]
}

/// 8-bit RGB (row-major, top row first, `width x height` pixels) as PNG bytes.
pub fn png_rgb(width: u32, height: u32, rgb: Vec<u8>) -> std::result::Result<Vec<u8>, String> {
    let image = image::RgbImage::from_raw(width, height, rgb)
        .ok_or_else(|| "bad image buffer".to_string())?;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(png)
}

/// Encode `hdr` (RGBA, row-major, top row first) in the format `path`'s extension names.
pub fn encode_image(path: &Path, width: u32, height: u32, hdr: &[[f32; 4]]) -> Result<Vec<u8>> {
    let format = ImageFormat::from_path(path)?;
    let fail = |message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    if hdr.len() != (width as usize) * (height as usize) {
        return Err(fail("pixel count does not match the image size".into()));
    }
    match format {
        ImageFormat::Png => {
            let bytes: Vec<u8> = hdr.iter().flat_map(|&p| srgb8(p)).collect();
            png_rgb(width, height, bytes).map_err(fail)
        }
        ImageFormat::Exr => {
            let mut out = Vec::new();
            let floats: Vec<f32> = hdr.iter().flat_map(|p| [p[0], p[1], p[2], 1.0]).collect();
            image::Rgba32FImage::from_raw(width, height, floats)
                .ok_or_else(|| fail("bad image buffer".into()))?
                .write_to(
                    &mut std::io::Cursor::new(&mut out),
                    image::ImageFormat::OpenExr,
                )
                .map_err(|e| fail(e.to_string()))?;
            Ok(out)
        }
    }
}

/// Write `hdr` (RGBA, row-major, top row first) to `path`.
pub fn write_image(path: &Path, width: u32, height: u32, hdr: &[[f32; 4]]) -> Result<()> {
    let bytes = encode_image(path, width, height, hdr)?;
    write_all_or_nothing(&[(path.to_path_buf(), bytes)])
}

/// The folder the crate keeps what it can compute again (the cost model's calibration,
/// compiled SPIR-V): `$DEFERRED_PHONG_CACHE`, else `$XDG_CACHE_HOME/deferred-phong`, else
/// `$HOME/.cache/deferred-phong` (`None` without any of them, or with
/// `DEFERRED_PHONG_CACHE` set empty: nothing is kept).
pub fn cache_dir() -> Option<PathBuf> {
    if std::env::var_os("DEFERRED_PHONG_CACHE").is_some_and(|v| v.is_empty()) {
        return None;
    }
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    var("DEFERRED_PHONG_CACHE").map(PathBuf::from).or_else(|| {
        var("XDG_CACHE_HOME")
            .map(|d| PathBuf::from(d).join("deferred-phong"))
            .or_else(|| var("HOME").map(|h| PathBuf::from(h).join(".cache/deferred-phong")))
    })
}

/// Write `bytes` to `path` through a temporary file (see [`write_all_or_nothing`]).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_all_or_nothing(&[(path.to_path_buf(), bytes.to_vec())])
}

/// An I/O error's reason without the path it names (a temporary file's, which the user never
/// asked for: every message names the destination instead).
fn reason(e: &std::io::Error) -> String {
    crate::error::plain(e)
}

/// The folder `path` goes into ("." for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Make sure `path` can be written, without writing anything that stays: it is not a folder,
/// and its folder exists and takes a new file, or the nearest folder above it that exists is
/// one that takes new folders (the missing ones are created when the file is written).
/// Commands call this for every destination before rendering, so a bad one fails the command
/// before anything is computed or written.
pub fn check_writable(path: &Path) -> Result<()> {
    let fail = |message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    if path.is_dir() {
        return Err(fail("is a directory".into()));
    }
    // The nearest ancestor that exists (the folder itself, usually).
    let mut dir = folder_of(path).to_path_buf();
    while !dir.exists() {
        match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => dir = p.to_path_buf(),
            _ => {
                dir = ".".into();
                break;
            }
        }
    }
    if !dir.is_dir() {
        return Err(fail(format!("{} is not a folder", dir.display())));
    }
    // A probe file, removed when dropped: the only reliable test of write permission.
    tempfile::Builder::new()
        .prefix(".deferred-phong-probe-")
        .tempfile_in(&dir)
        .map(drop)
        .map_err(|e| fail(format!("cannot write in {}: {}", dir.display(), reason(&e))))
}

/// A temporary file in `path`'s folder (which exists), with the mode a new file gets under
/// the umask: 0666 asked, the umask applied by the OS (tempfile's own default, 0600, would
/// survive the rename).
fn temp_beside(path: &Path) -> Result<tempfile::NamedTempFile> {
    let dir = folder_of(path);
    let mut b = tempfile::Builder::new();
    b.prefix(".deferred-phong-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir).map_err(|e| Error::Output {
        path: path.to_path_buf(),
        message: format!("cannot write in {}: {}", dir.display(), reason(&e)),
    })
}

/// Create `dir` and its missing parents, appending each folder created to `created`.
fn create_folders(dir: &Path, created: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let mut missing = Vec::new();
    let mut d = dir;
    while !d.as_os_str().is_empty() && !d.exists() {
        missing.push(d.to_path_buf());
        match d.parent() {
            Some(p) => d = p,
            None => break,
        }
    }
    for m in missing.into_iter().rev() {
        std::fs::create_dir(&m)?;
        created.push(m);
    }
    Ok(())
}

/// The file `path` names, as one name for it: absolute, with `.` and `..` resolved and the
/// symbolic links of the part that exists followed (a link as the last part too: where two
/// destinations reach one file through links, writing both would lose one). Two
/// destinations are one file exactly when their resolved paths are equal.
pub fn resolved(path: &Path) -> PathBuf {
    use std::path::Component;
    let absolute = match std::env::current_dir() {
        Ok(cwd) if path.is_relative() => cwd.join(path),
        _ => path.to_path_buf(),
    };
    // The longest part that exists, with its links followed; then the rest, lexically.
    let mut base = absolute.clone();
    let mut rest: Vec<std::ffi::OsString> = Vec::new();
    let canonical = loop {
        if let Ok(c) = std::fs::canonicalize(&base) {
            break c;
        }
        match (base.file_name(), base.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name.to_os_string());
                base = parent.to_path_buf();
            }
            // `..` as the last part, or the root: resolve lexically.
            _ => {
                rest.clear();
                break lexical(&absolute);
            }
        }
    };
    let mut out = canonical;
    for part in rest.iter().rev() {
        match Path::new(part).components().next() {
            Some(Component::ParentDir) => {
                out.pop();
            }
            Some(Component::CurDir) | None => {}
            Some(_) => out.push(part),
        }
    }
    out
}

/// `path` with `.` and `..` taken out by their names alone.
fn lexical(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// Refuse a set of destinations in which two are one file (after [`resolved`]), one is the
/// folder of another, or one is a folder. Each comes with what named it (`--out`,
/// `--heatmap`, ...), which the refusal quotes.
pub fn check_distinct_named(paths: &[(&str, &Path)]) -> Result<()> {
    let resolved: Vec<PathBuf> = paths.iter().map(|(_, p)| resolved(p)).collect();
    for (i, (what, p)) in paths.iter().enumerate() {
        if p.is_dir() {
            return Err(Error::Output {
                path: p.to_path_buf(),
                message: format!("({what}) is a folder: name a file"),
            });
        }
        for (j, (other, q)) in paths.iter().enumerate().skip(i + 1) {
            let (a, b) = (&resolved[i], &resolved[j]);
            let same = a == b;
            if same || b.starts_with(a) || a.starts_with(b) {
                let how = match same {
                    true => "are one file".to_string(),
                    false => ": one is the folder of the other".to_string(),
                };
                let both = match what.is_empty() {
                    true => format!("{} and {}", p.display(), q.display()),
                    false => format!("{what} {} and {other} {}", p.display(), q.display()),
                };
                return Err(Error::Invalid(
                    format!(
                        "{both} {how} ({}): give each output its own name",
                        a.display()
                    )
                    .replace(" : ", ": "),
                ));
            }
        }
    }
    Ok(())
}

/// [`check_distinct_named`] for paths without names.
pub fn check_distinct(paths: &[&Path]) -> Result<()> {
    let named: Vec<(&str, &Path)> = paths.iter().map(|p| ("", *p)).collect();
    check_distinct_named(&named)
}

/// Write every `(path, bytes)` or none: each goes to a temporary file beside its path first
/// (missing folders created); only when all are complete are they renamed into place. On any
/// error before the renames, every temporary file and every folder created is removed, and
/// every destination is left as it was. (A rename itself failing after others succeeded,
/// which needs the folder to change under us, is the one case that leaves some written.)
pub fn write_all_or_nothing(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    let paths: Vec<&Path> = files.iter().map(|(p, _)| p.as_path()).collect();
    check_distinct(&paths)?;
    let mut created = Vec::new();
    let pending = (|| {
        let mut pending = Vec::with_capacity(files.len());
        for (path, bytes) in files {
            let fail = |message: String| Error::Output {
                path: path.clone(),
                message,
            };
            let dir = folder_of(path);
            if !dir.exists() {
                check_writable(path)?;
                create_folders(dir, &mut created).map_err(|e| {
                    fail(format!(
                        "cannot create its folder {}: {}",
                        dir.display(),
                        reason(&e)
                    ))
                })?;
            }
            let mut tmp = temp_beside(path)?;
            {
                let mut w = std::io::BufWriter::new(tmp.as_file_mut());
                w.write_all(bytes).map_err(|e| fail(reason(&e)))?;
                w.flush().map_err(|e| fail(reason(&e)))?;
            }
            pending.push((path, tmp));
        }
        Ok(pending)
    })();
    let pending = match pending {
        Ok(p) => p,
        Err(e) => {
            // The temporary files are gone (dropped); so go the folders made for them.
            for d in created.iter().rev() {
                let _ = std::fs::remove_dir(d);
            }
            return Err(e);
        }
    };
    for (path, tmp) in pending {
        tmp.persist(path).map_err(|e| Error::Output {
            path: path.clone(),
            message: reason(&e.error),
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_endpoints_and_knee() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_encode(0.5) - 0.735_356_6).abs() < 1e-5);
        assert_eq!(srgb_encode(f32::NAN), 0.0);
        assert_eq!(srgb_encode(7.0), srgb_encode(1.0));
    }

    #[test]
    fn unknown_extension_is_refused_before_writing() {
        let e = write_image(Path::new("/nonexistent/out.jpg"), 1, 1, &[[0.0; 4]]).unwrap_err();
        assert!(e.to_string().contains(".png or .exr"));
    }
}
