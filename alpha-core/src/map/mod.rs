//! Layer 2, the map's structure, computed once per map: the skeleton of the free space
//! (medial axis or Zhang–Suen thinning) and the graph nodes taken from it.

pub mod map_graph;
pub mod skeleton;

pub use map_graph::MapGraph;
pub use skeleton::{SkeletonScratch, Thinning, skeletonize};
