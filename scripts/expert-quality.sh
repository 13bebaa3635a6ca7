#!/usr/bin/env bash
# The experts' plan quality on the rows of issue 14, SoC / LB (min–max over scenarios) at a time
# limit, in one of four tables:
#   planners (default): lacam (first solution) and lacam-star with both lacam3 techniques
#     (--scatter on --monte-carlo MC), lacam-lns with its defaults (both off), and the
#     first-solution times of lacam and lacam-lns;
#   ablation: lacam-lns with LaCAM's successor generation switched: as before the lacam3
#     techniques (--scatter off --monte-carlo 1), + scattering, + Monte-Carlo (MC successors,
#     default 4), + both; the first-solution time of each;
#   replanner: lacam-lns replanning by space-time A* and by SIPP (--replanner);
#   threads: lacam-lns refining on one thread and on THREADS (default 2; --threads);
#   first: the same four settings for lacam's first solution, with the CPU time of each command
#     (user + system, map loading included), which unlike wall time does not depend on the load.
# Usage: bash scripts/expert-quality.sh [ALPHA] [MAPS_DIR] [TIME_LIMIT] [SCENARIOS] [TABLE]
#   defaults: target/release/alpha, ../shared/maps, 1s, "1 2 3", planners; MC=N sets the count,
#   THREADS=N the threads.
set -euo pipefail
cd "$(dirname "$0")/.."
alpha=${1:-target/release/alpha}
maps=${2:-../shared/maps}
limit=${3:-1s}
scens=${4:-1 2 3}
table=${5:-planners}
mc=${MC:-4}
threads=${THREADS:-2}
rows="room-32-32-4:64 warehouse-10-20-10-2-1:256 den312d:128 random-32-32-20:128 maze-32-32-4:32"

# min–max of the numbers on stdin, with the given printf format; "unsolved" lines are counted.
range() {
    sort -g | awk -v f="$1" '/unsolved/ { u++; next } !n++ { lo = $1 } { hi = $1 }
        END { if (n) printf f "–" f, lo, hi; else printf "–"; if (u) printf " (%d unsolved)", u }'
}

# The columns: a name each, and the solver and flags it runs.
case $table in
planners)
    names=(lacam lacam-star lacam-lns)
    runs=("--solver lacam --scatter on --monte-carlo $mc" "--solver lacam-star --scatter on --monte-carlo $mc"
        "--solver lacam-lns")
    echo "| instance | lacam (first) | lacam-star ($limit) | lacam-lns ($limit) | first solution, ms: lacam / lacam-lns |"
    echo "|---|---|---|---|---|"
    ;;
ablation)
    names=(today scatter mc both)
    runs=("--solver lacam-lns --scatter off --monte-carlo 1" "--solver lacam-lns --scatter on --monte-carlo 1"
        "--solver lacam-lns --scatter off --monte-carlo $mc" "--solver lacam-lns --scatter on --monte-carlo $mc")
    echo "| instance | lacam-lns ($limit) | + scattering | + Monte-Carlo ($mc) | + both | first solution, ms: the four |"
    echo "|---|---|---|---|---|---|"
    ;;
replanner)
    names=(astar sipp)
    runs=("--solver lacam-lns --replanner astar" "--solver lacam-lns --replanner sipp")
    echo "| instance | lacam-lns ($limit), space-time A* | lacam-lns ($limit), SIPP |"
    echo "|---|---|---|"
    ;;
threads)
    names=(one many)
    runs=("--solver lacam-lns --threads 1" "--solver lacam-lns --threads $threads")
    echo "| instance | lacam-lns ($limit), 1 thread | lacam-lns ($limit), $threads threads |"
    echo "|---|---|---|"
    ;;
first)
    names=(today scatter mc both)
    runs=("--solver lacam --scatter off --monte-carlo 1" "--solver lacam --scatter on --monte-carlo 1"
        "--solver lacam --scatter off --monte-carlo $mc" "--solver lacam --scatter on --monte-carlo $mc")
    echo "| instance | lacam (first) | + scattering | + Monte-Carlo ($mc) | + both | CPU ms: the four |"
    echo "|---|---|---|---|---|---|"
    ;;
*)
    echo "unknown table $table (planners, ablation, replanner, threads or first)" >&2
    exit 2
    ;;
esac

for row in $rows; do
    map=${row%:*} agents=${row#*:}
    declare -A ratios=() times=()
    for c in "${!names[@]}"; do
        for k in $scens; do
            # shellcheck disable=SC2086 # the flags of a column split into words
            out=$(/usr/bin/time -f "cpu_s %U %S" "$alpha" solve --map "$maps/$map.map" \
                --scen "$maps/$map-random-$k.scen" --agents "$agents" ${runs[$c]} --time-limit "$limit" --seed 0 \
                --anytime-log 2>&1)
            ratio=$(grep -o 'ratio [0-9.]*' <<< "$out" | cut -d' ' -f2 || true)
            ratios[$c]+="${ratio:-unsolved} "
            if [ "$table" = first ]; then
                times[$c]+="$(awk '/^cpu_s/ { print ($2 + $3) * 1000 }' <<< "$out") "
            else
                # The first row of the anytime log: the first solution's time.
                times[$c]+="$(awk 'seen { print $1 * 1000; exit } /^time_s/ { seen = 1 }' <<< "$out") "
            fi
        done
    done
    cells=() firsts=()
    for c in "${!names[@]}"; do
        cells+=("$(tr ' ' '\n' <<< "${ratios[$c]}" | grep . | range %.2f)")
        firsts+=("$(tr ' ' '\n' <<< "${times[$c]}" | grep . | range %.0f)")
    done
    n=$(wc -w <<< "$scens")
    case $table in
    planners) echo "| $map, $agents agents ($n scenarios) | ${cells[0]} | ${cells[1]} | ${cells[2]} | ${firsts[0]} / ${firsts[2]} |" ;;
    replanner | threads) echo "| $map, $agents agents ($n scenarios) | ${cells[0]} | ${cells[1]} |" ;;
    ablation | first) echo "| $map, $agents agents ($n scenarios) | ${cells[0]} | ${cells[1]} | ${cells[2]} | ${cells[3]} | ${firsts[0]} / ${firsts[1]} / ${firsts[2]} / ${firsts[3]} |" ;;
    esac
    unset ratios times
done
