//! The policies an evaluation compares: their `--policy` spelling, their identity in the tables,
//! and how each one is made for an episode.

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Duration;

use alpha_core::capacity::{DEFAULT_INTENT_HORIZON, MAX_INTENT_HORIZON};
use alpha_core::nn::Precision;
use alpha_core::robot::{ActionChoice, Fallback, Unstick};
use alpha_core::{Blob, PriorityTieBreak, Ties};
use serde::{Deserialize, Serialize};

use crate::model::{self, ModelError};
use crate::shield::{
    DEFAULT_ESCAPE_PERIOD, DEFAULT_ESCAPE_RADIUS, DEFAULT_ESCAPE_STILL, EscapeSettings, MAX_ESCAPE_PERIOD, Shield,
};

/// A planner whose plan an `expert:` policy executes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Expert {
    /// LaCAM, first solution.
    Lacam,
    /// LaCAM*, refined until the time limit.
    LacamStar,
    /// LaCAM refined by LNS until the time limit.
    LacamLns,
    /// ODrM* with inflation [`EXPERT_ODRM_EPS`].
    Odrm,
}

/// ODrM*'s inflation in an `expert:odrm` policy.
pub const EXPERT_ODRM_EPS: f64 = 2.0;

impl Expert {
    /// The planner this policy runs (ODrM\* at [`EXPERT_ODRM_EPS`]).
    pub const fn planner(self) -> crate::data::Expert {
        match self {
            Expert::Lacam => crate::data::Expert::Lacam,
            Expert::LacamStar => crate::data::Expert::LacamStar,
            Expert::LacamLns => crate::data::Expert::LacamLns,
            Expert::Odrm => crate::data::Expert::Odrm { eps: EXPERT_ODRM_EPS },
        }
    }

    /// The `expert:` suffix: `lacam`, `lacam-star`, `lacam-lns` or `odrm`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Expert::Lacam => "lacam",
            Expert::LacamStar => "lacam-star",
            Expert::LacamLns => "lacam-lns",
            Expert::Odrm => "odrm",
        }
    }
}

/// A learned policy: a blob and how its robots run.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    /// The blob file.
    pub path: PathBuf,
    /// Arithmetic of the forward pass.
    pub precision: Precision,
    /// Greedy or seeded sampled actions.
    pub choice: ActionChoice,
    /// How proposals become moves.
    pub shield: Shield,
    /// Steps a robot may stand still off its goal before it ranks its actions by distance, as
    /// plain PIBT does ([`alpha_core::robot::RobotConfig::patience`]); 0: never.
    pub patience: u16,
    /// How the actions after the policy's choice are ranked for the PIBT shield
    /// ([`alpha_core::robot::RobotConfig::fallback`]).
    pub fallback: Fallback,
    /// How the robots' rankings by distance break ties ([`alpha_core::robot::RobotConfig::ties`]).
    pub ties: Ties,
    /// The least probability of the policy's choice for it to lead; below, the robot ranks by
    /// distance that step ([`alpha_core::robot::RobotConfig::confidence`]); 0: always leads.
    pub confidence: f32,
    /// Draws from a flattened policy for a robot standing still off its goal
    /// ([`alpha_core::robot::RobotConfig::unstick`]); off by default.
    pub unstick: Unstick,
    /// Cells of the shortest path an intent record summarises: the horizon the model was
    /// trained with (default [`DEFAULT_INTENT_HORIZON`]).
    pub horizon: usize,
    /// Under the PIBT shield: plan escapes for stuck robots ([`crate::shield::PibtShield::with_escape`]).
    pub escape: Option<EscapeSettings>,
    /// Under the PIBT shield: how robots of equal priority are ordered
    /// ([`crate::shield::PibtShield::with_tie_break`]).
    pub priority: PriorityTieBreak,
}

