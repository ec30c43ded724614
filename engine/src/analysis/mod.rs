//! The paper's analyses of a sample, beside the per-texel fit: surface profile parameters (Table
//! 1), texture (histograms, Koenderink–van Doorn PCA, autocorrelation and spectrum), the
//! normalized in-plane data of Fig. 3, and the equal-area hemisphere map of Figs. 2, 4 and 5.

pub mod hemisphere;
pub mod in_plane;
pub mod profile;
pub mod texture;
