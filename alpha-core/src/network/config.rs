//! The network's architecture as data: sizes, ablation switches and capacities, stored in every
//! weight blob. [`NetConfig::tensors`] lists every tensor the configuration needs, with its name
//! and shape, in blob order: the contract between the trainer, the blob and the forward pass.
//! The layers declare their own tensors ([`weights`](super::weights)); the list is what they
//! declare.
//!
//! # Layers, in the order of the forward pass
//! 1. **CNN** on the `4 × 9 × 9` local view (VGG-like): `conv1` 3×3 pad 1 (4 → c₁), `conv2` 3×3
//!    pad 1 (c₁ → c₁), max-pool 2×2 (9 → 4), `conv3` 3×3 pad 1 (c₁ → c₂), `conv4` 3×3 pad 1
//!    (c₂ → c₂), max-pool 2×2 (4 → 2), `conv5` 2×2 pad 0 (c₂ → `cnn_out`, 2 → 1); ReLU after
//!    every convolution.
//! 2. **Goal vector**: `vector` linear (4 → `vector_out`), ReLU.
//! 3. **Each graph** (static: 5 features a token, dynamic: 9), unless switched off: `embed`
//!    linear (→ `embed` = d), its weight stored **transposed**, `[features, d]`, so that one
//!    token's embedding is a sum of d-wide rows (`u = Eᵀ x + b`, which vectorizes where 64 dot
//!    products of length 5 or 9 do not); in int8 its scales are per input feature and the
//!    product is [`linear_transposed_rows`](crate::network::nn::linear::linear_transposed_rows); `focus_layers` attention-focusing layers; `encoder_layers`
//!    encoder layers, the last computed for the ego token only. The graph's output is its ego
//!    token (the static graph's ego index, the dynamic graph's first record). With
//!    `share_encoder` both graphs use the same focusing and encoder weights (`graph.*`), else
//!    each its own (`static.*`, `dynamic.*`).
//! 4. **Merge**: concatenation `[cnn, vector, static ego, dynamic ego]` (the switched-off graphs
//!    left out), `merge` linear (→ `hidden` = H), ReLU.
//! 5. **Residual block**: `h = ReLU(x + fc2(ReLU(fc1(x))))`, both H → H.
//! 6. **LSTM cell** (H → H), gates in the order input, forget, cell, output; one bias.
//! 7. **Heads** on the LSTM output: `policy` (5 logits, [`Action::index`](crate::Action::index)
//!    order), `value` (1), `blocking` (1 logit; the probability is its sigmoid).
//!
//! # Default sizes, and why
//! d = 64 with 4 heads of 16 (the paper's 512 does not fit a microcontroller: one 512 × 512 int8
//! matrix alone is 256 KiB), one focusing and one encoder layer shared by both graphs (the
//! reference code shares them), an 8/16-channel CNN (the CNN is the largest cost per decision,
//! and 16/32 channels took it alone past half of the 100 µs host budget), H = 96. That is
//! 164 775 parameters (an int8 blob of 178 449 bytes; the budget is 256 KiB) and 449 984
//! multiply-accumulates per decision at 64 agents and 50 nodes (the budget is 5 M). Both figures
//! are checked by `tests/network.rs`.

use serde::{Deserialize, Serialize};

pub use super::nn::tensor::{MAX_NAME, Shape, TensorName, TensorSpec};
use crate::capacity::{
    FOV_CHANNELS, FOV_SIZE, MAX_AGENTS, MAX_CNN_CHANNELS, MAX_EMBED, MAX_FFN, MAX_HEAD_DIM, MAX_HIDDEN, MAX_NODES,
    MAX_QUANT_INPUT,
};
use crate::observation::{DYNAMIC_FEATURES, IntentRecords, STATIC_FEATURES};

/// Most attention-focusing layers per graph.
pub const MAX_FOCUS_LAYERS: usize = 2;
/// Most encoder layers per graph.
pub const MAX_ENCODER_LAYERS: usize = 2;
/// Most tensors of one configuration (the table of a blob: about 48 bytes each).
pub const MAX_TENSORS: usize = 128;
/// Number of actions, the width of the policy head.
pub const ACTIONS: usize = 5;

