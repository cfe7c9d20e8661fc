//! Texel formats: the one table of every image a frame renders into, its format under each
//! knob, its size and what it holds. The G-buffer pass creates its images from here, the
//! readback decodes by it, the plan sums its bytes, and docs/architecture.md prints
//! [`markdown_table`] (a test holds the two equal).

use ash::vk;

use crate::error::{Error, Result};
use crate::settings::{Hdr, Knobs, Normals, Positions};

/// The view-space position attachment with `positions = "stored"` (w = 1).
pub const POSITION_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
/// The view-space unit normal with `normals = "f32"`.
pub const NORMAL_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
/// Object id + 1 (0: background) and primitive id.
pub const IDS_FORMAT: vk::Format = vk::Format::R32G32_UINT;
/// The colour lit in the vertex stage (flat, Gouraud).
pub const COLOR_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
/// Reversed-Z depth (1 at near, 0 at far or infinity), cleared to 0, test GREATER.
pub const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;
/// The lighting pass's output with the default `hdr = "f32"` (a host's own output image must
/// match [`formats`]`(knobs)[2]`).
pub const HDR_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
/// The depth slice cull.comp put each pixel in (culling frames only).
pub const CLUSTER_FORMAT: vk::Format = vk::Format::R32_UINT;
/// The certified bound of what culling dropped (rgb) and the lights evaluated (a).
pub const BOUND_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;

/// One image of a frame: its name, the knob that picks its format (if any) and each choice.
#[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
pub struct Target {
    pub name: &'static str,
    /// `(knob value, format, what a texel holds)`, the default first; one entry for images
    /// no knob changes.
    pub choices: &'static [(&'static str, vk::Format, &'static str)],
    /// The knob whose value picks among `choices` (`None`: always the first).
    pub knob: Option<&'static str>,
    /// When the frame has it.
    pub when: &'static str,
}

/// Every image of a frame, in attachment order (position, normal, ids, color, depth), then
/// the storage images the lighting and culling passes write: the table docs/architecture.md
/// prints and `plan` sums, held equal to [`formats`] by a test.
#[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
pub static TARGETS: [Target; 8] = [
    Target {
        name: "position",
        choices: &[
            (
                "stored",
                POSITION_FORMAT,
                "view-space position (camera at origin), w = 1",
            ),
            (
                "depth",
                vk::Format::R32_SFLOAT,
                "view depth -z; the point is rebuilt from the pixel's ray",
            ),
        ],
        knob: Some("positions"),
        when: "always",
    },
    Target {
        name: "normal",
        choices: &[
            ("f32", NORMAL_FORMAT, "view-space unit normal"),
            (
                "oct16",
                vk::Format::R32_UINT,
                "octahedral, 2 x 16-bit snorm",
            ),
            ("oct8", vk::Format::R16_UINT, "octahedral, 2 x 8-bit snorm"),
        ],
        knob: Some("normals"),
        when: "always",
    },
    Target {
        name: "ids",
        choices: &[(
            "-",
            IDS_FORMAT,
            "object id + 1 (0: background), primitive id",
        )],
        knob: None,
        when: "always",
    },
    Target {
        name: "color",
        choices: &[(
            "-",
            COLOR_FORMAT,
            "colour lit in the vertex stage (flat, Gouraud)",
        )],
        knob: None,
        when: "vertex lighting and a lighting pass",
    },
    Target {
        name: "depth",
        choices: &[(
            "-",
            DEPTH_FORMAT,
            "reversed-Z depth, cleared to 0, test GREATER",
        )],
        knob: None,
        when: "always",
    },
    Target {
        name: "output",
        choices: &[
            ("f32", HDR_FORMAT, "linear radiance"),
            (
                "f16",
                vk::Format::R16G16B16A16_SFLOAT,
                "linear radiance, saturated at 65504",
            ),
        ],
        knob: Some("hdr"),
        when: "always (the raster pass's attachment 3 without a lighting pass)",
    },
    Target {
        name: "cluster",
        choices: &[(
            "-",
            CLUSTER_FORMAT,
            "the depth slice cull.comp put the pixel in",
        )],
        knob: None,
        when: "frames that cull",
    },
    Target {
        name: "bound",
        choices: &[(
            "-",
            BOUND_FORMAT,
            "certified bound of what culling dropped (rgb), lights evaluated (a)",
        )],
        knob: None,
        when: "frames that cull",
    },
];

/// The position, normal and output formats the G-buffer knobs ask for, by value (a test
/// holds [`TARGETS`]' rows, which the docs are made from, equal to these).
pub fn formats(k: &Knobs) -> [vk::Format; 3] {
    let position = match k.positions {
        Positions::Stored => POSITION_FORMAT,
        Positions::Depth => vk::Format::R32_SFLOAT,
    };
    let normal = match k.normals {
        Normals::F32 => NORMAL_FORMAT,
        Normals::Oct16 => vk::Format::R32_UINT,
        Normals::Oct8 => vk::Format::R16_UINT,
    };
    let output = match k.hdr {
        Hdr::F32 => HDR_FORMAT,
        Hdr::F16 => vk::Format::R16G16B16A16_SFLOAT,
    };
    [position, normal, output]
}

