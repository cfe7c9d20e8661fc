//! The streams only culling reads (the many-lights part, docs/many-lights.md): the lights
//! bounded [`RUN`] at a time ([`GpuRun::of`]) and the light hierarchy (`gpu::tree`), staged
//! beside the core's streams (upload.rs) and copied by the same pass.

use ash::vk;

use super::staged::Staged;
use crate::error::Result;
use crate::gpu::layout::{GpuLight, GpuRun};
use crate::vk::Context;

/// Culling's streams, and what the last tree build left.
pub struct CullStreams {
    /// The lights bounded `RUN` at a time, for culling ([`GpuRun::of`]).
    pub light_runs: Staged,
    /// The light hierarchy (`gpu::tree`), for frames whose culling walks it (else empty).
    pub light_tree: Staged,
    /// Its roots (first node, count), and the host milliseconds its build took.
    pub tree_roots: (u32, u32),
    pub tree_ms: f64,
    /// `light_tree` holds the tree of the lights last staged.
    tree_current: bool,
}

impl Default for CullStreams {
    fn default() -> Self {
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        CullStreams {
            light_runs: Staged::new("light runs", storage),
            light_tree: Staged::new("light tree", storage),
            tree_roots: (0, 0),
            tree_ms: 0.0,
            tree_current: false,
        }
    }
}

impl CullStreams {
    pub(super) fn all(&self) -> [&Staged; 2] {
        [&self.light_runs, &self.light_tree]
    }

    pub(super) fn all_mut(&mut self) -> [&mut Staged; 2] {
        [&mut self.light_runs, &mut self.light_tree]
    }

    /// Bytes of the light hierarchy last staged.
    pub fn light_tree_bytes(&self) -> u64 {
        self.light_tree.last.len() as u64
    }

    /// Stage the runs of `lights` (the light buffer's records, in its order) and, with
    /// `tree`, their hierarchy; `lights_unchanged`: the light records were the same as last
    /// frame's.
    pub(super) fn update(
        &mut self,
        ctx: &Context,
        lights: &[GpuLight],
        lights_unchanged: bool,
        tree: bool,
    ) -> Result<()> {
        self.light_runs
            .update(ctx, bytemuck::cast_slice(&GpuRun::of(lights)))?;
        // Built where the lights changed since the tree last built (they move in view space
        // with the camera): the light records and runs hold everything the tree reads
        // (positions, types, intensities, attenuation, ranges: a shared range folded out of
        // compact records is in the runs), so where neither changed the tree is kept.
        let unchanged = lights_unchanged && self.light_runs.pending == 0;
        if !tree {
            self.tree_ms = 0.0;
            self.tree_roots = (0, 0);
            self.tree_current = false;
            self.light_tree.update(ctx, &[])?;
        } else if !(unchanged && self.tree_current) {
            let start = std::time::Instant::now();
            let t = crate::gpu::tree::build(lights);
            self.tree_ms = start.elapsed().as_secs_f64() * 1e3;
            self.tree_roots = t.roots;
            self.tree_current = true;
            self.light_tree
                .update(ctx, bytemuck::cast_slice(&t.nodes))?;
        } else {
            self.light_tree.pending = 0;
        }
        Ok(())
    }
}
