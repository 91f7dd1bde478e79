"""Frames on a Dask cluster (a LocalCluster of 2 worker processes): the same pixels and the
same GIF bytes as the local pool, also when a worker is killed mid-run; content-addressed task
keys; an unreachable scheduler is a one-line error (exit 3)."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from scenec.animate import cluster
from scenec.imagecmp import read_pixels
from tests.conftest import ROOT
from tests.helpers import run_cli

distributed = pytest.importorskip("distributed")
SCENE = ROOT / "scenes" / "snake_slide.place"
SIZE = ("--width", "96", "--height", "72")


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The scene compiled and rendered by the local pool: the reference."""
    from scenec.cli import main

    tmp = tmp_path_factory.mktemp("local")
    assert main(["render", str(SCENE), "--frames", *SIZE, "--outdir", str(tmp / "b"), "-q",
                 "-o", str(tmp / "local.gif")]) == 0
    return tmp


@pytest.fixture(scope="module")
def workers():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c, distributed.Client(c) as client:
        yield c, client


def _same_frames(a, b, frames=4):
    for k in range(frames):
        name = f"snake_slide.f{k:03d}.png"
        assert np.array_equal(read_pixels(a / name), read_pixels(b / name)), name


@pytest.mark.povray
def test_cluster_frames_equal_the_local_pool(local, workers, tmp_path, capsys):
    c, _ = workers
    code, out, err = run_cli(capsys, "render", SCENE, "--frames", *SIZE, "--outdir",
                             tmp_path / "b", "-o", tmp_path / "dask.gif", "--scheduler",
                             c.scheduler_address)
    assert code == 0, err
    assert "on the Dask cluster" in out
    _same_frames(local / "b", tmp_path / "b")
    assert (tmp_path / "dask.gif").read_bytes() == (local / "local.gif").read_bytes()


@pytest.mark.povray
def test_a_worker_killed_mid_run_has_its_frame_rerun(local, workers, tmp_path):
    """Kill the worker process that holds a frame while it renders: the scheduler reruns it on
    the other worker and every frame comes out as the local pool's."""
    import json

    from scenec.animate.frames import frame_png

    c, client = workers
    outdir = local / "b"
    report = json.loads((outdir / "report.json").read_text())
    pngs = [frame_png(tmp_path, "snake_slide", k, 4) for k in range(4)]
    failure: list[BaseException] = []

    def run():
        try:
            cluster.render_on_cluster(client, outdir / "snake_slide.pov", outdir, report, 4, 96,
                                      72, True, pngs)
        except BaseException as exc:  # noqa: BLE001 - re-raised below
            failure.append(exc)

    thread = threading.Thread(target=run)
    thread.start()
    victim = None
    deadline = time.monotonic() + 60
    while victim is None and time.monotonic() < deadline:
        busy = [w for w, tasks in client.processing().items() if tasks]
        if busy:
            victim = busy[0]
        time.sleep(0.02)
    assert victim is not None, "no worker started a frame"
    pid = client.run(os.getpid, workers=[victim])[victim]
    os.kill(pid, signal.SIGKILL)
    thread.join(120)
    assert not thread.is_alive() and not failure, failure
    _same_frames(local / "b", tmp_path)


def test_task_keys_address_the_frames_inputs(local):
    import json

    outdir = local / "b"
    report = json.loads((outdir / "report.json").read_text())
    still, per_frame = cluster.frame_inputs(outdir, report, 4)
    assert "snake_slide.pov" in still and "floor.inc" in still and "snake_along_climb.inc" in still
    assert not any(".f0" in name for name in still)
    assert [sorted(f) for f in per_frame] == [[f"snake_along_climb.f{k:03d}.inc"] for k in range(4)]
    digest = cluster.frame_digest(still, per_frame[1], "snake_slide.pov", 1, 4, 96, 72, True)
    assert digest == cluster.frame_digest(dict(still), dict(per_frame[1]), "snake_slide.pov", 1,
                                          4, 96, 72, True)
    changed = {**per_frame[1], "snake_along_climb.f001.inc": per_frame[1][
        "snake_along_climb.f001.inc"] + b" "}
    assert digest != cluster.frame_digest(still, changed, "snake_slide.pov", 1, 4, 96, 72, True)
    assert digest != cluster.frame_digest(still, per_frame[1], "snake_slide.pov", 1, 4, 96, 72,
                                          False)


def test_an_unreachable_scheduler_is_an_error_line(local, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", "2s")
    code, _, err = run_cli(capsys, "render", SCENE, "--frames", *SIZE, "--outdir", tmp_path / "b",
                           "--scheduler", "tcp://127.0.0.1:9", "-q")
    assert code == 3 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in err
    assert "Traceback" not in err
    assert not (tmp_path / "b").exists()  # said before any frame was placed or written
    code, _, err = run_cli(capsys, "render", SCENE, "--scheduler", "tcp://127.0.0.1:9", "-q")
    assert code == 2 and "use it with --frames" in err
