"""Summary of an A/B timing run (benches/device/ab.sh): for each scene, passes and skip mode,
the median over rounds of each binary's median GPU and wall time, and head / base."""
import csv
import glob
import os
import statistics
import sys

res = sys.argv[1] if len(sys.argv) > 1 else "."
rows = {}
for path in sorted(glob.glob(os.path.join(res, "*.csv"))):
    name = os.path.basename(path).split(".")
    kind, binary = name[0], name[1]
    with open(path) as f:
        for r in csv.DictReader(f):
            key = (os.path.basename(r["scene"]), r["passes"], r["skip"])
            d = rows.setdefault(key, {}).setdefault(binary, {"gpu": [], "wall": []})
            if r["gpu_ms_median"]:
                d["gpu"].append(float(r["gpu_ms_median"]))
            d["wall"].append(float(r["wall_ms_median"]))
print(f"{'scene':28} {'passes':6} {'skip':9} {'base gpu':>9} {'head gpu':>9} {'head/base':>9} {'base wall':>9} {'head wall':>9}  rounds")
for key in sorted(rows):
    d = rows[key]
    if "base" not in d or "head" not in d:
        continue
    bg, hg = (statistics.median(d[b]["gpu"]) if d[b]["gpu"] else float("nan") for b in ("base", "head"))
    bw, hw = (statistics.median(d[b]["wall"]) for b in ("base", "head"))
    print(f"{key[0]:28} {key[1]:6} {key[2]:9} {bg:9.3f} {hg:9.3f} {hg / bg:9.3f} {bw:9.2f} {hw:9.2f}  {len(d['base']['gpu'])}/{len(d['head']['gpu'])}")
