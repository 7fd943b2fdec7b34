"""The eigenbasis cache under faults: corrupt, truncated, wrong or unreadable entries are detected and
recomputed (never trusted, never a crash), and concurrent writers of one entry never leave a
corrupt file (writes go to a temporary file that is renamed into place)."""

from __future__ import annotations

import multiprocessing as mp
import os

import numpy as np
import pytest
from meshes import bumpy_torus

from corrkit.shape import Shape
from corrkit.spectral import cache_dir, fix_signs, load_cached, store_cached

K = 12


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("CORRKIT_NO_CACHE", raising=False)
    return tmp_path


@pytest.fixture(scope="module")
def mesh():
    return bumpy_torus(24, 12)


def _entry(shape) -> str:
    return str(cache_dir() / f"{shape.content_key}_k{K}.npz")


def _reference(mesh):
    return Shape(*mesh).eigenbasis(K, use_cache=False)


def _good_file(shape, path):
    with np.load(path, allow_pickle=False) as data:
        ev, vec = data["evals"], data["evecs"]
    gram = vec.T @ (shape.mass[:, None] * vec)
    return ev.shape == (K,) and np.abs(gram - np.eye(K)).max() < 1e-8


def _fault(kind: str, path: str, shape) -> None:
    good = open(path, "rb").read()
    n = shape.n_vertices
    if kind == "garbage":
        open(path, "wb").write(os.urandom(2000))
    elif kind == "truncated":
        open(path, "wb").write(good[: len(good) // 2])
    elif kind == "empty":
        open(path, "wb").write(b"")
    elif kind == "wrong_shape":
        np.savez(open(path, "wb"), evals=np.zeros(K), evecs=np.zeros((n + 3, K)))
    elif kind == "nan":
        with np.load(path) as d:
            vec = d["evecs"].copy()
            ev = d["evals"]
        vec[5, 3] = np.nan
        np.savez(open(path, "wb"), evals=ev, evecs=vec)
    elif kind == "not_orthonormal":
        with np.load(path) as d:
            vec, ev = d["evecs"] * 1.01, d["evals"]
        np.savez(open(path, "wb"), evals=ev, evecs=vec)
    elif kind == "pickled":
        np.savez(open(path, "wb"), evals=np.array([object()], dtype=object), evecs=np.zeros((n, K)))
    elif kind == "missing_key":
        np.savez(open(path, "wb"), evals=np.zeros(K))
    elif kind == "directory":
        os.unlink(path)
        os.mkdir(path)
    elif kind in ("permuted", "rotated", "negative", "unsorted", "sign_flipped", "symlink_to_dev_zero", "oversized"):
        with np.load(path) as d:
            vec, ev = d["evecs"].copy(), d["evals"].copy()
        a, b = _distinct_pair(ev)
        if kind == "permuted":  # two columns swapped: still A-orthonormal, no longer eigenvectors of their values
            vec[:, [a, b]] = vec[:, [b, a]]
        elif kind == "rotated":  # a small rotation within the basis: A-orthonormality cannot see it
            c, s_ = np.cos(0.05), np.sin(0.05)
            vec[:, a], vec[:, b] = c * vec[:, a] + s_ * vec[:, b], -s_ * vec[:, a] + c * vec[:, b]
        elif kind == "negative":
            ev[3] = -abs(ev[3])
        elif kind == "unsorted":
            ev[[4, 8]] = ev[[8, 4]]
        elif kind == "sign_flipped":
            vec[:, 5] *= -1
        if kind == "symlink_to_dev_zero":
            os.unlink(path)
            os.symlink("/dev/zero", path)
        elif kind == "oversized":
            np.savez(open(path, "wb"), evals=ev, evecs=vec, padding=np.zeros(10 * vec.size))
        else:
            np.savez(open(path, "wb"), evals=ev, evecs=vec)
    else:
        raise ValueError(kind)


def _distinct_pair(ev):
    """Two columns whose eigenvalues differ clearly (a rotation within a degenerate pair is harmless)."""
    gaps = np.diff(ev[1:]) / max(ev.max(), 1e-300)
    j = 1 + int(np.argmax(gaps))
    return j, j + 1


@pytest.mark.parametrize("kind", ["garbage", "truncated", "empty", "wrong_shape", "nan", "not_orthonormal",
                                  "pickled", "missing_key", "directory", "permuted", "rotated", "negative",
                                  "unsorted", "sign_flipped", "symlink_to_dev_zero", "oversized"])
def test_a_bad_cache_entry_is_recomputed(cache, mesh, kind):
    ref_evals, ref_vecs = _reference(mesh)
    first = Shape(*mesh)
    first.eigenbasis(K)
    path = _entry(first)
    assert _good_file(first, path)
    _fault(kind, path, first)
    again = Shape(*mesh)
    evals, vecs = again.eigenbasis(K)  # no exception, and not the damaged data
    np.testing.assert_allclose(evals, ref_evals, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(np.abs(vecs.T @ (again.mass[:, None] * ref_vecs)).max(axis=0), 1.0, atol=1e-6)
    if kind != "directory":
        assert _good_file(again, path)  # the entry was rewritten
    if kind in ("permuted", "rotated"):
        from corrkit.spectral import check_eigenbasis

        _fault(kind, path, again)
        with np.load(path) as d:
            ev, vec = d["evals"], d["evecs"]
        assert check_eigenbasis(ev, vec, again.mass, again.laplacian[0]) is not None
        if kind == "permuted":  # orthonormality and the signs cannot see it; the eigen-equation does
            assert check_eigenbasis(ev, vec, again.mass) is None
            assert "does not solve W phi = lambda A phi" in check_eigenbasis(ev, vec, again.mass, again.laplacian[0])


def test_unwritable_cache_is_not_an_error(cache, mesh, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(cache / "file-not-dir"))
    (cache / "file-not-dir").write_text("a file where the cache folder should be")
    evals, _ = Shape(*mesh).eigenbasis(K)
    assert np.isfinite(evals).all()


def test_a_larger_entry_serves_a_smaller_request(cache, mesh):
    s = Shape(*mesh)
    s.eigenbasis(K)
    found = load_cached(s.content_key, K - 4, s.n_vertices, s.mass)
    assert found is not None and found[1].shape == (s.n_vertices, K - 4)


def _writer(args):
    root, key, seed, rounds = args
    os.environ["CORRKIT_CACHE_DIR"] = root
    rng = np.random.default_rng(seed)
    n = 20000  # ~2 MB per file: a write takes long enough to overlap with the others
    mass = np.ones(n) / n
    q, _ = np.linalg.qr(rng.standard_normal((n, K)))
    evecs = fix_signs(q * np.sqrt(n), mass)  # A-orthonormal for mass 1/n, signs as the solver's
    evals = np.sort(rng.random(K))
    bad = 0
    for _ in range(rounds):
        store_cached(key, evals, evecs)
        got = load_cached(key, K, n, mass)  # right after a complete write, some writer's whole entry
        if got is None or not (np.isfinite(got[1]).all() and got[1].shape == (n, K)):
            bad += 1
    return bad


def test_concurrent_writers_of_one_entry_never_corrupt_it(cache):
    key = "0123456789abcdef0123456789abcdef"
    ctx = mp.get_context("spawn")
    with ctx.Pool(4) as pool:
        bad = pool.map(_writer, [(str(cache), key, seed, 15) for seed in range(4)])
    assert sum(bad) == 0
    files = sorted(p.name for p in (cache / "eigen").iterdir())
    assert files == [f"{key}_k{K}.npz"]  # one entry, no temporary files left behind
    n = 20000
    got = load_cached(key, K, n, np.ones(n) / n)
    assert got is not None  # the survivor is a complete, valid file from one of the writers


_KILLED_WRITER = """
import os, sys, time
os.environ["CORRKIT_CACHE_DIR"] = sys.argv[1]
sys.path.insert(0, sys.argv[2])
from meshes import bumpy_torus
import corrkit.atomicio as atomicio
from corrkit.shape import Shape

def stuck(fd):  # the cache entry's data is written; the process dies before the rename
    print("writing", flush=True)
    time.sleep(120)

atomicio._fsync = stuck
Shape(*bumpy_torus(24, 12)).eigenbasis(12)
"""


def test_a_cache_write_killed_with_9_is_cleaned_by_the_next_run(cache, mesh):
    import subprocess
    import sys
    from pathlib import Path

    from corrkit.atomicio import is_temp_name

    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(cache), str(Path(__file__).parent)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    proc.kill()
    proc.wait(timeout=60)
    folder = cache / "eigen"
    stale = [p.name for p in folder.iterdir() if is_temp_name(p.name)]
    assert len(stale) == 1 and [p.name for p in folder.iterdir()] == stale  # a temporary file, no entry
    evals, _ = Shape(*mesh).eigenbasis(K)  # the next run: a miss, recomputed, stored
    assert np.isfinite(evals).all()
    names = sorted(p.name for p in folder.iterdir())
    assert len(names) == 1 and names[0].endswith(f"_k{K}.npz")  # the stale temporary file is gone
