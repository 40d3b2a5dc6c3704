#!/bin/sh
# What ran (from /work/wt-walkstep; main's tree at /work/main is the "before"), interleaved, one at a time.
R=/work/wt-walkstep/benchmarks/results/walkstep-s18
PY=/work/main/.venv/bin/python
SET=${1:-bench}        # bench (first set, beside the G1 tests' end) or bench2 (after the whole suite)
for n in 1 2 3; do
  for tree in main walkstep; do
    if [ $tree = main ]; then dir=/work/main; else dir=/work/wt-walkstep; fi
    (cd $dir && PYTHONPATH=$dir/src nice -n 5 $PY -m wbc.apps.cli bench --stacks g1-walk --solvers daqp-native \
        --json --no-progress > $R/$SET-$tree-run$n.json 2> $R/$SET-$tree-run$n.err)
    echo "$SET $tree run$n $(uptime)" >> $R/load.txt
  done
done
# per phase (benchmarks/g1_step_parts.py, the walker's callables wrapped; this tree's script on both trees)
for n in 1 2; do
  for tree in main walkstep; do
    if [ $tree = main ]; then dir=/work/main; else dir=/work/wt-walkstep; fi
    (cd $dir && PYTHONPATH=$dir/src nice -n 5 $PY /work/wt-walkstep/benchmarks/g1_step_parts.py --duration 5 \
        --json $R/parts-$tree-run$n.json > $R/parts-$tree-run$n.txt 2>&1)
    echo "parts $tree run$n $(uptime)" >> $R/load.txt
  done
done
