#!/bin/bash
# round 15, queue 1: the product on 4 new pose-6/7 training pairs (+ 50-67 as a check against pc13's file), then IFM k_max 200 on the 26-pair training set
set -e
cd /work/wt/pc15
export CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt/pc15
R=benchmarks/results/pc15
CONTACT=50-67,50-57,14-66,54-76,6-23,30-36,55-66,45-57,26-60,17-57,47-56,26-53,3-37,27-41,7-58,16-47
CONTROL=21-24,1-5,51-64,39-48,44-74,53-64,31-68,2-61,1-68,32-33
python3 benchmarks/point_clouds.py --only 3-37,27-41,7-58,16-47,50-67 --variants vertices --partial off --out $R/train_product.jsonl
python3 benchmarks/point_clouds.py --only $CONTACT,$CONTROL --variants vertices --partial off --refiner-params '{"k_max": 200}' --out $R/train_kmax200.jsonl
