//! deferred-phong: the classic local lighting model (ambient, point, spot and directional
//! lights; Phong and Blinn-Phong specular; flat, Gouraud and Phong shading) as a Vulkan
//! deferred shader, held against an f64 CPU reference.
//!
//! A frame flows one way: a [`Scene`] (built in code, [`load_scene`]d from TOML, or
//! [`builtin_scene`]) becomes a [`Frame`] (matrices, vertex data and view-space lights in f64),
//! which a [`Renderer`] draws on a [`Context`]'s device: an upload, a raster pass into the
//! G-buffer, light culling when the frame culls, the lighting compute pass, and a read-back
//! ([`RenderOutput`], its diagnostics in a [`FrameReport`]) or a host's own image
//! ([`Renderer::record`] into the host's command buffer, writing a [`HostImage`]).
//!
//! This page is the whole API of the core, what a host gets with `default-features = false`.
//! The `lab` feature (on by default) adds the f64 reference, `check`, the error ledger, the
//! stress catalogue, sweeps, the planner and the command line, and opens the core's modules
//! to them (docs/architecture.md, "Core and lab").
//!
//! A host that renders many frames keeps a [`Renderer`] (README, "Use it as a library");
//! [`render`] is the one-shot convenience:
//!
//! ```no_run
//! use deferred_phong::{builtin_scene, render, write_image, Context, ContextOptions};
//! let ctx = Context::new(&ContextOptions::default())?;
//! let image = render(&ctx, &builtin_scene(), &Default::default())?;
//! write_image("out.png".as_ref(), image.width, image.height, &image.hdr)?;
//! # Ok::<(), deferred_phong::Error>(())
//! ```

/// The core's modules: private behind the facade below for a host (`default-features =
/// false`); the `lab` feature opens them to the lab's consumers (the binary, the tests, the
/// benchmarks), which reach into the core as a research bench must.
macro_rules! core_modules {
    ($($(#[$attr:meta])* $name:ident),* $(,)?) => {$(
        $(#[$attr])* #[cfg(feature = "lab")] pub mod $name;
        $(#[$attr])* #[cfg(not(feature = "lab"))] mod $name;
    )*};
}

core_modules!(
    error, far_field, frame, geometry, gpu, math, output, passes, plan, renderer, rng, scene,
    settings, vk
);

// The lab: built only with the `lab` feature, so the core cannot name it (a host's
// `default-features = false` build would fail).
#[cfg(feature = "lab")]
pub mod check;
#[cfg(feature = "lab")]
pub mod conditioning;
#[cfg(feature = "lab")]
pub mod knob_error;
#[cfg(feature = "lab")]
pub mod light_grid;
#[cfg(feature = "lab")]
pub mod light_tree;
#[cfg(feature = "lab")]
pub mod lighting;
#[cfg(feature = "lab")]
pub mod metrics;
#[cfg(feature = "lab")]
pub mod reference;
#[cfg(feature = "lab")]
pub mod tools;
#[cfg(feature = "viewer")]
pub mod viewer;

// ---- The facade: what a host renderer and a learner use (docs/architecture.md, "Core and
// lab"). Each item is documented where it is defined.

/// The `ash` this crate is built on, so a host passes handles of the same version.
pub use ash;
pub use error::{Error, Result};

// The device.
pub use vk::{Access, Context, ContextOptions, ExternalDevice};

// The scene: built in code, parsed from TOML (with OBJ meshes), or the built-in one.
pub use scene::{
    builtin_scene, load_scene, parse_scene, primitives, Animation, Attenuation, Camera, Light,
    LightCloud, LightColor, Material, Mesh, NormalWeighting, Object, Scene, ShadingModel,
};
// Its `[render]` table.
pub use settings::{
    Culling, Hdr, Interpolation, Knobs, LightBudget, LightBuffer, MaxError, Normals, Positions,
    PowMode, Precision, RenderSettings, SpecularModel,
};
// A scene made ready to draw (what `Renderer::record` takes).
pub use frame::Frame;

// Rendering.
pub use plan::{CullMode, CullPlan, LightBatches};
pub use renderer::{
    render, FrameReport, GBuffer, HostImage, RenderOptions, RenderOutput, Renderer, RendererStats,
    Timings, TreeStats, MAX_FRAMES_IN_FLIGHT,
};
pub use vk::timestamps::SpanTime;

// Writing the image.
pub use output::write_image;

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
