#!/usr/bin/env bash
# The kill matrix as a benchmark: SIGKILL and SIGSTOP of each process of a real-time run
# (executive, plant, disturbance, bridge, recorder), REPS times per cell (default 20), and the
# table of times from the signal to the run's end (for the disturbance generator, whose loss the
# flight outlives, to the loss being declared), p50 and max per cell. Every repetition also
# asserts what the test does: noticed and named, nothing left after 2 s, no stale iceoryx2 node,
# the next run of the same name works, the MCAP file opens.
#   tests/kill_matrix.sh [REPS]      (about 55 s per repetition of the ten cells: 18 min for 20)
set -euo pipefail
cd "$(dirname "$0")/.."
QUADEXEC_KILL_MATRIX_REPS="${1:-20}" cargo test -q -p system-tests --test failures kill_matrix -- --nocapture 2>&1 |
    sed -n '/^cell /,/^$/p'
