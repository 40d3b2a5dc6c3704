#!/bin/sh
# The arm rows on main after the overhead merge (3ce6352) against 15af133, interleaved, normal priority
# (the soaks beside them run at nice 19, a helper at nice 5); `uptime` after each run. From this folder.
PY=/work/main/.venv/bin/python
HERE=$(pwd)
OLD=/work/wt-15af
B='import sys; from wbc.apps.cli import main; sys.exit(main())'
: > load.txt
for i in 1 2 3; do
  (cd $OLD && PYTHONPATH=$OLD $PY -c "$B" bench --stacks osc impedance \
      --solvers proxsuite daqp-native --json --no-progress > $HERE/arm-15af133-run$i.json)
  echo "arm-15af133-run$i $(uptime)" >> load.txt
  (cd /work/main && PYTHONPATH=/work/main/src $PY -c "$B" bench --stacks osc impedance \
      --solvers proxsuite daqp-native --json --no-progress > $HERE/arm-speed-run$i.json)
  echo "arm-speed-run$i $(uptime)" >> load.txt
done
$PY /work/main/benchmarks/results/bench-s15/compare_bench.py > compare.txt
