//! The passes of a frame, in the order they run. Each file reads top to bottom like a recipe:
//! compile, lay out descriptors, build the pipeline, record the commands.

pub mod gbuffer;
pub mod lighting;
