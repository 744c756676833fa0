"""read_mesh / write_mesh, and the errors of bad inputs."""

import subprocess

import numpy as np
import pytest

import heatseek
from conftest import BAD, POSES


@pytest.mark.parametrize("ext", ["obj", "off", "ply", "stl"])
def test_write_read_round_trip(tmp_path, ext):
    V, F = heatseek.read_mesh(POSES / "horse" / "horse-01.ply")
    assert V.dtype == np.float64 and F.dtype == np.int64 and V.shape[1] == F.shape[1] == 3
    p = tmp_path / f"h.{ext}"
    heatseek.write_mesh(p, V, F)
    V2, F2 = heatseek.read_mesh(p)
    if ext == "stl":  # float32 corners, welded back into vertices in order of appearance
        assert V2.shape == V.shape and F2.shape == F.shape
        assert np.allclose(V2[F2], V[F], rtol=0, atol=1e-6 * np.abs(V).max())
    else:  # bit for bit
        assert np.array_equal(F2, F)
        assert np.array_equal(V2, V)


def test_ply_colors(tmp_path):
    V, F = heatseek.read_mesh(POSES / "lion" / "lion-01.ply")
    colors = (np.arange(len(V) * 3) % 256).astype(np.uint8).reshape(-1, 3)
    heatseek.write_mesh(tmp_path / "c.ply", V, F, colors=colors)
    head = (tmp_path / "c.ply").read_bytes()[:400]
    assert b"property uchar red" in head
    V2, _ = heatseek.read_mesh(tmp_path / "c.ply")
    assert np.array_equal(V2, V)
    with pytest.raises(ValueError):
        heatseek.write_mesh(tmp_path / "c.obj", V, F, colors=colors)


def cli_error(cli, path):
    """heatseek inspect's verdict on a file: None when it loads, else its error line."""
    r = subprocess.run([cli, "inspect", str(path)], capture_output=True, text=True)
    if r.returncode == 0:
        return None
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    return lines


def test_bad_input_corpus_raises_the_cli_messages(cli):
    """read_shape reads what the CLI reads (meshes and point clouds) with the CLI's errors."""
    files = sorted(p for p in BAD.iterdir() if p.suffix != ".py")
    assert len(files) > 40
    refused = 0
    for p in files:
        expected = cli_error(cli, p)
        if expected is None:
            V, F = heatseek.read_shape(p)
            assert len(V) > 0 and F.shape[1] == 3, p
            if len(F) == 0:
                with pytest.raises(heatseek.MeshError, match="no faces"):
                    heatseek.read_mesh(p)
            else:
                assert np.array_equal(heatseek.read_mesh(p)[1], F), p
            continue
        refused += 1
        with pytest.raises(heatseek.MeshError) as e:
            heatseek.read_shape(p)
        msg = str(e.value)
        assert msg.startswith(str(p)), msg
        assert any(msg in line for line in expected), (msg, expected)
        assert isinstance(e.value, heatseek.HeatseekError)
    assert refused > 25


def test_read_shape_point_cloud(tmp_path):
    V, F = heatseek.read_mesh(POSES / "cat" / "cat-01.ply")
    p = tmp_path / "cat.xyz"
    p.write_text("".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in V.tolist()))
    P, E = heatseek.read_shape(p)
    assert E.shape == (0, 3) and E.dtype == np.int64
    assert np.array_equal(P, V)
    V2, F2 = heatseek.read_shape(POSES / "cat" / "cat-01.ply")
    assert np.array_equal(V2, V) and np.array_equal(F2, F)


def test_missing_file():
    with pytest.raises(heatseek.MeshError, match="cannot read"):
        heatseek.read_mesh("/nonexistent/x.obj")


TRI_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])


@pytest.mark.parametrize(
    "V,F,match",
    [
        (TRI_V, [[0, 1, 3]], "face 0: face index 3 out of range"),
        (TRI_V, [[0, 1, -1]], "face index -1 out of range"),
        (np.array([[0.0, 0, 0], [1, np.nan, 0], [0, 1, 0]]), [[0, 1, 2]], "vertex 1: coordinate is NaN"),
        (TRI_V, np.zeros((0, 3), dtype=int), "no faces"),
        (TRI_V[:, :2], [[0, 1, 2]], r"shape \(n, 3\)"),
        (TRI_V, [[0, 1]], r"shape \(m, 3\)"),
        (TRI_V, [[0.5, 1, 2]], "integer"),
    ],
)
def test_bad_arrays_raise_mesh_error(V, F, match):
    for call in (
        lambda: heatseek.eigs(V, F, k=2),
        lambda: heatseek.laplacian(V, F),
        lambda: heatseek.sihks(V, F),
    ):
        with pytest.raises(heatseek.MeshError, match=match):
            call()


def test_bad_arguments():
    V, F = heatseek.read_mesh(POSES / "lion" / "lion-01.ply")
    with pytest.raises(ValueError, match="mass"):
        heatseek.eigs(V, F, k=5, mass="cotan")
    with pytest.raises(ValueError, match="k must be"):
        heatseek.eigs(V, F, k=0)
    with pytest.raises(ValueError, match="window"):
        heatseek.sihks(V, F, window=(1.0, 0.0, 0.1))
    with pytest.raises(ValueError, match="time"):
        heatseek.sihks(V, F, time="relative")
    with pytest.raises(ValueError, match="times"):
        heatseek.hks(V, F, [-1.0])
    # An unreferenced vertex has no mass: the whole-mesh solver says which.
    V2 = np.vstack([V, [[5.0, 5.0, 5.0]]])
    with pytest.raises(heatseek.SpectralError, match=f"vertex {len(V)} has mass 0"):
        heatseek.eigs(V2, F, k=5, per_component=False)
