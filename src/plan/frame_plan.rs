//! The plan: what a frame leaves out, derived from the scene alone (issue "leave out what a
//! scene does not need"). The renderer executes it: its `#define`s are part of every shader
//! variant ([`crate::plan::defines`] writes them, so the pipeline cache
//! keys on the plan), and the lighting pass dispatches once, without a light loop, when no
//! pixel is lit per fragment. `deferred-phong plan` prints it.
//!
//! What a plan decides today (each with the reason `left_out` gives):
//! - light types: only those present are compiled into `shade_light`, with no type branch
//!   when one type remains (`HAS_AMBIENT_LIGHTS`, `HAS_POINT`, `HAS_SPOT`, `HAS_DIRECTIONAL`);
//! - the ambient term `k_a L_a` when no light has `L_a` (`AMBIENT_TERM`), the specular term when
//!   every `k_s` or every `L_s` is 0 (`SPECULAR_TERM`);
//! - attenuation folded to constants when every point and spot light has the same `(a, b, c)`
//!   (`ATTENUATION_FOLDED`, `ATT_A`, `ATT_B`, `ATT_C`), and the distance terms too when
//!   `a = b = 0` (`ATT_DISTANCE`); likewise each of `L_a`, `L_d`, `L_s` every light shares
//!   (`LIGHT_LA_SHARED`, ...: on lavapipe every light field is a per-lane load);
//! - the shininess every material shares (`SHININESS`; an even integer one also drops the
//!   Blinn-Phong square root, `BLINN_SQUARED` in lighting.glsl);
//! - the vertex-stage lighting when no object is flat or Gouraud (`VERTEX_LIGHTING`);
//! - the lighting pass when nothing is lit per fragment: the raster pass writes the vertex-lit
//!   colours straight into the output image, cleared to the background (`DIRECT_OUTPUT`), and
//!   the culling pass when no object is Phong;
//! - the vertex-lit colour attachment (16 bytes per pixel) without flat or Gouraud objects, or
//!   where the output image takes its place;
//! - the range window when no light has a `range` (`HAS_RANGE`), and the range folded into a
//!   constant when every point and spot light has the same one (`RANGE_FOLDED`, `ATT_RANGE`);
//! - the spot cone's fields of the light records without spot lights: 64-byte records
//!   (`LIGHT_COMPACT`, [`LightRecord::Compact`]) instead of 96, so a 64 KiB uniform batch
//!   holds 1,024 lights instead of 682.

#[cfg(feature = "lab")]
use serde_json::json;

use crate::frame::Frame;
use crate::gpu::layout::LightRecord;
use crate::scene::{Light, ShadingModel};
#[cfg(feature = "lab")]
use crate::settings::Knobs;
use crate::settings::Precision;

/// Which light types the shaders handle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct LightTypes {
    pub ambient: bool,
    pub point: bool,
    pub spot: bool,
    pub directional: bool,
}

/// The range windows of a frame's point and spot lights.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum Ranges {
    /// No light has a range: the window is compiled out.
    None,
    /// Every point and spot light has this range: folded into the shaders (`ATT_RANGE`).
    Shared(f64),
    /// Ranges differ (or some light has none): read per light from the 96-byte record.
    PerLight,
}

/// What a frame compiles and runs. [`Plan::general`] has everything in.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Plan {
    /// False for the general pipeline (every feature compiled in).
    pub specialized: bool,
    pub lights: LightTypes,
    /// Some light can add `k_a L_a`.
    pub ambient_term: bool,
    /// Some material and light can add a highlight.
    pub specular_term: bool,
    /// The `(a, b, c)` every point and spot light shares, folded into the shaders.
    pub attenuation: Option<[f64; 3]>,
    /// The range windows (`range = R`, an opt-in departure from the seed's falloff).
    pub ranges: Ranges,
    /// The `L_a`, `L_d` and `L_s` every point, spot and directional light shares, each folded
    /// into the shaders where all of them agree (the loop then loads 3 floats less per light
    /// for each; on lavapipe every light field is a per-lane load, docs/plans.md).
    pub intensities: [Option<[f64; 3]>; 3],
    /// The shininess every material shares, folded into the shaders (an integer one is
    /// computed by unrolled squaring with `pow = "auto"` or `"squaring"`).
    pub shininess: Option<f64>,
    /// Some object is flat or Gouraud (lit in the vertex stage).
    pub vertex_lighting: bool,
    /// The vertex stage reads shade points (vertex lighting with a light that depends on the
    /// point: positional, or directional with a highlight); else the attribute is not bound.
    pub shade_points: bool,
    /// Some object is Phong (lit per fragment: the culling pass can pay).
    pub per_fragment: bool,
    /// No spot light, no per-light range (and not `precision = "f64"`, whose records are f64): the light buffer
    /// holds 64-byte records without the cone (`LIGHT_COMPACT`, [`LightRecord::Compact`]).
    pub compact_lights: bool,
    /// The lighting pass runs: Phong objects, or f64 with vertex-lit ones (`precision =
    /// "f64"` relights those too). Without it the raster pass writes the output image.
    pub lighting_pass: bool,
    /// The largest a light's bracket `k_a L_a + k_d (n.l) L_d + k_s spec L_s` can reach over
    /// every light and material (`n.l`, `spec` <= 1), per channel: where it nears the
    /// arithmetic's largest value the shaders scale each term by the falloff first
    /// (`BRACKET_SCALED`), so a bracket beyond f32 under a small falloff is not saturated;
    /// elsewhere they multiply the sum once ([`Plan::general`] alone: infinite, always
    /// scaled; [`Plan::for_frame`] gives the general pipeline the frame's own).
    pub bracket_max: f64,
}

