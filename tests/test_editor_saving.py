"""Safe saves: a chosen folder, never inside the package, confirmation before overwriting,
and a log of every save."""
import numpy as np
import pytest
from editor_helpers import fork_file

from irbf_core import IRBFError, IRBFParams, load_mesh
from irbf_editor import EditorModel, saving


@pytest.fixture()
def model(tmp_path):
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    m.open_mesh(fork_file(tmp_path, subdivisions=2))
    return m


def test_default_folder_is_the_working_folder_but_never_the_package(tmp_path, monkeypatch):
    assert saving.default_save_folder(tmp_path) == tmp_path.resolve()
    inside = saving.PACKAGE_FOLDERS[-1]  # assets/, where the demo meshes are
    assert saving.default_save_folder(inside) == saving.Path.home().resolve()
    monkeypatch.chdir(tmp_path)
    assert EditorModel(cache=False, background=False).save_folder == tmp_path.resolve()


def test_saves_go_to_the_chosen_folder(model, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    model.set_save_folder(out)
    assert model.save_posed() == "saved"  # the default name, in the folder
    assert (out / "fork-posed.obj").exists()
    with pytest.raises(IRBFError, match="installed package"):
        model.set_save_folder(saving.PACKAGE_FOLDERS[-1])
    with pytest.raises(IRBFError, match="installed package"):
        model.save_posed(saving.PACKAGE_FOLDERS[-1] / "creature-posed.obj")
    with pytest.raises(IRBFError, match="does not exist"):
        model.save_posed("missing/x.obj")


def test_overwriting_asks_first(model, tmp_path):
    model.set_save_folder(tmp_path)
    V = model.V
    k = model.add_handle(V[np.argmax(V[:, 2])], 0.15)
    assert model.save_posed("p.ply") == "saved"
    first = (tmp_path / "p.ply").read_bytes()
    T = np.eye(4)
    T[0, 3] = 0.3
    model.set_handle_transform(k, T, record=True)
    model.settle()
    assert model.save_posed("p.ply") == "needs confirmation"
    assert (tmp_path / "p.ply").read_bytes() == first and "overwrite" in model.status
    model.cancel_save()
    assert model.pending_save is None and (tmp_path / "p.ply").read_bytes() == first
    assert model.save_posed("p.ply") == "needs confirmation"
    assert model.confirm_save() == "saved"
    U, _ = load_mesh(tmp_path / "p.ply")
    assert np.allclose(U[model.handles[k].vertices, 0] - V[model.handles[k].vertices, 0], 0.3, atol=0.01)
    assert model.save_session("s.json") == "saved"
    assert model.save_session("s.json") == "needs confirmation"
    model.confirm_save()
    log = [str(r) for r in model.save_log]
    assert len(log) == 4 and log[0].endswith("p.ply") and "session" in log[-1]
    with pytest.raises(IRBFError):
        model.confirm_save()  # nothing pending
