//! The Vulkan backend, one file per concern: the device ([`context`]; its debug hooks in `debug.rs`, a host's own device in
//! [`external`]),
//! buffers and images with their allocations ([`resources`]), named accesses and the barriers
//! derived from them ([`access`]), timestamp queries with named spans ([`timestamps`]), GLSL
//! compilation ([`shader`]) and the pipeline cache over it ([`pipelines`]), descriptor sets
//! ([`descriptors`]) and the frame's command buffer ([`commands`]); with the `viewer` feature,
//! a window's surface ([`surface`]) and swapchain ([`swapchain`]).

pub mod access;
pub mod commands;
pub mod context;
mod debug;
pub mod descriptors;
pub mod external;
pub mod pipelines;
pub mod resources;
pub mod shader;
#[cfg(feature = "viewer")]
pub mod surface;
#[cfg(feature = "viewer")]
pub mod swapchain;
pub mod timestamps;

pub use access::{Access, Resource, Tracker, Use};
pub use context::{Context, ContextOptions};
pub use external::ExternalDevice;
pub use resources::{Buffer, Image, ImageRef};
