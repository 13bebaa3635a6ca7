//! [`AlphaNet`]: the layers assembled in `alpha-core`'s order (its `config` module docs), over
//! the variables of a [`tch::nn::VarStore`] named and shaped as the blob's tensors.

mod attention;
mod cnn;
mod linear;
mod lstm;

use alpha_core::net_config::{Graph, Shape};
use alpha_core::observation::FeatureScales;
use alpha_core::{NetConfig, nn::Precision};
use tch::{Device, Kind, Tensor, nn};

use self::attention::{Encoder, Focus};
use self::cnn::Cnn;
use self::linear::{Embedding, Linear};
use self::lstm::LstmCell;
use super::{Batch, LstmBatch, TrainError};
use crate::model::{self, NamedTensor};

/// The network's variables in blob order, each under its dotted blob name (the var store's own
/// naming: `cnn.conv1.weight` is the variable `weight` of the path `cnn` / `conv1`).
#[derive(Debug)]
pub(crate) struct Params {
    vars: Vec<(String, Tensor)>,
}

impl Params {
    /// Creates a variable under `root` for each tensor of `tensors`, with the values given and the
    /// shape of `config`'s table; `tensors` must be the table's, in order.
    fn create(root: &nn::Path, config: &NetConfig, tensors: &[NamedTensor]) -> Result<Self, TrainError> {
        let specs = config.tensors()?;
        let mut vars = Vec::with_capacity(specs.len());
        for (i, spec) in specs.iter().enumerate() {
            let name = spec.name.as_str();
            let values = tensors
                .get(i)
                .filter(|t| t.name == name)
                .ok_or_else(|| TrainError::MissingTensor(name.to_owned()))?;
            let value = to_tensor(name, spec.shape, &values.values)?;
            let (dirs, last) = name.rsplit_once('.').unwrap_or(("", name));
            let mut path: Option<nn::Path> = None;
            for part in dirs.split('.').filter(|p| !p.is_empty()) {
                path = Some(path.as_ref().unwrap_or(root).sub(part));
            }
            let var = path
                .as_ref()
                .unwrap_or(root)
                .f_var_copy(last, &value.to_device(root.device()))?;
            vars.push((name.to_owned(), var));
        }
        Ok(Params { vars })
    }

    /// The variable `name` (sharing its storage and gradient).
    pub(crate) fn get(&self, name: &str) -> Result<Tensor, TrainError> {
        self.vars
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t.shallow_clone())
            .ok_or_else(|| TrainError::MissingTensor(name.to_owned()))
    }
}

/// `values` as a tensor of the stored `shape`.
fn to_tensor(name: &str, shape: Shape, values: &[f32]) -> Result<Tensor, TrainError> {
    let dims: Vec<i64> = match shape {
        Shape::Matrix { rows, cols } => vec![rows as i64, cols as i64],
        Shape::Vector { len } => vec![len as i64],
    };
    if values.len() != shape.len() {
        return Err(TrainError::Model(model::ModelError::TensorLength {
            name: name.to_owned(),
            expected: shape.len(),
            got: values.len(),
        }));
    }
    Ok(Tensor::from_slice(values).view(dims.as_slice()))
}

/// One graph's branch: embedding, focusing layers, encoder layers.
#[derive(Debug)]
struct Branch {
    graph: Graph,
    embed: Embedding,
    focus: Vec<Focus>,
    encoders: Vec<Encoder>,
}

/// The outputs of a batched forward pass.
#[derive(Debug)]
pub struct NetForward {
    /// Policy logits, `[B, 5]`, in [`Action::index`](alpha_core::Action::index) order.
    pub logits: Tensor,
    /// Value estimates, `[B]`.
    pub value: Tensor,
    /// Blocking logits, `[B]`.
    pub blocking: Tensor,
    /// The new LSTM states.
    pub state: LstmBatch,
}

/// The ALPHA network in tch; see the [module docs](super).
#[derive(Debug)]
pub struct AlphaNet {
    config: NetConfig,
    scales: FeatureScales,
    params: Params,
    cnn: Cnn,
    vector: Linear,
    branches: Vec<Branch>,
    merge: Linear,
    residual: [Linear; 2],
    lstm: LstmCell,
    policy: Linear,
    value: Linear,
    blocking: Linear,
}

impl AlphaNet {
    /// A network of `config` under `root`, initialised as `alpha model init --seed seed` (the
    /// weights of [`model::random_blob`], [`FeatureScales::default`]).
    ///
    /// Errors: an invalid configuration, or libtorch's.
    pub fn new(root: &nn::Path, config: &NetConfig, seed: u64) -> Result<Self, TrainError> {
        Self::from_blob(root, &model::random_blob(config, seed, Precision::F32)?)
    }

