//! The shields: two convoys meeting head-on deadlock under the veto and pass under PIBT; a
//! head-on meeting on a one-cell loop that PIBT never resolves, solved by an escape after a
//! while without progress and by one once its moves repeat (a livelock), a frozen
//! deadlock in a dead end freed by an escape once its agents stood still, and the
//! searches for an agent no escape can free spaced out, and the same escapes planned by the
//! robots' messages; the
//! decentralized PIBT step gives the centralized moves on room maps with 16 to 128 agents, and
//! what its exchange costs (run with `--nocapture` for the table).

use alpha_core::{Action, Cell, HostPibtScratch, PibtSlot, ShieldNode, pibt_step, update_priorities};
use alpha_train::episode::run_episode;
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::{Instance, sample_instance};
use alpha_train::movingai::MovingAiMap;
use alpha_train::policy::{GoalFields, Pibt, ShortestPath, shortest_path_preferences};
use alpha_train::shield::{EscapeSettings, ExchangeCost, exchange};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

mod common;
use common::{ONE_CELL_LOOP_MAP, grid_from};

#[test]
fn two_convoys_head_on_deadlock_under_the_veto_and_pass_under_pibt() {
    // A corridor with a side pocket between two open areas; the convoys of three start in it,
    // nose to nose two cells apart, each bound for the area behind the other.
    let grid = grid_from(&["....@@@@@@@@@....", ".................", "....@@@@.@@@@...."]);
    let starts: Vec<Cell> = [4, 5, 6, 10, 11, 12].iter().map(|&c| Cell::new(1, c)).collect();
    let goals = vec![
        Cell::new(0, 14),
        Cell::new(1, 15),
        Cell::new(2, 16),
        Cell::new(0, 2),
        Cell::new(1, 1),
        Cell::new(2, 0),
    ];
    let instance = Instance::new(&grid, starts, goals).unwrap();
    let limit = 100;

    let mut veto = ShortestPath::with_veto(&grid, instance.goals()).unwrap();
    let vetoed = run_episode(&grid, &instance, &mut veto, limit, false).unwrap();
    assert!(
        !vetoed.metrics.success,
        "the leaders meet nose to nose and wait forever"
    );
    assert_eq!(vetoed.metrics.agent_stops, 0, "the veto stopped every collision itself");
    assert!(veto.vetoes() >= 2 * (limit - 5));

    for seed in 0..5 {
        let mut pibt = Pibt::new(&grid, instance.goals(), seed).unwrap();
        let passed = run_episode(&grid, &instance, &mut pibt, limit, false).unwrap();
        assert!(
            passed.metrics.success,
            "seed {seed}: under PIBT one convoy backs out and lets the other pass"
        );
        assert_eq!(passed.metrics.agent_stops, 0);
        assert_eq!(passed.metrics.executed_collisions, 0);
        assert!(passed.metrics.makespan < 40, "seed {seed}: {}", passed.metrics.makespan);
    }
}

/// Mean and largest value.
#[test]
fn a_head_on_meeting_on_a_one_cell_loop_fails_under_pibt_and_passes_with_an_escape() {
    // A loop one cell wide, 26 cells round. The two agents meet nose to nose on its left side,
    // each with its goal two cells behind the other: one has to go the long way round, which
    // no one-step PIBT ranking ever chooses.
    let grid = MovingAiMap::read(ONE_CELL_LOOP_MAP.as_ref())
        .and_then(|m| m.grid())
        .unwrap();
    let starts = vec![Cell::new(3, 1), Cell::new(4, 1)];
    let goals = vec![Cell::new(5, 1), Cell::new(2, 1)];
    let instance = Instance::new(&grid, starts, goals).unwrap();
    let limit = 200;
    let escape = EscapeSettings {
        after: 16,
        radius: 24,
        still: 0,
        period: 0,
    };
    for seed in 0..3 {
        let mut pibt = Pibt::new(&grid, instance.goals(), seed).unwrap();
        let stuck = run_episode(&grid, &instance, &mut pibt, limit, false).unwrap();
        assert!(!stuck.metrics.success, "seed {seed}: plain PIBT solved it");
        assert_eq!(pibt.escape_stats(), None);

        let mut escaping = Pibt::new(&grid, instance.goals(), seed)
            .unwrap()
            .with_escape(&grid, escape)
            .unwrap();
        let passed = run_episode(&grid, &instance, &mut escaping, limit, false).unwrap();
        assert!(passed.metrics.success, "seed {seed}: the escape did not solve it");
        assert_eq!(passed.metrics.executed_collisions, 0);
        let stats = escaping.escape_stats().unwrap();
        assert_eq!((stats.planned, stats.broken), (1, 0), "seed {seed}: {stats:?}");
        // Stuck after 16 steps, then the long way round (at least 13 steps) for one of them.
        assert!(passed.metrics.makespan > 16 + 13, "{}", passed.metrics.makespan);
    }
}

