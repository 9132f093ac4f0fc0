"""Session files: the whole document written and read back equal; old and bad files."""
import json

import numpy as np
import pytest

from irbf_core import IRBFError, IRBFParams, load_mesh, save_mesh
from irbf_core.shapes import tuning_fork
from irbf_editor import session
from irbf_editor.document import Document, EditorHandle, Key, documents_equal


@pytest.fixture(scope="module")
def fork(tmp_path_factory):
    V, F = tuning_fork(subdivisions=2)
    path = tmp_path_factory.mktemp("mesh") / "fork.obj"
    save_mesh(path, V, F)
    V, F = load_mesh(path)  # what the file holds (its hash is what sessions check)
    return path, V, F


def full_document(V):
    rng = np.random.default_rng(3)
    T = np.eye(4)
    T[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0] * np.sign(np.linalg.det(np.linalg.qr(rng.normal(size=(3, 3)))[0]))
    T[:3, 3] = rng.normal(size=3) / 3
    a = EditorHandle(vertices=np.array([0, 1, 2]), center=V[[0, 1, 2]].mean(0), anchor=True,
                     name="base", uid=4)
    b = EditorHandle(vertices=np.array([10, 11]), center=V[[10, 11]].mean(0), transform=T,
                     name="tip", uid=7, mirror=4)
    density = np.ones(V.shape[0])
    density[5:9] = [2.5, 4.0, 1.0 / 3.0, 8.0]
    scales = np.ones((6, 3))
    scales[2] = [1.2, 0.9, 1.0 / 7.0]
    return Document(params=IRBFParams(distance="fmm", n_centers=77, h=0.123456789),
                    handles=[a, b], sphere_scales=scales, selected_handle=1,
                    keys=[Key(0.0, {4: np.eye(4), 7: np.eye(4)}), Key(1.0 / 3.0, {4: np.eye(4), 7: T})],
                    time=0.1, poses={"lifted": [a, b]}, symmetry=np.array([0.0, 1.0, 0.0, 0.125]),
                    mirror_posing=True, density=density, next_uid=8)


def test_a_session_reads_back_to_an_equal_document(fork, tmp_path):
    path, V, F = fork
    doc = full_document(V)
    out = tmp_path / "s.json"
    session.write_session(out, doc, path, V, F)
    mesh, V2, F2, back, pending = session.read_session(out)
    assert mesh == str(path.resolve()) and np.array_equal(V2, V)
    # Sphere scales come back as pending entries until the spheres exist.
    assert back.sphere_scales is None
    assert pending == [{"index": 2, "scale": [1.2, 0.9, 1.0 / 7.0]}]
    back.sphere_scales = np.ones((6, 3))
    for item in pending:
        back.sphere_scales[item["index"]] = item["scale"]
    assert documents_equal(back, doc)
    # and not equal when anything differs
    back.keys[1].transforms[7][0, 3] += 1e-12
    assert not documents_equal(back, doc)


def test_version_1_sessions_still_load(fork, tmp_path):
    path, V, F = fork
    from irbf_editor.document import mesh_hash

    old = {"version": 1, "mesh": str(path), "mesh_sha256": mesh_hash(V, F),
           "params": IRBFParams().to_dict(),
           "handles": [{"name": "h", "vertices": [3, 4], "center": V[[3, 4]].mean(0).tolist(),
                        "transform": np.eye(4).tolist(), "anchor": True}],
           "sphere_scales": []}
    f = tmp_path / "old.json"
    f.write_text(json.dumps(old))
    _, _, _, doc, _ = session.read_session(f)
    assert len(doc.handles) == 1 and doc.handles[0].anchor and doc.handles[0].uid == 1
    assert doc.next_uid == 2 and doc.keys == [] and doc.symmetry is None


def test_an_anchor_saved_before_version_3_loads_at_rest(fork, tmp_path):
    # Before version 3 an anchor held its vertices at rest whatever its transform (pinning a
    # moved handle dropped its move); such a session loads with the identity, so it shows the
    # pose it saved. A version 3 anchor keeps its transform.
    path, V, F = fork
    from irbf_editor.document import mesh_hash

    T = np.eye(4)
    T[2, 3] = 0.25
    item = {"name": "h", "uid": 1, "vertices": [3, 4], "center": V[[3, 4]].mean(0).tolist(),
            "transform": T.tolist(), "anchor": True}
    for version, expected in ((2, np.eye(4)), (3, T)):
        data = {"version": version, "mesh": str(path), "mesh_sha256": mesh_hash(V, F),
                "params": IRBFParams().to_dict(), "handles": [item], "sphere_scales": [],
                "poses": {"p": [item]}}
        f = tmp_path / f"v{version}.json"
        f.write_text(json.dumps(data))
        _, _, _, doc, _ = session.read_session(f)
        assert doc.handles[0].anchor and np.array_equal(doc.handles[0].transform, expected)
        assert np.array_equal(doc.poses["p"][0].transform, expected)


