//! The Vulkan backend, one file per concern: the device and its debug hooks ([`context`]),
//! buffers and images with their allocations ([`resources`]), GLSL compilation ([`shader`]) and
//! one-shot command submission ([`commands`]).

pub mod commands;
pub mod context;
pub mod resources;
pub mod shader;

pub use context::{Context, ContextOptions, ExternalDevice};
pub use resources::Resources;
