#!/usr/bin/env bash
# Host side of an A/B timing run: builds the release binary at BASE (a commit) and at HEAD with
# one target directory (the dependencies build once), and stages both, as
# .device/bin/volcast-base and .device/bin/volcast-head, with the data (stage.sh). Then, on the
# device: `bash benches/device/ab.sh` times them in the same run, interleaved.
#   bash benches/device/prepare_ab.sh a100ac5
set -euo pipefail
base=${1:?usage: prepare_ab.sh BASE_COMMIT}
cd "$(dirname "$0")/../.."
target=$(realpath -m "${CARGO_TARGET_DIR:-target}")
wt=$(mktemp -d)/base
git worktree add -q --detach "$wt" "$base"
trap 'git worktree remove --force "$wt"' EXIT
(cd "$wt" && CARGO_TARGET_DIR="$target" cargo build --release --bin volcast)
cp "$target/release/volcast" /tmp/volcast-base.$$
CARGO_TARGET_DIR="$target" cargo build --release --bin volcast
bash benches/device/stage.sh
mv /tmp/volcast-base.$$ .device/bin/volcast-base
cp "$target/release/volcast" .device/bin/volcast-head
strip .device/bin/*
{
    echo "base $(git rev-parse --short "$base")"
    echo "head $(git rev-parse --short HEAD)"
    git diff --quiet HEAD -- src wgsl opencl || echo "(head with uncommitted changes)"
} > .device/commit.txt
ls .gl/*.deb >/dev/null 2>&1 || { echo "fetch the loader .debs into .gl first (see docs/BENCHMARKS.md)"; exit 1; }
du -sh .device .gl
