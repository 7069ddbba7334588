#!/bin/bash
# Seeds each target's corpus (fuzz/corpus/<target>/, not committed) with real
# inputs: the repository's configuration files and the start of each
# recording in $DODGER_DATA_DIR (default ../../shared/data/lidar).
set -eu
cd "$(dirname "$0")"
data="${DODGER_DATA_DIR:-../../shared/data/lidar}"
mkdir -p corpus/{carmen_log,ros_bag,dodger_toml,scenario_toml,rule_base_toml}

cp ../dodger.toml corpus/dodger_toml/dodger.toml
printf 'prefix = "x"\n[timing]\ncommand_timeout_ms = 200\n\0timing.input_deadline_scans=4\nactuator.rate_hz=fast\n\0TIMING__ODOMETRY_TIMEOUT_MS=50\n' \
  > corpus/dodger_toml/layers
for f in ../scenarios/*.toml; do cp "$f" corpus/scenario_toml/; done
cp ../controller/fuzzy/paper.toml corpus/rule_base_toml/paper.toml

if [ -d "$data" ]; then
  for log in "$data"/*.log.gz; do
    name=$(basename "$log" .log.gz)
    # A few PARAM and FLASER lines; the fuzzer's inputs stay small.
    zcat "$log" | grep -m 3 '^PARAM' > "corpus/carmen_log/$name-param" || true
    zcat "$log" | grep -m 2 '^FLASER' > "corpus/carmen_log/$name-flaser" || true
  done
  # The first byte of a ros_bag input chooses the topics; 0 = the first ones.
  bag="$data/demo_stationary_simple_environment.bag"
  if [ -f "$bag" ]; then
    { printf '\0'; head -c 12000 "$bag"; } > corpus/ros_bag/demo-head
  fi
  zipped="$data/general_tracking_moving_1.bag.zip"
  if [ -f "$zipped" ] && command -v unzip > /dev/null; then
    { printf '\0'; unzip -p "$zipped" '*.bag' | head -c 12000; } > corpus/ros_bag/tracking-head
  fi
fi
ls corpus/*
