//! The network's architecture as data: sizes, ablation switches and capacities, stored in every
//! weight blob. [`NetConfig::tensors`] lists every tensor the configuration needs, with its name
//! and shape, in blob order: the contract between the trainer, the blob and the forward pass.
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

use core::fmt::Write;

use heapless::{String, Vec};
use serde::{Deserialize, Serialize};

use crate::capacity::{
    FOV_CHANNELS, FOV_SIZE, MAX_AGENTS, MAX_CNN_CHANNELS, MAX_EMBED, MAX_FFN, MAX_HEAD_DIM, MAX_HIDDEN, MAX_NODES,
    MAX_QUANT_INPUT,
};
use crate::error::Error;
use crate::observation::{DYNAMIC_FEATURES, STATIC_FEATURES};

/// Most attention-focusing layers per graph.
pub const MAX_FOCUS_LAYERS: usize = 2;
/// Most encoder layers per graph.
pub const MAX_ENCODER_LAYERS: usize = 2;
/// Most tensors of one configuration (the table of a blob: about 48 bytes each).
pub const MAX_TENSORS: usize = 128;
/// Longest tensor name, in bytes.
pub const MAX_NAME: usize = 32;
/// Number of actions, the width of the policy head.
pub const ACTIONS: usize = 5;

/// The network's sizes and switches; see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    /// Dynamic-graph tokens the network was built for (must equal [`MAX_AGENTS`]).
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

/// The shape of one tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A weight matrix `[rows, cols]` (int8-quantizable, one scale per row).
    Matrix {
        /// Outputs.
        rows: usize,
        /// Inputs.
        cols: usize,
    },
    /// An f32 vector (bias, LayerNorm gain or shift).
    Vector {
        /// Length.
        len: usize,
    },
}

impl Shape {
    /// Number of values.
    pub fn len(&self) -> usize {
        match *self {
            Shape::Matrix { rows, cols } => rows * cols,
            Shape::Vector { len } => len,
        }
    }

    /// Whether the tensor holds no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One tensor a configuration needs: its name and shape.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorSpec {
    /// Dotted name, e.g. `graph.encoder0.wq`.
    pub name: String<MAX_NAME>,
    /// Shape.
    pub shape: Shape,
    /// Whether the matrix is stored `[inputs, outputs]` (the graph embeddings; see the
    /// [module docs](self)) instead of `[outputs, inputs]`.
    pub transposed: bool,
}