/// [`Plan::bracket_max`] of `frame`'s lights and materials.
fn bracket_max(frame: &Frame) -> f64 {
    frame
        .lights
        .iter()
        .filter_map(Light::color)
        .flat_map(|c| {
            frame.materials.iter().map(move |m| {
                (m.ka * c.ambient + m.kd * c.diffuse + m.ks * c.specular).max_element()
            })
        })
        .fold(0.0f64, f64::max)
}

impl Plan {
    /// Everything compiled in: what every frame ran before plans existed.
    pub fn general() -> Plan {
        Plan {
            specialized: false,
            lights: LightTypes {
                ambient: true,
                point: true,
                spot: true,
                directional: true,
            },
            ambient_term: true,
            specular_term: true,
            attenuation: None,
            ranges: Ranges::PerLight,
            intensities: [None; 3],
            shininess: None,
            vertex_lighting: true,
            shade_points: true,
            per_fragment: true,
            compact_lights: false,
            lighting_pass: true,
            bracket_max: f64::INFINITY,
        }
    }

    /// The plan `frame` gets: [`Plan::specialize`] unless its settings turn plans off.
    pub fn for_frame(frame: &Frame) -> Plan {
        if frame.specialize {
            Plan::specialize(frame)
        } else {
            // Scaling the terms is a guard of the numbers, not a feature: the general
            // pipeline takes it only where the scene needs it, too.
            Plan {
                bracket_max: bracket_max(frame),
                ..Plan::general()
            }
        }
    }

    /// What `frame` needs, from its lights, materials and objects.
    pub fn specialize(frame: &Frame) -> Plan {
        let mut t = LightTypes {
            ambient: false,
            point: false,
            spot: false,
            directional: false,
        };
        let (mut la, mut ls) = (false, false);
        for l in &frame.lights {
            let color = match l {
                Light::Ambient { intensity } => {
                    t.ambient = true;
                    la |= intensity.max_element() > 0.0;
                    continue;
                }
                Light::Point { color, .. } => {
                    t.point = true;
                    color
                }
                Light::Spot { color, .. } => {
                    t.spot = true;
                    color
                }
                Light::Directional { color, .. } => {
                    t.directional = true;
                    color
                }
            };
            la |= color.ambient.max_element() > 0.0;
            ls |= color.specular.max_element() > 0.0;
        }
        let attenuation = shared(
            frame
                .lights
                .iter()
                .filter_map(|l| l.attenuation().map(|a| [a.a, a.b, a.c])),
        );
        let all_ranges = || {
            frame
                .lights
                .iter()
                .filter_map(|l| l.attenuation().map(|a| a.range))
        };
        let ranges = match shared(all_ranges()) {
            Some(Some(r)) => Ranges::Shared(r),
            Some(None) => Ranges::None,
            None if all_ranges().next().is_none() => Ranges::None,
            None => Ranges::PerLight,
        };
        let colors = || frame.lights.iter().filter_map(Light::color);
        let intensities = [
            shared(colors().map(|c| c.ambient.to_array())),
            shared(colors().map(|c| c.diffuse.to_array())),
            shared(colors().map(|c| c.specular.to_array())),
        ];
        let ks = frame.materials.iter().any(|m| m.ks.max_element() > 0.0);
        let shininess = shared(frame.materials.iter().map(|m| m.shininess));
        let ka = frame.materials.iter().any(|m| m.ka.max_element() > 0.0);
        let shading = |s: ShadingModel| frame.objects.iter().any(|o| o.shading == s);
        let vertex_lighting = shading(ShadingModel::Flat) || shading(ShadingModel::Gouraud);
        let per_fragment = shading(ShadingModel::Phong);
        let f64_relit = frame.knobs.precision == Precision::F64 && vertex_lighting;
        let specular_term = ls && ks;
        let bracket_max = bracket_max(frame);
        let shade_points =
            vertex_lighting && (t.point || t.spot || (t.directional && specular_term));
        Plan {
            specialized: true,
            lights: t,
            ambient_term: la && ka,
            specular_term,
            attenuation,
            ranges,
            intensities,
            shininess,
            vertex_lighting,
            shade_points,
            per_fragment,
            compact_lights: !t.spot
                && ranges != Ranges::PerLight
                && frame.knobs.precision != Precision::F64,
            lighting_pass: per_fragment || f64_relit,
            bracket_max,
        }
    }