/// One `--policy` of `alpha eval`.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicySpec {
    /// Every agent follows its own shortest path, through a shield: `none` (the simulator
    /// stops collisions), `veto` (a blocked agent waits) or `pibt` (plain PIBT with
    /// shortest-path preferences, spelled `pibt`).
    ShortestPath(Shield),
    /// Plain PIBT with options: escapes for stuck agents ([`crate::shield::PibtShield::with_escape`]),
    /// spelled `pibt@escape:N`, `pibt@escape:N:R`, `pibt@escape:N:R:S` or `pibt@escape:N:R:S:P`,
    /// its ties, `pibt@ties:free` ([`crate::policy::Pibt::with_ties`]), and the order of equal
    /// priorities, `pibt@priority:distance` ([`crate::policy::Pibt::with_tie_break`]).
    Pibt(PibtOptions),
    /// Execute an expert planner's plan, solved first within the time limit.
    Expert(Expert),
    /// The learned policy.
    Model(ModelSpec),
}

/// What `pibt@…` adds to plain PIBT.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PibtOptions {
    /// Plan escapes for stuck agents.
    pub escape: Option<EscapeSettings>,
    /// How equal distances are ranked.
    pub ties: Ties,
    /// How agents of equal priority are ordered.
    pub priority: PriorityTieBreak,
}

/// The `--policy` values, for messages.
pub const POLICY_HELP: &str = "shortest-path[@none|@veto|@pibt], \
     pibt[@escape:N[:R[:S[:P]]]][@ties:free][@priority:distance], \
     expert:lacam, expert:lacam-star, expert:lacam-lns, expert:odrm or \
     model:FILE[@f32|@int8][@greedy|@sampled:SEED[:T]][@none|@veto|@pibt][@patience:N][@fallback:distance]\
     [@ties:free][@confidence:P][@unstick:K:T[:M]][@escape:N[:R[:S[:P]]]][@priority:distance][@horizon:N]";

