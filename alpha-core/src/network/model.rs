//! The ALPHA network assembled from a weight blob: one decision's forward pass from a
//! [`NetworkInput`] and the LSTM state to the policy logits, the value and the blocking logit.
//!
//! The layer order is that of [`config`](crate::network::config), the tensors those the layers
//! declare in [`weights`](crate::network::weights); the layers themselves are in
//! [`nn`](crate::network::nn). [`Network`] holds only views into the blob
//! (zero-copy); all activations live in a caller-owned [`Workspace`], so a forward pass uses no
//! heap and little stack.
//!
//! # Memory (x86-64 and thumbv7em alike, every field f32 or i8)
//! | part | bytes |
//! |---|---|
//! | token buffer `MAX_TOKENS × MAX_EMBED` (also the CNN's two activation maps) | 32 768 |
//! | [`EncoderScratch`] (scores, feed-forward, small vectors) | 3 328 |
//! | [`FocusScratch`] | see its docs |
//! | merged features, hidden vectors, LSTM gates | ≤ 4 352 |
//! | int8 input buffer `MAX_QUANT_INPUT` | 2 592 |
//!
//! [`Workspace::BYTES`] is the total; `tests/network.rs` checks it. A network with more than one
//! encoder layer also needs a [`FullLayerScratch`] (52 480 bytes, [`Network::forward_with`]): the
//! layers before the last keep every token's LayerNorm output and one head's keys and values.

use crate::capacity::{FOV_CHANNELS, FOV_SIZE, MAX_EMBED, MAX_HIDDEN, MAX_NODES, MAX_QUANT_INPUT, MAX_TOKENS};
use crate::error::Error;
use crate::network::blob::{Blob, BlobError};
use crate::network::config::{ACTIONS, Graph, NetConfig};
use crate::network::nn::Precision;
use crate::network::nn::conv::{ConvShape, conv2d, max_pool2};
use crate::network::nn::encoder::{EncoderScratch, FullLayerScratch, encoder_layer, encoder_layer_ego};
use crate::network::nn::focus::{FocusScratch, focus};
use crate::network::nn::linear::linear_transposed_rows;
use crate::network::nn::lstm::lstm_cell;
use crate::network::nn::norm::relu;
use crate::network::weights::Weights;
use crate::observation::{FeatureScales, IntentRecords, NetworkInput};

/// Largest width of the merged features: CNN, goal vector and two graph outputs.
const MAX_MERGED: usize = 2 * MAX_HIDDEN + 2 * MAX_EMBED;

/// The network: the configuration and views of every tensor of one blob.
#[derive(Debug, Clone)]
pub struct Network<'a> {
    config: NetConfig,
    scales: FeatureScales,
    records: IntentRecords,
    precision: Precision,
    weights: Weights<'a>,
}

/// The recurrent state of one robot: the LSTM's hidden and cell vectors (`2 × MAX_HIDDEN` f32,
/// 1 KiB). Starts at zero; reset it at the start of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct LstmState {
    h: [f32; MAX_HIDDEN],
    c: [f32; MAX_HIDDEN],
}

impl Default for LstmState {
    fn default() -> Self {
        LstmState {
            h: [0.0; MAX_HIDDEN],
            c: [0.0; MAX_HIDDEN],
        }
    }
}

impl LstmState {
    /// A state with the given hidden and cell vectors (the trainer's stored state, or one
    /// restored from a log), the rest zero: `h` and `c` are the first `hidden` values.
    ///
    /// Errors: [`Error::ShapeMismatch`] if `h` and `c` differ in length;
    /// [`Error::CapacityExceeded`] beyond [`MAX_HIDDEN`] values.
    pub fn new(h: &[f32], c: &[f32]) -> Result<Self, Error> {
        if h.len() != c.len() {
            return Err(Error::ShapeMismatch {
                what: "lstm cell vector (the hidden vector's length)",
                expected: h.len(),
                got: c.len(),
            });
        }
        let mut state = LstmState::default();
        let (hs, cs) = (state.h.get_mut(..h.len()), state.c.get_mut(..c.len()));
        match (hs, cs) {
            (Some(hs), Some(cs)) => {
                hs.copy_from_slice(h);
                cs.copy_from_slice(c);
                Ok(state)
            }
            _ => Err(Error::CapacityExceeded {
                what: "lstm state values",
                capacity: MAX_HIDDEN,
            }),
        }
    }

