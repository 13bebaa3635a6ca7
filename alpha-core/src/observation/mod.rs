//! Layer 3, what one agent observes at one step: the static graph of the map's nodes, the
//! intent records of the dynamic graph, the 9×9 field of view, and their [`assembly`] into the
//! network's normalised input.

pub mod assembly;
pub mod fov;
pub mod intent;
pub mod static_graph;

pub use assembly::{
    AgentState, DYNAMIC_FEATURES, FeatureScales, IntentRecords, NetworkInput, Observation, ObservationScratch,
    STATIC_FEATURES, observe,
};
pub use fov::{LocalView, local_view};
pub use intent::{Intent, intent, path_ahead};
pub use static_graph::{NodeFeature, StaticGraph, static_graph};
