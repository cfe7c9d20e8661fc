//! Writing the HDR image: PNG (clamped to [0, 1], sRGB-encoded, 8 bit) or OpenEXR (linear
//! 32-bit float), chosen by the file extension.
//!
//! Every file goes to a temporary file beside its destination and is renamed over it only once
//! complete, so a failed write never destroys an earlier file; [`write_all_or_nothing`] does
//! that for several files at once. New files get the mode the umask gives (0644 under 022),
//! missing folders are created, and errors name the destination, never the temporary file.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// Which format a path asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    Exr,
}

impl ImageFormat {
    pub fn from_path(path: &Path) -> Result<ImageFormat> {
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
    let mut out = Vec::new();
    let w = &mut std::io::Cursor::new(&mut out);
    let encoded = match format {
        ImageFormat::Png => {
            let bytes: Vec<u8> = hdr
                .iter()
                .flat_map(|p| {
                    let e = |c: f32| (srgb_encode(c) * 255.0 + 0.5) as u8;
                    [e(p[0]), e(p[1]), e(p[2])]
                })
                .collect();
            image::RgbImage::from_raw(width, height, bytes)
                .ok_or_else(|| fail("bad image buffer".into()))?
                .write_to(w, image::ImageFormat::Png)
        }
        ImageFormat::Exr => {
            let floats: Vec<f32> = hdr.iter().flat_map(|p| [p[0], p[1], p[2], 1.0]).collect();
            image::Rgba32FImage::from_raw(width, height, floats)
                .ok_or_else(|| fail("bad image buffer".into()))?
                .write_to(w, image::ImageFormat::OpenExr)
        }
    };
    encoded.map_err(|e| fail(e.to_string()))?;
    Ok(out)
}

/// Write `hdr` (RGBA, row-major, top row first) to `path`.
pub fn write_image(path: &Path, width: u32, height: u32, hdr: &[[f32; 4]]) -> Result<()> {
    let bytes = encode_image(path, width, height, hdr)?;
    write_all_or_nothing(&[(path.to_path_buf(), bytes)])
}

/// Write `bytes` to `path` through a temporary file (see [`write_all_or_nothing`]).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_all_or_nothing(&[(path.to_path_buf(), bytes.to_vec())])
}

/// An I/O error's reason without the path it names (a temporary file's, which the user never
/// asked for: every message names the destination instead).
fn reason(e: &std::io::Error) -> String {
    match e.raw_os_error() {
        Some(code) => std::io::Error::from_raw_os_error(code).to_string(),
        None => e.kind().to_string(),
    }
}

/// The folder `path` goes into ("." for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Make sure `path` can be written: create its missing folders and try a temporary file beside
/// it. Commands call this for every destination before rendering, so a bad one fails the
/// command before anything is computed or written.
pub fn check_writable(path: &Path) -> Result<()> {
    let tmp = temp_beside(path)?;
    drop(tmp);
    Ok(())
}

/// A temporary file in `path`'s folder (created if missing), with the mode a new file gets
/// under the umask: 0666 asked, the umask applied by the OS (tempfile's own default, 0600,
/// would survive the rename).
fn temp_beside(path: &Path) -> Result<tempfile::NamedTempFile> {
    let fail = |message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    let dir = folder_of(path);
    if path.is_dir() {
        return Err(fail("is a directory".into()));
    }
    std::fs::create_dir_all(dir).map_err(|e| {
        fail(format!(
            "cannot create its folder {}: {}",
            dir.display(),
            reason(&e)
        ))
    })?;
    let mut b = tempfile::Builder::new();
    b.prefix(".deferred-phong-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir)
        .map_err(|e| fail(format!("cannot write in {}: {}", dir.display(), reason(&e))))
}

/// Write every `(path, bytes)` or none: each goes to a temporary file beside its path first
/// (folders created as needed); only when all are complete are they renamed into place. On
/// any error before the renames, every temporary file is removed and every destination is
/// left as it was. (A rename itself failing after others succeeded, which needs the folder
/// to change under us, is the one case that leaves some files written.)
pub fn write_all_or_nothing(files: &[(std::path::PathBuf, Vec<u8>)]) -> Result<()> {
    let mut pending = Vec::with_capacity(files.len());
    for (path, bytes) in files {
        let fail = |message: String| Error::Output {
            path: path.clone(),
            message,
        };
        let mut tmp = temp_beside(path)?;
        {
            let mut w = std::io::BufWriter::new(tmp.as_file_mut());
            w.write_all(bytes).map_err(|e| fail(reason(&e)))?;
            w.flush().map_err(|e| fail(reason(&e)))?;
        }
        pending.push((path, tmp));
    }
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
