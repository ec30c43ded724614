//! The tson engine: the TSON reflectance model (Torrance–Sparrow specular plus Oren–Nayar rough
//! diffuse, L = kS + (1−k)D; Applied Optics 36(16), 1997) on the CPU in f64 and on the GPU in WGSL,
//! the surface-frame geometry both share, the one GPU context, and the kernels' host side.
//!
//! What it is not: a command-line program (that is the `tson` crate, a thin layer over this one),
//! nor an instrument driver (`drivers/`).
//!
//! Conventions (docs/model.md#geometry-and-conventions): normal +z, directions point away from the surface, angles in
//! radians everywhere inside this crate; the CLI converts from the degrees people use.

pub mod analysis;
pub mod backend;
pub mod bench;
pub mod capture;
pub mod constants;
pub mod curet;
pub mod error;
pub mod eval;
pub mod export;
pub mod files;
pub mod fit;
pub mod geometry;
pub mod gpu;
pub mod grid;
pub mod host;
pub mod maps;
pub mod model;
pub mod observations;
pub mod plan;
pub mod planning;
pub mod points;
pub mod relight;
pub mod simulate;
pub mod stages;
pub mod table;

pub use error::{Error, Result};
pub use model::{EvalOptions, Model, ObservationGeometry};
