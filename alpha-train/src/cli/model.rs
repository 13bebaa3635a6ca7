//! `alpha model`: create, describe, check, change (the intent records seen) and quantize network
//! weight blobs.

use std::path::{Path, PathBuf};

use alpha_core::Thinning;
use alpha_core::blob::Blob;
use alpha_core::capacity::{DEFAULT_INTENT_HORIZON, MAX_AGENTS};
use alpha_core::net_config::NetConfig;
use alpha_core::network::{LstmState, Network, Workspace};
use alpha_core::nn::Precision;
use alpha_core::nn::encoder::FullLayerScratch;
use alpha_core::observation::{FeatureScales, IntentRecords, NetworkInput};
use alpha_train::features::TeamObserver;
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::sample_instance;
use alpha_train::model;
use alpha_train::sim::Simulator;
use anyhow::{Context, anyhow, bail};
use clap::Subcommand;

use super::{PrecisionArg, flag_name};

/// The `model` subcommands.
#[derive(Subcommand, Debug)]
pub enum Args {
    /// Write a blob of seeded random weights for the default network configuration (the same
    /// seed gives the same bytes): matrices and biases uniform in ±1/√fan-in, LayerNorm gains 1
    /// and shifts 0. Int8 blobs are quantized with one scale per stored row.
    ///
    ///   alpha model init --seed 1 -o m.blob
    ///   alpha model init --seed 1 --precision f32 -o m-f32.blob
    #[command(verbatim_doc_comment)]
    Init {
        /// Seed of every random weight.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Storage of the weight matrices.
        #[arg(long, value_enum, default_value_t = PrecisionArg::Int8)]
        precision: PrecisionArg,
        /// Output blob file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Print a blob's network configuration, parameter count, sizes (file, and the tensor bytes at
    /// f32 and int8) and the multiply-accumulates of one decision.
    ///
    ///   alpha model info m.blob
    ///   alpha model info m.blob --agents 128 --nodes 50 --tensors
    ///   alpha model info m.blob --json
    #[command(verbatim_doc_comment)]
    Info {
        /// The blob file.
        blob: PathBuf,
        /// Team size for the MAC count: the network sees min(agents, K) intent records (its
        /// own included; K is the configuration's max_agents).
        #[arg(long, default_value_t = 64)]
        agents: usize,
        /// Static-graph tokens (map nodes, ego and goal included) for the MAC count.
        #[arg(long, default_value_t = 50)]
        nodes: usize,
        /// Also list every tensor: name, shape, storage and bytes.
        #[arg(long)]
        tensors: bool,
        /// Print the configuration, the feature scales, the parameter count and the tensor
        /// table (name, stored shape, transposed) as one JSON object instead.
        #[arg(long)]
        json: bool,
    },
    /// Validate a blob (magic, version, checksum, every shape against the configuration) and
    /// run one forward pass on a generated observation at every precision the blob supports.
    /// Prints OK, or the error, and exits non-zero on failure.
    ///
    ///   alpha model check m.blob
    #[command(verbatim_doc_comment)]
    Check {
        /// The blob file.
        blob: PathBuf,
    },
    /// Write a copy of a blob with one setting of its network configuration changed, the
    /// weights untouched (an int8 blob stays int8, byte for byte).
    ///
    /// --intent-records K sets how many intent records the network sees: its own record and
    /// the K − 1 others nearest to it (Manhattan distance between the records' cells, ties by
    /// the lower id); K is the configuration's max_agents, 1..=128, and 128 (the default) sees
    /// every record of the largest team. No weight's shape depends on K, so a trained model can
    /// be measured at another K without retraining. A model trained on small teams never saw
    /// more records than its team size: cutting K to about that size can help it in larger
    /// teams. The robot, the simulator and the trainer all read K from the blob; to train at a
    /// K, set `[network] max_agents = K` in the training configuration instead.
    ///
    ///   alpha model set --intent-records 8 alpha-room.blob -o alpha-room-k8.blob
    ///   alpha eval --suite paper-room --block "room 40x40" --agents 64 --policy model:alpha-room-k8.blob@int8@pibt
    #[command(verbatim_doc_comment)]
    Set {
        /// The blob file to copy.
        input: PathBuf,
        /// K: the intent records the network sees, its own included (1..=128).
        #[arg(long, value_name = "K")]
        intent_records: usize,
        /// Output blob file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Quantize an f32 blob to int8: symmetric, one scale per stored row (s = max|w| / 127),
    /// weights rounded half away from zero; vectors stay f32.
    ///
    ///   alpha model quantize m-f32.blob -o m.blob
    #[command(verbatim_doc_comment)]
    Quantize {
        /// The f32 blob file.
        input: PathBuf,
        /// Output int8 blob file.
        #[arg(short, long)]
        output: PathBuf,
    },
}

/// Runs a `model` subcommand.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    match args {
        Args::Init {
            seed,
            precision,
            output,
        } => {
            let config = NetConfig::default();
            let bytes = model::random_blob(&config, seed, precision.into())?;
            model::write(&output, &bytes)?;
            outln!(
                out,
                "wrote {} ({} blob, seed {seed}, {} parameters, {} bytes)",
                output.display(),
                flag_name(&precision),
                config.parameters()?,
                bytes.len()
            );
            Ok(())
        }
        Args::Info {
            blob,
            agents,
            nodes,
            tensors,
            json: false,
        } => model_info(&blob, agents, nodes, tensors, out),
        Args::Info { blob, json: true, .. } => model_info_json(&blob, out),
        Args::Check { blob } => model_check(&blob, out),
        Args::Set {
            input,
            intent_records,
            output,
        } => {
            let bytes = model::load(&input)?;
            let before = Blob::read(&bytes).map_err(blob_error(&input))?.config().max_agents;
            let set = model::set_intent_records(&bytes, intent_records)
                .with_context(|| format!("{}: cannot set --intent-records {intent_records}", input.display()))?;
            model::write(&output, &set)?;
            outln!(
                out,
                "wrote {} (intent records seen: {intent_records}, was {before}; weights unchanged, {} bytes)",
                output.display(),
                set.len()
            );
            Ok(())
        }
        Args::Quantize { input, output } => {
            let bytes = model::load(&input)?;
            let int8 = model::quantize_blob(&bytes).with_context(|| format!("{}: cannot quantize", input.display()))?;
            model::write(&output, &int8)?;
            outln!(
                out,
                "wrote {} (int8 blob, {} bytes; the f32 blob has {})",
                output.display(),
                int8.len(),
                bytes.len()
            );
            Ok(())
        }
    }
}

