//! The demonstration file: layout, [`DataWriter`], [`DataReader`] and the decoded [`Episode`].
//! See the [module docs](super) for the layout and its cost.

use std::fs::File;
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};

use alpha_core::capacity::{FOV_CHANNELS, FOV_SIZE, MAX_NODES};
use alpha_core::observation::{FeatureScales, IntentRecords};
use alpha_core::{Action, Cell, Intent, LocalView, NetworkInput, NodeFeature, Observation};
use serde::{Deserialize, Serialize};

use crate::atomic_file::AtomicWriter;
use crate::features::received_records;
use crate::generate::MapKind;

/// The first 8 bytes of every demonstration file.
pub const MAGIC: [u8; 8] = *b"ALPHADEM";

/// The format version this build writes and reads.
pub const VERSION: u16 = 1;

/// Bytes of the file's fixed prefix: magic, version, reserved, header length, header CRC.
const PREFIX_BYTES: usize = 8 + 2 + 2 + 4 + 4;

/// Bytes of a chunk's frame: tag, payload length, payload CRC.
const FRAME_BYTES: usize = 1 + 4 + 4;

/// Chunk tag of an episode.
const TAG_EPISODE: u8 = 1;

/// Chunk tag of the end marker (episode and sample totals).
const TAG_END: u8 = 2;

/// Bytes of one broadcast (intent) record: 4 cell coordinates as u16, 7 features as f32.
pub const RECORD_BYTES: usize = 4 * 2 + 7 * 4;

/// Bytes of the field of view as bits: 4 × 9 × 9 = 324 bits.
pub const FOV_BYTES: usize = (FOV_CHANNELS * FOV_SIZE * FOV_SIZE).div_ceil(8);

/// Bytes of one static-graph token: `rel_row`, `rel_col` (i16), `na`, `dg`, `od` (u16).
pub const NODE_BYTES: usize = 10;

/// Bytes of a sample besides its static-graph tokens: the view's bits, the goal vector (4 f32),
/// the valid-action bits, the action, the flags, the token count and the ego token's index.
pub const SAMPLE_FIXED_BYTES: usize = FOV_BYTES + 16 + 5;

/// Bytes of an episode chunk's fixed part (before the goals).
const EPISODE_FIXED_BYTES: usize = 8 + 8 + 1 + 2 * 4 + 4;

/// Flag bit: the expert's action is allowed by the sample's valid-action mask.
const FLAG_VALID: u8 = 1;
/// Flag bit: the expert's action moves into a cell another agent occupies at this step.
const FLAG_FOLLOW: u8 = 2;
/// Flag bit: the expert's action steps back into the cell the agent just left.
const FLAG_BACK_STEP: u8 = 4;
/// Flag bit: the sample has a blocking label.
const FLAG_BLOCKING_LABELLED: u8 = 8;
/// Flag bit: the blocking label is true.
const FLAG_BLOCKING: u8 = 16;
/// All flag bits.
const FLAG_ALL: u8 = 31;

static CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// What a demonstration file is, and what went wrong reading or writing one. Every variant
/// names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DataError {
    /// Opening, reading or writing the file failed.
    #[error("{}: cannot {op}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        op: &'static str,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file does not start with [`MAGIC`].
    #[error("{}: not a demonstration file (it does not start with \"ALPHADEM\")", path.display())]
    NotADataFile {
        /// The file.
        path: PathBuf,
    },
    /// The file was written in another format version.
    #[error("{}: format version {found}, this build reads version {VERSION}", path.display())]
    Version {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u16,
    },
    /// The file ends before its end marker.
    #[error("{}: truncated at byte {offset}: {what}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Where the missing part starts.
        offset: u64,
        /// What is missing.
        what: String,
    },
    /// A part's CRC-32 does not match its bytes.
    #[error("{}: corrupted: the CRC-32 of the {what} at byte {offset} is {computed:08x}, the file says {stored:08x}", path.display())]
    Checksum {
        /// The file.
        path: PathBuf,
        /// Where the part starts.
        offset: u64,
        /// The part.
        what: &'static str,
        /// CRC in the file.
        stored: u32,
        /// CRC of the bytes.
        computed: u32,
    },
    /// A part's content is impossible (checksum correct, so written by a broken writer).
    #[error("{}: invalid content at byte {offset}: {what}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Where the part starts.
        offset: u64,
        /// What is wrong.
        what: String,
    },
    /// An episode given to the writer is inconsistent (for example a step with more samples than
    /// agents).
    #[error("{}: cannot write episode {episode}: {what}", path.display())]
    BadEpisode {
        /// The file.
        path: PathBuf,
        /// The episode.
        episode: u64,
        /// What is wrong.
        what: String,
    },
}

