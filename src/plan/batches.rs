//! How a frame's lights are cut into uniform-buffer batches on a device: on lavapipe a
//! uniform-buffer light load is ~8x faster than a storage-buffer one (docs/PLATFORM.md), and a
//! uniform range is at most 64 KiB, so the lights reach the lighting loop a batch at a time.

use crate::frame::Frame;
use crate::gpu::layout::{LightRecord, LIGHT_WINDOWS};
use crate::vk::Context;

use super::frame_plan::Plan;

/// How the light list is cut into uniform-buffer batches on this device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LightBatches {
    pub lights: u32,
    /// The record layout the light buffer holds (the plan's).
    pub record: LightRecord,
    pub per_batch: u32,
    /// Bytes between batch starts (a multiple of minUniformBufferOffsetAlignment).
    pub stride: u64,
    /// Number of dispatches (at least 1, so background and vertex-lit pixels are written).
    pub count: u32,
}

impl LightBatches {
    pub fn new(ctx: &Context, lights: u32, record: LightRecord) -> LightBatches {
        let limits = &ctx.properties.limits;
        let size = record.bytes();
        let range = (limits.max_uniform_buffer_range as u64).min(65536);
        let align = limits.min_uniform_buffer_offset_alignment.max(1);
        let mut per = (range / size).max(1);
        while per > 1 && !(per * size).is_multiple_of(align) {
            per -= 1;
        }
        let stride = (per * size).div_ceil(align) * align;
        let count = (lights as u64).div_ceil(per).max(1) as u32;
        LightBatches {
            lights,
            record,
            per_batch: per as u32,
            stride,
            count,
        }
    }

    /// Light groups of the culled lighting: `LIGHT_WINDOWS` batches, one dispatch each
    /// (common.glsl's `light_groups_of`).
    pub fn groups(&self) -> u32 {
        self.count.div_ceil(LIGHT_WINDOWS)
    }

    /// Size of the light buffer: whole batches, so every bound range is in bounds.
    pub fn buffer_bytes(&self) -> u64 {
        self.stride * self.count as u64
    }
}

impl Plan {
    /// How `frame`'s lights are cut into uniform-buffer batches on `ctx`'s device, in this
    /// plan's record layout.
    pub fn light_batches(&self, ctx: &crate::vk::Context, frame: &Frame) -> LightBatches {
        LightBatches::new(ctx, frame.lights.len() as u32, self.light_record())
    }
}
