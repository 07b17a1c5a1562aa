#!/usr/bin/env bash
# The figures in RESULTS.md: one run on an otherwise idle machine.
set -euo pipefail
cd "$(dirname "$0")/.."
out=benchmarks/out
python benchmarks/throughput.py --worlds 256 1024 4096 16384 --agents 1 --beams 64 --steps 50 \
    --repeats 3 --json $out/scaling.json --plot $out/scaling.png
python benchmarks/throughput.py --worlds 4096 --agents 1 --beams 64 --steps 50 --repeats 3 \
    --numpy --json $out/numpy.json
python benchmarks/throughput.py --worlds 1024 --agents 1 4 8 32 --beams 64 --steps 20 --repeats 3 \
    --json $out/agents.json
python benchmarks/throughput.py --worlds 4096 --agents 1 --beams 32 200 360 --steps 20 --repeats 3 \
    --json $out/beams.json
python benchmarks/throughput.py --worlds 4096 --stack wrapped --steps 50 --repeats 3 \
    --json $out/wrapped.json
python benchmarks/throughput.py --worlds 4096 --stack wrapped --steps 50 --repeats 3 \
    --json $out/wrapped_bank.json env.scenario.bank_size=4096
python benchmarks/throughput.py --peers --worlds 1024 --steps 20 --repeats 3 --json $out/peers.json
python benchmarks/throughput.py --train ppo sac --repeats 3 --json $out/training.json
python benchmarks/map_worlds.py --repeats 3 --out $out/maps --plot
# scaling out over 4 forced host devices (on 2 cores: the sharding's overhead, not a speed-up)
XLA_FLAGS=--xla_force_host_platform_device_count=4 python benchmarks/throughput.py \
    --devices 1 2 4 --worlds 1024 --steps 50 --repeats 3 --json $out/devices_cpu.json
