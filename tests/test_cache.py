"""The on-disk cache: hits give the same deformer, bad entries are rebuilt, it can be bypassed."""
import numpy as np
import pytest
from conftest import capsule, end_handles

from irbf_core import Cancelled, Deformer, Handle, IRBFParams
from irbf_core.cache import cache_key, load_entry

PARAMS = IRBFParams(n_centers=40, grid_resolution=32, distance="fmm")


@pytest.fixture()
def mesh():
    return capsule(count=(12, 12))


def posed(d, V):
    bottom, top = end_handles(V)
    T = np.eye(4)
    T[:3, 3] = [0.3, 0, 0]
    d.set_handles([Handle(bottom), Handle(top, T)])
    d.solve(20)
    return d.vertices()


def entry_path(folder):
    files = list(folder.glob("*.npz"))
    assert len(files) == 1
    return files[0]


def test_second_open_hits_and_gives_the_same_result(tmp_path, mesh):
    V, F = mesh
    first = Deformer(V, F, PARAMS, cache=tmp_path)
    assert not first.cache_hit
    second = Deformer(V, F, PARAMS, cache=tmp_path)
    assert second.cache_hit
    assert np.allclose(posed(first, V), posed(second, V), atol=1e-6)
    # evaluation at new points goes through the restored distance too
    P = V[::9] * 0.9
    assert np.allclose(first.evaluate(P), second.evaluate(P), atol=1e-6)


@pytest.mark.parametrize("damage", ["truncate", "foreign", "garbage"])
def test_bad_entries_are_detected_and_rebuilt(tmp_path, mesh, damage):
    V, F = mesh
    Deformer(V, F, PARAMS, cache=tmp_path)
    path = entry_path(tmp_path)
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "foreign":
        np.savez(path, D_vertices=np.zeros((3, 3)))
    else:
        path.write_bytes(b"not a cache file at all")
    d = Deformer(V, F, PARAMS, cache=tmp_path)
    assert not d.cache_hit
    assert Deformer(V, F, PARAMS, cache=tmp_path).cache_hit  # rebuilt and stored again


def test_key_depends_on_mesh_and_parameters(tmp_path, mesh):
    V, F = mesh
    Deformer(V, F, PARAMS, cache=tmp_path)
    other = IRBFParams(n_centers=41, grid_resolution=32, distance="fmm")
    assert not Deformer(V, F, other, cache=tmp_path).cache_hit
    moved = V.copy()
    moved[0] += 1e-3
    assert not Deformer(moved, F, PARAMS, cache=tmp_path).cache_hit
    assert cache_key(V, F, {"a": 1}) != cache_key(V, F, {"a": 2})
    assert load_entry("0" * 40, tmp_path) is None


def test_cache_can_be_bypassed(tmp_path, mesh):
    V, F = mesh
    Deformer(V, F, PARAMS, cache=False)
    assert list(tmp_path.glob("*.npz")) == []


def test_progress_reports_stages_in_order_and_can_cancel(mesh):
    V, F = mesh
    seen = []
    Deformer(V, F, PARAMS, progress=lambda f, stage: seen.append((f, stage)))
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == pytest.approx(1.0)
    assert [s for _, s in seen][0] == "volume" and "distances" in {s for _, s in seen}

    def cancel(fraction, stage):
        return stage != "distances"

    with pytest.raises(Cancelled):
        Deformer(V, F, PARAMS, progress=cancel)