impl PolicySpec {
    /// Parses a `--policy` value. A model's options follow the file name, each after an `@`,
    /// in any order: `@f32` / `@int8` (default int8), `@greedy` / `@sampled:SEED` /
    /// `@sampled:SEED:T` (temperature T, default 1; default greedy), the shield `@none` /
    /// `@veto` / `@pibt` (default veto; `@paper` is accepted for `@none` and `@onboard` for
    /// `@veto`, the names of earlier runs), and `@patience:N` (a robot that stood still off its
    /// goal for N steps ranks its actions by distance until it reaches its goal; default 0,
    /// never), `@fallback:distance` (the actions after the policy's choice ranked by distance,
    /// as plain PIBT ranks them, instead of by probability: `@fallback:policy`, the default),
    /// `@ties:free` (those rankings by distance put the cells another robot stands on after the
    /// free ones of equal distance: `@ties:random`, the default, as plain PIBT), `@confidence:P`
    /// (a robot whose policy gives its choice a probability below P ranks its actions by
    /// distance that step; default 0, the policy always leads), `@unstick:K:T` or
    /// `@unstick:K:T:M` (a robot that stood still off its goal for K steps in a row draws its
    /// action at temperature T until it moves, greedy or not, and with M one that went M steps
    /// off its goal without coming closer, until it does; default off), `@escape:N`, `@escape:N:R`,
    /// `@escape:N:R:S` or `@escape:N:R:S:P` (with `@pibt`: a robot that has not come closer to
    /// its goal for N steps, has stood on one cell off its goal for S steps in a row, or whose
    /// cells repeat with a period of at most P steps, gets an escape plan for itself and the
    /// robots within R steps; defaults [`DEFAULT_ESCAPE_RADIUS`], [`DEFAULT_ESCAPE_STILL`] and
    /// [`DEFAULT_ESCAPE_PERIOD`]), `@priority:distance` (with `@pibt`: among robots off their
    /// goals for as many steps, the one whose goal was farther at the start goes first, as
    /// LaCAM orders them; `@priority:index`, the default, as plain PIBT), and `@horizon:N` (the
    /// intent horizon the model was trained with, default [`DEFAULT_INTENT_HORIZON`]).
    /// `shortest-path` takes a shield too (default none); `shortest-path@pibt` is `pibt`, and
    /// `pibt@escape:N[:R[:S[:P]]]`, `pibt@ties:free` and `pibt@priority:distance` are plain PIBT
    /// with escapes, with free cells first among equal distances and with the start distance
    /// breaking equal priorities.
    pub fn parse(s: &str) -> Result<PolicySpec, String> {
        if let Some(option) = s
            .strip_prefix("pibt@")
            .or_else(|| s.strip_prefix("shortest-path@pibt@"))
        {
            let mut options = PibtOptions::default();
            for option in option.split('@') {
                match option {
                    _ if option.starts_with("ties:") => options.ties = parse_ties(s, option)?,
                    _ if option.starts_with("escape:") => options.escape = Some(parse_escape(s, option)?),
                    _ if option.starts_with("priority:") => options.priority = parse_priority(s, option)?,
                    _ => {
                        return Err(format!(
                            "'{s}': pibt takes only @escape:N[:R[:S[:P]]], @ties:free and @priority:distance"
                        ));
                    }
                }
            }
            return Ok(PolicySpec::Pibt(options));
        }
        match s {
            "shortest-path" | "shortest-path@none" => return Ok(PolicySpec::ShortestPath(Shield::None)),
            "shortest-path@veto" => return Ok(PolicySpec::ShortestPath(Shield::Veto)),
            "pibt" | "shortest-path@pibt" => return Ok(PolicySpec::ShortestPath(Shield::Pibt)),
            "expert:lacam" => return Ok(PolicySpec::Expert(Expert::Lacam)),
            "expert:lacam-star" => return Ok(PolicySpec::Expert(Expert::LacamStar)),
            "expert:lacam-lns" => return Ok(PolicySpec::Expert(Expert::LacamLns)),
            "expert:odrm" => return Ok(PolicySpec::Expert(Expert::Odrm)),
            _ => {}
        }
        let Some(rest) = s.strip_prefix("model:") else {
            return Err(format!("'{s}' is not a policy: use {POLICY_HELP}"));
        };
        let mut spec = ModelSpec {
            path: PathBuf::new(),
            precision: Precision::Int8,
            choice: ActionChoice::Greedy,
            shield: Shield::Veto,
            patience: 0,
            fallback: Fallback::Policy,
            ties: Ties::Random,
            confidence: 0.0,
            unstick: Unstick::OFF,
            horizon: DEFAULT_INTENT_HORIZON,
            escape: None,
            priority: PriorityTieBreak::Index,
        };
        // Options are taken from the end, so that a file name may itself hold an `@`.
        let mut path = rest;
        while let Some((head, option)) = path.rsplit_once('@') {
            match option {
                "f32" => spec.precision = Precision::F32,
                "int8" => spec.precision = Precision::Int8,
                "greedy" => spec.choice = ActionChoice::Greedy,
                "none" | "paper" => spec.shield = Shield::None,
                "veto" | "onboard" => spec.shield = Shield::Veto,
                "pibt" => spec.shield = Shield::Pibt,
                _ => match option.strip_prefix("sampled:") {
                    Some(sampling) => spec.choice = parse_sampled(s, sampling)?,
                    None if option.starts_with("patience:") => spec.patience = parse_patience(s, option)?,
                    None if option.starts_with("horizon:") => spec.horizon = parse_horizon(s, option)?,
                    None if option.starts_with("fallback:") => spec.fallback = parse_fallback(s, option)?,
                    None if option.starts_with("ties:") => spec.ties = parse_ties(s, option)?,
                    None if option.starts_with("confidence:") => spec.confidence = parse_confidence(s, option)?,
                    None if option.starts_with("escape:") => spec.escape = Some(parse_escape(s, option)?),
                    None if option.starts_with("priority:") => spec.priority = parse_priority(s, option)?,
                    None if option.starts_with("unstick:") => spec.unstick = parse_unstick_option(s, option)?,
                    None if option.is_empty() || head.is_empty() => {
                        return Err(format!("'{s}': '@{option}' is not a model option ({POLICY_HELP})"));
                    }
                    None => break,
                },
            }
            path = head;
        }
        if path.is_empty() {
            return Err(format!("'{s}': model: needs a blob file, e.g. model:alpha.blob@int8"));
        }
        if spec.escape.is_some() && spec.shield != Shield::Pibt {
            return Err(format!("'{s}': @escape needs the PIBT shield: add @pibt"));
        }
        if spec.priority != PriorityTieBreak::Index && spec.shield != Shield::Pibt {
            return Err(format!("'{s}': @priority needs the PIBT shield: add @pibt"));
        }
        spec.path = PathBuf::from(path);
        Ok(PolicySpec::Model(spec))
    }