impl TensorSpec {
    /// Inputs per output of a matrix (its fan-in, for initialisation): `cols`, or `rows` for a
    /// transposed one; 0 for a vector.
    pub fn fan_in(&self) -> usize {
        match self.shape {
            Shape::Matrix { rows, .. } if self.transposed => rows,
            Shape::Matrix { cols, .. } => cols,
            Shape::Vector { .. } => 0,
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

/// The names of the parts of one encoder layer, in blob order, with their shapes as functions of
/// (d, ffn).
pub const ENCODER_PARTS: [&str; 16] = [
    "ln1.gain",
    "ln1.bias",
    "wq",
    "bq",
    "wk",
    "bk",
    "wv",
    "bv",
    "wo",
    "bo",
    "ln2.gain",
    "ln2.bias",
    "ffn1.weight",
    "ffn1.bias",
    "ffn2.weight",
    "ffn2.bias",
];

impl NetConfig {
    /// Checks every size against the crate's capacities.
    ///
    /// Errors: [`Error::InvalidConfig`] naming the first violated rule.
    pub fn validate(&self) -> Result<(), Error> {
        let rule = |ok: bool, why: &'static str| if ok { Ok(()) } else { Err(Error::InvalidConfig(why)) };
        let [c1, c2] = self.cnn_channels.map(usize::from);
        rule(
            (1..=MAX_CNN_CHANNELS).contains(&c1) && (1..=MAX_CNN_CHANNELS).contains(&c2),
            "CNN channels must be 1..=MAX_CNN_CHANNELS",
        )?;
        rule(
            (1..=MAX_HIDDEN).contains(&usize::from(self.cnn_out)),
            "cnn_out must be 1..=MAX_HIDDEN",
        )?;
        rule(
            (1..=MAX_HIDDEN).contains(&usize::from(self.vector_out)),
            "vector_out must be 1..=MAX_HIDDEN",
        )?;
        let d = usize::from(self.embed);
        rule((1..=MAX_EMBED).contains(&d), "embed must be 1..=MAX_EMBED")?;
        let heads = usize::from(self.heads);
        rule(
            heads >= 1 && d % heads == 0,
            "embed must be a positive multiple of heads",
        )?;
        rule(d / heads <= MAX_HEAD_DIM, "embed / heads must be at most MAX_HEAD_DIM")?;
        rule(
            (1..=MAX_FFN).contains(&usize::from(self.ffn)),
            "ffn must be 1..=MAX_FFN",
        )?;
        rule(
            usize::from(self.focus_layers) <= MAX_FOCUS_LAYERS,
            "focus_layers must be at most MAX_FOCUS_LAYERS",
        )?;
        rule(
            (1..=MAX_ENCODER_LAYERS).contains(&usize::from(self.encoder_layers)),
            "encoder_layers must be 1..=MAX_ENCODER_LAYERS",
        )?;
        rule(
            (1..=MAX_HIDDEN).contains(&usize::from(self.hidden)),
            "hidden must be 1..=MAX_HIDDEN",
        )?;
        rule(
            self.merged_width() <= MAX_QUANT_INPUT,
            "the merged features exceed MAX_QUANT_INPUT",
        )?;
        rule(
            usize::from(self.max_nodes) == MAX_NODES,
            "max_nodes differs from this build's MAX_NODES",
        )?;
        rule(
            usize::from(self.max_agents) == MAX_AGENTS,
            "max_agents differs from this build's MAX_AGENTS",
        )?;
        rule(
            usize::from(self.fov) == FOV_SIZE,
            "fov differs from this build's FOV_SIZE",
        )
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

    /// Every tensor of the configuration, in blob order; see the [module docs](self).
    ///
    /// Errors: [`Error::InvalidConfig`] from [`validate`](Self::validate).
    pub fn tensors(&self) -> Result<Vec<TensorSpec, MAX_TENSORS>, Error> {
        self.validate()?;
        let mut out = Vec::new();
        let [c1, c2] = self.cnn_channels.map(usize::from);
        let k3 = 9;
        let convs = [
            (1, c1, FOV_CHANNELS * k3),
            (2, c1, c1 * k3),
            (3, c2, c1 * k3),
            (4, c2, c2 * k3),
            (5, usize::from(self.cnn_out), c2 * 4),
        ];
        for (i, rows, cols) in convs {
            push_layer(&mut out, format_args!("cnn.conv{i}"), rows, cols)?;
        }
        push_layer(&mut out, format_args!("vector"), usize::from(self.vector_out), 4)?;
        let d = usize::from(self.embed);
        let ffn = usize::from(self.ffn);
        for graph in self.graphs() {
            let p = graph.prefix();
            push(
                &mut out,
                format_args!("{p}.embed.weight"),
                Shape::Matrix {
                    rows: graph.features(),
                    cols: d,
                },
            )?;
            push(&mut out, format_args!("{p}.embed.bias"), Shape::Vector { len: d })?;
        }
        let shared_once = if self.share_encoder && self.graphs().next().is_some() {
            1
        } else {
            0
        };
        let owners: Vec<Graph, 2> = self
            .graphs()
            .take(if self.share_encoder { shared_once } else { 2 })
            .collect();
        for graph in owners {
            let p = self.encoder_prefix(graph);
            for k in 0..usize::from(self.focus_layers) {
                push(
                    &mut out,
                    format_args!("{p}.focus{k}.wq"),
                    Shape::Matrix { rows: d, cols: d },
                )?;
                push(
                    &mut out,
                    format_args!("{p}.focus{k}.wk"),
                    Shape::Matrix { rows: d, cols: d },
                )?;
            }
            for k in 0..usize::from(self.encoder_layers) {
                for part in ENCODER_PARTS {
                    let shape = match part {
                        "wq" | "wk" | "wv" | "wo" => Shape::Matrix { rows: d, cols: d },
                        "ffn1.weight" => Shape::Matrix { rows: ffn, cols: d },
                        "ffn1.bias" => Shape::Vector { len: ffn },
                        "ffn2.weight" => Shape::Matrix { rows: d, cols: ffn },
                        _ => Shape::Vector { len: d },
                    };
                    push(&mut out, format_args!("{p}.encoder{k}.{part}"), shape)?;
                }
            }
        }
        let h = usize::from(self.hidden);
        push_layer(&mut out, format_args!("merge"), h, self.merged_width())?;
        push_layer(&mut out, format_args!("residual.fc1"), h, h)?;
        push_layer(&mut out, format_args!("residual.fc2"), h, h)?;
        push(
            &mut out,
            format_args!("lstm.w_ih"),
            Shape::Matrix { rows: 4 * h, cols: h },
        )?;
        push(
            &mut out,
            format_args!("lstm.w_hh"),
            Shape::Matrix { rows: 4 * h, cols: h },
        )?;
        push(&mut out, format_args!("lstm.bias"), Shape::Vector { len: 4 * h })?;
        push_layer(&mut out, format_args!("policy"), ACTIONS, h)?;
        push_layer(&mut out, format_args!("value"), 1, h)?;
        push_layer(&mut out, format_args!("blocking"), 1, h)?;
        Ok(out)
    }

    /// Number of parameters (weights, biases, LayerNorm gains and shifts).
    ///
    /// Errors: [`Error::InvalidConfig`].
    pub fn parameters(&self) -> Result<usize, Error> {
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

/// A tensor name from its formatted parts, e.g. `tensor_name(format_args!("{p}.focus{k}.wq"))`.
///
/// Errors: [`Error::CapacityExceeded`] for a name longer than [`MAX_NAME`] bytes.
pub(crate) fn tensor_name(parts: core::fmt::Arguments<'_>) -> Result<String<MAX_NAME>, Error> {
    let mut s = String::new();
    s.write_fmt(parts).map_err(|_| Error::CapacityExceeded {
        what: "tensor name bytes",
        capacity: MAX_NAME,
    })?;
    Ok(s)
}

fn push(out: &mut Vec<TensorSpec, MAX_TENSORS>, name: core::fmt::Arguments<'_>, shape: Shape) -> Result<(), Error> {
    let s = tensor_name(name)?;
    let transposed = s.ends_with(".embed.weight");
    out.push(TensorSpec {
        name: s,
        shape,
        transposed,
    })
    .map_err(|_| Error::CapacityExceeded {
        what: "tensors",
        capacity: MAX_TENSORS,
    })
}

/// A weight matrix `{name}.weight` and its bias `{name}.bias`.
fn push_layer(
    out: &mut Vec<TensorSpec, MAX_TENSORS>,
    name: core::fmt::Arguments<'_>,
    rows: usize,
    cols: usize,
) -> Result<(), Error> {
    push(out, format_args!("{name}.weight"), Shape::Matrix { rows, cols })?;
    push(out, format_args!("{name}.bias"), Shape::Vector { len: rows })
}
