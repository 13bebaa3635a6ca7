//! Every weight of the network, declared once, in blob order, by the layer that reads it.
//!
//! [`Weights::read`] walks the network of a [`NetConfig`] and asks a [`TensorSource`] for each
//! layer's tensors; the layers ([`Linear`], [`FocusWeights`], [`EncoderWeights`],
//! [`LstmWeights`]) name and shape their own. Two sources answer: the weight blob (views of its
//! data, for the forward pass) and [`SpecTable`] (the declarations themselves, for
//! [`NetConfig::tensors`], which the blob is validated against and the trainer builds from).
//!
//! Blob order: `cnn.conv1..5`, `vector`, each graph's `embed`, then the focusing and encoder
//! layers of each graph that owns weights (one `graph.*` set when shared, else `static.*` and
//! `dynamic.*`), `merge`, `residual.fc1`, `residual.fc2`, `lstm`, `policy`, `value`, `blocking`.

use heapless::Vec;

use super::config::{ACTIONS, ConfigError, Graph, MAX_ENCODER_LAYERS, MAX_FOCUS_LAYERS, MAX_TENSORS, NetConfig};
use super::nn::encoder::EncoderWeights;
use super::nn::focus::FocusWeights;
use super::nn::lstm::LstmWeights;
use super::nn::{Linear, Matrix, TensorName, TensorSource, TensorSpec, Vector};
use crate::capacity::FOV_CHANNELS;

/// One graph's branch: its embedding, focusing layers and encoder layers.
#[derive(Debug, Clone)]
pub struct Branch<'a> {
    /// The graph it serves.
    pub graph: Graph,
    /// Token embedding, stored transposed `[features, d]`.
    pub embed: Linear<'a>,
    /// Attention-focusing layers, in order.
    pub focus: Vec<FocusWeights<'a>, MAX_FOCUS_LAYERS>,
    /// Encoder layers, in order.
    pub encoders: Vec<EncoderWeights<'a>, MAX_ENCODER_LAYERS>,
}