/// The network's sizes and switches; see the [module docs](self). In a self-describing format
/// (the trainer's TOML) a missing field takes its [`Default`] value; the blob's postcard
/// encoding always holds every field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetConfig {
    /// Channels of the CNN's two blocks, `[c₁, c₂]`.
    pub cnn_channels: [u16; 2],
    /// Width of the CNN's output (`conv5`).
    pub cnn_out: u16,
    /// Width of the goal-vector features.
    pub vector_out: u16,
    /// Embedding width d of both graphs.
    pub embed: u16,
    /// Attention heads of an encoder layer (d must be a multiple).
    pub heads: u16,
    /// Hidden width of an encoder layer's feed-forward block.
    pub ffn: u16,
    /// Attention-focusing layers per graph (0: the "no focusing" ablation).
    pub focus_layers: u8,
    /// Encoder layers per graph.
    pub encoder_layers: u8,
    /// One set of focusing and encoder weights for both graphs.
    pub share_encoder: bool,
    /// Use the static graph (false: the "no static graph" ablation).
    pub use_static: bool,
    /// Use the dynamic graph (false: the "no dynamic graph" ablation).
    pub use_dynamic: bool,
    /// Width H of the merge, the residual block and the LSTM.
    pub hidden: u16,
    /// Static-graph tokens the network was built for (must equal [`MAX_NODES`]).
    pub max_nodes: u16,
    /// K, the intent records (dynamic-graph tokens) the network sees: the ego's own and the
    /// K − 1 nearest others ([`IntentRecords`], the rule in
    /// [`assembly`](crate::observation::assembly)). `1..=MAX_AGENTS`; no tensor's shape depends
    /// on it, so it can change without retraining (`alpha model set --intent-records`).
    pub max_agents: u16,
    /// Side of the field of view (must equal [`FOV_SIZE`]).
    pub fov: u8,
}

impl Default for NetConfig {
    /// The default sizes; see the [module docs](self) for why.
    fn default() -> Self {
        NetConfig {
            cnn_channels: [8, 16],
            cnn_out: 64,
            vector_out: 16,
            embed: 64,
            heads: 4,
            ffn: 128,
            focus_layers: 1,
            encoder_layers: 1,
            share_encoder: true,
            use_static: true,
            use_dynamic: true,
            hidden: 96,
            max_nodes: MAX_NODES as u16,
            max_agents: MAX_AGENTS as u16,
            fov: FOV_SIZE as u8,
        }
    }
}

/// Which graph a branch of the network serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Graph {
    /// The static (map-structure) graph, 5 features a token.
    Static,
    /// The dynamic (intent) graph, 9 features a token.
    Dynamic,
}

impl Graph {
    /// The prefix of the graph's own tensors.
    pub fn prefix(self) -> &'static str {
        match self {
            Graph::Static => "static",
            Graph::Dynamic => "dynamic",
        }
    }

    /// Features of one input token.
    pub fn features(self) -> usize {
        match self {
            Graph::Static => STATIC_FEATURES,
            Graph::Dynamic => DYNAMIC_FEATURES,
        }
    }
}