/// The file's header: what its samples were made with. Stored as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataHeader {
    /// Cells of path ahead summarised by each intent record.
    pub horizon: usize,
    /// The skeleton thinning of the static graph.
    pub thinning: alpha_core::Thinning,
    /// How the file was made (the generator's settings), free-form JSON.
    pub source: serde_json::Value,
}

/// What an episode is: its identity, map, team and expert.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EpisodeInfo {
    /// Episode id: the instance's number in the generator's mix (unique within a run, whatever
    /// the shard).
    pub id: u64,
    /// Seed of the map, the instance and the expert's tie-breaks.
    pub seed: u64,
    /// Map family.
    pub kind: MapKind,
    /// Map side given to the generator.
    pub size: usize,
    /// Map rows.
    pub height: usize,
    /// Map columns.
    pub width: usize,
    /// Team size.
    pub agents: usize,
    /// Recorded steps (the expert plan's length until every agent stood on its goal).
    pub steps: usize,
}

/// The expert's label of one sample and what the robot could make of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Label {
    /// The expert's action.
    pub action: Action,
    /// Whether the action is allowed by the sample's valid-action mask (obstacles and the
    /// back-step rule). A robot never takes an action outside the mask.
    pub valid: bool,
    /// Whether the action moves into a cell another agent occupies at this step (the expert
    /// follows it as it leaves): the robot's veto turns such a move into a wait.
    pub follow: bool,
    /// Whether the action steps back into the cell the agent left at the previous step: the
    /// valid-action rule forbids it (so `valid` is false).
    pub back_step: bool,
    /// The blocking label: `Some(blocks another agent)` where the blocking scope applies, `None`
    /// outside it (no loss).
    pub blocking: Option<bool>,
}

impl Label {
    /// Whether the robot can carry the action out: valid and not a follow move.
    pub fn executable(&self) -> bool {
        self.valid && !self.follow
    }
}

/// One agent at one step: the parts of its observation (the raw static-graph tokens, the local
/// view, the valid actions; the intent records are shared by the step, see
/// [`Episode::input`]) and the expert's label.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The episode.
    pub episode: u64,
    /// The agent.
    pub agent: usize,
    /// The step, 0 first.
    pub step: usize,
    /// The agent's cell.
    pub cell: Cell,
    /// The agent's goal.
    pub goal: Cell,
    /// Static-graph tokens, raw integers (ego, goal, kept map nodes).
    pub nodes: Vec<NodeFeature>,
    /// Index of the ego token in `nodes`.
    pub ego: usize,
    /// The 9 × 9 view and the goal vector, raw.
    pub local: LocalView,
    /// Valid actions, indexed by [`Action::index`].
    pub valid: [bool; 5],
    /// The expert's label.
    pub label: Label,
}

/// One decoded episode: every agent's samples, step-major (`samples[step × agents + agent]`),
/// and every step's broadcast records (`records[step × agents + agent]`, agent `i`'s own record
/// at index `i`).
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// Identity, map, team and expert.
    pub info: EpisodeInfo,
    /// The samples, step-major.
    pub samples: Vec<Sample>,
    /// The broadcast records, step-major.
    pub records: Vec<Intent>,
}

