//! What the GPU sees: the `#[repr(C)]` twins of the shaders' structs with their size and
//! offset checks ([`layout`]), the texel formats of every image and their sizes, one table
//! ([`formats`]), the host decoders of what the shaders encode ([`encoding`]), and the light
//! hierarchy the culling pass walks ([`tree`]).
//!
//! Above the scene and the frame, below the plan and the passes.

pub mod encoding;
pub mod formats;
pub mod layout;
pub mod tree;