/// Bytes per texel of every format a frame uses (the one `match` over formats).
pub fn texel_bytes(f: vk::Format) -> Result<usize> {
    Ok(match f {
        vk::Format::R32G32B32A32_SFLOAT | vk::Format::R32G32B32A32_UINT => 16,
        vk::Format::R16G16B16A16_SFLOAT | vk::Format::R32G32_UINT => 8,
        vk::Format::R32_SFLOAT | vk::Format::R32_UINT | vk::Format::D32_SFLOAT => 4,
        vk::Format::R16_UINT => 2,
        other => return Err(Error::Invalid(format!("no host decoding for {other:?}"))),
    })
}

/// [`texel_bytes`] for formats known to be in [`TARGETS`] (0 for any other).
#[cfg(feature = "lab")]
pub fn bytes_of(f: vk::Format) -> u32 {
    texel_bytes(f).map_or(0, |b| b as u32)
}

/// Whether `f` is an integer format (cleared with integer values).
pub fn is_uint(f: vk::Format) -> bool {
    matches!(
        f,
        vk::Format::R32G32B32A32_UINT
            | vk::Format::R32G32_UINT
            | vk::Format::R32_UINT
            | vk::Format::R16_UINT
    )
}

/// G-buffer bytes per pixel (attachments and depth; the output image not included), with or
/// without the vertex-lit colour attachment (the plan's `color_attachment`).
#[cfg(feature = "lab")]
pub fn gbuffer_bytes_per_pixel(knobs: &Knobs, color: bool) -> u32 {
    let [position, normal, _] = formats(knobs);
    let color = color.then_some(COLOR_FORMAT);
    [
        Some(position),
        Some(normal),
        Some(IDS_FORMAT),
        color,
        Some(DEPTH_FORMAT),
    ]
    .into_iter()
    .flatten()
    .map(bytes_of)
    .sum()
}

/// Output image bytes per pixel.
#[cfg(feature = "lab")]
pub fn hdr_bytes_per_pixel(knobs: &Knobs) -> u32 {
    bytes_of(formats(knobs)[2])
}

/// The table of [`TARGETS`] as Markdown (docs/architecture.md holds it between the
/// `formats-table` anchors; `tests/docs.rs` checks they agree).
#[cfg(feature = "lab")]
pub fn markdown_table() -> String {
    let mut s = String::from(
        "| image | knob value | format | bytes/pixel | contents | present |\n|---|---|---|---:|---|---|\n",
    );
    for t in &TARGETS {
        for (value, f, what) in t.choices {
            let knob = match t.knob {
                Some(k) => format!("`{k} = \"{value}\"`"),
                None => "-".into(),
            };
            s.push_str(&format!(
                "| {} | {knob} | {f:?} | {} | {what} | {} |\n",
                t.name,
                bytes_of(*f),
                t.when
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::name_of;

    /// Every knob value's format is the one the table (and so docs/architecture.md) lists
    /// for it, and every row of the table is a value's.
    #[test]
    fn the_table_lists_the_format_of_every_knob_value() {
        let mut listed = 0;
        let mut check = |target: &str, value: String, format: vk::Format| {
            let row = TARGETS.iter().find(|t| t.name == target).unwrap_or_else(|| panic!("{target}"));
            let choice = row.choices.iter().find(|c| c.0 == value);
            assert_eq!(choice.map(|c| c.1), Some(format), "{target} = {value}");
            listed += 1;
        };
        for p in [Positions::Stored, Positions::Depth] {
            let k = Knobs { positions: p, ..Knobs::default() };
            check("position", name_of(&p), formats(&k)[0]);
        }
        for n in [Normals::F32, Normals::Oct16, Normals::Oct8] {
            let k = Knobs { normals: n, ..Knobs::default() };
            check("normal", name_of(&n), formats(&k)[1]);
        }
        for h in [Hdr::F32, Hdr::F16] {
            let k = Knobs { hdr: h, ..Knobs::default() };
            check("output", name_of(&h), formats(&k)[2]);
        }
        let rows: usize = ["position", "normal", "output"]
            .iter()
            .map(|n| TARGETS.iter().find(|t| t.name == *n).map_or(0, |t| t.choices.len()))
            .sum();
        assert_eq!(listed, rows, "a row of the table no knob value picks");
    }

    #[test]
    fn every_format_in_the_table_has_a_size() {
        for t in &TARGETS {
            for c in t.choices {
                assert!(bytes_of(c.1) > 0, "{} {}", t.name, c.0);
            }
        }
    }

    #[test]
    fn bytes_per_pixel() {
        let mut k = Knobs::default();
        assert_eq!(gbuffer_bytes_per_pixel(&k, true), 60);
        k.positions = Positions::Depth;
        k.normals = Normals::Oct8;
        assert_eq!(gbuffer_bytes_per_pixel(&k, true), 34);
        assert_eq!(gbuffer_bytes_per_pixel(&k, false), 18);
        assert_eq!(hdr_bytes_per_pixel(&k), 16);
    }

    #[test]
    fn knob_values_match_the_registry() {
        for t in TARGETS.iter().filter(|t| t.knob.is_some()) {
            let Some(name) = t.knob else { continue };
            let knob = crate::settings::knob(name).map(|k| k.values);
            let Ok(values) = knob else {
                panic!("no knob {name}")
            };
            let listed: Vec<&str> = values.split(", ").collect();
            let ours: Vec<&str> = t.choices.iter().map(|c| c.0).collect();
            assert_eq!(listed, ours, "{name}");
        }
    }
}