impl Episode {
    /// Agent `agent`'s sample at step `step`.
    pub fn sample(&self, step: usize, agent: usize) -> Option<&Sample> {
        (agent < self.info.agents)
            .then(|| self.samples.get(step * self.info.agents + agent))
            .flatten()
    }

    /// The samples of step `step`, in agent order: one batch row per agent when a trainer runs
    /// the recurrent state of every agent along the episode together.
    pub fn step_samples(&self, step: usize) -> &[Sample] {
        let n = self.info.agents;
        self.samples.get(step * n..(step + 1) * n).unwrap_or(&[])
    }

    /// Agent `agent`'s trajectory: its samples in step order.
    pub fn trajectory(&self, agent: usize) -> impl Iterator<Item = &Sample> + '_ {
        (0..self.info.steps).filter_map(move |step| self.sample(step, agent))
    }

    /// The records of step `step`, in agent order.
    pub fn step_records(&self, step: usize) -> &[Intent] {
        let n = self.info.agents;
        self.records.get(step * n..(step + 1) * n).unwrap_or(&[])
    }

    /// The network input of `sample` (one of this episode's) with the feature scales and the K
    /// (`seen`) of the network being trained: the dynamic graph is the agent's own record,
    /// then the others' records of the step chosen by [`received_records`] (the selection rule of
    /// [`TeamObserver`](crate::features::TeamObserver)), and the whole is normalised by
    /// [`NetworkInput::from_parts`], the arithmetic and the nearest-K choice of
    /// [`Observation::normalise`]. Equal, bit for bit, to the input `observe` and `normalise` built
    /// for the agent. Errors only for a sample of another episode (no record of its agent at its
    /// step).
    pub fn input(
        &self,
        sample: &Sample,
        scales: &FeatureScales,
        seen: IntentRecords,
    ) -> Result<NetworkInput, alpha_core::Error> {
        let records = self.step_records(sample.step);
        let own = records.get(sample.agent).ok_or(alpha_core::Error::LengthMismatch {
            agents: records.len(),
            got: sample.agent,
        })?;
        let mut dynamic = Vec::with_capacity(records.len());
        received_records(records, sample.agent, own.cell, &mut dynamic);
        dynamic.insert(0, *own);
        NetworkInput::from_parts(
            &sample.nodes,
            sample.ego,
            &dynamic,
            &sample.local,
            sample.valid,
            scales,
            seen,
        )
    }
}

/// An episode encoded as a chunk payload, ready for [`DataWriter::write_episode`] (encoding runs
/// in the generator's worker threads, writing in one).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncodedEpisode {
    bytes: Vec<u8>,
    samples: usize,
}

impl EncodedEpisode {
    /// Samples in the episode.
    pub fn samples(&self) -> usize {
        self.samples
    }
}

/// Encodes one episode step by step, from what the simulator's observer built.
#[derive(Debug)]
pub struct EpisodeEncoder {
    bytes: Vec<u8>,
    agents: usize,
    steps: usize,
    samples: usize,
    steps_at: usize,
}

impl EpisodeEncoder {
    /// Starts an episode; `info.steps` is ignored (the steps pushed count). Errors when `goals`
    /// is not one per agent or a size exceeds 65 535.
    pub fn new(info: &EpisodeInfo, goals: &[Cell]) -> Result<Self, String> {
        if goals.len() != info.agents {
            return Err(format!("{} goals for {} agents", goals.len(), info.agents));
        }
        if [info.size, info.height, info.width, info.agents]
            .iter()
            .any(|v| *v > usize::from(u16::MAX))
        {
            return Err("a map side or the team size exceeds 65 535".to_owned());
        }
        let mut bytes = Vec::new();
        bytes.extend_from_slice(&info.id.to_le_bytes());
        bytes.extend_from_slice(&info.seed.to_le_bytes());
        bytes.push(kind_code(info.kind));
        for v in [info.size, info.height, info.width, info.agents] {
            bytes.extend_from_slice(&(v as u16).to_le_bytes());
        }
        let steps_at = bytes.len();
        bytes.extend_from_slice(&0u32.to_le_bytes());
        for goal in goals {
            put_cell(&mut bytes, *goal);
        }
        Ok(EpisodeEncoder {
            bytes,
            agents: info.agents,
            steps: 0,
            samples: 0,
            steps_at,
        })
    }

