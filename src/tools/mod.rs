//! Tools built on the renderer and the CPU reference: benchmarks ([`bench`](mod@bench), [`many_lights`],
//! [`specialization`], [`sequence`], [`in_flight`]; [`specular_floor`], what a certified budget
//! cannot leave out), the stress catalogue ([`stress`]) and error against run
//! time ([`sweep`], drawn by [`plot`]), and false-colour pictures of per-pixel figures
//! ([`heatmap`]) and the frame's pictures by view ([`views`]). The command line and the viewer
//! call them; nothing below imports them.

pub mod bench;
pub mod cost_model;
pub mod heatmap;
pub mod in_flight;
pub mod many_lights;
pub mod max_error;
pub mod plot;
pub mod sequence;
pub mod specialization;
pub mod specular_floor;
pub mod stress;
pub mod sweep;
pub mod views;