    /// The hidden vector (the first `hidden` values are used).
    pub fn hidden(&self) -> &[f32] {
        &self.h
    }

    /// The cell vector (the first `hidden` values are used).
    pub fn cell(&self) -> &[f32] {
        &self.c
    }
}

/// What one forward pass produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetOutput {
    /// Policy logits, indexed by [`Action::index`](crate::Action::index).
    pub logits: [f32; ACTIONS],
    /// The value estimate.
    pub value: f32,
    /// The blocking logit (its sigmoid is the predicted probability that the agent blocks others).
    pub blocking: f32,
}

/// Every activation buffer of one forward pass; see the [module docs](self) for the sizes.
#[derive(Debug, Clone)]
pub struct Workspace {
    tokens: [f32; MAX_TOKENS * MAX_EMBED],
    focus: FocusScratch,
    encoder: EncoderScratch,
    merged: [f32; MAX_MERGED],
    hidden: [f32; MAX_HIDDEN],
    inner: [f32; MAX_HIDDEN],
    gates: [f32; 4 * MAX_HIDDEN],
    q: [i8; MAX_QUANT_INPUT],
}

impl Default for Workspace {
    fn default() -> Self {
        Workspace {
            tokens: [0.0; MAX_TOKENS * MAX_EMBED],
            focus: FocusScratch::new(),
            encoder: EncoderScratch::new(),
            merged: [0.0; MAX_MERGED],
            hidden: [0.0; MAX_HIDDEN],
            inner: [0.0; MAX_HIDDEN],
            gates: [0.0; 4 * MAX_HIDDEN],
            q: [0; MAX_QUANT_INPUT],
        }
    }
}

impl Workspace {
    /// Size of a workspace in bytes.
    pub const BYTES: usize = core::mem::size_of::<Workspace>();
}

/// Splits `buf` at `len`, erroring instead of panicking.
fn prefix(buf: &mut [f32], len: usize) -> Result<&mut [f32], Error> {
    let got = buf.len();
    buf.get_mut(..len).ok_or(Error::BufferTooSmall { needed: len, got })
}