/// A typed blob error, prefixed with the file.
fn blob_error<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow!("{}: {e}", path.display())
}

fn model_info(path: &Path, agents: usize, nodes: usize, tensors: bool, out: &mut String) -> anyhow::Result<()> {
    let bytes = model::load(path)?;
    let blob = Blob::read(&bytes).map_err(blob_error(path))?;
    let c = *blob.config();
    if !(1..=MAX_AGENTS).contains(&agents) {
        bail!("--agents {agents} is outside 1..={MAX_AGENTS} (the largest team, MAX_AGENTS)");
    }
    let records = agents.min(usize::from(c.max_agents));
    if !(1..=usize::from(c.max_nodes)).contains(&nodes) {
        bail!(
            "--nodes {nodes} is outside 1..={} (the network's max_nodes)",
            c.max_nodes
        );
    }
    let scales = blob.feature_scales();
    outln!(
        out,
        "{}: {} blob, {} bytes",
        path.display(),
        flag_name(&PrecisionArg::from(blob.precision())),
        bytes.len()
    );
    outln!(out, "configuration:");
    let on = |b: bool| if b { "yes" } else { "no" };
    let rows: [(&str, String); 15] = [
        ("cnn_channels", format!("{}, {}", c.cnn_channels[0], c.cnn_channels[1])),
        ("cnn_out", c.cnn_out.to_string()),
        ("vector_out", c.vector_out.to_string()),
        ("embed", c.embed.to_string()),
        ("heads", c.heads.to_string()),
        ("ffn", c.ffn.to_string()),
        ("focus_layers", c.focus_layers.to_string()),
        ("encoder_layers", c.encoder_layers.to_string()),
        ("share_encoder", on(c.share_encoder).to_owned()),
        ("use_static", on(c.use_static).to_owned()),
        ("use_dynamic", on(c.use_dynamic).to_owned()),
        ("hidden", c.hidden.to_string()),
        ("max_nodes", c.max_nodes.to_string()),
        ("max_agents", format!("{} (K, the intent records seen)", c.max_agents)),
        ("fov", c.fov.to_string()),
    ];
    for (name, value) in rows {
        outln!(out, "  {name:<16} {value}");
    }
    outln!(
        out,
        "feature scales: distance {} cells, variance {} cells²",
        scales.distance,
        scales.variance
    );
    outln!(out, "parameters {}", c.parameters()?);
    outln!(
        out,
        "tensor bytes: f32 {}, int8 {}",
        model::payload_bytes(&c, Precision::F32)?,
        model::payload_bytes(&c, Precision::Int8)?
    );
    let seen = if records < agents {
        format!(" (the network sees {records} intent records)")
    } else {
        String::new()
    };
    outln!(
        out,
        "MACs per decision at {agents} agents and {nodes} nodes{seen}: {}",
        c.macs(records, nodes)
    );
    if tensors {
        outln!(out, "{:<32} {:>10} {:>5} {:>8}", "tensor", "shape", "type", "bytes");
        for t in blob.tensors() {
            let shape: Vec<String> = t.shape.iter().map(u32::to_string).collect();
            let storage = if t.scales.is_empty() { "f32" } else { "int8" };
            outln!(
                out,
                "{:<32} {:>10} {:>5} {:>8}",
                t.name,
                shape.join("×"),
                storage,
                t.data.len() + t.scales.len()
            );
        }
    }
    Ok(())
}

