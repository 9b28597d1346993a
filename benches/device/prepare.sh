#!/usr/bin/env bash
# Host side of a GPU run: builds the release binary and the criterion bench, and stages them
# with the Vulkan loader .debs and the volumes they read into .device/ (git-ignored), which
# the device tool carries. The volumes are staged, never committed.
set -euo pipefail
cd "$(dirname "$0")/../.."
target=${CARGO_TARGET_DIR:-target}
cargo build --release --bin volcast
cargo bench --bench render --bench skip_modes --bench tiles --no-run 2>&1 | tee /tmp/volcast-bench-build.log
bench=$(grep -o '[^ (]*/release/deps/render-[0-9a-f]*' /tmp/volcast-bench-build.log | tail -1)
skipbench=$(grep -o '[^ (]*/release/deps/skip_modes-[0-9a-f]*' /tmp/volcast-bench-build.log | tail -1)
tilesbench=$(grep -o '[^ (]*/release/deps/tiles-[0-9a-f]*' /tmp/volcast-bench-build.log | tail -1)
bash benches/device/stage.sh
cp "$target/release/volcast" .device/bin/
cp "$bench" .device/bin/render-bench
cp "$skipbench" .device/bin/skip-bench
cp "$tilesbench" .device/bin/tiles-bench
# Symbols are not needed there, and the tool carries at most 64 MiB.
strip .device/bin/*
git rev-parse --short HEAD > .device/commit.txt
git diff --quiet HEAD -- src wgsl benches || echo "(with uncommitted changes)" >> .device/commit.txt
ls .gl/*.deb >/dev/null 2>&1 || { echo "fetch the loader .debs into .gl first (see docs/BENCHMARKS.md)"; exit 1; }
ls .whl/*.whl >/dev/null 2>&1 || bash benches/peers/fetch_wheels.sh
du -sh .device .gl .whl
