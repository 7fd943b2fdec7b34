"""Scale and resolution benchmark: ``corrkit match`` with IFM* from a 5k FAUST_r source to targets of
500 to 150k vertices (and the reverse), time, peak memory and geodesic error (the paper's Fig. 2).

Targets are made here from a FAUST_r shape with pymeshlab: Loop subdivision until the mesh has
at least 1.6x the wanted vertex count, then quadric edge-collapse decimation to the wanted count, so
every target is a genuine remeshing (not a superset of the original vertices). Generated meshes are
kept in ``$CORRKIT_CACHE_DIR/bench_meshes`` (default ``~/.cache/corrkit/bench_meshes``), never in the
repository. Ground truth: the FAUST_r ``.vts`` points of the target shape, each moved to the nearest
vertex of the remeshed target.

Every run is a separate ``corrkit match`` process with an empty eigenbasis cache (cold start), timed
by wall clock; peak memory is the process's maximum resident set size (``os.wait4``). The machine
has 2 cores shared with other engineers' jobs: the load average is printed beside the figures.

    python benchmarks/scale.py        # all sizes, both directions: docs/scale.{md,png}, benchmarks/results/scale.json
    python benchmarks/scale.py --sizes 500,5000 --no-reverse --out /tmp/scale
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from corrkit.datasets import LANDMARK_ROWS, read_vts, resolve_dataset  # noqa: E402

SIZES = (500, 5000, 20000, 50000, 150000)
SOURCE_SHAPE, TARGET_SHAPE = "tr_reg_080", "tr_reg_081"


def mesh_cache() -> Path:
    """Folder of the generated meshes (outside the repository)."""
    root = os.environ.get("CORRKIT_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "corrkit")
    return Path(root) / "bench_meshes"


def remeshed(shape_path: Path, n: int, cache: Path | None = None) -> Path:
    """``shape_path`` remeshed to about ``n`` vertices (subdivision then decimation), cached by name and n."""
    import pymeshlab

    cache = cache or mesh_cache()
    cache.mkdir(parents=True, exist_ok=True)
    out = cache / f"{shape_path.stem}_n{n}.off"
    if out.exists():
        return out
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(shape_path))
    while ms.current_mesh().vertex_number() < 1.6 * n:
        ms.meshing_surface_subdivision_loop(iterations=1, threshold=pymeshlab.PercentageValue(0))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=2 * n, preservenormal=True, optimalplacement=True,
                                                preservetopology=True)
    tmp = out.with_suffix(".tmp.off")
    ms.save_current_mesh(str(tmp), save_vertex_normal=False, save_vertex_color=False)
    os.replace(tmp, out)
    return out


def ground_truth_lines(original: Path, remesh: Path, vts: np.ndarray) -> np.ndarray:
    """For every ``.vts`` line, the remeshed vertex (file index) nearest the original's vertex."""
    from scipy.spatial import cKDTree

    from corrkit.meshio import read_mesh_file

    V0 = read_mesh_file(original).vertices
    V1 = read_mesh_file(remesh).vertices
    return cKDTree(V1).query(V0[vts])[1]


def _run(cmd: list[str], env: dict, cores: int | None = None) -> tuple[float, float, str, str, int]:
    """Wall seconds, peak RSS (MB), stdout, stderr and exit status of one process (on ``cores`` cores)."""
    pin = None
    if cores:
        allowed = sorted(os.sched_getaffinity(0))[:cores]

        def pin():
            os.sched_setaffinity(0, allowed)

    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env, preexec_fn=pin)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return wall, usage.ru_maxrss / 1024.0, out.read(), err.read(), proc.returncode


def _stages(stdout: str) -> dict[str, float]:
    line = next((ln for ln in stdout.splitlines() if ln.startswith("corrkit: matched")), "")
    stages = {}
    for part in line.split(";")[1:]:
        for item in part.split(","):
            bits = item.strip().split()
            if len(bits) == 2 and bits[1].endswith("s"):
                try:
                    stages[bits[0]] = float(bits[1][:-1])
                except ValueError:
                    pass
    return stages


