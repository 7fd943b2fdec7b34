#!/bin/bash
# round 15, queue 9 (after queue 8): PCA of 6 on pc13's other 18 training pairs of train:40 (information after the decision; the product's figures are pc13's)
cd /work/wt/pc15
export CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt/pc15
R=benchmarks/results/pc15
while kill -0 $(cat $R/queue8.pid) 2>/dev/null; do sleep 5; done
OTHER=0-9,42-52,20-49,63-78,30-70,30-41,33-38,5-70,28-41,20-45,25-71,3-6,32-65,19-25,6-69,11-68,63-70,18-61
python3 benchmarks/pc15_normal_variants.py pca6 --only $OTHER --variants vertices --partial off --out $R/train_pca6_other18.jsonl