/// `model info --json`: the configuration, the feature scales, the parameter count and
/// [`model::tensor_table`], one JSON object.
fn model_info_json(path: &Path, out: &mut String) -> anyhow::Result<()> {
    let bytes = model::load(path)?;
    let blob = Blob::read(&bytes).map_err(blob_error(path))?;
    let config = *blob.config();
    let scales = blob.feature_scales();
    let value = serde_json::json!({
        "precision": flag_name(&PrecisionArg::from(blob.precision())),
        "config": config,
        "feature_scales": { "distance": scales.distance, "variance": scales.variance },
        "parameters": config.parameters()?,
        "tensors": model::tensor_table(&config)?,
    });
    outln!(out, "{}", serde_json::to_string_pretty(&value)?);
    Ok(())
}

/// The observation `model check` runs the network on: agent 0 at its start, on a 20 × 20 room
/// map (seed 1) with 8 agents (seed 1), built by the simulator's observation code.
fn check_input(scales: &FeatureScales, records: IntentRecords) -> anyhow::Result<NetworkInput> {
    let grid = generate(MapKind::Room, 20, 1)?;
    let instance = sample_instance(&grid, 8, 1)?;
    let mut observer = TeamObserver::new(&grid, instance.goals(), Thinning::MedialAxis, DEFAULT_INTENT_HORIZON)?;
    let sim = Simulator::new(grid.clone(), &instance, Default::default())?;
    let intents = observer.intents(&sim)?;
    Ok(observer.observe(&sim, &intents, 0)?.normalise(scales, records))
}

fn model_check(path: &Path, out: &mut String) -> anyhow::Result<()> {
    let bytes = model::load(path)?;
    let blob = Blob::read(&bytes).map_err(blob_error(path))?;
    let network = Network::new(&blob).map_err(blob_error(path))?;
    let input =
        check_input(network.feature_scales(), network.intent_records()).context("building the check observation")?;
    let precisions: &[Precision] = match blob.precision() {
        Precision::Int8 => &[Precision::Int8, Precision::F32],
        Precision::F32 => &[Precision::F32],
    };
    let mut workspace = Box::new(Workspace::default());
    let mut full = Box::new(FullLayerScratch::new());
    for &p in precisions {
        let mut state = LstmState::default();
        let o = network
            .forward_with(p, &input, &mut state, &mut workspace, &mut full)
            .map_err(blob_error(path))?;
        if !(o.logits.iter().all(|l| l.is_finite()) && o.value.is_finite() && o.blocking.is_finite()) {
            bail!(
                "{}: the {} forward pass gave non-finite outputs (logits {:?}, value {}, blocking {})",
                path.display(),
                flag_name(&PrecisionArg::from(p)),
                o.logits,
                o.value,
                o.blocking
            );
        }
        outln!(
            out,
            "{:<4} forward pass: logits [{}], value {:.4}, blocking logit {:.4}",
            flag_name(&PrecisionArg::from(p)),
            o.logits.map(|l| format!("{l:.4}")).join(", "),
            o.value,
            o.blocking
        );
    }
    outln!(out, "{}: OK", path.display());
    Ok(())
}