def match(source: Path, target: Path, landmarks: Path, work: Path, threads: int, extra: list[str],
          cores: int | None = None) -> dict:
    """One cold ``corrkit match`` with IFM* (500 samples); time, memory, stages and the map."""
    cache = work / "eigcache"
    shutil.rmtree(cache, ignore_errors=True)
    env = {**os.environ, "CORRKIT_CACHE_DIR": str(cache)}
    out = work / f"map_{source.stem}_{target.stem}.txt"
    cmd = [sys.executable, "-m", "corrkit.cli", "match", str(source), str(target), "--refine", "ifm",
           "--set", "samples=500", "--landmarks", str(landmarks), "--out", str(out), "--quiet",
           "--threads", str(threads), *extra]
    wall, rss, stdout, stderr, code = _run(cmd, env, cores)
    if code != 0:
        raise RuntimeError(f"corrkit match failed ({code}): {stderr.strip()[-500:]}")
    return {"wall_s": wall, "peak_mb": rss, "stages": _stages(stdout), "map": str(out)}


def errors(map_file: str, source: Path, target: Path, gt_source: np.ndarray, gt_target: np.ndarray,
           sample: int | None = None) -> float:
    """Mean geodesic error (x sqrt(source area)) of a map file over the ground-truth lines."""
    from corrkit.evaluation import geodesic_errors
    from corrkit.geodesics import HeatGeodesics
    from corrkit.shape import Shape

    src, tgt = Shape.load(source), Shape.load(target)
    p2p_file = np.loadtxt(map_file, dtype=np.int64, comments="#")
    p2p = src.file_to_clean[p2p_file[tgt.clean_to_file]]
    lines = np.arange(len(gt_source))
    if sample and len(lines) > sample:
        lines = np.random.default_rng(0).choice(lines, sample, replace=False)
    gs, gtt = src.file_to_clean[gt_source[lines]], tgt.file_to_clean[gt_target[lines]]
    dist = HeatGeodesics(src.vertices, src.faces, W=src.laplacian[0], A=src.laplacian[1])
    return float(np.mean(geodesic_errors(p2p, gs, gtt, src, distances=dist)))


