//! Writing the HDR image: PNG (clamped to [0, 1], sRGB-encoded, 8 bit) or OpenEXR (linear
//! 32-bit float), chosen by the file extension.
//!
//! The image goes to a temporary file beside the target and is renamed over it only once
//! complete, so a failed write never destroys an earlier file.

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

/// Write `hdr` (RGBA, row-major, top row first) to `path`.
pub fn write_image(path: &Path, width: u32, height: u32, hdr: &[[f32; 4]]) -> Result<()> {
    let format = ImageFormat::from_path(path)?;
    let fail = |message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    if hdr.len() != (width as usize) * (height as usize) {
        return Err(fail("pixel count does not match the image size".into()));
    }
    write_via_temp(path, |w| {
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
                    .ok_or_else(|| "bad image buffer".to_string())?
                    .write_to(w, image::ImageFormat::Png)
            }
            ImageFormat::Exr => {
                let floats: Vec<f32> = hdr.iter().flat_map(|p| [p[0], p[1], p[2], 1.0]).collect();
                image::Rgba32FImage::from_raw(width, height, floats)
                    .ok_or_else(|| "bad image buffer".to_string())?
                    .write_to(w, image::ImageFormat::OpenExr)
            }
        };
        encoded.map_err(|e| e.to_string())
    })
}

/// Write `bytes` to `path` through [`write_via_temp`].
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_via_temp(path, |w| w.write_all(bytes).map_err(|e| e.to_string()))
}

/// Write a file by `fill`ing a temporary file beside `path` (same filesystem) and renaming it
/// over `path` only when complete: on any error the temporary file is removed and whatever
/// `path` held before is left as it was.
pub fn write_via_temp(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<&mut std::fs::File>) -> std::result::Result<(), String>,
) -> Result<()> {
    let fail = |message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".deferred-phong-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| fail(e.to_string()))?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        fill(&mut w).map_err(fail)?;
        w.flush().map_err(|e| fail(e.to_string()))?;
    }
    tmp.persist(path).map_err(|e| fail(e.error.to_string()))?;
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
