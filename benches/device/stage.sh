#!/usr/bin/env bash
# Stages what a device run reads into a fresh .device/ (git-ignored, carried by the device
# tool): the volumes, meshes and scenes, with the scenes' data paths rewritten to the staged
# copies. The data is staged, never committed. Used by prepare.sh and prepare_ab.sh.
set -euo pipefail
cd "$(dirname "$0")/../.."
rm -rf .device && mkdir -p .device/bin .device/data/volumes .device/scenes/counts
# hydrogen_orbital and headsq_quarter: `run.sh study` (docs/ACCURACY.md section 6).
for v in engine_256x256x128_uint8 vispy_mri_head_256x256x256_uint8 neghip_66x66x66_uint8 \
    hydrogen_orbital_3d_64x64x64_float32 headsq_quarter_64x64x93_int16; do
    cp "../shared/data/volumes/$v.nhdr" "../shared/data/volumes/$v.raw.gz" .device/data/volumes/
done
mkdir -p .device/data/meshes
for m in sphere_ico4.obj ico4.mtl torus.obj; do
    cp "../shared/data/meshes/$m" .device/data/meshes/
done
for s in scenes/*.toml; do
    sed 's|\.\./\.\./shared/data/volumes/|../data/volumes/|; s|\.\./\.\./shared/data/meshes/|../data/meshes/|' "$s" > ".device/scenes/$(basename "$s")"
done
for s in scenes/counts/*.toml; do
    sed 's|\.\./\.\./\.\./shared/data/volumes/|../../data/volumes/|; s|\.\./\.\./\.\./shared/data/meshes/|../../data/meshes/|' "$s" > ".device/scenes/counts/$(basename "$s")"
done
