//! The paper's analyses of a sample, beside the per-texel fit: surface profile parameters (Table
//! 1), texture (histograms, Koenderink–van Doorn PCA, autocorrelation and spectrum), the
//! normalized in-plane data of Fig. 3, the equal-area hemisphere map of Figs. 2, 4 and 5, and
//! the report that gathers them per input.

pub mod hemisphere;
pub mod in_plane;
pub mod profile;
pub mod report;
pub mod texture;
