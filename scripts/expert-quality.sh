#!/usr/bin/env bash
# The experts' plan quality on the rows of issue 14: SoC / LB (min–max over scenarios) at a time
# limit for lacam (first solution), lacam-star and lacam-lns, and the first-solution times of lacam
# and lacam-lns (which starts from the same first solution).
# Usage: bash scripts/expert-quality.sh [ALPHA] [MAPS_DIR] [TIME_LIMIT] [SCENARIOS]
#   defaults: target/release/alpha, ../shared/maps, 1s, "1 2 3"
set -euo pipefail
cd "$(dirname "$0")/.."
alpha=${1:-target/release/alpha}
maps=${2:-../shared/maps}
limit=${3:-1s}
scens=${4:-1 2 3}
rows="room-32-32-4:64 warehouse-10-20-10-2-1:256 den312d:128 random-32-32-20:128 maze-32-32-4:32"

# min–max of the numbers on stdin, with the given printf format.
range() { sort -g | awk -v f="$1" 'NR == 1 { lo = $1 } { hi = $1 } END { printf f "–" f, lo, hi }'; }

echo "| instance | lacam (first) | lacam-star ($limit) | lacam-lns ($limit) | first solution, ms: lacam / lacam-lns |"
echo "|---|---|---|---|---|"
for row in $rows; do
    map=${row%:*} agents=${row#*:}
    declare -A ratios=() times=()
    for solver in lacam lacam-star lacam-lns; do
        for k in $scens; do
            out=$("$alpha" solve --map "$maps/$map.map" --scen "$maps/$map-random-$k.scen" --agents "$agents" \
                --solver "$solver" --time-limit "$limit" --seed 0 --anytime-log)
            ratios[$solver]+="$(grep -o 'ratio [0-9.]*' <<< "$out" | cut -d' ' -f2) "
            # The first row of the anytime log: the first solution's time.
            times[$solver]+="$(awk 'seen { print $1 * 1000; exit } /^time_s/ { seen = 1 }' <<< "$out") "
        done
    done
    cells=()
    for solver in lacam lacam-star lacam-lns; do
        cells+=("$(tr ' ' '\n' <<< "${ratios[$solver]}" | grep . | range %.2f)")
    done
    first="$(tr ' ' '\n' <<< "${times[lacam]}" | grep . | range %.0f) / $(tr ' ' '\n' <<< "${times[lacam-lns]}" | grep . | range %.0f)"
    n=$(wc -w <<< "$scens")
    echo "| $map, $agents agents ($n scenarios) | ${cells[0]} | ${cells[1]} | ${cells[2]} | $first |"
    unset ratios times
done
