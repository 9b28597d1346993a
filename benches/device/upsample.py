#!/usr/bin/env python3
"""Upsamples a u8 NRRD volume (.nhdr + .raw.gz) by an integer factor per axis, nearest
neighbour, into a raw u8 file and writes a scene file for it: the larger volumes of
docs/BENCHMARKS.md section 10 (vispy_mri_head 256^3 -> 512^3 and 1024^3), so build times are
measured on the same anatomy at every size. numpy when present, plain Python otherwise.

    python3 upsample.py IN.nhdr FACTOR OUT_DIR SCENE_TEMPLATE.toml
"""
import gzip
import os
import re
import sys


def main():
    nhdr, factor, out_dir, template = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
    head = open(nhdr).read()
    dims = [int(x) for x in re.search(r"sizes:\s*(\d+)\s+(\d+)\s+(\d+)", head).groups()]
    data_file = re.search(r"data file:\s*(\S+)", head).group(1)
    raw = gzip.open(os.path.join(os.path.dirname(nhdr), data_file)).read()
    nx, ny, nz = dims
    assert len(raw) == nx * ny * nz, "expected u8 voxels"
    out_dims = [d * factor for d in dims]
    name = f"upsampled_{out_dims[0]}x{out_dims[1]}x{out_dims[2]}_uint8.raw"
    path = os.path.join(out_dir, name)
    with open(path, "wb") as f:
        try:
            import numpy as np

            v = np.frombuffer(raw, dtype=np.uint8).reshape(nz, ny, nx)
            for k in range(nz):
                s = np.repeat(np.repeat(v[k], factor, axis=0), factor, axis=1).tobytes()
                for _ in range(factor):
                    f.write(s)
        except ImportError:
            for k in range(nz):
                rows = []
                for j in range(ny):
                    row = raw[(k * ny + j) * nx:(k * ny + j + 1) * nx]
                    wide = bytes(b for b in row for _ in range(factor))
                    rows.append(wide * factor)
                s = b"".join(rows)
                for _ in range(factor):
                    f.write(s)
    scene = open(template).read()
    scene = re.sub(r'path = ".*"', f'path = "{os.path.abspath(path)}"\ndims = {out_dims}\ntype = "u8"', scene, count=1)
    scene_path = os.path.join(out_dir, f"upsampled_{out_dims[0]}.toml")
    open(scene_path, "w").write(scene)
    print(scene_path)


main()