impl<'a> Network<'a> {
    /// Resolves every tensor of `blob` (already validated by [`Blob::read`]) as the layers
    /// declare them ([`Weights::read`]).
    ///
    /// Errors: a tensor missing from the blob or not as its layer declares it (only possible for
    /// a blob that was not read with [`Blob::read`]).
    pub fn new(blob: &Blob<'a>) -> Result<Self, BlobError> {
        // A `Blob` exists only once `Blob::read` validated its configuration.
        let config = *blob.config();
        Ok(Network {
            config,
            scales: *blob.feature_scales(),
            records: config.intent_records().map_err(BlobError::Config)?,
            precision: blob.precision(),
            weights: Weights::read(&config, &mut &*blob)?,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NetConfig {
        &self.config
    }

    /// The feature scales the network was trained with.
    pub fn feature_scales(&self) -> &FeatureScales {
        &self.scales
    }

    /// K, the intent records the network sees (its own and the K − 1 nearest others): build its
    /// inputs with this value ([`Observation::normalise`](crate::Observation::normalise)).
    pub fn intent_records(&self) -> IntentRecords {
        self.records
    }

    /// The precision of the blob's matrices: an f32 blob runs only at [`Precision::F32`], an
    /// int8 blob at both (f32 on dequantized weights).
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// One decision: runs the network on `input`, advancing `state`. For a network with one
    /// encoder layer (the default); more need [`forward_with`](Self::forward_with).
    ///
    /// Errors: those of [`forward_with`](Self::forward_with), and [`Error::InvalidConfig`] for
    /// a network with more than one encoder layer.
    pub fn forward(
        &self,
        p: Precision,
        input: &NetworkInput,
        state: &mut LstmState,
        ws: &mut Workspace,
    ) -> Result<NetOutput, Error> {
        self.run(p, input, state, ws, None)
    }

    /// [`forward`](Self::forward) for any number of encoder layers: the layers before a graph's
    /// last one work in `full`.
    ///
    /// Errors: [`Error::NotQuantized`] for [`Precision::Int8`] on an f32 blob;
    /// [`Error::CapacityExceeded`] for more static tokens than `MAX_NODES`, or more dynamic
    /// tokens than the network's K ([`intent_records`](Self::intent_records));
    /// [`Error::ShapeMismatch`] for an input with no dynamic token, fewer than one static token
    /// or an ego index outside the static tokens.
    pub fn forward_with(
        &self,
        p: Precision,
        input: &NetworkInput,
        state: &mut LstmState,
        ws: &mut Workspace,
        full: &mut FullLayerScratch,
    ) -> Result<NetOutput, Error> {
        self.run(p, input, state, ws, Some(full))
    }

    /// Whether the network needs a [`FullLayerScratch`] (more than one encoder layer).
    pub fn needs_full_layers(&self) -> bool {
        self.config.encoder_layers > 1
    }

    /// The forward pass; `full` is required for more than one encoder layer.
    fn run(
        &self,
        p: Precision,
        input: &NetworkInput,
        state: &mut LstmState,
        ws: &mut Workspace,
        mut full: Option<&mut FullLayerScratch>,
    ) -> Result<NetOutput, Error> {
        if self.needs_full_layers() && full.is_none() {
            return Err(Error::InvalidConfig(
                "more than one encoder layer: use forward_with and a FullLayerScratch",
            ));
        }
        if p == Precision::Int8 && self.precision == Precision::F32 {
            return Err(Error::NotQuantized("the blob"));
        }
        let cfg = &self.config;
        let cnn_out = usize::from(cfg.cnn_out);
        let vector_out = usize::from(cfg.vector_out);
        self.cnn(p, input, ws)?;
        let v = ws
            .merged
            .get_mut(cnn_out..cnn_out + vector_out)
            .ok_or(Error::BufferTooSmall {
                needed: cnn_out + vector_out,
                got: MAX_MERGED,
            })?;
        self.weights.vector.forward(p, &input.vector, v, &mut ws.q)?;
        relu(v);
        let d = usize::from(cfg.embed);
        let heads = usize::from(cfg.heads);
        let mut offset = cnn_out + vector_out;
        for branch in &self.weights.branches {
            let (n, ego, capacity) = match branch.graph {
                Graph::Static => (input.static_len, input.static_ego, MAX_NODES),
                Graph::Dynamic => (input.dynamic_len, 0, self.records.get()),
            };
            if n > capacity {
                return Err(Error::CapacityExceeded {
                    what: "graph tokens (static: MAX_NODES, dynamic: the network's max_agents)",
                    capacity,
                });
            }
            if n == 0 || ego >= n {
                return Err(Error::ShapeMismatch {
                    what: "graph tokens (at least the ego)",
                    expected: ego + 1,
                    got: n,
                });
            }
            let tokens = prefix(&mut ws.tokens, n * d)?;
            for (j, row) in tokens.chunks_exact_mut(d).enumerate() {
                let features: &[f32] = match branch.graph {
                    Graph::Static => input.static_tokens.get(j).map_or(&[], |t| t.as_slice()),
                    Graph::Dynamic => input.dynamic_tokens.get(j).map_or(&[], |t| t.as_slice()),
                };
                let rows = 0..branch.embed.weight.rows();
                linear_transposed_rows(p, &branch.embed.weight, rows, features, row, &mut ws.q)?;
                for (u, b) in row.iter_mut().zip(branch.embed.bias.iter()) {
                    *u += b;
                }
            }
            for weights in &branch.focus {
                focus(p, weights, tokens, n, d, ego, &mut ws.focus, &mut ws.q)?;
            }
            let layers = branch.encoders.len();
            let out = ws.merged.get_mut(offset..offset + d).ok_or(Error::BufferTooSmall {
                needed: offset + d,
                got: MAX_MERGED,
            })?;
            for (k, weights) in branch.encoders.iter().enumerate() {
                if k + 1 == layers {
                    encoder_layer_ego(p, weights, heads, tokens, n, d, ego, out, &mut ws.encoder, &mut ws.q)?;
                } else {
                    let scratch = full.as_deref_mut().ok_or(Error::InvalidConfig(
                        "more than one encoder layer: use forward_with and a FullLayerScratch",
                    ))?;
                    encoder_layer(p, weights, heads, tokens, n, d, scratch, &mut ws.q)?;
                }
            }
            offset += d;
        }
        let h = usize::from(cfg.hidden);
        let merged = ws.merged.get(..offset).unwrap_or(&[]);
        let x = prefix(&mut ws.hidden, h)?;
        self.weights.merge.forward(p, merged, x, &mut ws.q)?;
        relu(x);
        let inner = prefix(&mut ws.inner, h)?;
        self.weights.residual[0].forward(p, x, inner, &mut ws.q)?;
        relu(inner);
        let gates = prefix(&mut ws.gates, h)?;
        self.weights.residual[1].forward(p, inner, gates, &mut ws.q)?;
        for (xi, yi) in x.iter_mut().zip(gates.iter()) {
            *xi = (*xi + yi).max(0.0);
        }
        let gates = prefix(&mut ws.gates, 4 * h)?;
        let (hs, cs) = (prefix(&mut state.h, h)?, prefix(&mut state.c, h)?);
        lstm_cell(
            p,
            &self.weights.lstm.w_ih,
            &self.weights.lstm.w_hh,
            &self.weights.lstm.bias,
            x,
            hs,
            cs,
            gates,
            &mut ws.q,
        )?;
        let mut out = NetOutput {
            logits: [0.0; ACTIONS],
            value: 0.0,
            blocking: 0.0,
        };
        self.weights.policy.forward(p, hs, &mut out.logits, &mut ws.q)?;
        let mut one = [0.0];
        self.weights.value.forward(p, hs, &mut one, &mut ws.q)?;
        out.value = one[0];
        self.weights.blocking.forward(p, hs, &mut one, &mut ws.q)?;
        out.blocking = one[0];
        Ok(out)
    }

    /// The CNN on the local view, its output written to `ws.merged[..cnn_out]`. The two halves
    /// of the token buffer hold the activation maps.
    fn cnn(&self, p: Precision, input: &NetworkInput, ws: &mut Workspace) -> Result<(), Error> {
        let [c1, c2] = self.config.cnn_channels.map(usize::from);
        let cnn_out = usize::from(self.config.cnn_out);
        let (a, b) = ws.tokens.split_at_mut(MAX_TOKENS * MAX_EMBED / 2);
        let side = FOV_SIZE;
        let fov = prefix(a, FOV_CHANNELS * side * side)?;
        for (dst, src) in fov.chunks_exact_mut(side).zip(input.fov.iter().flatten()) {
            dst.copy_from_slice(src);
        }
        let shape = |i, o, s, k, pad| ConvShape {
            in_channels: i,
            out_channels: o,
            height: s,
            width: s,
            kernel: k,
            padding: pad,
        };
        let pooled = side / 2;
        let steps = [
            (shape(FOV_CHANNELS, c1, side, 3, 1), false),
            (shape(c1, c1, side, 3, 1), true),
            (shape(c1, c2, pooled, 3, 1), false),
            (shape(c2, c2, pooled, 3, 1), true),
        ];
        // Ping-pong between a and b: conv1 a→b, conv2 b→a, pool a→b, conv3 b→a, conv4 a→b,
        // pool b→a, conv5 a→merged.
        let (mut src, mut dst) = (a, b);
        for ((s, pool), layer) in steps.iter().zip(&self.weights.convs) {
            let len_in = s.in_channels * s.height * s.width;
            let len_out = s.out_channels * s.out_height() * s.out_width();
            let x = src.get(..len_in).ok_or(Error::BufferTooSmall {
                needed: len_in,
                got: src.len(),
            })?;
            let y = prefix(dst, len_out)?;
            conv2d(p, &layer.weight, &layer.bias, s, x, y, &mut ws.q)?;
            relu(y);
            core::mem::swap(&mut src, &mut dst);
            if *pool {
                let (oh, ow) = (s.out_height(), s.out_width());
                let x = src.get(..len_out).ok_or(Error::BufferTooSmall {
                    needed: len_out,
                    got: src.len(),
                })?;
                let y = prefix(dst, s.out_channels * (oh / 2) * (ow / 2))?;
                max_pool2(s.out_channels, oh, ow, x, y)?;
                core::mem::swap(&mut src, &mut dst);
            }
        }
        let last = shape(c2, cnn_out, pooled / 2, 2, 0);
        let x = src.get(..c2 * 4).ok_or(Error::BufferTooSmall {
            needed: c2 * 4,
            got: src.len(),
        })?;
        let y = prefix(&mut ws.merged, cnn_out)?;
        let conv5 = &self.weights.convs[4];
        conv2d(p, &conv5.weight, &conv5.bias, &last, x, y, &mut ws.q)?;
        relu(y);
        Ok(())
    }
}
