//! Reading a rendered frame back: the HDR image and the G-buffer, decoded from the texels as
//! the knobs stored them, exactly as the lighting pass decodes them.

use ash::vk;

use super::{GBuffer, Renderer};
use crate::error::Result;
use crate::frame::Frame;
use crate::gpu::encoding::{decode_hdr, decode_ids, decode_normals, decode_positions};
use crate::gpu::formats::{formats, texel_bytes, IDS_FORMAT};
use crate::passes::ReadbackBuffers;
use crate::plan::Plan;

/// The bytes of `pixels` texels of format `f` in a readback buffer.
fn raw(b: Option<&crate::vk::Buffer>, pixels: u64, f: vk::Format) -> Result<&[u8]> {
    ReadbackBuffers::bytes(b, pixels, texel_bytes(f)?)
}

impl Renderer {
    /// The last frame's image, linear RGBA f32 (after its fence).
    pub(super) fn read_hdr(&self, frame: &Frame) -> Result<Vec<[f32; 4]>> {
        let pixels = frame.width as u64 * frame.height as u64;
        let [_, _, hf] = formats(&frame.knobs);
        decode_hdr(raw(self.readback.hdr.as_ref(), pixels, hf)?, hf)
    }

    /// The last frame's G-buffer (it was recorded with `read_gbuffer`); `hdr` its image.
    pub(super) fn read_gbuffer(
        &self,
        frame: &Frame,
        plan: &Plan,
        hdr: &[[f32; 4]],
    ) -> Result<GBuffer> {
        let pixels = frame.width as u64 * frame.height as u64;
        let [pf, nf, _] = formats(&frame.knobs);
        let Some([p, n, i, c]) = &self.readback.gbuffer else {
            return Err(crate::Error::Internal(
                "a G-buffer read back without its readback buffers".into(),
            ));
        };
        let ids = decode_ids(raw(Some(i), pixels, IDS_FORMAT)?, frame)?;
        let has_color = self.targets.as_ref().is_some_and(|t| t.has_color);
        let direct = !plan.lighting_pass;
        let rays = crate::geometry::pixel_rays(&frame.projection, frame.width, frame.height)
            .map(|x| x as f32);
        Ok(GBuffer {
            position: decode_positions(raw(Some(p), pixels, pf)?, pf, frame.width, rays)?,
            normal: decode_normals(raw(Some(n), pixels, nf)?, nf)?,
            // Without the attachment every colour is 0 (no vertex lighting), or the raster
            // pass wrote it into the output (no lighting pass).
            color: match (has_color, direct) {
                (true, _) => ReadbackBuffers::read(Some(c), pixels)?,
                (false, true) => ids
                    .iter()
                    .zip(hdr)
                    .map(|(i, h)| if i[0] != 0 { *h } else { [0.0; 4] })
                    .collect(),
                (false, false) => vec![[0.0; 4]; pixels as usize],
            },
            ids,
        })
    }
}
