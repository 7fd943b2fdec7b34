"""Defects found by review17 in round 17's changes (each test failed before its fix)."""

from __future__ import annotations

import numpy as np
from meshes import fibonacci_sphere, icosphere, write_off


def test_a_mesh_keeps_its_name_when_a_point_cloud_of_the_same_stem_sits_beside_it(tmp_path):
    """tidy17 added point clouds to a dataset folder's files; a stem held by ``x.ply`` and ``x.pcd`` (a
    mesh and a scan of it) went to the first name in sorted order, the cloud (``.pcd`` < ``.ply``), so a
    folder that matched meshes before silently matched point clouds."""
    from corrkit.datasets import CorrespondenceDataset
    V, F = icosphere(2)
    ply = (f"ply\nformat ascii 1.0\nelement vertex {len(V)}\nproperty float x\nproperty float y\n"
           f"property float z\nelement face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
    ply += "".join(f"{x} {y} {z}\n" for x, y, z in V) + "".join(f"3 {a} {b} {c}\n" for a, b, c in F)
    (tmp_path / "shape_01.ply").write_text(ply)
    points = fibonacci_sphere(60)
    header = ("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 60\nHEIGHT 1\n"
              "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 60\nDATA ascii\n")
    (tmp_path / "shape_01.pcd").write_text(header + "\n".join(" ".join(map(str, p)) for p in points) + "\n")
    write_off(tmp_path / "shape_02.off", V, F)
    np.savetxt(tmp_path / "shape_03.pts", fibonacci_sphere(40))  # a cloud alone keeps its stem
    dataset = CorrespondenceDataset(tmp_path)
    assert dataset.mesh_path("shape_01").name == "shape_01.ply"
    assert not dataset.load("shape_01").is_point_cloud
    assert dataset.mesh_path("shape_03").name == "shape_03.pts"


def test_a_running_background_call_cannot_be_cancelled_and_still_delivers_its_result():
    """tidy17's ``in_background`` returns its own future, set by a wrapper on the pool: ``cancel()`` said
    True while the call ran on (the executor's future says False), ``running()`` was never True, and the
    wrapper's ``set_result`` on the cancelled future raised InvalidStateError on the pool, unseen."""
    import threading

    from corrkit.threads import in_background, thread_budget

    started, release = threading.Event(), threading.Event()

    def work() -> int:
        started.set()
        release.wait(10)
        return 7

    with thread_budget(2):
        future = in_background(work)
        assert started.wait(10)
        assert future.running()
        assert not future.cancel() and not future.cancelled()
        release.set()
        assert future.result(10) == 7


def test_a_background_call_cancelled_before_it_starts_never_runs():
    import threading

    from corrkit.threads import in_background, thread_budget

    release, ran = threading.Event(), []
    with thread_budget(2):
        blocker = in_background(release.wait, 10)  # (the pool has one thread: the next call queues)
        queued = in_background(ran.append, 1)
        assert queued.cancel() and queued.cancelled()
        release.set()
        blocker.result(10)
        in_background(lambda: None).result(10)  # (the pool has passed the cancelled call)
    assert ran == []