def test_a_fine_width_saved_before_the_gap_rule_keeps_a_fine_function_at_every_centre(fork, tmp_path):
    # Sessions written before fine_gap existed had the fine block at every centre: they load
    # with fine_gap 0, so the pose they saved is the pose they show. New sessions keep theirs.
    path, V, F = fork
    data = session.document_to_dict(full_document(V), path, V, F)
    data["params"] = {k: v for k, v in data["params"].items() if k != "fine_gap"}
    data["params"]["fine_width"] = 0.5
    f = tmp_path / "older.json"
    f.write_text(json.dumps(data))
    assert session.read_session(f)[3].params.fine_gap == 0.0
    data["params"]["fine_gap"] = 0.4
    f.write_text(json.dumps(data))
    assert session.read_session(f)[3].params.fine_gap == 0.4
    del data["params"]["fine_gap"], data["params"]["fine_width"]
    f.write_text(json.dumps(data))
    assert session.read_session(f)[3].params.fine_gap == IRBFParams().fine_gap


@pytest.mark.parametrize("change, message", [
    (lambda d: d["handles"][0].update(vertices=[10 ** 7]), "out of range"),
    (lambda d: d["keys"].append({"time": "soon"}), "key 2"),
    (lambda d: d.update(symmetry=[1, 2]), "symmetry"),
    (lambda d: d.update(params={"nonsense": 1}), "nonsense"),
    (lambda d: d["handles"][1].update(transform=[[1, 2], [3, 4]]), "4x4"),
    (lambda d: d.update(density={"size": 3, "indices": [0], "values": [2.0]}), "density"),
    # every field of a session, of the wrong type (a new user's edited files)
    (lambda d: d.update(params=[1, 2]), "'params' must be an object"),
    (lambda d: d.update(time="abc"), "'time' must be a finite number"),
    (lambda d: d.update(selected_handle=None), "'selected_handle' must be an integer"),
    (lambda d: d.update(next_uid="x"), "'next_uid' must be an integer"),
    (lambda d: d.update(poses=[1]), "'poses' must be an object"),
    (lambda d: d.update(poses={"p": 3}), "pose 'p' must be a list"),
    (lambda d: d.update(sphere_scales=[{"index": "a", "scale": "x"}]), "'index' must be a sphere index"),
    (lambda d: d.update(sphere_scales={"a": 1}), "'sphere_scales' must be a list"),
    (lambda d: d.update(sphere_scales=[{"index": 3, "scale": [-2, 0, 2]}]), "scales must be positive"),
    (lambda d: d.update(mesh=5), "names no mesh"),
    (lambda d: d.update(mesh=None), "names no mesh"),
    (lambda d: d.update(symmetry="abc"), "symmetry"),
    (lambda d: d.update(fps="fast"), "'fps' must be a finite number"),
    (lambda d: d.update(version="3"), 'session version "3" is not one'),
    (lambda d: d["handles"][1].update(mirror=999), "mirror 999 is not another handle"),
    (lambda d: d["handles"][0].update(vertices=[True, False]), "non-integer vertices"),
    (lambda d: d["handles"][0].update(center="middle"), "center"),
    (lambda d: d["handles"][0].update(uid="one"), "'uid' must be an integer"),
])
def test_bad_sessions_say_which_file_and_what(fork, tmp_path, change, message):
    path, V, F = fork
    data = session.document_to_dict(full_document(V), path, V, F)
    change(data)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(data))
    with pytest.raises(IRBFError, match=message) as info:
        session.read_session(f)
    assert "bad.json" in str(info.value) and "\n" not in str(info.value)
    assert "not a readable session" not in str(info.value)  # said once, not wrapped again


def test_a_session_moved_with_its_mesh_opens_from_its_new_folder(fork, tmp_path):
    """A project folder moved or shared: the saved absolute path is gone, the mesh with the same
    content lies beside the session. A missing mesh is named as the session's."""
    path, V, F = fork
    first = tmp_path / "first"
    first.mkdir()
    save_mesh(first / "fork.obj", V, F)
    session.write_session(first / "s.json", full_document(V), first / "fork.obj", V, F)
    moved = tmp_path / "moved"
    first.rename(moved)
    mesh, V2, _, doc, _ = session.read_session(moved / "s.json")
    assert mesh == str(moved / "fork.obj") and np.array_equal(V2, V) and len(doc.handles) == 2
    # another mesh of that name beside it is not taken for the saved one
    save_mesh(moved / "fork.obj", V * 2.0, F)
    with pytest.raises(IRBFError, match="s.json: its mesh .*first/fork.obj: no such file"):
        session.read_session(moved / "s.json")


def test_autosave_path_is_per_mesh_content(fork, tmp_path):
    path, V, F = fork
    a = session.autosave_path(V, F, tmp_path)
    b = session.autosave_path(V * 1.5, F, tmp_path)
    assert a.parent == tmp_path and a != b
    assert session.write_autosave(a, full_document(V), path, V, F) and a.exists()
    assert session.is_session_file(a)
    # an autosave that cannot be written is logged, not raised
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert session.write_autosave(blocker / "sub" / "a.json", full_document(V), path, V, F) is False
