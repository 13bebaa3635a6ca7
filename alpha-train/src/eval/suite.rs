//! Suites: which maps, team sizes, instances, seeds and step limit an evaluation runs, as data.
//!
//! A [`Suite`] is a list of [`Block`]s; a block is one map family at one size (or one map file)
//! with its team sizes. [`Suite::episodes`] enumerates its episodes in a fixed order, and
//! [`EpisodeSpec::build`] makes each one's map and instance from its seeds alone, so the same
//! suite gives the same episodes on every machine, in every shard and thread.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use alpha_core::HostGrid;
use serde::{Deserialize, Serialize};

use crate::file;
use crate::generate::{MapKind, generate};
use crate::instance::{Instance, sample_instance};
use crate::movingai::{MovingAiMap, Scenario};
use crate::sim::EVALUATION_STEP_LIMIT;

/// The built-in suites, with what they hold, for `--help` and error messages.
pub const BUILT_IN: [(&str, &str); 3] = [
    (
        "paper-room",
        "the paper's table: room maps of side 20, 40, 60 x 4..128 agents x 100 instances, 512 steps",
    ),
    (
        "movingai",
        "the MovingAI maps of --maps-dir with their random scenarios 1-10 and a ladder of team sizes per map",
    ),
    (
        "mixed",
        "random, maze and warehouse maps of side 20 and 40 x 8..64 agents x 25 instances",
    ),
];

/// Team sizes of the paper's table.
const PAPER_TEAMS: [usize; 6] = [4, 8, 16, 32, 64, 128];

/// Where a block's maps come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapSource {
    /// Generated maps: instance `k` is `generate(kind, size, seed + k)` with agents sampled by
    /// `sample_instance(grid, agents, seed + k)`.
    Generated {
        /// Map family.
        kind: MapKind,
        /// Side of the square map.
        size: usize,
        /// Seed of instance 0.
        seed: u64,
        /// Instances per team size.
        instances: usize,
    },
    /// MovingAI files: instance `k` is the first `agents` entries of scenario `k` on its map.
    Files {
        /// The instances.
        instances: Vec<FileInstance>,
        /// Each instance once, with every line of its scenario (its own team size), instead of
        /// the block's team sizes × instances.
        all_lines: bool,
    },
}

/// One instance of a [`MapSource::Files`] block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileInstance {
    /// The `.map` file.
    pub map: PathBuf,
    /// The `.scen` file.
    pub scen: PathBuf,
    /// Entries in the scenario (read when the suite was made).
    pub entries: usize,
}

/// One map family at one size (or one map file), with its team sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Block {
    /// The block's name in tables and plots, e.g. `room 40x40` or `den312d`.
    pub name: String,
    /// The maps.
    pub maps: MapSource,
    /// Team sizes, ascending.
    pub agents: Vec<usize>,
    /// Step limit of each episode.
    pub step_limit: usize,
}

impl Block {
    /// Number of instances per team size.
    pub fn instances(&self) -> usize {
        match &self.maps {
            MapSource::Generated { instances, .. } => *instances,
            MapSource::Files { instances, .. } => instances.len(),
        }
    }

    /// The instances that run with `agents` agents: all of them, or with `all_lines` those whose
    /// scenario has exactly that many entries.
    fn instances_with(&self, agents: usize) -> Vec<usize> {
        match &self.maps {
            MapSource::Files {
                instances,
                all_lines: true,
            } => (0..instances.len())
                .filter(|&k| instances[k].entries == agents)
                .collect(),
            _ => (0..self.instances()).collect(),
        }
    }
}

/// An evaluation suite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Suite {
    /// The suite's name (`paper-room`, `dir:PATH`, a suite file's `name`).
    pub name: String,
    /// Its blocks, in table order.
    pub blocks: Vec<Block>,
}

/// One episode of a suite: a block, a team size and an instance number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeSpec {
    /// Position in [`Suite::episodes`], the episode's identity in `episodes.csv`.
    pub index: usize,
    /// The block, an index into [`Suite::blocks`].
    pub block: usize,
    /// Team size.
    pub agents: usize,
    /// Instance number within the block and team size.
    pub instance: usize,
}

