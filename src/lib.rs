//! deferred-phong: the classic local lighting model (ambient, point, spot and directional
//! lights; Phong and Blinn-Phong specular; flat, Gouraud and Phong shading) as a Vulkan
//! deferred shader, held against an f64 CPU reference.
//!
//! Data flows one way: [`scene`] (parse, validate, animate) -> [`frame`] (host geometry in
//! f64) -> [`plan`] (every decision about the frame) -> [`renderer::Renderer`] (its
//! [`passes`]: upload, raster pass into the G-buffer, light culling when the frame culls,
//! compute lighting pass, readback) -> [`output`] (PNG / EXR). [`reference`](mod@reference)
//! renders the same [`frame::Frame`] on the CPU and [`check`] compares the two.
//!
//! The imports run the same way, one layer on the ones below it (docs/architecture.md; `.ci/run`
//! fails on an import circle):
//!
//! ```text
//! commands (binary) > tools > check, reference, metrics, output > renderer > passes > plan
//!   > gpu > frame, geometry, lighting > scene > settings > math, vk, error, rng
//! ```
//!
//! A host that renders many frames keeps a [`renderer::Renderer`] (README, "Use it as a
//! library"); [`renderer::render`] is the one-shot convenience:
//!
//! ```no_run
//! use deferred_phong::{renderer, scene, vk};
//! let ctx = vk::Context::new(&vk::ContextOptions::default())?;
//! let image = renderer::render(&ctx, &scene::builtin_scene(), &Default::default())?;
//! deferred_phong::output::write_image("out.png".as_ref(), image.width, image.height, &image.hdr)?;
//! # Ok::<(), deferred_phong::Error>(())
//! ```

pub mod check;
pub mod conditioning;
pub mod error;
pub mod far_field;
pub mod frame;
pub mod geometry;
pub mod gpu;
pub mod knob_error;
pub mod light_grid;
pub mod light_tree;
pub mod lighting;
pub mod math;
pub mod metrics;
pub mod output;
pub mod passes;
pub mod plan;
pub mod reference;
pub mod renderer;
pub mod rng;
pub mod scene;
pub mod settings;
pub mod tools;
#[cfg(feature = "viewer")]
pub mod viewer;
pub mod vk;

/// The `ash` this crate is built on, so a host passes handles of the same version.
pub use ash;
pub use error::{Error, Result};

// The Rust examples of README and docs/ are compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
mod readme_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/accuracy.md")]
mod accuracy_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/architecture.md")]
mod architecture_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/cli.md")]
mod cli_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/equations.md")]
mod equations_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/knobs.md")]
mod knobs_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/many-lights.md")]
mod many_lights_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/measurements.md")]
mod measurements_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/plans.md")]
mod plans_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/scene-format.md")]
mod scene_format_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/testing.md")]
mod testing_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/tutorial.md")]
mod tutorial_examples {}
#[cfg(doctest)]
#[doc = include_str!("../docs/PLATFORM.md")]
mod platform_examples {}