    /// Whether the policy plans first (and so takes `--time-limit`).
    pub fn plans(&self) -> bool {
        matches!(self, PolicySpec::Expert(_))
    }

    /// The shield of a shortest-path or model policy (`None` for an expert's plan).
    pub fn shield(&self) -> Option<Shield> {
        match self {
            PolicySpec::ShortestPath(shield) => Some(*shield),
            PolicySpec::Pibt(_) => Some(Shield::Pibt),
            PolicySpec::Model(m) => Some(m.shield),
            PolicySpec::Expert(_) => None,
        }
    }
}

/// Parses the `SEED` or `SEED:T` of a `@sampled:` option of the policy `policy`.
fn parse_sampled(policy: &str, sampling: &str) -> Result<ActionChoice, String> {
    let (seed, temperature) = sampling.split_once(':').unwrap_or((sampling, "1"));
    let seed = seed
        .parse()
        .map_err(|_| format!("'{policy}': @sampled:SEED needs an integer seed, not '{seed}'"))?;
    let temperature = parse_temperature(temperature)
        .map_err(|e| format!("'{policy}': @sampled:SEED:T needs a positive temperature T: {e}"))?;
    Ok(ActionChoice::Sampled { seed, temperature })
}

/// Parses a sampling temperature: a finite positive number (what [`alpha_core::robot::Robot::new`]
/// accepts), for `@sampled:SEED:T` here and `alpha sim --temperature`.
pub fn parse_temperature(s: &str) -> Result<f32, String> {
    s.parse()
        .ok()
        .filter(|t: &f32| t.is_finite() && *t > 0.0)
        .ok_or_else(|| format!("'{s}' is not a temperature: give a positive number, e.g. 0.5"))
}

/// Parses the `horizon:N` option of the policy `policy`: 1 to [`MAX_INTENT_HORIZON`] cells.
fn parse_horizon(policy: &str, option: &str) -> Result<usize, String> {
    let cells = option.trim_start_matches("horizon:");
    cells
        .parse()
        .ok()
        .filter(|n: &usize| (1..=MAX_INTENT_HORIZON).contains(n))
        .ok_or_else(|| {
            format!(
                "'{policy}': @horizon:N needs a whole number of cells from 1 to {MAX_INTENT_HORIZON}, not '{cells}'"
            )
        })
}

/// Parses the `fallback:policy` or `fallback:distance` option of the policy `policy`.
fn parse_fallback(policy: &str, option: &str) -> Result<Fallback, String> {
    match option {
        "fallback:policy" => Ok(Fallback::Policy),
        "fallback:distance" => Ok(Fallback::Distance),
        _ => Err(format!(
            "'{policy}': '@{option}' is not a fallback: use @fallback:policy or @fallback:distance"
        )),
    }
}

/// Parses the `ties:random` or `ties:free` option of the policy `policy`.
fn parse_ties(policy: &str, option: &str) -> Result<Ties, String> {
    match option {
        "ties:random" => Ok(Ties::Random),
        "ties:free" => Ok(Ties::Free),
        _ => Err(format!(
            "'{policy}': '@{option}' is not a tie order: use @ties:random or @ties:free"
        )),
    }
}

/// Parses the `priority:index` or `priority:distance` option of the policy `policy`.
fn parse_priority(policy: &str, option: &str) -> Result<PriorityTieBreak, String> {
    match option {
        "priority:index" => Ok(PriorityTieBreak::Index),
        "priority:distance" => Ok(PriorityTieBreak::StartDistance),
        _ => Err(format!(
            "'{policy}': '@{option}' is not a priority order: use @priority:index or @priority:distance"
        )),
    }
}