#[test]
fn a_livelock_on_a_one_cell_loop_gets_an_escape_once_its_moves_repeat() {
    // The head-on meeting above under plain PIBT is a livelock: each agent reaches its goal in
    // turn and is pushed off it again, up and down the left side, 8 steps a lap. Every lap
    // brings both back to their goals, so a trigger on progress (here after 1,000 steps) never
    // fires; one on repeating moves (periods up to 32, seen over 32 steps) does.
    let grid = MovingAiMap::read(ONE_CELL_LOOP_MAP.as_ref())
        .and_then(|m| m.grid())
        .unwrap();
    let instance = Instance::new(
        &grid,
        vec![Cell::new(3, 1), Cell::new(4, 1)],
        vec![Cell::new(5, 1), Cell::new(2, 1)],
    )
    .unwrap();
    let run = |period: u16, seed: u64| {
        let escape = EscapeSettings {
            after: 1000,
            radius: 24,
            still: 0,
            period,
        };
        let mut pibt = Pibt::new(&grid, instance.goals(), seed)
            .unwrap()
            .with_escape(&grid, escape)
            .unwrap();
        let episode = run_episode(&grid, &instance, &mut pibt, 200, false).unwrap();
        (episode.metrics, pibt.escape_stats().unwrap())
    };
    for seed in 0..3 {
        let (looping, stats) = run(0, seed);
        assert!(!looping.success, "seed {seed}: plain PIBT left the loop");
        assert_eq!(stats.planned, 0, "seed {seed}: {stats:?}");
        let (escaped, stats) = run(32, seed);
        assert!(escaped.success, "seed {seed}: the escape did not solve it ({stats:?})");
        assert_eq!(escaped.executed_collisions, 0);
        assert_eq!((stats.planned, stats.broken), (1, 0), "seed {seed}: {stats:?}");
        // Not before 32 steps of repeating moves, then the long way round for one of them.
        assert!(escaped.makespan > 32 + 13, "seed {seed}: {}", escaped.makespan);
    }
}

#[test]
fn a_frozen_deadlock_in_a_dead_end_gets_an_escape_once_the_agents_stood_still() {
    // A dead end one cell wide, its goals in the wrong order: the agent inside must come out
    // for the other to pass. With the outer one first in PIBT's order both wait forever, and
    // neither comes closer to its goal. An escape after 1,000 steps without progress never comes
    // within the episode; one after 8 steps standing still does.
    let grid = grid_from(&[".@@@@", ".@@@@", ".@@@@", ".....", "....."]);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 0), Cell::new(1, 0)],
        vec![Cell::new(2, 0), Cell::new(0, 0)],
    )
    .unwrap();
    let limit = 200;
    let run = |still: u16, seed: u64| {
        let escape = EscapeSettings {
            after: 1000,
            radius: 8,
            still,
            period: 0,
        };
        let mut pibt = Pibt::new(&grid, instance.goals(), seed)
            .unwrap()
            .with_escape(&grid, escape)
            .unwrap();
        let episode = run_episode(&grid, &instance, &mut pibt, limit, false).unwrap();
        (episode.metrics, pibt.escape_stats().unwrap())
    };
    for seed in 0..4 {
        let (waiting, _) = run(0, seed);
        assert!(!waiting.success, "seed {seed}: plain PIBT freed the dead end");
        let (escaped, stats) = run(8, seed);
        assert!(escaped.success, "seed {seed}: the escape did not solve it ({stats:?})");
        assert_eq!(escaped.executed_collisions, 0);
        assert_eq!((stats.planned, stats.broken), (1, 0), "seed {seed}: {stats:?}");
        assert!(escaped.makespan > 8, "seed {seed}: {}", escaped.makespan);
    }
}

#[test]
fn a_stuck_agent_that_no_plan_can_free_is_searched_for_less_and_less_often() {
    // Two agents on a line, each with its goal behind the other: no plan exists. The wait
    // between searches doubles, 16 steps up to 256: in 512 steps each agent is searched for at
    // most 6 times (it would be 31 times at a fixed wait of 16 steps).
    let grid = grid_from(&["......"]);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 1), Cell::new(0, 3)],
        vec![Cell::new(0, 4), Cell::new(0, 0)],
    )
    .unwrap();
    let escape = EscapeSettings {
        after: 16,
        radius: 8,
        still: 0,
        period: 0,
    };
    let mut pibt = Pibt::new(&grid, instance.goals(), 0)
        .unwrap()
        .with_escape(&grid, escape)
        .unwrap();
    let episode = run_episode(&grid, &instance, &mut pibt, 512, false).unwrap();
    assert!(!episode.metrics.success);
    let stats = pibt.escape_stats().unwrap();
    assert_eq!(stats.planned, 0, "{stats:?}");
    assert!((1..=12).contains(&stats.unplanned), "{stats:?}");
}

