#!/bin/bash
# round 15, queue 8 (after queue 7): PCA of 12, with the PCA of 6's directions where the two differ by over 20 degrees; contact and control training pairs
cd /work/wt/pc15
export CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt/pc15
R=benchmarks/results/pc15
while kill -0 $(cat $R/queue7.pid) 2>/dev/null; do sleep 5; done
CONTACT=50-67,50-57,14-66,54-76,6-23,30-36,55-66,45-57,26-60,17-57,47-56,26-53,3-37,27-41,7-58,16-47
CONTROL=21-24,1-5,51-64,39-48,44-74,53-64,31-68,2-61,1-68,32-33
python3 benchmarks/pc15_normal_variants.py mix20 --only $CONTACT,$CONTROL --variants vertices --partial off --out $R/train_mix20.jsonl
