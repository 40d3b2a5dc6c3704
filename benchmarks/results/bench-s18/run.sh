#!/bin/sh
# What ran for bench-s18 (from this folder, benchmarks/results/bench-s18 of the overhead worktree, and
# from its final/ as `sh ../run.sh`):
# the arm's osc and impedance rows and the step's phases, 15af133 and this tree interleaved, `uptime`
# after each run; then the comparison. PY is the project's interpreter.
PY=/work/main/.venv/bin/python
HERE=$(pwd)
TREE=/work/wt-overhead
OLD=/work/wt-15af
B='import sys; from wbc.apps.cli import main; sys.exit(main())'
: > load.txt
for i in 1 2 3; do
  (cd $OLD && PYTHONPATH=$OLD nice -n 5 $PY $TREE/benchmarks/step_overhead.py --stacks osc impedance \
      --steps 1000 --rounds 3 > $HERE/phases-15af-$i.txt)
  echo "phases-15af-$i $(uptime)" >> load.txt
  (cd $TREE && PYTHONPATH=$TREE/src nice -n 5 $PY benchmarks/step_overhead.py --stacks osc impedance \
      --steps 1000 --rounds 3 > $HERE/phases-overhead-$i.txt)
  echo "phases-overhead-$i $(uptime)" >> load.txt
done
for i in 1 2 3; do
  (cd $OLD && PYTHONPATH=$OLD nice -n 5 $PY -c "$B" bench --stacks osc impedance \
      --solvers proxsuite daqp-native --json --no-progress > $HERE/arm-15af133-run$i.json)
  echo "arm-15af133-run$i $(uptime)" >> load.txt
  (cd $TREE && PYTHONPATH=$TREE/src nice -n 5 $PY -c "$B" bench --stacks osc impedance \
      --solvers proxsuite daqp-native --json --no-progress > $HERE/arm-speed-run$i.json)
  echo "arm-speed-run$i $(uptime)" >> load.txt
done
$PY $TREE/benchmarks/results/bench-s15/compare_bench.py > compare.txt
