"""The Python module's Renderer loop against the CLI's bench protocol, on the same scenes.

    python3 benches/device/python_loop.py VOLCAST_BIN OUT.csv SCENE.toml [SCENE.toml ...]

Per scene: `volcast bench SCENE --frames 20 --warmup 5` (VTK's protocol: each frame turns the
camera 1 degree in azimuth and 1 in elevation), then the same path from Python: one
`volcast.Renderer("wgpu")`, 5 untimed frames, 20 timed ones, each the previous camera turned
by `orbit_camera(1, 1)` (the same `Camera::orbit` as the bench). Rows give the median wall ms
per frame of both (Python's around `render` alone, and around the whole loop iteration with
its `Scene.replace`), the median GPU ms of both, and the resources created after frame 1
(0 when the Renderer reuses its device objects). Issue 32's target: Python within 5 % of the
bench's wall time. Numbers mean something only on a real GPU (benches/device/run.sh stages one).
"""

import csv
import io
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import volcast

FRAMES = 20
WARMUP = 5


def cli_bench(binary, scene):
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "bench.csv"
        subprocess.run(
            [binary, "bench", scene, "--frames", str(FRAMES), "--warmup", str(WARMUP), "--csv", str(out)],
            check=True,
            capture_output=True,
            text=True,
        )
        rows = list(csv.DictReader(io.StringIO(out.read_text())))
    # The scene's own configuration is the only one benched: one row.
    row = rows[0]
    return float(row["wall_ms_median"]), float(row["gpu_ms_median"] or "nan"), row["device"]


def python_loop(scene_path):
    scene = volcast.Scene.load(scene_path)
    renderer = volcast.Renderer("wgpu")
    view = scene
    for _ in range(WARMUP):
        renderer.render(view)
        view = view.replace(camera=view._core.orbit_camera(1.0, 1.0))
    render_ms, loop_ms, gpu_ms, created = [], [], [], []
    for _ in range(FRAMES):
        t0 = time.perf_counter()
        _, stats = renderer.render(view)
        t1 = time.perf_counter()
        view = view.replace(camera=view._core.orbit_camera(1.0, 1.0))
        t2 = time.perf_counter()
        render_ms.append(1e3 * (t1 - t0))
        loop_ms.append(1e3 * (t2 - t0))
        gpu_ms.append(stats["gpu_time_ms"] or float("nan"))
        created.append(stats["resources_created"] or 0)
    med = statistics.median
    return med(render_ms), med(loop_ms), med(gpu_ms), sum(created), renderer.device


def main(argv):
    if len(argv) < 4:
        print(__doc__)
        return 2
    binary, out, scenes = argv[1], pathlib.Path(argv[2]), argv[3:]
    rows = []
    for s in scenes:
        cli_wall, cli_gpu, device = cli_bench(binary, s)
        py_render, py_loop, py_gpu, created, adapter = python_loop(s)
        rows.append(
            dict(
                scene=pathlib.Path(s).stem,
                cli_wall_ms=f"{cli_wall:.4f}",
                py_render_wall_ms=f"{py_render:.4f}",
                py_loop_wall_ms=f"{py_loop:.4f}",
                py_over_cli=f"{py_loop / cli_wall:.4f}",
                cli_gpu_ms=f"{cli_gpu:.4f}",
                py_gpu_ms=f"{py_gpu:.4f}",
                resources_created_after_first=created,
                device=device or adapter,
            )
        )
        print(rows[-1], flush=True)
    with out.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