/// Parses the `confidence:P` option of the policy `policy`: a probability P in [0, 1].
fn parse_confidence(policy: &str, option: &str) -> Result<f32, String> {
    let value = option.trim_start_matches("confidence:");
    parse_probability(value).map_err(|e| format!("'{policy}': @confidence:P {e}"))
}

/// Parses the `unstick:K:T[:M]` option of the policy `policy` ([`parse_unstick`]).
fn parse_unstick_option(policy: &str, option: &str) -> Result<Unstick, String> {
    parse_unstick(option.trim_start_matches("unstick:")).map_err(|e| format!("'{policy}': @unstick:K:T[:M] {e}"))
}

/// Parses `K:T` or `K:T:M`, the unstick draws of `@unstick:K:T[:M]` here and `alpha sim
/// --unstick`: K steps standing still, from 1, a finite positive temperature T, and M steps
/// without coming closer to the goal (0, the default: never; [`Unstick::stalled`]).
pub fn parse_unstick(s: &str) -> Result<Unstick, String> {
    let help = || {
        format!(
            "needs K steps from 1, a positive temperature T and optionally M steps without progress, e.g. 1:3 or 1:3:32, not '{s}'"
        )
    };
    let mut parts = s.split(':');
    let (Some(after), Some(temperature)) = (parts.next(), parts.next()) else {
        return Err(help());
    };
    let after = after.parse().ok().filter(|k: &u16| *k > 0).ok_or_else(help)?;
    let temperature = parse_temperature(temperature).map_err(|e| format!("{}: {e}", help()))?;
    let stalled = match parts.next() {
        None => 0,
        Some(m) => m.parse().map_err(|_| help())?,
    };
    if parts.next().is_some() {
        return Err(help());
    }
    Ok(Unstick {
        after,
        temperature,
        stalled,
    })
}

/// Parses a probability in [0, 1]: `@confidence:P` here and `alpha sim --confidence`.
pub fn parse_probability(s: &str) -> Result<f32, String> {
    s.parse()
        .ok()
        .filter(|p: &f32| (0.0..=1.0).contains(p))
        .ok_or_else(|| format!("needs a probability from 0 to 1, e.g. 0.6, not '{s}'"))
}

/// Parses the `escape:N`, `escape:N:R`, `escape:N:R:S` or `escape:N:R:S:P` option of the
/// policy `policy`: N steps from 1, a radius R from 1 to
/// [`MAX_ESCAPE_RADIUS`](alpha_core::shield::escape::MAX_ESCAPE_RADIUS) (default
/// [`DEFAULT_ESCAPE_RADIUS`]), S stand-still steps (0: off; default [`DEFAULT_ESCAPE_STILL`])
/// and the longest livelock period P (0: off, else 2 to [`MAX_ESCAPE_PERIOD`]; default
/// [`DEFAULT_ESCAPE_PERIOD`]).
fn parse_escape(policy: &str, option: &str) -> Result<EscapeSettings, String> {
    let value = option.trim_start_matches("escape:");
    let mut parts = value.split(':');
    let after = parse_steps(policy, "escape", parts.next().unwrap_or(""))?;
    let max = alpha_core::shield::escape::MAX_ESCAPE_RADIUS;
    let radius = match parts.next() {
        None => DEFAULT_ESCAPE_RADIUS,
        Some(r) => r
            .parse()
            .ok()
            .filter(|n: &u16| (1..=max).contains(n))
            .ok_or_else(|| format!("'{policy}': @escape:N:R needs a radius R from 1 to {max} steps, not '{r}'"))?,
    };
    let still = match parts.next() {
        None => DEFAULT_ESCAPE_STILL,
        Some(s) => s.parse().map_err(|_| {
            format!("'{policy}': @escape:N:R:S needs S, the stand-still steps, from 0 (off) to 65535, not '{s}'")
        })?,
    };
    let period = match parts.next() {
        None => DEFAULT_ESCAPE_PERIOD,
        Some(p) => parse_escape_period(p).map_err(|e| format!("'{policy}': @escape:N:R:S:P {e}"))?,
    };
    if let Some(extra) = parts.next() {
        return Err(format!(
            "'{policy}': @escape takes at most N:R:S:P, not the extra ':{extra}'"
        ));
    }
    Ok(EscapeSettings {
        after,
        radius,
        still,
        period,
    })
}

