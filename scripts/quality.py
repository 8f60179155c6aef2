#!/usr/bin/env python3
"""The quality benchmark (scripts/bench.sh quality): vdbrecon's reconstruct at its defaults
against Open3D's Screened Poisson at depths 9 and 10 on the same points with the same
normals, measured as shared/docs/evaluation.md says. For each input it reports the
whole-process time (median of alternated runs) and peak RSS; the Chamfer and Hausdorff
distances and the F-scores at 0.01, 0.05 and 0.1 % of the reference's diagonal (exact
point-to-triangle distances, `vdbrecon check --ref`); and the boundary edges and components.

Usage: quality.py VDBRECON POISSON_PY WORK_DIR REPEATS NAME=POINTS.ply:REFERENCE.ply[:VOXEL] ...
A VOXEL passes --voxel to vdbrecon (the generated shapes: the spacing estimate of a sparse
cloud floors at its diagonal / 256)."""
import json
import statistics
import subprocess
import os
import sys


def timed(cmd, env=None):
    """Runs cmd under /usr/bin/time; returns (seconds, peak RSS in MB)."""
    out = subprocess.run(["/usr/bin/time", "-f", "%e %M"] + cmd, env=env, check=True,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seconds, kb = out.stderr.strip().splitlines()[-1].split()
    return float(seconds), int(kb) / 1024.0


def check(exe, mesh, reference, threshold=None):
    cmd = [exe, "check", mesh, "--ref", reference, "--json"]
    if threshold is not None:
        cmd += ["--threshold", repr(threshold)]
    out = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)  # exit 6 for open meshes
    return json.loads(out.stdout)


def main():
    exe, poisson, work, repeats = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    inputs = [a.split("=", 1) for a in sys.argv[5:]]
    env = dict(os.environ, OMP_WAIT_POLICY="passive")
    rows = []
    for name, files in inputs:
        points, reference, *voxel = files.split(":")
        extra = ["--voxel", voxel[0]] if voxel else []
        methods = {
            "vdbrecon": lambda out: [exe, "reconstruct", points, "-o", out, "--no-preview"] + extra,
            "poisson d9": lambda out: ["/usr/bin/python3", poisson, points, "9", out],
            "poisson d10": lambda out: ["/usr/bin/python3", poisson, points, "10", out],
        }
        times = {m: [] for m in methods}
        peaks = {m: [] for m in methods}
        for _ in range(repeats):  # alternated
            for m, cmd in methods.items():
                s, mb = timed(cmd(points_mesh(work, name, m)), env)
                times[m].append(s)
                peaks[m].append(mb)
        diagonal = check(exe, points_mesh(work, name, "vdbrecon"), reference)["threshold"] / 0.01
        for m in methods:
            mesh = points_mesh(work, name, m)
            base = check(exe, mesh, reference)
            f = [check(exe, mesh, reference, diagonal * p / 100.0)["f_score"]
                 for p in (0.01, 0.05, 0.1)]
            rows.append((name, m, statistics.median(times[m]), max(peaks[m]),
                         100.0 * base["chamfer"] / diagonal, 100.0 * base["hausdorff"] / diagonal,
                         f, base["boundary_edges"], base["components"], base["triangles"]))
    print("| input | method | time (s) | peak RSS (MB) | Chamfer % | Hausdorff % | F 0.01 % | "
          "F 0.05 % | F 0.1 % | boundary edges | components | triangles |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]:.2f} | {r[3]:.0f} | {r[4]:.4f} | {r[5]:.4f} | "
              f"{r[6][0]:.3f} | {r[6][1]:.3f} | {r[6][2]:.3f} | {r[7]} | {r[8]} | {r[9]} |")


def points_mesh(work, name, method):
    return os.path.join(work, f"{name}_{method.replace(' ', '_')}.ply")


if __name__ == "__main__":
    main()