impl NetConfig {
    /// Checks every size against the crate's capacities.
    ///
    /// Errors: the first violated rule, as a [`ConfigError`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        let [c1, c2] = self.cnn_channels.map(usize::from);
        within("cnn_channels[0]", c1, MAX_CNN_CHANNELS)?;
        within("cnn_channels[1]", c2, MAX_CNN_CHANNELS)?;
        within("cnn_out", usize::from(self.cnn_out), MAX_HIDDEN)?;
        within("vector_out", usize::from(self.vector_out), MAX_HIDDEN)?;
        let d = usize::from(self.embed);
        within("embed", d, MAX_EMBED)?;
        let heads = usize::from(self.heads);
        if heads == 0 || d % heads != 0 {
            return Err(ConfigError::HeadsDoNotDivide { embed: d, heads });
        }
        within("embed / heads", d / heads, MAX_HEAD_DIM)?;
        within("ffn", usize::from(self.ffn), MAX_FFN)?;
        if usize::from(self.focus_layers) > MAX_FOCUS_LAYERS {
            return Err(ConfigError::OutOfRange {
                field: "focus_layers",
                value: usize::from(self.focus_layers),
                min: 0,
                max: MAX_FOCUS_LAYERS,
            });
        }
        within("encoder_layers", usize::from(self.encoder_layers), MAX_ENCODER_LAYERS)?;
        within("hidden", usize::from(self.hidden), MAX_HIDDEN)?;
        within("merged width", self.merged_width(), MAX_QUANT_INPUT)?;
        built_for("max_nodes", usize::from(self.max_nodes), MAX_NODES)?;
        self.intent_records()?;
        built_for("fov", usize::from(self.fov), FOV_SIZE)
    }

    /// K, the intent records the network sees ([`max_agents`](Self::max_agents)).
    ///
    /// Errors: [`ConfigError::OutOfRange`] outside `1..=MAX_AGENTS`.
    pub fn intent_records(&self) -> Result<IntentRecords, ConfigError> {
        let k = usize::from(self.max_agents);
        IntentRecords::new(k).ok_or(ConfigError::OutOfRange {
            field: "max_agents",
            value: k,
            min: 1,
            max: MAX_AGENTS,
        })
    }

    /// The graphs switched on, static first.
    pub fn graphs(&self) -> impl Iterator<Item = Graph> {
        [(self.use_static, Graph::Static), (self.use_dynamic, Graph::Dynamic)]
            .into_iter()
            .filter_map(|(on, g)| on.then_some(g))
    }

    /// Width of the merged features: `cnn_out + vector_out + d × graphs`.
    pub fn merged_width(&self) -> usize {
        usize::from(self.cnn_out) + usize::from(self.vector_out) + usize::from(self.embed) * self.graphs().count()
    }

    /// The prefix of the focusing and encoder tensors of `graph` (`graph` when shared).
    pub fn encoder_prefix(&self, graph: Graph) -> &'static str {
        if self.share_encoder { "graph" } else { graph.prefix() }
    }

    /// Number of parameters (weights, biases, LayerNorm gains and shifts).
    ///
    /// Errors: those of [`tensors`](Self::tensors).
    pub fn parameters(&self) -> Result<usize, ConfigError> {
        Ok(self.tensors()?.iter().map(|t| t.shape.len()).sum())
    }

    /// Multiply-accumulates of one decision with `agents` dynamic tokens and `nodes` static
    /// tokens, counted as the forward pass computes them: every weight product, every
    /// attention score and attention-weighted sum, and the focusing layer's scaling (one
    /// multiply a value). Additions, normalisations and activations are not counted.
    pub fn macs(&self, agents: usize, nodes: usize) -> usize {
        let [c1, c2] = self.cnn_channels.map(usize::from);
        let cnn = 81 * c1 * FOV_CHANNELS * 9
            + 81 * c1 * c1 * 9
            + 16 * c2 * c1 * 9
            + 16 * c2 * c2 * 9
            + usize::from(self.cnn_out) * c2 * 4;
        let vector = usize::from(self.vector_out) * 4;
        let d = usize::from(self.embed);
        let heads = usize::from(self.heads);
        let ffn = usize::from(self.ffn);
        let graph = |n: usize, features: usize| {
            let embed = n * features * d;
            let focus = usize::from(self.focus_layers) * (2 * d * d + 2 * n * d);
            let full = 4 * n * d * d + 2 * n * n * d + 2 * n * d * ffn;
            let ego = 4 * d * d + 2 * heads * n * d + 2 * d * ffn;
            embed + focus + usize::from(self.encoder_layers).saturating_sub(1) * full + ego
        };
        let graphs: usize = self
            .graphs()
            .map(|g| match g {
                Graph::Static => graph(nodes, STATIC_FEATURES),
                Graph::Dynamic => graph(agents, DYNAMIC_FEATURES),
            })
            .sum();
        let h = usize::from(self.hidden);
        cnn + vector + graphs + h * self.merged_width() + 2 * h * h + 8 * h * h + (ACTIONS + 2) * h
    }
}

/// `Ok` when `value` is in `1..=max`.
fn within(field: &'static str, value: usize, max: usize) -> Result<(), ConfigError> {
    if (1..=max).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            field,
            value,
            min: 1,
            max,
        })
    }
}

/// `Ok` when the configuration's `value` equals the build's capacity `build`.
fn built_for(field: &'static str, value: usize, build: usize) -> Result<(), ConfigError> {
    if value == build {
        Ok(())
    } else {
        Err(ConfigError::BuildMismatch { field, value, build })
    }
}

/// Why a [`NetConfig`] cannot be used by this build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A size outside the range this build supports.
    OutOfRange {
        /// The field (or derived size) out of range.
        field: &'static str,
        /// Its value.
        value: usize,
        /// Smallest supported value.
        min: usize,
        /// Largest supported value.
        max: usize,
    },
    /// The embedding width is not a positive multiple of the head count.
    HeadsDoNotDivide {
        /// `embed`.
        embed: usize,
        /// `heads`.
        heads: usize,
    },
    /// A size fixed when this build was compiled ([`MAX_NODES`], [`FOV_SIZE`]) differs from the
    /// configuration's.
    BuildMismatch {
        /// The field.
        field: &'static str,
        /// The configuration's value.
        value: usize,
        /// This build's value.
        build: usize,
    },
    /// A tensor name longer than [`MAX_NAME`] bytes.
    NameTooLong,
    /// More tensors than [`MAX_TENSORS`].
    TooManyTensors,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ConfigError::OutOfRange { field, value, min, max } => {
                write!(f, "{field} is {value}; this build supports {min}..={max}")
            }
            ConfigError::HeadsDoNotDivide { embed, heads } => {
                write!(f, "embed {embed} is not a positive multiple of heads {heads}")
            }
            ConfigError::BuildMismatch { field, value, build } => {
                write!(f, "{field} is {value} but this build is compiled for {build}")
            }
            ConfigError::NameTooLong => write!(f, "a tensor name exceeds {MAX_NAME} bytes"),
            ConfigError::TooManyTensors => write!(f, "more than {MAX_TENSORS} tensors"),
        }
    }
}

impl core::error::Error for ConfigError {}