/// Parses the longest livelock period of the escapes ([`EscapeSettings::period`]): 0 (off) or
/// 2 to [`MAX_ESCAPE_PERIOD`] steps; `@escape:N:R:S:P` here and `alpha sim --escape-period`.
pub fn parse_escape_period(s: &str) -> Result<u16, String> {
    s.parse()
        .ok()
        .filter(|p: &u16| *p == 0 || (2..=MAX_ESCAPE_PERIOD).contains(p))
        .ok_or_else(|| {
            format!("needs the longest livelock period P, 0 (off) or 2 to {MAX_ESCAPE_PERIOD} steps, not '{s}'")
        })
}

/// `@escape:N`, `@escape:N:R` when R is not the default, `@escape:N:R:S` when S is not: the
/// spelling of [`parse_escape`].
fn escape_suffix(escape: EscapeSettings) -> String {
    let EscapeSettings {
        after,
        radius,
        still,
        period,
    } = escape;
    match (radius, still, period) {
        (DEFAULT_ESCAPE_RADIUS, DEFAULT_ESCAPE_STILL, DEFAULT_ESCAPE_PERIOD) => format!("@escape:{after}"),
        (radius, DEFAULT_ESCAPE_STILL, DEFAULT_ESCAPE_PERIOD) => format!("@escape:{after}:{radius}"),
        (radius, still, DEFAULT_ESCAPE_PERIOD) => format!("@escape:{after}:{radius}:{still}"),
        (radius, still, period) => format!("@escape:{after}:{radius}:{still}:{period}"),
    }
}

/// Parses the `patience:N` option of the policy `policy`: N steps, at least 1.
fn parse_patience(policy: &str, option: &str) -> Result<u16, String> {
    parse_steps(policy, "patience", option.trim_start_matches("patience:"))
}

/// Parses the N of the option `@NAME:N` of the policy `policy`: a whole number of steps from 1.
fn parse_steps(policy: &str, name: &str, steps: &str) -> Result<u16, String> {
    steps
        .parse()
        .ok()
        .filter(|n: &u16| *n > 0)
        .ok_or_else(|| format!("'{policy}': @{name}:N needs a whole number of steps from 1 to 65535, not '{steps}'"))
}

impl fmt::Display for PolicySpec {
    /// The canonical spelling, every model option written out: the policy's name in tables.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PolicySpec::ShortestPath(Shield::None) => f.write_str("shortest-path"),
            PolicySpec::ShortestPath(Shield::Veto) => f.write_str("shortest-path@veto"),
            PolicySpec::ShortestPath(Shield::Pibt) => f.write_str("pibt"),
            PolicySpec::Pibt(options) => {
                f.write_str("pibt")?;
                if let Some(escape) = options.escape {
                    f.write_str(&escape_suffix(escape))?;
                }
                f.write_str(ties_suffix(options.ties))?;
                f.write_str(priority_suffix(options.priority))
            }
            PolicySpec::Expert(e) => write!(f, "expert:{}", e.as_str()),
            PolicySpec::Model(m) => {
                let precision = match m.precision {
                    Precision::F32 => "f32",
                    Precision::Int8 => "int8",
                };
                write!(f, "model:{}@{precision}@", m.path.display())?;
                match m.choice {
                    ActionChoice::Greedy => f.write_str("greedy")?,
                    ActionChoice::Sampled { seed, temperature: 1.0 } => write!(f, "sampled:{seed}")?,
                    ActionChoice::Sampled { seed, temperature } => write!(f, "sampled:{seed}:{temperature}")?,
                }
                write!(f, "@{}", m.shield)?;
                if m.patience > 0 {
                    write!(f, "@patience:{}", m.patience)?;
                }
                if m.fallback == Fallback::Distance {
                    f.write_str("@fallback:distance")?;
                }
                f.write_str(ties_suffix(m.ties))?;
                if m.confidence > 0.0 {
                    write!(f, "@confidence:{}", m.confidence)?;
                }
                if m.unstick.after > 0 {
                    write!(f, "@unstick:{}:{}", m.unstick.after, m.unstick.temperature)?;
                    if m.unstick.stalled > 0 {
                        write!(f, ":{}", m.unstick.stalled)?;
                    }
                }
                if let Some(escape) = m.escape {
                    f.write_str(&escape_suffix(escape))?;
                }
                f.write_str(priority_suffix(m.priority))?;
                if m.horizon != DEFAULT_INTENT_HORIZON {
                    write!(f, "@horizon:{}", m.horizon)?;
                }
                Ok(())
            }
        }
    }
}

