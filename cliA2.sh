#!/bin/bash
cd /work/main
go() { name=$1; shift; for s in 5 6 7 8 9; do
  rm -rf /tmp/rl/cli/$name/$s; mkdir -p /tmp/rl/cli/$name
  .venv/bin/uavthreat train --scenario tiny --n-uavs 1 --timesteps 20000 --seed $s --out /tmp/rl/cli/$name/$s --no-progress "$@" > /tmp/rl/cli/$name/train_$s.log 2>&1
  echo "$name seed $s $(.venv/bin/uavthreat evaluate --model /tmp/rl/cli/$name/$s/model.zip --json 2>&1 | tail -1)"
done; }
go F3 --algo maskable-ppo --progress risk --progress-reward 5 --exposure-cost 0 --n-episodes 32
