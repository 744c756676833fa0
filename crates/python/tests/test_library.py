"""Library: byte-identical to `heatseek index`, the same hits as `heatseek query`,
add/remove/info, threads, the writer lock and Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import heatseek
from conftest import POSES

QUERIES = [POSES / "cat" / "cat-01.ply", POSES / "horse" / "horse-02.ply", POSES / "lion" / "lion-reference.ply"]


@pytest.fixture(scope="module")
def built(tmp_path_factory, cli):
    d = tmp_path_factory.mktemp("lib")
    py_out, cli_out = d / "py" / "lib.hsx", d / "cli" / "lib.hsx"
    py_out.parent.mkdir()
    cli_out.parent.mkdir()
    lib, summary = heatseek.Library.build(POSES, py_out, jobs=2, progress=False, return_summary=True)
    subprocess.run([cli, "index", str(POSES), "-o", str(cli_out), "-q", "--jobs", "2"], check=True,
                   capture_output=True)
    return lib, summary, py_out, cli_out


def test_build_is_byte_identical_to_the_cli(built):
    lib, summary, py_out, cli_out = built
    assert summary["indexed"] == 9 and summary["skipped"] == []
    assert py_out.read_bytes() == cli_out.read_bytes()
    assert (py_out.parent / "lib.hsx.cache").is_dir()  # the CLI's default cache place
    assert len(lib) == 9
    info = lib.info(shapes=True)
    assert info["shapes"] == 9 and info["classes"] == {"cat": 3, "horse": 3, "lion": 3}
    assert len(info["shape_list"]) == 9 and info["params"]["vocab_size"] == 48


def test_build_from_files_with_other_parameters(tmp_path, cli):
    files = sorted(str(p) for p in POSES.glob("*/*.ply"))
    lib = heatseek.Library.build(files, tmp_path / "f.hsx", root=POSES, vocab=16, k=40,
                                 progress=False, no_cache=True)
    subprocess.run([cli, "index", str(POSES), "-o", str(tmp_path / "c.hsx"), "-q", "--vocab", "16",
                    "--k", "40", "--no-cache"], check=True, capture_output=True)
    assert (tmp_path / "f.hsx").read_bytes() == (tmp_path / "c.hsx").read_bytes()
    assert lib.info()["vocabulary"]["words"] == 16


def cli_hits(cli, lib, q, k):
    r = subprocess.run([cli, "query", str(lib), str(q), "-k", str(k), "--json"], check=True,
                       capture_output=True, text=True)
    return json.loads(r.stdout.splitlines()[0])["hits"]


def same(py_hits, cli):
    assert [(h.rank, h.path, h.class_, h.shape_id) for h in py_hits] == [
        (c["rank"], c["path"], c["class"], c["shape_id"]) for c in cli]
    assert [np.float32(h.distance) for h in py_hits] == [np.float32(c["distance"]) for c in cli]


def test_queries_equal_the_cli(built, cli):
    lib, _, _, cli_out = built
    opened = heatseek.Library.open(cli_out)
    for q in QUERIES:
        expected = cli_hits(cli, cli_out, q, 5)
        same(lib.query_file(q, k=5), expected)
        same(opened.query_file(q, k=5), expected)
        V, F = heatseek.read_mesh(q)
        same(lib.query(V, F, k=5), expected)
    hits = lib.query_file(QUERIES[0], k=3)
    assert hits[0].rank == 1 and hits[0].class_ == "cat" and hits[0].distance == 0.0


def test_two_threads_query_one_library(built):
    lib = built[0]
    meshes = [heatseek.read_mesh(q) for q in QUERIES]
    serial = [lib.query(V, F, k=9) for V, F in meshes]
    results = {}

    def worker(t):
        results[t] = [lib.query(V, F, k=9) for V, F in meshes[t:] + meshes[:t]]

    threads = [threading.Thread(target=worker, args=(t,)) for t in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results[0] == serial
    assert results[1] == serial[1:] + serial[:1]


def test_add_remove_info(built, tmp_path):
    py_out = built[2]
    path = tmp_path / "lib.hsx"
    path.write_bytes(py_out.read_bytes())
    lib = heatseek.Library.open(path)
    before = lib.query_file(QUERIES[1], k=9)
    assert lib.remove(["horse/horse-02.ply", "nope.ply"]) == ["nope.ply"]
    assert len(lib) == 8 and lib.info()["classes"]["horse"] == 2
    assert heatseek.Library.open(path).info()["shapes"] == 8  # written to the file
    s = lib.add([POSES / "horse" / "horse-02.ply"], root=POSES, progress=False)
    assert s["indexed"] == 1
    after = lib.query_file(QUERIES[1], k=9)
    assert [(h.path, h.distance) for h in after] == [(h.path, h.distance) for h in before]


def test_library_errors(tmp_path, cli):
    bad = tmp_path / "x.hsx"
    bad.write_bytes(b"not an index")
    with pytest.raises(heatseek.LibraryError, match="x.hsx"):
        heatseek.Library.open(bad)
    with pytest.raises(heatseek.LibraryError, match="not a folder"):
        heatseek.Library.build(tmp_path / "missing", tmp_path / "o.hsx")
    with pytest.raises(heatseek.LibraryError, match="nothing indexed"):
        heatseek.Library.build([str(bad)], tmp_path / "o.hsx", progress=False)


def test_lock_error_when_another_writer_holds_it(built, tmp_path, cli):
    path = tmp_path / "lib.hsx"
    path.write_bytes(built[2].read_bytes())
    lib = heatseek.Library.open(path)
    env = dict(os.environ, HEATSEEK_TEST_HOLD_LOCK_MS="4000")
    holder = subprocess.Popen([cli, "remove", str(path), "cat/cat-01.ply"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 3.5
        while time.time() < deadline:
            lock = Path(str(path) + ".lock")
            if lock.exists() and lock.read_text().strip():
                break
            time.sleep(0.05)
        with pytest.raises(heatseek.LockError, match="locked by another writer"):
            lib.remove(["lion/lion-01.ply"], wait=False)
        assert isinstance(heatseek.LockError("x"), heatseek.LibraryError)
    finally:
        holder.wait(timeout=30)


def test_ctrl_c_stops_a_build(tmp_path):
    out = tmp_path / "lib.hsx"
    code = (
        "import heatseek, sys\n"
        "try:\n"
        f"    heatseek.Library.build({str(POSES)!r}, {str(out)!r}, jobs=1, no_cache=True, progress=False)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted'); sys.exit(3)\n"
        "print('finished')\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    time.sleep(1.5)
    t0 = time.time()
    p.send_signal(signal.SIGINT)
    stdout, _ = p.communicate(timeout=60)
    if "finished" in stdout:
        pytest.skip("the build finished before the signal (machine too fast for this test)")
    assert p.returncode == 3 and "interrupted" in stdout
    assert time.time() - t0 < 10
    assert not out.exists()