/// The `@ties:` option of a policy's name: nothing for the default, random ties.
fn ties_suffix(ties: Ties) -> &'static str {
    match ties {
        Ties::Random => "",
        Ties::Free => "@ties:free",
    }
}

/// The `@priority:` option of a policy's name: nothing for the default, ties by index.
fn priority_suffix(priority: PriorityTieBreak) -> &'static str {
    match priority {
        PriorityTieBreak::Index => "",
        PriorityTieBreak::StartDistance => "@priority:distance",
    }
}

/// A policy ready to run: its spec, its blob (for a model) and its identity.
#[derive(Debug, Clone)]
pub struct LoadedPolicy {
    /// What was asked for.
    pub spec: PolicySpec,
    /// The name in tables ([`PolicySpec`]'s `Display`).
    pub label: String,
    /// A model's blob at the run's precision (an f32 blob quantized in memory for an int8 run).
    pub blob: Option<Vec<u8>>,
    /// CRC-32 of the blob file as stored, in hex: which weights made a row.
    pub checksum: String,
    /// The planner's time limit of an `expert:` policy.
    pub time_limit: Option<Duration>,
}

/// Why a policy could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// The blob file is unreadable or malformed.
    #[error("{path}: {source}")]
    Model {
        /// The blob file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Box<ModelError>,
    },
    /// The blob file is not a valid blob.
    #[error("{path}: {source}")]
    Blob {
        /// The blob file.
        path: PathBuf,
        /// Why.
        #[source]
        source: alpha_core::BlobError,
    },
}

impl LoadedPolicy {
    /// Loads a model's blob (quantizing an f32 blob for an int8 run); `time_limit` is kept for an
    /// `expert:` policy only.
    pub fn load(spec: PolicySpec, time_limit: Duration) -> Result<LoadedPolicy, LoadError> {
        let label = spec.to_string();
        let time_limit = spec.plans().then_some(time_limit);
        let (blob, checksum) = match &spec {
            PolicySpec::Model(m) => {
                let (bytes, checksum) = load_blob(&m.path, m.precision)?;
                (Some(bytes), checksum)
            }
            _ => (None, String::new()),
        };
        Ok(LoadedPolicy {
            spec,
            label,
            blob,
            checksum,
            time_limit,
        })
    }
}

/// The blob at `path` at `precision`, and the stored file's CRC-32.
fn load_blob(path: &Path, precision: Precision) -> Result<(Vec<u8>, String), LoadError> {
    let model_error = |source| LoadError::Model {
        path: path.to_path_buf(),
        source: Box::new(source),
    };
    let bytes = model::load(path).map_err(model_error)?;
    let checksum = format!("{:08x}", crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes));
    let stored = Blob::read(&bytes)
        .map_err(|source| LoadError::Blob {
            path: path.to_path_buf(),
            source,
        })?
        .precision();
    let bytes = if precision == Precision::Int8 && stored == Precision::F32 {
        model::quantize_blob(&bytes).map_err(model_error)?
    } else {
        bytes
    };
    Ok((bytes, checksum))
}