    /// A network under `root` with the configuration, feature scales and weights of the blob
    /// `bytes` (an int8 blob gives its dequantized weights).
    ///
    /// Errors: an invalid blob, or libtorch's.
    pub fn from_blob(root: &nn::Path, bytes: &[u8]) -> Result<Self, TrainError> {
        let blob = model::blob_tensors(bytes)?;
        let config = blob.config;
        let params = Params::create(root, &config, &blob.tensors)?;
        let mut branches = Vec::new();
        for graph in config.graphs() {
            let p = config.encoder_prefix(graph);
            branches.push(Branch {
                graph,
                embed: Embedding::new(&params, graph.prefix())?,
                focus: (0..config.focus_layers)
                    .map(|k| Focus::new(&params, &format!("{p}.focus{k}")))
                    .collect::<Result<_, _>>()?,
                encoders: (0..config.encoder_layers)
                    .map(|k| Encoder::new(&params, &format!("{p}.encoder{k}"), i64::from(config.heads)))
                    .collect::<Result<_, _>>()?,
            });
        }
        Ok(AlphaNet {
            config,
            scales: blob.scales,
            cnn: Cnn::new(&params)?,
            vector: Linear::new(&params, "vector")?,
            branches,
            merge: Linear::new(&params, "merge")?,
            residual: [
                Linear::new(&params, "residual.fc1")?,
                Linear::new(&params, "residual.fc2")?,
            ],
            lstm: LstmCell::new(&params, "lstm")?,
            policy: Linear::new(&params, "policy")?,
            value: Linear::new(&params, "value")?,
            blocking: Linear::new(&params, "blocking")?,
            params,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NetConfig {
        &self.config
    }

    /// The feature scales the inputs are normalised with (stored in every exported blob).
    pub fn feature_scales(&self) -> &FeatureScales {
        &self.scales
    }

    /// The network's variables in blob order, with their blob names (for an optimizer or a
    /// checkpoint; the var store holds the same tensors).
    pub fn variables(&self) -> impl Iterator<Item = (&str, &Tensor)> {
        self.params.vars.iter().map(|(n, t)| (n.as_str(), t))
    }

    /// Every variable as named f32 values, in blob order.
    ///
    /// Errors: libtorch's.
    pub fn named_tensors(&self) -> Result<Vec<NamedTensor>, TrainError> {
        self.params
            .vars
            .iter()
            .map(|(name, t)| {
                let flat = t
                    .detach()
                    .to_device(Device::Cpu)
                    .to_kind(Kind::Float)
                    .contiguous()
                    .view([-1]);
                Ok(NamedTensor {
                    name: name.clone(),
                    values: Vec::<f32>::try_from(&flat)?,
                })
            })
            .collect()
    }

    /// The network as an f32 blob file that `alpha-core` reads
    /// ([`model::quantize_blob`] makes the int8 one).
    ///
    /// Errors: a non-finite weight (the blob would be refused), or libtorch's.
    pub fn to_blob(&self) -> Result<Vec<u8>, TrainError> {
        Ok(model::f32_blob(&self.config, &self.scales, &self.named_tensors()?)?)
    }

    /// Overwrites every weight (and the feature scales) with those of the blob `bytes`, keeping
    /// the variables (an optimizer built on them stays valid): resuming or fine-tuning.
    ///
    /// Errors: an invalid blob, [`TrainError::ConfigMismatch`] for another configuration, or
    /// libtorch's.
    pub fn load_blob(&mut self, bytes: &[u8]) -> Result<(), TrainError> {
        let blob = model::blob_tensors(bytes)?;
        if blob.config != self.config {
            return Err(TrainError::ConfigMismatch);
        }
        let specs = self.config.tensors()?;
        tch::no_grad(|| -> Result<(), TrainError> {
            for ((spec, (name, var)), values) in specs.iter().zip(&self.params.vars).zip(&blob.tensors) {
                let value = to_tensor(name, spec.shape, &values.values)?;
                var.shallow_clone().f_copy_(&value.to_device(var.device()))?;
            }
            Ok(())
        })?;
        self.scales = blob.scales;
        Ok(())
    }

    /// The forward pass of a batch from the LSTM states `state`; see [`NetForward`]. The inputs
    /// must hold at most K intent records (`config().max_agents`), as `alpha-core` builds them
    /// for this network ([`NetConfig::intent_records`]), the check `alpha-core`'s forward makes.
    ///
    /// Errors: [`TrainError::Shape`] for states that are not `[B, hidden]`, or inputs with more
    /// than K dynamic tokens.
    pub fn forward(&self, batch: &Batch, state: &LstmBatch) -> Result<NetForward, TrainError> {
        let b = batch.len();
        let tokens = batch.dynamic_tokens.size();
        let k = i64::from(self.config.max_agents);
        if tokens.get(1).is_some_and(|&nd| nd > k) {
            return Err(TrainError::Shape {
                what: "dynamic tokens (at most the network's max_agents)",
                expected: vec![b, k, tokens.get(2).copied().unwrap_or(0)],
                got: tokens,
            });
        }
        let expected = vec![b, i64::from(self.config.hidden)];
        for (what, t) in [("lstm h", &state.h), ("lstm c", &state.c)] {
            if t.size() != expected {
                return Err(TrainError::Shape {
                    what,
                    expected,
                    got: t.size(),
                });
            }
        }
        let mut parts = vec![self.cnn.forward(&batch.fov), self.vector.forward(&batch.vector).relu()];
        let dynamic_ego = Tensor::zeros([b], (Kind::Int64, batch.vector.device()));
        for branch in &self.branches {
            let (tokens, mask, ego) = match branch.graph {
                Graph::Static => (&batch.static_tokens, &batch.static_mask, &batch.static_ego),
                Graph::Dynamic => (&batch.dynamic_tokens, &batch.dynamic_mask, &dynamic_ego),
            };
            let mut u = branch.embed.forward(tokens);
            for layer in &branch.focus {
                u = layer.forward(&u, mask, ego);
            }
            let last = branch.encoders.len().saturating_sub(1);
            for (k, layer) in branch.encoders.iter().enumerate() {
                u = layer.forward(&u, mask, (k == last).then_some(ego));
            }
            parts.push(u);
        }
        let x = self.merge.forward(&Tensor::cat(&parts, 1)).relu();
        let inner = self.residual[0].forward(&x).relu();
        let x = (&x + self.residual[1].forward(&inner)).relu();
        let (h, c) = self.lstm.forward(&x, &state.h, &state.c);
        Ok(NetForward {
            logits: self.policy.forward(&h),
            value: self.value.forward(&h).squeeze_dim(-1),
            blocking: self.blocking.forward(&h).squeeze_dim(-1),
            state: LstmBatch { h, c },
        })
    }
}
