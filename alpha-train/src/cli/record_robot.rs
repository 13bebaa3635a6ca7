//! `alpha record-robot`: record one robot's stream from a host simulation, with its decisions.

use std::path::PathBuf;
use std::str::FromStr;

use alpha_core::Thinning;
use alpha_core::blob::Blob;
use alpha_core::network::Network;
use alpha_core::robot::{ActionChoice, Unstick};
use alpha_train::eval::policy::{parse_probability, parse_unstick};
use alpha_train::model;
use alpha_train::model_policy::ModelSettings;
use alpha_train::robot_stream::{decision_line, record};
use alpha_train::shield::Shield;
use anyhow::{Context, anyhow};

use super::{InstanceArgs, PrecisionArg, TiesArg, flag_name, map_features, parse_count};

/// The arguments of `record-robot`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    instance: InstanceArgs,
    /// The weight blob every robot of the team runs; its stored precision is the precision of
    /// the run (an int8 blob runs int8, an f32 blob f32).
    #[arg(long)]
    blob: PathBuf,
    /// The robot whose stream is recorded (its id: its line in the scenario, from 0).
    #[arg(long, default_value_t = 0)]
    robot: usize,
    /// Steps to record (the episode runs on after the team is solved).
    #[arg(long, value_parser = parse_count)]
    steps: usize,
    /// How proposals become moves: none or veto (pibt replaces actions from outside the robot,
    /// so a stream cannot reproduce it).
    #[arg(long, default_value = "veto", value_parser = Shield::from_str)]
    shield: Shield,
    /// A robot that stood still off its goal for this many steps ranks its actions by distance
    /// until it reaches its goal (as `alpha sim --patience`); recorded in the stream's header.
    /// Default: never.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    patience: Option<u16>,
    /// A robot whose policy gives its choice a probability below this (0 to 1) ranks its
    /// actions by distance that step (as `alpha sim --confidence`); recorded in the stream's
    /// header. Default 0: the policy always leads.
    #[arg(long, value_parser = parse_probability)]
    confidence: Option<f32>,
    /// How the robot's rankings by distance order equal distances: random or free (the cells
    /// no other robot stands on first; as `alpha sim --ties`); recorded in the stream's header.
    /// Default random.
    #[arg(long, value_enum)]
    ties: Option<TiesArg>,
    /// K:T or K:T:M: a robot that stood still off its goal for K steps in a row, or went M
    /// steps without coming closer to it, draws its action at temperature T until it moves or
    /// comes closer (as `alpha sim --unstick`); recorded in the stream's header. Default: never.
    #[arg(long, value_parser = parse_unstick, value_name = "K:T[:M]")]
    unstick: Option<Unstick>,
    /// The stream file to write.
    #[arg(short, long)]
    output: PathBuf,
    /// Also write the robot's decisions here, one line a step as the firmware logs them.
    #[arg(long)]
    expected: Option<PathBuf>,
}

/// Runs `record-robot`.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    let (grid, instance) = args.instance.load()?;
    let bytes = model::load(&args.blob)?;
    let blob = Blob::read(&bytes).map_err(|e| anyhow!("{}: {e}", args.blob.display()))?;
    let precision = blob.precision();
    let network = Network::new(&blob).map_err(|e| anyhow!("{}: {e}", args.blob.display()))?;
    let map = map_features(&grid, Thinning::MedialAxis, &args.instance.map)?;
    let settings = ModelSettings {
        precision,
        choice: ActionChoice::Greedy,
        shield: args.shield,
        patience: args.patience.unwrap_or(0),
        confidence: args.confidence.unwrap_or(0.0),
        ties: args.ties.map_or(alpha_core::Ties::Random, alpha_core::Ties::from),
        unstick: args.unstick.unwrap_or(Unstick::OFF),
        ..ModelSettings::default()
    };
    let recording = record(
        &grid,
        map.graph.nodes(),
        &network,
        &instance,
        settings,
        args.robot,
        args.steps,
    )?;
    std::fs::write(&args.output, &recording.stream).with_context(|| format!("{}", args.output.display()))?;
    outln!(
        out,
        "wrote {} (robot {} of {}, {} steps, {} blob, shield {}, {} bytes)",
        args.output.display(),
        args.robot,
        instance.agents(),
        args.steps,
        flag_name(&PrecisionArg::from(precision)),
        args.shield,
        recording.stream.len()
    );
    if let Some(path) = &args.expected {
        let lines: String = recording
            .decisions
            .iter()
            .enumerate()
            .map(|(k, d)| decision_line(k, d) + "\n")
            .collect();
        std::fs::write(path, lines).with_context(|| format!("{}", path.display()))?;
        outln!(
            out,
            "wrote {} ({} decisions)",
            path.display(),
            recording.decisions.len()
        );
    }
    Ok(())
}
