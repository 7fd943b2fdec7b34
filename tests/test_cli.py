"""The command line: the sample pair end to end, outputs in file order, one-line errors."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from meshes import bumpy_torus, write_off

from corrkit.mapio import read_p2p
from corrkit.samples import sample_pair

FAST = ["--set", "k_max=40", "--set", "k_step=2", "--quiet"]


def run(*args, cwd=None, env=None):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", **(env or {})}
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env)


@pytest.fixture(scope="module")
def sample():
    return sample_pair()


def test_match_on_sample_writes_file_order_map_and_reports_error(tmp_path, sample):
    out, fmap = tmp_path / "map.txt", tmp_path / "C.npy"
    r = run("match", sample["source"], sample["target"], "--landmarks", sample["landmarks"], "--out", out,
            "--fmap", fmap, "--gt", sample["gt"], *FAST)
    assert r.returncode == 0, r.stderr
    text = out.read_text().splitlines()
    assert any("index-base: 0" in line for line in text if line.startswith("#"))
    n_target = int(Path(sample["target"]).read_text().splitlines()[1].split()[0])
    p2p = read_p2p(out, n_target=n_target)
    gt = read_p2p(sample["gt"], n_target=n_target)
    assert np.mean(p2p == gt) > 0.6
    assert "mean geodesic error" in r.stdout
    err = float(r.stdout.split("mean geodesic error")[1].split()[0])
    assert err < 0.02
    assert np.load(fmap).shape == (40, 40)
    assert "refine" not in r.stderr and "loaded" not in r.stderr  # --quiet: no stage lines, no bar


def test_one_based_output(tmp_path, sample):
    out0, out1 = tmp_path / "m0.txt", tmp_path / "m1.txt"
    for out, extra in ((out0, []), (out1, ["--one-based"])):
        assert run("match", sample["source"], sample["target"], "--out", out, "--refine", "nn", "--quiet",
                   *extra).returncode == 0
    a = np.loadtxt(out0, dtype=int)
    b = np.loadtxt(out1, dtype=int)
    np.testing.assert_array_equal(a + 1, b)
    assert "index-base: 1" in out1.read_text()
    np.testing.assert_array_equal(read_p2p(out1), a)


def test_output_uses_the_files_vertex_order_after_cleaning(tmp_path):
    # the target file has a duplicated vertex and an isolated one: the map still has one line per file vertex
    V, F = bumpy_torus(30, 14)
    write_off(tmp_path / "src.off", V, F)
    V2 = np.vstack([V, V[10], [[5.0, 5.0, 5.0]]])
    F2 = F.copy()
    F2[F2 == 10] = len(V)
    F2[0] = F[0]
    write_off(tmp_path / "tgt.off", V2, F2)
    out = tmp_path / "m.txt"
    r = run("match", tmp_path / "src.off", tmp_path / "tgt.off", "--out", out, *FAST)
    assert r.returncode == 0, r.stderr
    p2p = np.loadtxt(out, dtype=int)
    assert len(p2p) == len(V2)
    # identical geometry: vertex j of the target is vertex j of the source (and the duplicate is vertex 10)
    assert np.mean(p2p[: len(V)] == np.arange(len(V))) > 0.9
    assert p2p[len(V)] == p2p[10]


@pytest.mark.parametrize(
    "content, expected",
    [
        ("0 1 2\n", "line 1 has 3 columns"),
        ("0 x\n", "line 1 is not two integers"),
        ("0 1\n0 2\n", "source vertex 0 is used by more than one landmark"),
        ("0 999999\n", "target vertex 999999, but the target mesh has only"),
    ],
)
def test_bad_landmarks_give_one_clear_line(tmp_path, sample, content, expected):
    lm = tmp_path / "lm.txt"
    lm.write_text(content)
    r = run("match", sample["source"], sample["target"], "--landmarks", lm, "--quiet")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "lm.txt" in lines[0] and expected in lines[0]
    assert "Traceback" not in r.stderr


def test_bad_mesh_and_debug_traceback(tmp_path, sample):
    bad = tmp_path / "broken.off"
    bad.write_text("OFF\n10 10 0\n1 2\n")
    r = run("match", bad, sample["target"], "--quiet")
    assert r.returncode == 2 and "broken.off" in r.stderr and "Traceback" not in r.stderr
    r = run("match", bad, sample["target"], "--quiet", "--debug")
    assert r.returncode != 0 and "Traceback" in r.stderr


def test_unknown_parameter_and_plugin(sample):
    r = run("match", sample["source"], sample["target"], "--set", "k_maxx=3")
    assert r.returncode == 2 and "unknown parameter 'k_maxx'" in r.stderr and "k_max" in r.stderr
    r = run("match", sample["source"], sample["target"], "--refine", "nope")
    assert r.returncode == 2 and "no refiner called 'nope'" in r.stderr


def test_help_and_set_follow_a_third_party_declaration(tmp_path, sample):
    """A plugin the test declares itself: its parameters appear in --help and --set checks them."""
    from fake_plugin import install_fake_plugin

    site = install_fake_plugin(tmp_path / "site")
    env = {"PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    r = run("match", "--help", env=env)
    assert r.returncode == 0, r.stderr
    assert "shuffle-free: Test refiner" in r.stdout
    assert "steps (int [1..10], default 2): how many no-op steps" in r.stdout
    assert "mode (choice {a|b}, default 'a')" in r.stdout
    base = ("match", sample["source"], sample["target"], "--refine", "shuffle-free", "--quiet")
    r = run(*base, "--set", "steps=11", env=env)
    assert r.returncode == 2 and "'steps' = 11" in r.stderr and "[1, 10]" in r.stderr and "Traceback" not in r.stderr
    r = run(*base, "--set", "mode=c", env=env)
    assert r.returncode == 2 and "'mode'" in r.stderr and "a, b" in r.stderr and "Traceback" not in r.stderr
    out = tmp_path / "m.txt"
    r = run(*base, "--set", "steps=3", "--set", "init.k=10", "--out", out, env=env)
    assert r.returncode == 0, r.stderr
    assert "with fmap + shuffle-free" in r.stdout and len(np.loadtxt(out, dtype=int)) > 0
    r = run("plugins", env=env)
    assert "refiners:" in r.stdout and "shuffle-free: Test refiner" in r.stdout


@pytest.mark.parametrize("refiner, sets, last", [
    ("ifm", ["k_max=50", "k_step=5"], "7/7"),  # k0 = 30: steps at k = 30, 35, ..., 50, then 2 smooth steps
    ("ifm", ["k_max=40", "k_step=5", "smooth_steps=3"], "6/6"),
    ("zoomout", ["k_max=40", "k_step=4"], "3/3"),  # k = 34, 38, 40
    ("mwp", ["iterations=3"], None),  # may stop early when the map is fixed: no overshoot either way
])
def test_progress_counts_the_refiners_own_schedule(sample, refiner, sets, last):
    """The bar's denominator is the refiner's declared step count, so it never overshoots."""
    args = [a for s in sets for a in ("--set", s)]
    r = run("match", sample["source"], sample["target"], "--landmarks", sample["landmarks"], "--refine", refiner,
            *args)
    assert r.returncode == 0, r.stderr
    pairs = [(int(a), int(b)) for a, b in re.findall(r"(?<![\w.])(\d+)/(\d+)(?!\w)", r.stderr)]
    assert pairs and all(done <= total for done, total in pairs)
    assert len({total for _, total in pairs}) == 1  # one declared total, never revised
    if last is not None:
        assert f"{pairs[-1][0]}/{pairs[-1][1]}" == last


def test_export_without_matplotlib_skips_the_plots_with_one_note(tmp_path, sample):
    """A core install (no matplotlib) still exports everything else; a one-line warning says why no PNG."""
    out = tmp_path / "exp"
    code = ("import sys; sys.modules['matplotlib'] = None; from corrkit.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    r = subprocess.run([sys.executable, "-c", code, "match", sample["source"], sample["target"], "--landmarks",
                        sample["landmarks"], "--gt", sample["gt"], "--export", out, *FAST],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    names = {p.name for p in out.iterdir()}
    assert any(n.endswith("_metrics.csv") for n in names) and any(n.endswith("_session.json") for n in names)
    assert any(n.endswith("_target_to_source.txt") for n in names) and not any(n.endswith(".png") for n in names)
    notes = [line for line in r.stderr.splitlines() if "matplotlib" in line]
    assert len(notes) == 1 and notes[0].startswith("corrkit: warning: metric plots skipped")
    # With matplotlib, the same export writes one PNG per metric.
    r = run("match", sample["source"], sample["target"], "--landmarks", sample["landmarks"], "--gt", sample["gt"],
            "--export", tmp_path / "exp2", *FAST)
    assert r.returncode == 0, r.stderr
    assert any(p.suffix == ".png" for p in (tmp_path / "exp2").iterdir()) and "matplotlib" not in r.stderr
