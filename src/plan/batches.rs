//! How a frame's lights are cut into uniform-buffer batches on a device: on lavapipe a
//! uniform-buffer light load is 2.4-8x faster than a storage-buffer one (docs/PLATFORM.md),
//! and a uniform range is at most 64 KiB, so the lights reach the lighting loop a batch at a
//! time. That is a CPU driver's fast path: on a GPU (`light_buffer = "auto"`) the brute-force
//! pass reads the whole light buffer as one storage buffer instead, in dispatches of
//! [`STORAGE_BATCH_LIGHTS`]. The culled lighting always reads uniform-buffer windows.

use ash::vk;

use crate::frame::Frame;
use crate::gpu::layout::{LightRecord, LIGHT_WINDOWS};
use crate::settings::LightBuffer;
use crate::vk::Context;

/// Lights per dispatch where the brute-force pass reads a storage buffer: below llvmpipe's
/// limit of 65,535 loop iterations per invocation (docs/PLATFORM.md), so the path a user forces
/// there is right too; a GPU pays ~10 dispatches at 100k lights.
pub const STORAGE_BATCH_LIGHTS: u32 = 16384;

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
    /// Number of uniform-buffer batches (at least 1, so background and vertex-lit pixels are
    /// written).
    pub count: u32,
    /// The brute-force pass reads the light buffer as one storage buffer
    /// ([`crate::LightBuffer`], resolved for the device).
    pub storage: bool,
}

impl LightBatches {
    pub fn new(ctx: &Context, lights: u32, record: LightRecord, buffer: LightBuffer) -> LightBatches {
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
            storage: match buffer {
                LightBuffer::Uniform => false,
                LightBuffer::Storage => true,
                LightBuffer::Auto => ctx.properties.device_type != vk::PhysicalDeviceType::CPU,
            },
        }
    }

    /// The brute-force pass's dispatches: `(lights in each but the last, dispatches)`.
    pub fn brute_dispatches(&self) -> (u32, u32) {
        match self.storage {
            true => (
                STORAGE_BATCH_LIGHTS,
                self.lights.div_ceil(STORAGE_BATCH_LIGHTS).max(1),
            ),
            false => (self.per_batch, self.count),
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
        let buffer = frame.knobs.light_buffer;
        LightBatches::new(ctx, frame.lights.len() as u32, self.light_record(), buffer)
    }
}