def plot(rows: list[dict], out: Path) -> None:
    """Log-log time and memory against target size, and error against target size."""
    from matplotlib.figure import Figure

    fwd = [r for r in rows if r["direction"] == "5k -> n"]
    n = np.array([r["n"] for r in fwd])
    fig = Figure(figsize=(13, 3.8))
    axes = fig.subplots(1, 3)
    ax = axes[0]
    ax.loglog(n, [r["wall_s"] for r in fwd], "o-", label="total (wall)")
    ax.loglog(n, [r["stages"].get("eigenbasis", np.nan) for r in fwd], "s--", label="eigenbasis")
    ax.loglog(n, [r["stages"].get("refinement", np.nan) for r in fwd], "^--", label="IFM* refinement")
    ax.loglog(n, [r["stages"].get("initial_map", np.nan) for r in fwd], "v--", label="initial map")
    ax.loglog(n, 60 * (n / n.max()), ":", color="grey", label="linear, 60 s at max")
    ax.set_xlabel("target vertices")
    ax.set_ylabel("seconds")
    ax.legend(fontsize=7)
    ax.set_title("time, 5k source -> target")
    ax = axes[1]
    ax.loglog(n, [r["peak_mb"] for r in fwd], "o-")
    ax.axhline(4096, color="red", ls=":", label="4 GB aim")
    ax.set_xlabel("target vertices")
    ax.set_ylabel("peak RSS (MB)")
    ax.legend(fontsize=7)
    ax.set_title("peak memory")
    ax = axes[2]
    ax.semilogx(n, [1e3 * r["error"] for r in fwd], "o-")
    ax.set_xlabel("target vertices")
    ax.set_ylabel("mean geodesic error (x1e-3)")
    ax.set_ylim(bottom=0)
    ax.set_title("error vs target resolution (cf. Fig. 2)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def markdown(rows: list[dict], load: tuple[float, float], cores: str = "all cores") -> str:
    """The results as a Markdown table."""
    lines = [
        "| direction | source n | target n | total wall s | load s | eigenbasis s | initial map s | IFM* s "
        "| peak MB | mean geodesic error x1e-3 |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        st = r["stages"]
        lines.append(
            f"| {r['direction']} | {r['n_source']} | {r['n_target']} | {r['wall_s']:.1f} | {st.get('load', 0):.1f} | "
            f"{st.get('eigenbasis', 0):.1f} | {st.get('initial_map', 0):.1f} | {st.get('refinement', 0):.1f} | "
            f"{r['peak_mb']:.0f} | {1e3 * r['error']:.1f} |")
    lines.append("")
    lines.append(f"Load average (1 min) at start/end: {load[0]:.1f} / {load[1]:.1f} on 2 cores shared with "
                 f"other jobs; {cores}.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="faust_r")
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--no-reverse", action="store_true", help="skip the largest target -> 5k source run")
    ap.add_argument("--threads", type=int, default=1, help="BLAS threads of corrkit match (default 1)")
    ap.add_argument("--cores", type=int, default=None,
                    help="pin each run to this many cores (corrkit then uses that many BLAS threads everywhere, "
                    "the eigensolver included; default: all cores)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "scale"), help="prefix of the .png/.md outputs")
    ap.add_argument("--json", help="the raw rows (default: benchmarks/results/NAME.json for an --out under docs/, "
                    "else OUT.json)")
    ap.add_argument("--error-sample", type=int, default=400,
                    help="ground-truth lines scored when the source is a remeshed (large) shape")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    data = resolve_dataset(args.dataset)
    src = data / f"{SOURCE_SHAPE}.off"
    tgt0 = data / f"{TARGET_SHAPE}.off"
    vts_s, vts_t = read_vts(data / "corres" / f"{SOURCE_SHAPE}.vts"), read_vts(data / "corres" / f"{TARGET_SHAPE}.vts")
    load0 = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory(prefix="corrkit-scale-") as tmp:
        work = Path(tmp)
        for n in sizes:
            t = time.perf_counter()
            target = remeshed(tgt0, n)
            gt_t = ground_truth_lines(tgt0, target, vts_t)
            made = time.perf_counter() - t
            lm = work / f"lm_{n}.txt"
            rows_lm = list(LANDMARK_ROWS)
            lm.write_text("".join(f"{vts_s[r]} {gt_t[r]}\n" for r in rows_lm))
            res = match(src, target, lm, work, args.threads, [], args.cores)
            res["error"] = errors(res["map"], src, target, vts_s, gt_t)
            nt = int(open(target).read().split("\n")[1].split()[0])
            res.update(direction="5k -> n", n=n, n_source=5000, n_target=nt)
            rows.append(res)
            print(f"5k -> {nt}: {res['wall_s']:.1f} s, {res['peak_mb']:.0f} MB, error {1e3 * res['error']:.1f}e-3 "
                  f"(stages {res['stages']}; mesh made/cached in {made:.0f} s)", flush=True)
        if not args.no_reverse:
            n = max(sizes)
            target = remeshed(tgt0, n)
            gt_t = ground_truth_lines(tgt0, target, vts_t)
            lm = work / "lm_reverse.txt"
            lm.write_text("".join(f"{gt_t[r]} {vts_s[r]}\n" for r in LANDMARK_ROWS))
            res = match(target, src, lm, work, args.threads, [], args.cores)
            res["error"] = errors(res["map"], target, src, gt_t, vts_s, sample=args.error_sample)
            nt = int(open(target).read().split("\n")[1].split()[0])
            res.update(direction="n -> 5k", n=n, n_source=nt, n_target=5000)
            rows.append(res)
            print(f"{nt} -> 5k: {res['wall_s']:.1f} s, {res['peak_mb']:.0f} MB, error {1e3 * res['error']:.1f}e-3 "
                  f"(stages {res['stages']})", flush=True)
    load1 = os.getloadavg()[0]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for r in rows:
        r.pop("map", None)
    where = f"each run pinned to {args.cores} core(s)" if args.cores else "each run on all cores"
    table = markdown(rows, (load0, load1), f"{where}, --threads {args.threads}")
    print(table)
    Path(f"{out}.md").write_text("# corrkit match at scale (IFM*, 500 samples, 5 landmarks)\n\n" + table + "\n")
    raw = Path(args.json) if args.json else (
        ROOT / "benchmarks" / "results" / f"{out.name}.json" if (ROOT / "docs") in out.resolve().parents
        else Path(f"{out}.json"))
    raw.parent.mkdir(parents=True, exist_ok=True)
    raw.write_text(json.dumps({"rows": rows, "load": [load0, load1]}, indent=1))
    plot(rows, Path(f"{out}.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
