#!/bin/bash
# cloud16's matching runs, one after another (one thread).
cd /work/wt/cloud16
export PYTHONPATH=/work/wt/cloud16 CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
FLIPS=53-64,3-37
CONTROL=21-24,1-5,51-64,39-48,44-74,31-68,2-61,1-68,32-33
CONTACT=50-67,50-57,14-66,54-76,6-23,30-36,55-66,45-57,26-60,17-57,47-56,26-53,27-41,7-58,16-47
R=benchmarks/results/cloud16
for set in $FLIPS $CONTROL $CONTACT; do
  for n in gate pca12; do
    python3 benchmarks/cloud16_flips.py --normals $n --only $set --out $R/flips_$n.jsonl 2>>$R/queue.err
  done
done
echo done
