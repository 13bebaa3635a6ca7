//! The robot stream without QEMU: a recording replays on a firmware-sized `Robot` to the
//! decisions of the simulation it came from (its patience, confidence and ties included), the golden stream replays to its expected file,
//! and a damaged stream is refused with a typed error.

use alpha_core::blob::Blob;
use alpha_core::nn::Precision;
use alpha_core::robot::{Fallback, Unstick};
use alpha_core::stream::{StreamError, read_stream};
use alpha_core::{NetConfig, Network, Thinning, Ties};
use alpha_train::features::MapFeatures;
use alpha_train::model::random_blob;
use alpha_train::model_policy::ModelSettings;
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::robot_stream::{RobotStreamError, decision_line, record, replay};
use alpha_train::shield::Shield;

mod common;
use common::{fixture, model_blob, root};

#[test]
fn a_recording_replays_to_the_simulated_decisions() {
    let grid = MovingAiMap::read(&root().join("fixtures/room-32-32-4.map"))
        .and_then(|m| m.grid())
        .expect("the fixture map");
    let instance = Scenario::read(&root().join("fixtures/room-32-32-4-random-1.scen"))
        .expect("the fixture scenario")
        .instance(&grid, 12)
        .expect("an instance");
    let bytes = random_blob(&NetConfig::default(), 3, Precision::Int8).expect("a random blob");
    let blob = Blob::read(&bytes).expect("a valid blob");
    let network = Network::new(&blob).expect("a network");
    let map = MapFeatures::build(&grid, Thinning::MedialAxis).expect("the map graph");
    for shield in [Shield::None, Shield::Veto] {
        let settings = ModelSettings {
            shield,
            ..ModelSettings::default()
        };
        let recording = record(&grid, map.graph.nodes(), &network, &instance, settings, 5, 30).expect("a recording");
        let replayed = replay(&recording.stream, &network, Precision::Int8).expect("a replay");
        assert_eq!(replayed, recording.decisions, "shield {shield}");
    }
    // The robot's patience, fallback and confidence travel in the header: a robot unsure of
    // some of its choices replays them ranked by distance, as it decided them.
    let unsure = ModelSettings {
        shield: Shield::Veto,
        patience: 2,
        fallback: Fallback::Distance,
        confidence: 0.3,
        ..ModelSettings::default()
    };
    let recording = record(&grid, map.graph.nodes(), &network, &instance, unsure, 5, 30).expect("a recording");
    let deferred = recording.decisions.iter().filter(|d| d.deferred).count();
    assert!(deferred > 0 && deferred < 30, "{deferred} of 30 decisions deferred");
    let replayed = replay(&recording.stream, &network, Precision::Int8).expect("a replay");
    assert_eq!(replayed, recording.decisions);
    // And its ties: the header says free, and the replay ranks equal distances as the robot did.
    let free = ModelSettings {
        ties: Ties::Free,
        ..unsure
    };
    let recording = record(&grid, map.graph.nodes(), &network, &instance, free, 5, 30).expect("a recording");
    let (header, _) = read_stream(&recording.stream).expect("a stream");
    assert_eq!(header.ties, Ties::Free);
    let replayed = replay(&recording.stream, &network, Precision::Int8).expect("a replay");
    assert_eq!(replayed, recording.decisions);
    // So do its unstick draws: a robot jammed in a team of 8 draws off its greedy choice, and
    // the replay draws the same.
    let jammed = ModelSettings {
        shield: Shield::Veto,
        unstick: Unstick {
            after: 1,
            temperature: 20.0,
            stalled: 0,
        },
        ..ModelSettings::default()
    };
    let recording = record(&grid, map.graph.nodes(), &network, &instance, jammed, 5, 30).expect("a recording");
    let plain = record(
        &grid,
        map.graph.nodes(),
        &network,
        &instance,
        ModelSettings::default(),
        5,
        30,
    )
    .expect("a recording");
    assert_ne!(recording.decisions, plain.decisions, "the draws changed nothing");
    let replayed = replay(&recording.stream, &network, Precision::Int8).expect("a replay");
    assert_eq!(replayed, recording.decisions);
    // And the draws after steps without progress: never standing still long enough for the
    // first trigger, the robot draws by the second alone, and the replay draws the same.
    let stalled = ModelSettings {
        unstick: Unstick {
            after: 1000,
            stalled: 2,
            ..jammed.unstick
        },
        ..jammed
    };
    let recording = record(&grid, map.graph.nodes(), &network, &instance, stalled, 5, 30).expect("a recording");
    let drawn = recording.decisions.iter().filter(|d| d.drawn).count();
    assert!(drawn > 0, "no draw without progress");
    let replayed = replay(&recording.stream, &network, Precision::Int8).expect("a replay");
    assert_eq!(replayed, recording.decisions);
    let pibt = ModelSettings {
        shield: Shield::Pibt,
        ..ModelSettings::default()
    };
    assert!(matches!(
        record(&grid, map.graph.nodes(), &network, &instance, pibt, 0, 1),
        Err(RobotStreamError::PibtShield)
    ));
}

#[test]
fn the_golden_stream_replays_to_its_expected_decisions() {
    let bytes = std::fs::read(model_blob("int8")).expect("the shipped model");
    let blob = Blob::read(&bytes).expect("a valid blob");
    let network = Network::new(&blob).expect("a network");
    let stream = std::fs::read(fixture("int8-16.stream")).expect("the golden stream");
    let expected = std::fs::read_to_string(fixture("int8-16.expected")).expect("the expected decisions");
    let replayed = replay(&stream, &network, Precision::Int8).expect("a replay");
    let lines: Vec<String> = replayed.iter().enumerate().map(|(k, d)| decision_line(k, d)).collect();
    assert_eq!(lines, expected.lines().collect::<Vec<_>>());
}

#[test]
fn a_damaged_stream_is_refused() {
    let stream = std::fs::read(fixture("int8-16.stream")).expect("the golden stream");
    let mut wrong_magic = stream.clone();
    wrong_magic[0] ^= 0x01;
    assert!(matches!(read_stream(&wrong_magic), Err(StreamError::Magic(_))));
    let (_, mut reader) = read_stream(&stream[..stream.len() - 7]).expect("the header");
    let error = loop {
        match reader.next_step() {
            Ok(Some(_)) => {}
            Ok(None) => panic!("a truncated stream reads to its end"),
            Err(e) => break e,
        }
    };
    assert_eq!(error, StreamError::Decode { step: Some(49) });
    let mut longer = stream.clone();
    longer.push(0);
    let (_, mut reader) = read_stream(&longer).expect("the header");
    let error = loop {
        match reader.next_step() {
            Ok(Some(_)) => {}
            Ok(None) => panic!("a stream with trailing bytes reads to its end"),
            Err(e) => break e,
        }
    };
    assert_eq!(error, StreamError::TrailingBytes(1));
}