/// The weights of the whole network, layer by layer; see the [module docs](self).
#[derive(Debug, Clone)]
pub struct Weights<'a> {
    /// `cnn.conv1` … `cnn.conv5`, each `[out, in · kh · kw]`.
    pub convs: [Linear<'a>; 5],
    /// `vector`: the goal vector, `[vector_out, 4]`.
    pub vector: Linear<'a>,
    /// The switched-on graphs, static first.
    pub branches: Vec<Branch<'a>, 2>,
    /// `merge`: `[hidden, merged width]`.
    pub merge: Linear<'a>,
    /// `residual.fc1` and `residual.fc2`, both `[hidden, hidden]`.
    pub residual: [Linear<'a>; 2],
    /// `lstm`.
    pub lstm: LstmWeights<'a>,
    /// `policy`: `[5, hidden]`.
    pub policy: Linear<'a>,
    /// `value`: `[1, hidden]`.
    pub value: Linear<'a>,
    /// `blocking`: `[1, hidden]`.
    pub blocking: Linear<'a>,
}

impl<'a> Weights<'a> {
    /// Reads every tensor of `config` from `source`, in blob order. `config` must be valid
    /// ([`NetConfig::validate`]).
    pub fn read<S>(config: &NetConfig, source: &mut S) -> Result<Self, S::Error>
    where
        S: TensorSource<'a>,
        S::Error: From<ConfigError>,
    {
        let [c1, c2] = config.cnn_channels.map(usize::from);
        let cnn_out = usize::from(config.cnn_out);
        let conv = |source: &mut S, i: usize, outputs: usize, inputs: usize| {
            Linear::read(source, format_args!("cnn.conv{i}"), outputs, inputs)
        };
        let convs = [
            conv(source, 1, c1, FOV_CHANNELS * 9)?,
            conv(source, 2, c1, c1 * 9)?,
            conv(source, 3, c2, c1 * 9)?,
            conv(source, 4, c2, c2 * 9)?,
            conv(source, 5, cnn_out, c2 * 4)?,
        ];
        let vector = Linear::read(source, format_args!("vector"), usize::from(config.vector_out), 4)?;
        let d = usize::from(config.embed);
        let ffn = usize::from(config.ffn);
        let mut branches: Vec<Branch<'a>, 2> = Vec::new();
        for graph in config.graphs() {
            let p = graph.prefix();
            let branch = Branch {
                graph,
                // Stored transposed, `[features, d]`: applied with `linear_transposed_rows`.
                embed: Linear {
                    weight: source.read_transposed(format_args!("{p}.embed.weight"), graph.features(), d)?,
                    bias: source.read_vector(format_args!("{p}.embed.bias"), d)?,
                },
                focus: Vec::new(),
                encoders: Vec::new(),
            };
            branches.push(branch).map_err(|_| ConfigError::TooManyTensors)?;
        }
        let mut shared: Option<Branch<'a>> = None;
        for branch in branches.iter_mut() {
            if let Some(first) = &shared {
                branch.focus = first.focus.clone();
                branch.encoders = first.encoders.clone();
                continue;
            }
            let p = config.encoder_prefix(branch.graph);
            for k in 0..config.focus_layers {
                let layer = FocusWeights::read(source, format_args!("{p}.focus{k}"), d)?;
                branch
                    .focus
                    .push(layer)
                    .map_err(|_| layers_out_of_range("focus_layers", config.focus_layers, MAX_FOCUS_LAYERS))?;
            }
            for k in 0..config.encoder_layers {
                let layer = EncoderWeights::read(source, format_args!("{p}.encoder{k}"), d, ffn)?;
                branch
                    .encoders
                    .push(layer)
                    .map_err(|_| layers_out_of_range("encoder_layers", config.encoder_layers, MAX_ENCODER_LAYERS))?;
            }
            if config.share_encoder {
                shared = Some(branch.clone());
            }
        }
        let h = usize::from(config.hidden);
        Ok(Weights {
            convs,
            vector,
            branches,
            merge: Linear::read(source, format_args!("merge"), h, config.merged_width())?,
            residual: [
                Linear::read(source, format_args!("residual.fc1"), h, h)?,
                Linear::read(source, format_args!("residual.fc2"), h, h)?,
            ],
            lstm: LstmWeights::read(source, format_args!("lstm"), h, h)?,
            policy: Linear::read(source, format_args!("policy"), ACTIONS, h)?,
            value: Linear::read(source, format_args!("value"), 1, h)?,
            blocking: Linear::read(source, format_args!("blocking"), 1, h)?,
        })
    }
}

/// The error of more layers than a branch holds (a configuration that skipped
/// [`NetConfig::validate`]).
fn layers_out_of_range(field: &'static str, value: u8, max: usize) -> ConfigError {
    ConfigError::OutOfRange {
        field,
        value: usize::from(value),
        min: 0,
        max,
    }
}

/// The table of every tensor a configuration declares, in blob order: a [`TensorSource`] that
/// records each declaration and answers with empty views. About 48 bytes a tensor.
#[derive(Debug, Clone, Default)]
pub struct SpecTable {
    specs: Vec<TensorSpec, MAX_TENSORS>,
}

impl SpecTable {
    fn record(&mut self, spec: TensorSpec) -> Result<(), ConfigError> {
        self.specs.push(spec).map_err(|_| ConfigError::TooManyTensors)
    }
}

impl TensorSource<'static> for SpecTable {
    type Error = ConfigError;

    fn matrix(&mut self, spec: TensorSpec) -> Result<Matrix<'static>, ConfigError> {
        self.record(spec)?;
        Ok(Matrix::EMPTY)
    }

    fn vector(&mut self, spec: TensorSpec) -> Result<Vector<'static>, ConfigError> {
        self.record(spec)?;
        Ok(Vector::EMPTY)
    }

    fn name(&mut self, parts: core::fmt::Arguments<'_>) -> Result<TensorName, ConfigError> {
        TensorName::new(parts).ok_or(ConfigError::NameTooLong)
    }
}

impl NetConfig {
    /// Every tensor of the configuration, in blob order, as the layers declare them; see the
    /// [module docs](self).
    ///
    /// Errors: the [`ConfigError`] of [`validate`](Self::validate).
    pub fn tensors(&self) -> Result<Vec<TensorSpec, MAX_TENSORS>, ConfigError> {
        self.validate()?;
        let mut table = SpecTable::default();
        Weights::read(self, &mut table)?;
        Ok(table.specs)
    }
}