    /// Every feature this plan leaves out, with the reason (for `plan` and logs).
    pub fn left_out(&self) -> Vec<String> {
        if !self.specialized {
            return vec!["nothing: the general pipeline (specialize = false)".into()];
        }
        let mut v = Vec::new();
        let types = [
            (self.lights.ambient, "ambient", "the ambient-light branch"),
            (self.lights.point, "point", "the point-light path"),
            (self.lights.spot, "spot", "the cone and (l0 . l)^e code"),
            (
                self.lights.directional,
                "directional",
                "the directional branch",
            ),
        ];
        for (present, name, what) in types {
            if !present {
                v.push(format!("no {name} lights: {what} compiled out"));
            }
        }
        let present = types.iter().filter(|t| t.0).count();
        if present == 1 {
            v.push("one light type: no type branch per light".into());
        }
        if !self.ambient_term {
            v.push("no light with L_a (or every k_a is 0): the ambient term compiled out".into());
        }
        if !self.specular_term {
            v.push(
                "every k_s or every L_s is 0: the specular term and its pow compiled out".into(),
            );
        }
        match self.attenuation {
            Some([a, b, c]) if a == 0.0 && b == 0.0 => v.push(format!(
                "every point/spot light has a = b = 0: attenuation is the constant 1/{c}"
            )),
            Some([a, b, c]) => v.push(format!(
                "every point/spot light has (a, b, c) = ({a}, {b}, {c}): folded into the shaders"
            )),
            None => {}
        }
        match self.ranges {
            Ranges::None => v.push("no light has a range: the range window compiled out".into()),
            Ranges::Shared(r) => v.push(format!(
                "every point/spot light has range {r}: folded into the shaders"
            )),
            Ranges::PerLight => {}
        }
        // (Only where the term exists: a folded L_a without an ambient term says nothing.)
        let terms = [self.ambient_term, true, self.specular_term];
        for ((v3, what), used) in self
            .intensities
            .iter()
            .zip(["L_a", "L_d", "L_s"])
            .zip(terms)
        {
            if let (Some([r, g, b]), true) = (v3, used) {
                v.push(format!(
                    "every point/spot/directional light has {what} = ({r}, {g}, {b}): folded into the shaders, not loaded per light"
                ));
            }
        }
        if let Some(a) = self.shininess {
            v.push(format!(
                "every material has shininess {a}: a constant (integer: unrolled squaring with pow = auto)"
            ));
        }
        if self.compact_lights {
            v.push(
                "no spot lights: 64-byte light records without the cone (96 with it), more lights per batch"
                    .into(),
            );
        }
        if !self.vertex_lighting {
            v.push(
                "no flat or Gouraud object: vertex-stage lighting compiled out, no colour attachment (16 B/px)"
                    .into(),
            );
        }
        if !self.per_fragment {
            v.push("no Phong object: no culling pass".into());
        }
        if !self.lighting_pass {
            v.push(
                "nothing lit per fragment: no lighting pass; the raster pass writes the vertex-lit colours into the output image"
                    .into(),
            );
        }
        v
    }

    /// The layout of the light buffer's records.
    pub fn light_record(&self) -> LightRecord {
        match self.compact_lights {
            true => LightRecord::Compact,
            false => LightRecord::Full,
        }
    }

    /// Bytes per pixel of the G-buffer this plan creates with `knobs`' formats (the one
    /// figure `plan`, `sweep` and `bench --specialization` report).
    #[cfg(feature = "lab")]
    pub fn gbuffer_bytes_per_pixel(&self, knobs: &Knobs) -> u32 {
        crate::gpu::formats::gbuffer_bytes_per_pixel(knobs, self.color_attachment())
    }

    /// The G-buffer has the vertex-lit colour attachment: something is vertex-lit and a
    /// lighting pass reads it (without one the output image is attachment 3).
    pub fn color_attachment(&self) -> bool {
        self.vertex_lighting && self.lighting_pass
    }

    #[cfg(feature = "lab")]
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = json!(self);
        v["left_out"] = json!(self.left_out());
        v
    }
}