/// Why a suite could not be made or one of its episodes built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SuiteError {
    /// A suite name that is neither built in nor `dir:PATH`.
    #[error("unknown suite {0:?}: use paper-room, movingai, mixed, dir:PATH or --suite-file FILE")]
    Unknown(String),
    /// A `--block` that the suite does not have.
    #[error("suite {suite} has no block {block:?}; its blocks: {known}")]
    UnknownBlock {
        /// The suite.
        suite: String,
        /// The block asked for.
        block: String,
        /// The suite's blocks, comma-separated.
        known: String,
    },
    /// A folder, file or map could not be read.
    #[error(transparent)]
    File(#[from] file::FileError),
    /// A map or scenario file is malformed, or does not fit its map.
    #[error(transparent)]
    Format(#[from] crate::movingai::FormatError),
    /// A generated map could not be made.
    #[error("{block}: {source}")]
    Generate {
        /// The block.
        block: String,
        /// Why.
        #[source]
        source: crate::generate::GenerateError,
    },
    /// A sampled instance could not be made (too many agents for the map).
    #[error("{block}, instance {instance}, {agents} agents: {source}")]
    Sample {
        /// The block.
        block: String,
        /// Instance number.
        instance: usize,
        /// Team size.
        agents: usize,
        /// Why.
        #[source]
        source: crate::instance::SampleError,
    },
    /// A `dir:` folder holds a scenario without its map, or no map at all.
    #[error("{path}: {message}")]
    Folder {
        /// The folder or file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A suite file is not valid TOML or misses a field.
    #[error("{path}: {message}")]
    SuiteFile {
        /// The suite file.
        path: PathBuf,
        /// The parser's message (it names the line and the field).
        message: String,
    },
    /// A block asks for something impossible (no team sizes, a zero step limit, ...).
    #[error("suite {suite}, block {block}: {message}")]
    InvalidBlock {
        /// The suite.
        suite: String,
        /// The block.
        block: String,
        /// What is wrong.
        message: String,
    },
}

impl Suite {
    /// A built-in suite by name, or `dir:PATH`; `maps_dir` is where `movingai` finds its maps,
    /// and `agents` (if given) replaces every block's team sizes.
    pub fn named(name: &str, maps_dir: &Path, agents: Option<&[usize]>) -> Result<Suite, SuiteError> {
        let mut suite = match name {
            "paper-room" => paper_room(),
            "movingai" => movingai(maps_dir)?,
            "mixed" => mixed(),
            _ => match name.strip_prefix("dir:") {
                Some(dir) => folder(Path::new(dir), agents)?,
                None => return Err(SuiteError::Unknown(name.to_owned())),
            },
        };
        if let Some(agents) = agents {
            for block in &mut suite.blocks {
                block.agents = agents.to_vec();
            }
        }
        suite.check()?;
        Ok(suite)
    }

    /// Reads a suite file (TOML; see [`SuiteFile`]). Relative paths in it are relative to the
    /// file's folder.
    pub fn read(path: &Path) -> Result<Suite, SuiteError> {
        let bytes = file::read(path)?;
        let text = String::from_utf8(bytes).map_err(|e| SuiteError::SuiteFile {
            path: path.to_path_buf(),
            message: format!("not UTF-8 text: {e}"),
        })?;
        let parsed: SuiteFile = toml::from_str(&text).map_err(|e| SuiteError::SuiteFile {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let suite = parsed.into_suite(path)?;
        suite.check()?;
        Ok(suite)
    }

    /// Keeps only the blocks named in `names` (in the suite's order); an unknown name is an
    /// error that lists the suite's blocks.
    pub fn keep_blocks(&mut self, names: &[String]) -> Result<(), SuiteError> {
        if let Some(unknown) = names.iter().find(|n| !self.blocks.iter().any(|b| &b.name == *n)) {
            let known: Vec<&str> = self.blocks.iter().map(|b| b.name.as_str()).collect();
            return Err(SuiteError::UnknownBlock {
                suite: self.name.clone(),
                block: unknown.clone(),
                known: known.join(", "),
            });
        }
        self.blocks.retain(|b| names.contains(&b.name));
        Ok(())
    }

    /// Keeps the first `instances` instances of every block (a quick look at a big suite).
    pub fn truncate_instances(&mut self, instances: usize) {
        for block in &mut self.blocks {
            match &mut block.maps {
                MapSource::Generated { instances: n, .. } => *n = (*n).min(instances),
                MapSource::Files { instances: list, .. } => list.truncate(instances),
            }
        }
    }

    /// Every episode, block by block, team size by team size, instance by instance.
    pub fn episodes(&self) -> Vec<EpisodeSpec> {
        let mut out = Vec::new();
        for (b, block) in self.blocks.iter().enumerate() {
            for &agents in &block.agents {
                for instance in block.instances_with(agents) {
                    out.push(EpisodeSpec {
                        index: out.len(),
                        block: b,
                        agents,
                        instance,
                    });
                }
            }
        }
        out
    }

    /// Refuses blocks without team sizes, instances or steps.
    fn check(&self) -> Result<(), SuiteError> {
        for block in &self.blocks {
            let invalid = |message: &str| SuiteError::InvalidBlock {
                suite: self.name.clone(),
                block: block.name.clone(),
                message: message.to_owned(),
            };
            if block.agents.is_empty() || block.agents.contains(&0) {
                return Err(invalid("team sizes must be a non-empty list of positive counts"));
            }
            if block.instances() == 0 {
                return Err(invalid("the block has no instances"));
            }
            if block.step_limit == 0 {
                return Err(invalid("the step limit must be positive"));
            }
        }
        Ok(())
    }
}

impl EpisodeSpec {
    /// The map and instance of this episode, made from the suite's data alone.
    pub fn build(&self, suite: &Suite) -> Result<(HostGrid, Instance), SuiteError> {
        let block = &suite.blocks[self.block];
        match &block.maps {
            MapSource::Generated { kind, size, seed, .. } => {
                let seed = seed + self.instance as u64;
                let grid = generate(*kind, *size, seed).map_err(|source| SuiteError::Generate {
                    block: block.name.clone(),
                    source,
                })?;
                let instance = sample_instance(&grid, self.agents, seed).map_err(|source| SuiteError::Sample {
                    block: block.name.clone(),
                    instance: self.instance,
                    agents: self.agents,
                    source,
                })?;
                Ok((grid, instance))
            }
            MapSource::Files { instances, .. } => {
                let files = &instances[self.instance];
                let grid = MovingAiMap::read(&files.map)?.grid()?;
                let scen = Scenario::read(&files.scen)?;
                scen.validate(&grid)?;
                let instance = scen.instance(&grid, self.agents)?;
                Ok((grid, instance))
            }
        }
    }

    /// The instance's name in tables: `seed 17` for a generated map, the scenario's file name
    /// otherwise.
    pub fn instance_name(&self, suite: &Suite) -> String {
        match &suite.blocks[self.block].maps {
            MapSource::Generated { seed, .. } => format!("seed {}", seed + self.instance as u64),
            MapSource::Files { instances, .. } => file_name(&instances[self.instance].scen),
        }
    }
}

/// The paper's table: room maps of side 20, 40 and 60.
fn paper_room() -> Suite {
    Suite {
        name: "paper-room".to_owned(),
        blocks: [20, 40, 60]
            .into_iter()
            .map(|size| generated(MapKind::Room, size, &PAPER_TEAMS, 100))
            .collect(),
    }
}

/// Random, maze and warehouse generator maps at 20 and 40.
fn mixed() -> Suite {
    let mut blocks = Vec::new();
    for kind in [MapKind::Random, MapKind::Maze, MapKind::Warehouse] {
        for size in [20, 40] {
            blocks.push(generated(kind, size, &[8, 16, 32, 64], 25));
        }
    }
    Suite {
        name: "mixed".to_owned(),
        blocks,
    }
}

/// A block of generated maps; seeds start at `size × 1000` so that blocks of one suite do not
/// share maps.
fn generated(kind: MapKind, size: usize, agents: &[usize], instances: usize) -> Block {
    Block {
        name: format!("{kind} {size}x{size}"),
        maps: MapSource::Generated {
            kind,
            size,
            seed: size as u64 * 1000,
            instances,
        },
        agents: agents.to_vec(),
        step_limit: EVALUATION_STEP_LIMIT,
    }
}

/// The MovingAI benchmark maps and their team-size ladders (also the expert tests' ladders).
pub const MOVINGAI_LADDERS: [(&str, &[usize]); 5] = [
    ("room-32-32-4", &[8, 16, 32, 64]),
    ("random-32-32-20", &[8, 16, 32, 64, 128]),
    ("maze-32-32-4", &[8, 16, 32]),
    ("warehouse-10-20-10-2-1", &[32, 64, 128, 256]),
    ("den312d", &[32, 64, 128, 256]),
];

/// The `movingai` suite: each map of [`MOVINGAI_LADDERS`] with its scenarios `random-1..10`.
fn movingai(maps_dir: &Path) -> Result<Suite, SuiteError> {
    let mut blocks = Vec::new();
    for (name, agents) in MOVINGAI_LADDERS {
        let map = maps_dir.join(format!("{name}.map"));
        if !map.is_file() {
            return Err(SuiteError::Folder {
                path: map,
                message: "the movingai suite needs this map (give its folder with --maps-dir)".to_owned(),
            });
        }
        let instances = (1..=10)
            .map(|k| file_instance(&map, &maps_dir.join(format!("{name}-random-{k}.scen"))))
            .collect::<Result<_, _>>()?;
        blocks.push(Block {
            name: name.to_owned(),
            maps: MapSource::Files {
                instances,
                all_lines: false,
            },
            agents: agents.to_vec(),
            step_limit: EVALUATION_STEP_LIMIT,
        });
    }
    Ok(Suite {
        name: "movingai".to_owned(),
        blocks,
    })
}

/// The instance of `scen` on `map`, both read and checked now, so that a broken file stops a run
/// before it starts.
fn file_instance(map: &Path, scen: &Path) -> Result<FileInstance, SuiteError> {
    let grid = MovingAiMap::read(map)?.grid()?;
    let scenario = Scenario::read(scen)?;
    scenario.validate(&grid)?;
    Ok(FileInstance {
        map: map.to_path_buf(),
        scen: scen.to_path_buf(),
        entries: scenario.entries.len(),
    })
}

/// Suffix that `alpha eval instances` puts between a block's name and an instance number in
/// the files it writes (`room_40x40.i007.map`); a `dir:` suite groups the maps that share the
/// name before it into one block.
pub const INSTANCE_MARK: &str = ".i";

/// The block of a map file: its stem, without an [`INSTANCE_MARK`] and digits at the end.
fn block_of(map_stem: &str) -> &str {
    match map_stem.rsplit_once(INSTANCE_MARK) {
        Some((block, number))
            if !block.is_empty() && !number.is_empty() && number.bytes().all(|b| b.is_ascii_digit()) =>
        {
            block
        }
        _ => map_stem,
    }
}

/// The `dir:PATH` suite: every `NAME.map` of the folder with the scenarios `NAME.scen` and
/// `NAME-*.scen` beside it; maps named `BLOCK.iNNN.map` (as `alpha eval instances` writes them)
/// form one block, every other map its own. With `agents`, each scenario runs with each of
/// those team sizes; without, once with every line.
fn folder(dir: &Path, agents: Option<&[usize]>) -> Result<Suite, SuiteError> {
    let list_error = |e: std::io::Error| SuiteError::Folder {
        path: dir.to_path_buf(),
        message: format!("cannot list the folder: {e}"),
    };
    let mut maps: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut scens: Vec<PathBuf> = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(list_error)? {
        let path = entry.map_err(list_error)?.path();
        match path.extension().and_then(|e| e.to_str()) {
            Some("map") => {
                maps.insert(stem(&path), path);
            }
            Some("scen") => scens.push(path),
            _ => {}
        }
    }
    scens.sort();
    let mut blocks: BTreeMap<String, Vec<FileInstance>> = BTreeMap::new();
    for scen in scens {
        let name = stem(&scen);
        // The longest map name that is the scenario's name or a `NAME-` prefix of it.
        let owner = maps
            .keys()
            .filter(|map| name == **map || name.starts_with(&format!("{map}-")))
            .max_by_key(|map| map.len());
        let Some(map) = owner else {
            return Err(SuiteError::Folder {
                path: scen,
                message: "no map for this scenario in its folder (expected NAME.map for NAME.scen or NAME-*.scen)"
                    .to_owned(),
            });
        };
        let instance = file_instance(&maps[map], &scen)?;
        blocks.entry(block_of(map).to_owned()).or_default().push(instance);
    }
    if blocks.is_empty() {
        return Err(SuiteError::Folder {
            path: dir.to_path_buf(),
            message: "no NAME.map with a NAME.scen or NAME-*.scen in this folder".to_owned(),
        });
    }
    let blocks = blocks
        .into_iter()
        .map(|(name, instances)| {
            let (agents, all_lines) = match agents {
                Some(agents) => (agents.to_vec(), false),
                None => {
                    let mut counts: Vec<usize> = instances.iter().map(|i| i.entries).collect();
                    counts.sort_unstable();
                    counts.dedup();
                    (counts, true)
                }
            };
            Block {
                name,
                maps: MapSource::Files { instances, all_lines },
                agents,
                step_limit: EVALUATION_STEP_LIMIT,
            }
        })
        .collect();
    Ok(Suite {
        name: format!("dir:{}", dir.display()),
        blocks,
    })
}

/// A suite file: TOML with a `name`, an optional `step_limit` (default 512) and `[[block]]`
/// tables, each either generated (`kind`, `size`, `instances`, optional `seed`) or from files
/// (`map` and `scens`), with `agents` and an optional `name` and `step_limit`:
///
/// ```toml
/// name = "my-suite"
///
/// [[block]]
/// kind = "room"
/// size = 40
/// instances = 50
/// agents = [8, 16, 32]
///
/// [[block]]
/// map = "maps/office.map"
/// scens = ["maps/office-1.scen", "maps/office-2.scen"]
/// agents = [10, 20]
/// ```
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteFile {
    name: String,
    step_limit: Option<usize>,
    block: Vec<SuiteFileBlock>,
}

/// One `[[block]]` of a [`SuiteFile`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFileBlock {
    name: Option<String>,
    kind: Option<MapKind>,
    size: Option<usize>,
    instances: Option<usize>,
    seed: Option<u64>,
    map: Option<PathBuf>,
    scens: Option<Vec<PathBuf>>,
    agents: Vec<usize>,
    step_limit: Option<usize>,
}

impl SuiteFile {
    /// The suite of the file read from `path`.
    fn into_suite(self, path: &Path) -> Result<Suite, SuiteError> {
        let base = path.parent().unwrap_or(Path::new("."));
        let step_limit = self.step_limit.unwrap_or(EVALUATION_STEP_LIMIT);
        let mut blocks = Vec::new();
        for (k, b) in self.block.into_iter().enumerate() {
            let invalid = |message: &str| SuiteError::SuiteFile {
                path: path.to_path_buf(),
                message: format!("block {}: {message}", k + 1),
            };
            let maps = match (b.map, b.kind, b.size, b.instances) {
                (Some(map), None, None, None) => {
                    let map = base.join(map);
                    let instances = b
                        .scens
                        .unwrap_or_default()
                        .into_iter()
                        .map(|scen| file_instance(&map, &base.join(scen)))
                        .collect::<Result<_, _>>()?;
                    MapSource::Files {
                        instances,
                        all_lines: false,
                    }
                }
                (None, Some(kind), Some(size), Some(instances)) if b.scens.is_none() => MapSource::Generated {
                    kind,
                    size,
                    seed: b.seed.unwrap_or(0),
                    instances,
                },
                _ => {
                    return Err(invalid(
                        "give either `map` and `scens` (map files) or `kind`, `size` and `instances` (generated maps)",
                    ));
                }
            };
            let name = b.name.unwrap_or_else(|| match &maps {
                MapSource::Generated { kind, size, .. } => format!("{kind} {size}x{size}"),
                MapSource::Files { instances, .. } => instances.first().map_or_else(String::new, |i| stem(&i.map)),
            });
            blocks.push(Block {
                name,
                maps,
                agents: b.agents,
                step_limit: b.step_limit.unwrap_or(step_limit),
            });
        }
        Ok(Suite {
            name: self.name,
            blocks,
        })
    }
}

/// A file's name without its extension.
fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// A file's name.
fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}
