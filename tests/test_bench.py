"""Smoke tests of corrkit.bench on a synthetic dataset (and on 2 FAUST_r pairs, marked dataset)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from test_evaluation import icosphere

from corrkit import bench
from corrkit import datasets as ds
from corrkit.maps import RefineState

SEEN: list[tuple[str, bytes, object]] = []


def _write_off(path, V, F):
    lines = ["OFF", f"{len(V)} {len(F)} 0"]
    lines += [f"{x:.9f} {y:.9f} {z:.9f}" for x, y, z in V]
    lines += [f"3 {a} {b} {c}" for a, b, c in F]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    """Three permuted, mildly stretched copies of an ellipsoid, FAUST-style names and .vts files."""
    root = tmp_path_factory.mktemp("toyset")
    (root / "corres").mkdir()
    V, F = icosphere(3)
    V = V * [1.0, 0.7, 0.5]
    for k, num in enumerate((80, 81, 82)):
        rng = np.random.default_rng(k)
        perm = rng.permutation(len(V))
        inv = np.argsort(perm)
        W = V * (1 + 0.03 * k) + 0.01 * k * np.sin(3 * V[:, [1, 2, 0]])
        _write_off(root / f"tr_reg_{num:03d}.off", W[perm], inv[F])
        (root / "corres" / f"tr_reg_{num:03d}.vts").write_text("\n".join(str(i + 1) for i in inv) + "\n")
    return root


STEP_SLEEP = 0.02  # seconds each fake step takes, so its timed refinement has a known lower bound


def fake_refiner(source, target, init, steps: int = 3):
    """Yields the initial p2p ``steps + 1`` times, and scribbles over its copy of ``init``."""
    SEEN.append(("fake", init.C.tobytes(), init.info.get("landmarks")))
    for step in range(steps + 1):
        time.sleep(STEP_SLEEP)
        yield RefineState(step, min(init.C.shape), init.C.copy(), float(steps - step), 0.0,
                          final=step == steps, _p2p=np.array(init.p2p))
    init.C[:] = 0.0  # must not leak into the next method


def recording_refiner(source, target, init):
    """Records what it is given, then returns the initial map lazily (dense computed on demand)."""
    SEEN.append(("rec", init.C.tobytes(), init.info.get("landmarks")))
    p2p = np.array(init.p2p)
    yield RefineState(0, min(init.C.shape), init.C, 0.0, 0.0, final=True, _dense=lambda: p2p)


def test_parse_methods():
    ms = bench.parse_methods("init,nn,zoomout:k_max=60:samples=200")
    assert [m.label for m in ms] == ["init", "nn", "zoomout:k_max=60:samples=200"]
    assert ms[0].refiner is None and ms[2].refiner == "zoomout"
    assert ms[2].params == {"k_max": "60", "samples": "200"}
    assert ms[2].resolved_params()["k_max"] == 60
    from corrkit.registry import registry

    fmap = registry().get("initialiser", "fmap")
    assert bench._eigenpairs_needed(fmap, {"k": 20, "descriptor_k": 50}, ms) == 60  # zoomout's k_max
    assert bench._eigenpairs_needed(fmap, {"k": 20, "descriptor_k": 80}, ms) == 80
    with pytest.raises(ValueError, match="duplicate"):
        bench.parse_methods("nn,nn")
    from corrkit.errors import ParameterError

    with pytest.raises(ParameterError):
        bench.parse_method("zoomout:k_max")


def test_bench_smoke_on_toy_dataset(toy, tmp_path, monkeypatch, capsys):
    """2 pairs, both settings: the real initialiser, nn, and two fake refiners (well under 30 s)."""
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    SEEN.clear()
    methods = ["init", "nn", bench.Method("fake", fake_refiner, {"steps": 3}),
               bench.Method("rec", recording_refiner)]
    out = tmp_path / "bench.json"
    result = bench.run_bench(
        toy, pairs=[("tr_reg_080", "tr_reg_081"), ("tr_reg_080", "tr_reg_082")], methods=methods,
        json_out=out, init_params={"k": 10, "descriptor_k": 30, "n_descriptors": 20, "subsample": 1},
        landmark_rows=(0, 100, 200, 300, 400), plot_dir=tmp_path / "plots", threads=1, quiet=True,
    )
    printed = capsys.readouterr().out
    assert "landmarks" in printed and "fake" in printed and "median seconds per pair" in printed
    data = json.loads(out.read_text())
    assert data["pairs"] == [["tr_reg_080", "tr_reg_081"], ["tr_reg_080", "tr_reg_082"]]
    summ = data["summary"]
    for setting in ("landmarks", "auto"):
        rows = summ[setting]["methods"]
        assert set(rows) == {"init", "nn", "fake", "rec"}
        # The fake refiners return the initial map: identical scores to the 'init' row.
        for lab in ("fake", "rec"):
            assert rows[lab]["mean"] == pytest.approx(rows["init"]["mean"])
            assert rows[lab]["coverage"] == pytest.approx(rows["init"]["coverage"])
        assert len(rows["fake"]["curve"]["mean"]) == 4
        assert rows["fake"]["curve"]["mean"][0] == pytest.approx(rows["init"]["mean"])
        assert 0 <= rows["init"]["auc"] <= 1 and rows["init"]["pairs"] == 2
        cqc = rows["init"]["cqc"]
        assert len(cqc["thresholds"]) == len(cqc["fractions"]) == 101
    for key in ("load", "laplacian", "eigenbasis"):  # the summary's stage times are the per-pair medians
        per_pair = [r["stages"][key] for r in data["per_pair"]]
        assert all(t > 0 for t in per_pair) and summ["stages"][key] == pytest.approx(float(np.median(per_pair)))
    # Every method saw the same initial map per (pair, setting), and the landmark setting passed
    # the landmarks (auto: none).
    assert len(SEEN) == 2 * 2 * 2
    for i in range(0, len(SEEN), 2):
        assert SEEN[i][1] == SEEN[i + 1][1]
    lm = [s[2] for s in SEEN]
    assert lm[0] is not None and len(lm[0]) == 5 and lm[2] is None
    d = ds.CorrespondenceDataset(toy)
    assert np.array_equal(lm[0], d.landmarks("tr_reg_080", "tr_reg_081", (0, 100, 200, 300, 400)))
    # Plots and per-pair records.
    assert {p.name for p in (tmp_path / "plots").iterdir()} >= {"bench_cqc_landmarks.png", "bench_cqc_auto.png",
                                                                "bench_iterations_landmarks.png"}
    pp = data["per_pair"][0]["settings"]["landmarks"]["methods"]["fake"]
    assert "errors" not in pp and pp["refinement"] >= 4 * STEP_SLEEP  # the refiner's own time is counted
    stages = data["per_pair"][0]["stages"]
    init_s = data["per_pair"][0]["settings"]["landmarks"]["initial_map"]
    assert pp["total"] == pytest.approx(sum(stages.values()) + init_s + pp["refinement"])
    assert "tr_reg_080" in result["table"] or "init" in result["table"]


def test_bench_main_argv(toy, tmp_path, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    pairs = tmp_path / "pairs.txt"
    pairs.write_text("80 81\n")
    out = tmp_path / "b.json"
    code = bench.main(["--dataset", str(toy), "--pairs", str(pairs), "--methods", "init,icp:iterations=2",
                       "--settings", "auto", "--init-set", "k=8", "--init-set", "descriptor_k=20",
                       "--init-set", "n_descriptors=10", "--json", str(out), "--quiet", "--no-curves",
                       "--markdown", str(tmp_path / "table.md")])
    assert code == 0
    md = (tmp_path / "table.md").read_text().splitlines()
    assert md[0].startswith("| setting | method |") and len(md) == 4
    assert md[3].startswith("| auto | icp:iterations=2 | 1 |")
    data = json.loads(out.read_text())
    assert data["settings"] == ["auto"] and list(data["summary"]["auto"]["methods"]) == ["init", "icp:iterations=2"]
    assert "curve" not in data["summary"]["auto"]["methods"]["icp:iterations=2"]


def test_parallel_jobs_give_the_same_records_in_order(toy, tmp_path, monkeypatch):
    """--jobs 2 runs pairs in spawned workers; results (not timings) equal the serial run."""
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    kw = dict(pairs=[("tr_reg_080", "tr_reg_081"), ("tr_reg_080", "tr_reg_082"), ("tr_reg_081", "tr_reg_082")],
              methods="init,icp:iterations=3,zoomout:k_max=16:k_step=2", settings=["auto"],
              init_params={"k": 8, "descriptor_k": 20, "n_descriptors": 10, "subsample": 1}, quiet=True,
              print_table=False, curves=False)
    serial = bench.run_bench(toy, **kw)
    parallel = bench.run_bench(toy, jobs=2, **kw)
    assert [(r["source"], r["target"]) for r in parallel["per_pair"]] == kw["pairs"]
    for a, b in zip(serial["per_pair"], parallel["per_pair"], strict=True):
        for label, row in a["settings"]["auto"]["methods"].items():
            assert b["settings"]["auto"]["methods"][label]["mean"] == pytest.approx(row["mean"], rel=1e-9)


@pytest.mark.dataset
@pytest.mark.slow
@pytest.mark.skipif(not ds.dataset_available("faust_r"), reason="faust_r dataset not found")
def test_bench_faust_two_pairs_nn(tmp_path):
    """Two real FAUST_r pairs, landmark setting, initial map and nn only (uses the geodesic cache)."""
    result = bench.run_bench("faust_r", pairs=[("tr_reg_080", "tr_reg_081"), ("tr_reg_080", "tr_reg_082")],
                             methods="init,nn", settings=("landmarks",), json_out=tmp_path / "f.json",
                             eig_cache=True, quiet=True, print_table=False, curves=False)
    rows = result["summary"]["landmarks"]["methods"]
    # With 5 landmarks the initial map is far better than chance (random maps score ~0.5).
    assert rows["init"]["mean"] < 0.1
    assert rows["init"]["flipped"] == 0


def test_pyfm_compare_script_on_toy(toy, tmp_path, monkeypatch, capsys):
    """The side-by-side script runs end to end on one toy pair (skipped without pyFM)."""
    pytest.importorskip("pyFM")
    import importlib.util
    from pathlib import Path

    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    script = Path(__file__).resolve().parent.parent / "benchmarks" / "pyfm_compare.py"
    spec = importlib.util.spec_from_file_location("pyfm_compare", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "cmp.json"
    (tmp_path / "pairs.txt").write_text("80 81\n")
    code = mod.main(["--dataset", str(toy), "--pairs", str(tmp_path / "pairs.txt"), "--settings", "landmarks",
                     "--landmark-rows", "0,100,200,300,400", "--methods", "init,zoomout:k_max=30",
                     "--init-set", "k=10", "--init-set", "descriptor_k=30", "--pyfm-k", "10",
                     "--pyfm-k-process", "40", "--pyfm-zoomout-to", "30", "--pyfm-preprocess", "n_descr=20",
                     "--pyfm-preprocess", "k_descr=30", "--json", str(out), "--quiet"])
    assert code == 0
    data = json.loads(out.read_text())
    assert set(data["pyfm"]["summary"]["landmarks"]["methods"]) == {"init", "zoomout"}
    assert "landmarks/zoomout:k_max=30" in data["ratios"]
    assert "pyFM" in capsys.readouterr().out