/// The value every item has, if there is at least one and they all agree (what a plan can
/// fold into a constant).
fn shared<T: PartialEq>(mut values: impl Iterator<Item = T>) -> Option<T> {
    let first = values.next()?;
    values.all(|v| v == first).then_some(first)
}

/// What a renderer has seen change between the frames of one sequence (a frame and its
/// `Frame::update`s) among the values a plan folds into the shaders (the shared `(a, b, c)`,
/// each shared intensity, the shared shininess). Folding a value that changes compiles a
/// shader per value, and the pipeline cache keeps each: a host animating one light colour
/// would compile every frame. Once a folded value changes within a sequence, the renderer
/// stops folding it and the shaders load it per light or material, as they do where lights
/// disagree (the records always hold it; with `pow = "auto"` an integer shininess is then
/// raised by GLSL's pow instead of unrolled squaring). A frame of another sequence (another
/// `Frame::new`) starts afresh, so a frame's image never depends on what unrelated frames the
/// renderer drew before it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Varying {
    sequence: Option<u64>,
    last: Folds,
    attenuation: bool,
    intensities: [bool; 3],
    shininess: bool,
}

/// The folded values of one plan.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Folds {
    attenuation: Option<[f64; 3]>,
    intensities: [Option<[f64; 3]>; 3],
    shininess: Option<f64>,
}

impl Varying {
    /// Learn from `plan` (the plan of `frame`, the next frame) which folded values changed
    /// since the sequence's last value folded, and return `plan` without the folds that vary.
    pub fn apply(&mut self, frame: &Frame, mut plan: Plan) -> Plan {
        if self.sequence != Some(frame.sequence) {
            *self = Varying {
                sequence: Some(frame.sequence),
                ..Varying::default()
            };
        }
        fn changed<T: PartialEq + Copy>(last: &mut Option<T>, now: Option<T>) -> bool {
            let moved = matches!((*last, now), (Some(a), Some(b)) if a != b);
            if now.is_some() {
                *last = now;
            }
            moved
        }
        if changed(&mut self.last.attenuation, plan.attenuation) && !self.attenuation {
            log::info!("the shared attenuation changes between frames: no longer folded");
            self.attenuation = true;
        }
        for k in 0..3 {
            if changed(&mut self.last.intensities[k], plan.intensities[k]) && !self.intensities[k] {
                log::info!("a shared light intensity changes between frames: no longer folded");
                self.intensities[k] = true;
            }
        }
        if changed(&mut self.last.shininess, plan.shininess) && !self.shininess {
            log::info!("the shared shininess changes between frames: no longer folded");
            self.shininess = true;
        }
        if self.attenuation {
            plan.attenuation = None;
        }
        for k in 0..3 {
            if self.intensities[k] {
                plan.intensities[k] = None;
            }
        }
        if self.shininess {
            plan.shininess = None;
        }
        plan
    }
}

#[cfg(test)]
#[cfg(feature = "lab")] // the tests build their scenes with the lab's helpers
mod tests {
    use super::*;

    #[test]
    fn the_built_in_scene_needs_almost_everything() {
        let f = Frame::new(&crate::scene::builtin_scene());
        let p = Plan::specialize(&f);
        assert!(p.lights.ambient && p.lights.point && p.lights.spot && p.lights.directional);
        assert!(p.vertex_lighting && p.per_fragment && p.specular_term && p.ambient_term);
        assert_ne!(p, Plan::general());
        let g = Plan::general();
        assert_eq!(g.left_out().len(), 1);
    }

    #[test]
    fn a_point_light_scene_folds_its_shared_attenuation() {
        let s = crate::tools::bench::bench_scene(4, 16, 16);
        let p = Plan::specialize(&Frame::new(&s));
        assert_eq!(
            p.lights,
            LightTypes {
                ambient: false,
                point: true,
                spot: false,
                directional: false
            }
        );
        assert_eq!(p.attenuation, Some([4.0, 0.5, 1.0]));
        // L_a and L_s are shared (0.01, 1/4), L_d is not.
        assert_eq!(p.intensities[0], Some([0.01; 3]));
        assert_eq!(p.intensities[1], None);
        assert_eq!(p.intensities[2], Some([0.25; 3]));
        assert!(p.compact_lights);
        assert!(!p.vertex_lighting && p.per_fragment);
        let d = p.defines(Precision::F32);
        assert!(d.contains(&("ATT_B".into(), "0.5".into())));
        assert!(p.left_out().iter().any(|r| r.contains("no spot lights")));
        let d64 = p.defines(Precision::F64);
        assert!(d64.contains(&("ATT_A".into(), "4.0lf".into())));
    }
}
