#!/bin/bash
# cloud16's one run of the 45 test pairs (80-89): both normal settings, 15 pairs at a time.
cd /work/wt/cloud16
export PYTHONPATH=/work/wt/cloud16 CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
R=benchmarks/results/cloud16
for set in 80-81,80-82,80-83,80-84,80-85,80-86,80-87,80-88,80-89,81-82,81-83,81-84,81-85,81-86,81-87 81-88,81-89,82-83,82-84,82-85,82-86,82-87,82-88,82-89,83-84,83-85,83-86,83-87,83-88,83-89 84-85,84-86,84-87,84-88,84-89,85-86,85-87,85-88,85-89,86-87,86-88,86-89,87-88,87-89,88-89; do
  for n in gate pca12; do
    python3 benchmarks/cloud16_flips.py --normals $n --only $set --out $R/flips_${n}_test.jsonl 2>>$R/queue_test.err
  done
done
echo done