#[test]
fn escapes_planned_by_messages_equal_the_centralized_ones_move_for_move() {
    // Dense PIBT episodes whose agents get stuck early (after 4 steps without progress or 3
    // standing still) and often, so that many stuck robots claim in one step, near each other:
    // the exchange must give the same plans.
    let mut exchanges = 0;
    for (side, agents, seed) in [(20, 48, 0), (20, 96, 1), (40, 64, 2), (40, 128, 3)] {
        let grid = generate(MapKind::Room, side, seed).unwrap();
        let instance = sample_instance(&grid, agents, seed).unwrap();
        let escape = EscapeSettings {
            after: 4,
            radius: 8,
            still: 3,
            period: 8,
        };
        let run = |by_messages: bool| {
            let mut pibt = Pibt::new(&grid, instance.goals(), seed)
                .unwrap()
                .with_escape(&grid, escape)
                .unwrap();
            if by_messages {
                pibt = pibt.with_escape_exchange();
            }
            let episode = run_episode(&grid, &instance, &mut pibt, 128, true).unwrap();
            (episode.steps, pibt.escape_stats(), pibt.escape_exchange_cost())
        };
        let (central_steps, central_stats, none) = run(false);
        let (exchange_steps, exchange_stats, cost) = run(true);
        assert_eq!(none, None);
        let stats = central_stats.unwrap();
        assert!(stats.planned > 0, "side {side}, {agents} agents: no escape to compare");
        assert_eq!(exchange_stats, central_stats, "side {side}, {agents} agents");
        assert_eq!(exchange_steps, central_steps, "side {side}, {agents} agents");
        let cost = cost.unwrap();
        println!(
            "side {side}, {agents} agents: {stats}; exchange on {} steps, {:.1} rounds a step (max {}), {:.1} messages a step",
            cost.exchanges,
            cost.rounds as f64 / cost.exchanges.max(1) as f64,
            cost.max_rounds,
            cost.messages as f64 / cost.exchanges.max(1) as f64
        );
        assert!(cost.max_rounds >= 3, "claims, records and a resolution");
        exchanges += cost.exchanges;
    }
    assert!(exchanges > 0);
}

fn mean_max(values: &[usize]) -> (f64, usize) {
    let max = values.iter().copied().max().unwrap_or(0);
    (values.iter().sum::<usize>() as f64 / values.len().max(1) as f64, max)
}

/// PIBT episodes with shortest-path preferences on room maps of side 40: every step both forms
/// run and must agree; returns each step's exchange cost.
fn decentralized_episodes(agents: usize, instances: u64, steps: usize, radius: u16) -> Vec<ExchangeCost> {
    let mut costs = Vec::new();
    for seed in 0..instances {
        let grid = generate(MapKind::Room, 40, seed).unwrap();
        let instance = sample_instance(&grid, agents, seed).unwrap();
        let fields = GoalFields::new(&grid, instance.goals()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut positions = instance.starts().to_vec();
        let mut priorities = vec![0; agents];
        let mut cells = vec![PibtSlot::EMPTY; grid.cell_count()];
        let mut scratch = Box::new(HostPibtScratch::new());
        let mut nodes = vec![ShieldNode::new(); agents];
        let (mut central, mut local) = (vec![Action::Wait; agents], vec![Action::Wait; agents]);
        for step in 0..steps {
            let preferences: Vec<_> = (0..agents)
                .map(|i| shortest_path_preferences(&grid, &fields, i, positions[i], &mut rng, |_| false))
                .collect();
            pibt_step(
                &grid,
                &positions,
                &preferences,
                &priorities,
                &mut cells,
                &mut scratch,
                &mut central,
            )
            .unwrap();
            let cost = exchange(
                &grid,
                &positions,
                &preferences,
                &priorities,
                radius,
                &mut nodes,
                &mut cells,
                &mut local,
            )
            .unwrap();
            assert_eq!(local, central, "{agents} agents, seed {seed}, step {step}");
            costs.push(cost);
            for (cell, action) in positions.iter_mut().zip(&central) {
                *cell = grid.step(*cell, *action).unwrap();
            }
            update_priorities(&positions, instance.goals(), &mut priorities).unwrap();
            if positions == instance.goals() {
                break;
            }
        }
    }
    costs
}

#[test]
fn decentralized_pibt_equals_the_centralized_step_and_its_cost() {
    println!(
        "| agents | steps | rounds per step (mean / max) | messages per step (mean / max) | records per message |"
    );
    println!("|---:|---:|---:|---:|---:|");
    for agents in [16, 32, 64, 128] {
        let costs = decentralized_episodes(agents, 2, 150, alpha_core::shield::MIN_RADIUS);
        let rounds: Vec<usize> = costs.iter().map(|c| c.rounds).collect();
        let messages: Vec<usize> = costs.iter().map(|c| c.messages).collect();
        let records: usize = costs.iter().map(|c| c.records).sum();
        let (rounds_mean, rounds_max) = mean_max(&rounds);
        let (messages_mean, messages_max) = mean_max(&messages);
        println!(
            "| {agents} | {} | {rounds_mean:.1} / {rounds_max} | {messages_mean:.1} / {messages_max} | {:.1} |",
            costs.len(),
            records as f64 / messages.iter().sum::<usize>().max(1) as f64
        );
        assert!(rounds.iter().all(|&r| (1..=agents).contains(&r)));
        assert!(costs.iter().all(|c| c.messages >= agents));
    }
}