    /// Appends one step: every agent's broadcast record (agent order) and every agent's
    /// observation with its label (agent order). Errors (naming nothing: the caller adds the
    /// file) when the lengths differ from the team size.
    pub fn push_step(&mut self, records: &[Intent], observations: &[(Observation, Label)]) -> Result<(), String> {
        if records.len() != self.agents || observations.len() != self.agents {
            return Err(format!(
                "step {} has {} records and {} samples for {} agents",
                self.steps,
                records.len(),
                observations.len(),
                self.agents
            ));
        }
        for r in records {
            put_cell(&mut self.bytes, r.cell);
            put_cell(&mut self.bytes, r.next);
            for v in [
                r.mean_row, r.mean_col, r.var_row, r.var_col, r.dir_row, r.dir_col, r.mag,
            ] {
                self.bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        if let Some((_, label)) = observations
            .iter()
            .find(|(obs, label)| label.valid != obs.valid.is_valid(label.action))
        {
            return Err(format!(
                "a label's valid flag disagrees with the mask for {:?}",
                label.action
            ));
        }
        for (obs, label) in observations {
            put_sample(&mut self.bytes, obs, label);
        }
        self.steps += 1;
        self.samples += self.agents;
        Ok(())
    }

    /// The finished payload.
    pub fn finish(mut self) -> EncodedEpisode {
        let steps = (self.steps as u32).to_le_bytes();
        self.bytes[self.steps_at..self.steps_at + 4].copy_from_slice(&steps);
        EncodedEpisode {
            bytes: self.bytes,
            samples: self.samples,
        }
    }
}

fn put_cell(bytes: &mut Vec<u8>, cell: Cell) {
    bytes.extend_from_slice(&cell.row.to_le_bytes());
    bytes.extend_from_slice(&cell.col.to_le_bytes());
}

fn put_sample(bytes: &mut Vec<u8>, obs: &Observation, label: &Label) {
    let mut fov = [0u8; FOV_BYTES];
    let bits = obs.local.channels.iter().flatten().flatten();
    for (i, v) in bits.enumerate() {
        if *v != 0 {
            fov[i / 8] |= 1 << (i % 8);
        }
    }
    bytes.extend_from_slice(&fov);
    for v in obs.local.vector {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    bytes.push(obs.valid.bits());
    bytes.push(label.action.index() as u8);
    let mut flags = 0;
    for (on, bit) in [
        (label.valid, FLAG_VALID),
        (label.follow, FLAG_FOLLOW),
        (label.back_step, FLAG_BACK_STEP),
        (label.blocking.is_some(), FLAG_BLOCKING_LABELLED),
        (label.blocking == Some(true), FLAG_BLOCKING),
    ] {
        if on {
            flags |= bit;
        }
    }
    bytes.push(flags);
    let nodes = obs.static_graph.nodes();
    // Both are at most MAX_NODES = 50 (heapless capacity).
    bytes.push(nodes.len() as u8);
    bytes.push(obs.static_graph.ego() as u8);
    for n in nodes {
        bytes.extend_from_slice(&n.rel_row.to_le_bytes());
        bytes.extend_from_slice(&n.rel_col.to_le_bytes());
        for v in [n.na, n.dg, n.od] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
}

fn kind_code(kind: MapKind) -> u8 {
    MapKind::ALL.iter().position(|k| *k == kind).unwrap_or(0) as u8
}

/// Writes a demonstration file, one episode chunk at a time, atomically: the file appears at its
/// path only when [`DataWriter::finish`] succeeds.
#[derive(Debug)]
pub struct DataWriter {
    path: PathBuf,
    out: AtomicWriter,
    episodes: u64,
    samples: u64,
    bytes: u64,
}

impl DataWriter {
    /// Creates the file's temporary twin and writes the prefix and `header`.
    pub fn create(path: &Path, header: &DataHeader) -> Result<Self, DataError> {
        let io = |source| DataError::Io {
            path: path.to_path_buf(),
            op: "write",
            source,
        };
        let json = serde_json::to_vec(header).map_err(|e| io(std::io::Error::other(e)))?;
        let mut out = AtomicWriter::create(path).map_err(io)?;
        let mut prefix = Vec::with_capacity(PREFIX_BYTES + json.len());
        prefix.extend_from_slice(&MAGIC);
        prefix.extend_from_slice(&VERSION.to_le_bytes());
        prefix.extend_from_slice(&0u16.to_le_bytes());
        prefix.extend_from_slice(&(json.len() as u32).to_le_bytes());
        prefix.extend_from_slice(&CRC32.checksum(&json).to_le_bytes());
        prefix.extend_from_slice(&json);
        out.write_all(&prefix).map_err(io)?;
        Ok(DataWriter {
            path: path.to_path_buf(),
            out,
            episodes: 0,
            samples: 0,
            bytes: prefix.len() as u64,
        })
    }

    /// Appends one episode chunk.
    pub fn write_episode(&mut self, episode: &EncodedEpisode) -> Result<(), DataError> {
        self.write_chunk(TAG_EPISODE, &episode.bytes)?;
        self.episodes += 1;
        self.samples += episode.samples as u64;
        Ok(())
    }

    /// Writes the end marker and moves the file into place. Returns the file's size in bytes.
    pub fn finish(mut self) -> Result<u64, DataError> {
        let mut end = Vec::with_capacity(16);
        end.extend_from_slice(&self.episodes.to_le_bytes());
        end.extend_from_slice(&self.samples.to_le_bytes());
        self.write_chunk(TAG_END, &end)?;
        let bytes = self.bytes;
        let path = self.path;
        self.out.commit().map_err(|source| DataError::Io {
            path,
            op: "write",
            source,
        })?;
        Ok(bytes)
    }

    fn write_chunk(&mut self, tag: u8, payload: &[u8]) -> Result<(), DataError> {
        let len = u32::try_from(payload.len()).map_err(|_| DataError::BadEpisode {
            path: self.path.clone(),
            episode: self.episodes,
            what: format!("{} bytes is more than a chunk holds (4 GiB)", payload.len()),
        })?;
        let mut frame = [0u8; FRAME_BYTES];
        frame[0] = tag;
        frame[1..5].copy_from_slice(&len.to_le_bytes());
        frame[5..9].copy_from_slice(&CRC32.checksum(payload).to_le_bytes());
        self.out
            .write_all(&frame)
            .and_then(|()| self.out.write_all(payload))
            .map_err(|source| DataError::Io {
                path: self.path.clone(),
                op: "write",
                source,
            })?;
        self.bytes += (FRAME_BYTES + payload.len()) as u64;
        Ok(())
    }
}

/// Reads a demonstration file one episode at a time (memory: one episode), checking every CRC,
/// and refuses a truncated file (no end marker) or one whose totals disagree with its chunks.
#[derive(Debug)]
pub struct DataReader {
    path: PathBuf,
    input: BufReader<File>,
    header: DataHeader,
    offset: u64,
    file_len: u64,
    episodes: u64,
    samples: u64,
    done: bool,
}

impl DataReader {
    /// Opens `path` and reads its prefix and header.
    pub fn open(path: &Path) -> Result<Self, DataError> {
        let file = File::open(path).map_err(|source| DataError::Io {
            path: path.to_path_buf(),
            op: "read",
            source,
        })?;
        let file_len = file.metadata().map_err(|source| DataError::Io {
            path: path.to_path_buf(),
            op: "read",
            source,
        })?;
        let mut reader = DataReader {
            path: path.to_path_buf(),
            file_len: file_len.len(),
            input: BufReader::with_capacity(1 << 20, file),
            header: DataHeader {
                horizon: 0,
                thinning: alpha_core::Thinning::default(),
                source: serde_json::Value::Null,
            },
            offset: 0,
            episodes: 0,
            samples: 0,
            done: false,
        };
        let mut prefix = [0u8; PREFIX_BYTES];
        reader.read_exact(&mut prefix, "the file's prefix (magic, version, header length)")?;
        if prefix[..8] != MAGIC {
            return Err(DataError::NotADataFile {
                path: path.to_path_buf(),
            });
        }
        let version = u16::from_le_bytes([prefix[8], prefix[9]]);
        if version != VERSION {
            return Err(DataError::Version {
                path: path.to_path_buf(),
                found: version,
            });
        }
        let len = u32::from_le_bytes([prefix[12], prefix[13], prefix[14], prefix[15]]) as usize;
        let stored = u32::from_le_bytes([prefix[16], prefix[17], prefix[18], prefix[19]]);
        let at = reader.offset;
        reader.check_remaining(len, "the header")?;
        let mut json = vec![0u8; len];
        reader.read_exact(&mut json, "the header")?;
        let computed = CRC32.checksum(&json);
        if computed != stored {
            return Err(DataError::Checksum {
                path: path.to_path_buf(),
                offset: at,
                what: "header",
                stored,
                computed,
            });
        }
        reader.header = serde_json::from_slice(&json).map_err(|e| DataError::Invalid {
            path: path.to_path_buf(),
            offset: at,
            what: format!("the header is not the expected JSON: {e}"),
        })?;
        Ok(reader)
    }

    /// The file's header.
    pub fn header(&self) -> &DataHeader {
        &self.header
    }

    /// The next episode, `None` after the last (once the end marker has been checked).
    pub fn next_episode(&mut self) -> Result<Option<Episode>, DataError> {
        if self.done {
            return Ok(None);
        }
        let at = self.offset;
        let mut frame = [0u8; FRAME_BYTES];
        self.read_exact(
            &mut frame,
            &format!("a chunk frame after {} episodes, and no end marker", self.episodes),
        )?;
        let len = u32::from_le_bytes([frame[1], frame[2], frame[3], frame[4]]) as usize;
        let stored = u32::from_le_bytes([frame[5], frame[6], frame[7], frame[8]]);
        let what = format!("{len} bytes of chunk {}", self.episodes);
        self.check_remaining(len, &what)?;
        let mut payload = vec![0u8; len];
        self.read_exact(&mut payload, &what)?;
        let computed = CRC32.checksum(&payload);
        let what = if frame[0] == TAG_END {
            "end marker"
        } else {
            "episode chunk"
        };
        if computed != stored {
            return Err(DataError::Checksum {
                path: self.path.clone(),
                offset: at,
                what,
                stored,
                computed,
            });
        }
        match frame[0] {
            TAG_EPISODE => {
                let episode = decode_episode(&payload).map_err(|what| self.invalid(at, what))?;
                self.episodes += 1;
                self.samples += episode.samples.len() as u64;
                Ok(Some(episode))
            }
            TAG_END => {
                let mut cursor = Cursor::new(&payload);
                let (episodes, samples) = (cursor.u64(), cursor.u64());
                let totals = episodes.and_then(|e| samples.map(|s| (e, s)));
                if totals != Ok((self.episodes, self.samples)) || !cursor.at_end() {
                    return Err(self.invalid(
                        at,
                        format!(
                            "the end marker's totals ({totals:?}) differ from the {} episodes and {} samples read",
                            self.episodes, self.samples
                        ),
                    ));
                }
                let mut rest = [0u8; 1];
                if self.input.read(&mut rest).map_err(|e| self.io(e))? != 0 {
                    return Err(self.invalid(self.offset, "bytes after the end marker".to_owned()));
                }
                self.done = true;
                Ok(None)
            }
            tag => Err(self.invalid(at, format!("unknown chunk tag {tag}"))),
        }
    }

    /// Refuses a length beyond the file's end before allocating for it.
    fn check_remaining(&self, len: usize, what: &str) -> Result<(), DataError> {
        if self.offset + len as u64 > self.file_len {
            return Err(DataError::Truncated {
                path: self.path.clone(),
                offset: self.file_len,
                what: format!("the file ends inside {what}"),
            });
        }
        Ok(())
    }

    fn read_exact(&mut self, buf: &mut [u8], what: &str) -> Result<(), DataError> {
        match self.input.read_exact(buf) {
            Ok(()) => {
                self.offset += buf.len() as u64;
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Err(DataError::Truncated {
                path: self.path.clone(),
                offset: self.offset,
                what: format!("the file ends inside {what}"),
            }),
            Err(e) => Err(self.io(e)),
        }
    }

    fn io(&self, source: std::io::Error) -> DataError {
        DataError::Io {
            path: self.path.clone(),
            op: "read",
            source,
        }
    }

    fn invalid(&self, offset: u64, what: String) -> DataError {
        DataError::Invalid {
            path: self.path.clone(),
            offset,
            what,
        }
    }
}

impl Iterator for DataReader {
    type Item = Result<Episode, DataError>;

    /// The next episode; after an error, nothing more.
    fn next(&mut self) -> Option<Self::Item> {
        match self.next_episode() {
            Ok(episode) => episode.map(Ok),
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

/// Little-endian reads from a chunk payload; a read past the end is an error message.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Cursor { bytes, pos: 0 }
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let out = self
            .bytes
            .get(self.pos..self.pos + N)
            .and_then(|s| <[u8; N]>::try_from(s).ok())
            .ok_or_else(|| format!("the chunk ends at its byte {} inside a field", self.bytes.len()))?;
        self.pos += N;
        Ok(out)
    }

    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take::<1>()?[0])
    }

    fn u16(&mut self) -> Result<u16, String> {
        self.take().map(u16::from_le_bytes)
    }

    fn i16(&mut self) -> Result<i16, String> {
        self.take().map(i16::from_le_bytes)
    }

    fn u32(&mut self) -> Result<u32, String> {
        self.take().map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Result<u64, String> {
        self.take().map(u64::from_le_bytes)
    }

    fn f32(&mut self) -> Result<f32, String> {
        self.take().map(f32::from_le_bytes)
    }

    fn cell(&mut self, height: usize, width: usize) -> Result<Cell, String> {
        let (row, col) = (self.u16()?, self.u16()?);
        if usize::from(row) >= height || usize::from(col) >= width {
            return Err(format!("cell ({row}, {col}) is off the {height} × {width} map"));
        }
        Ok(Cell::new(row, col))
    }

    fn at_end(&self) -> bool {
        self.pos == self.bytes.len()
    }
}

fn decode_episode(payload: &[u8]) -> Result<Episode, String> {
    let mut c = Cursor::new(payload);
    let (id, seed, kind) = (c.u64()?, c.u64()?, c.u8()?);
    let kind = *MapKind::ALL
        .get(usize::from(kind))
        .ok_or_else(|| format!("unknown map kind {kind}"))?;
    let (size, height, width, agents) = (c.u16()?, c.u16()?, c.u16()?, c.u16()?);
    let (height, width, agents) = (usize::from(height), usize::from(width), usize::from(agents));
    let steps = c.u32()? as usize;
    debug_assert_eq!(c.pos, EPISODE_FIXED_BYTES);
    let min_bytes = agents * 4 + steps * agents * (RECORD_BYTES + SAMPLE_FIXED_BYTES + 2 * NODE_BYTES);
    if payload.len() < EPISODE_FIXED_BYTES + min_bytes {
        return Err(format!(
            "{steps} steps of {agents} agents need at least {min_bytes} bytes, the chunk has {}",
            payload.len()
        ));
    }
    let goals = (0..agents)
        .map(|_| c.cell(height, width))
        .collect::<Result<Vec<_>, _>>()?;
    let mut records = Vec::with_capacity(steps * agents);
    let mut samples = Vec::with_capacity(steps * agents);
    for step in 0..steps {
        let first = records.len();
        for agent in 0..agents {
            let (cell, next) = (c.cell(height, width)?, c.cell(height, width)?);
            let mut v = [0f32; 7];
            for x in &mut v {
                *x = c.f32()?;
            }
            records.push(Intent {
                agent: agent as u16,
                cell,
                next,
                mean_row: v[0],
                mean_col: v[1],
                var_row: v[2],
                var_col: v[3],
                dir_row: v[4],
                dir_col: v[5],
                mag: v[6],
            });
        }
        for (agent, goal) in goals.iter().enumerate() {
            let cell = records[first + agent].cell;
            samples.push(decode_sample(&mut c, id, agent, step, cell, *goal)?);
        }
    }
    if !c.at_end() {
        return Err(format!("{} bytes after the last step", payload.len() - c.pos));
    }
    Ok(Episode {
        info: EpisodeInfo {
            id,
            seed,
            kind,
            size: usize::from(size),
            height,
            width,
            agents,
            steps,
        },
        samples,
        records,
    })
}

fn decode_sample(
    c: &mut Cursor<'_>,
    episode: u64,
    agent: usize,
    step: usize,
    cell: Cell,
    goal: Cell,
) -> Result<Sample, String> {
    let at = || format!("step {step}, agent {agent}");
    let fov: [u8; FOV_BYTES] = c.take()?;
    let mut local = LocalView {
        channels: [[[0; FOV_SIZE]; FOV_SIZE]; FOV_CHANNELS],
        vector: [0.0; 4],
    };
    for (i, v) in local.channels.iter_mut().flatten().flatten().enumerate() {
        *v = (fov[i / 8] >> (i % 8)) & 1;
    }
    if fov[FOV_BYTES - 1] >> ((FOV_CHANNELS * FOV_SIZE * FOV_SIZE) % 8) != 0 {
        return Err(format!("{}: padding bits of the view are set", at()));
    }
    for v in &mut local.vector {
        *v = c.f32()?;
    }
    let (valid_bits, action, flags) = (c.u8()?, c.u8()?, c.u8()?);
    let action = Action::from_index(usize::from(action)).ok_or_else(|| format!("{}: action {action}", at()))?;
    if valid_bits >= 32 || flags & !FLAG_ALL != 0 {
        return Err(format!(
            "{}: unknown bits in the mask {valid_bits:#x} or flags {flags:#x}",
            at()
        ));
    }
    let valid = Action::ALL.map(|a| valid_bits & (1 << a.index()) != 0);
    let label = Label {
        action,
        valid: flags & FLAG_VALID != 0,
        follow: flags & FLAG_FOLLOW != 0,
        back_step: flags & FLAG_BACK_STEP != 0,
        blocking: (flags & FLAG_BLOCKING_LABELLED != 0).then_some(flags & FLAG_BLOCKING != 0),
    };
    if label.valid != valid[action.index()] {
        return Err(format!("{}: the valid flag disagrees with the mask", at()));
    }
    let (count, ego) = (usize::from(c.u8()?), usize::from(c.u8()?));
    if !(2..=MAX_NODES).contains(&count) || ego >= count {
        return Err(format!("{}: {count} static tokens with the ego at {ego}", at()));
    }
    let mut nodes = Vec::with_capacity(count);
    for _ in 0..count {
        let (rel_row, rel_col) = (c.i16()?, c.i16()?);
        let (na, dg, od) = (c.u16()?, c.u16()?, c.u16()?);
        let row = i32::from(cell.row) + i32::from(rel_row);
        let col = i32::from(cell.col) + i32::from(rel_col);
        let (Ok(row), Ok(col)) = (u16::try_from(row), u16::try_from(col)) else {
            return Err(format!("{}: a static token lies off the map", at()));
        };
        nodes.push(NodeFeature {
            cell: Cell::new(row, col),
            rel_row,
            rel_col,
            na,
            dg,
            od,
        });
    }
    Ok(Sample {
        episode,
        agent,
        step,
        cell,
        goal,
        nodes,
        ego,
        local,
        valid,
        label,
    })
}
