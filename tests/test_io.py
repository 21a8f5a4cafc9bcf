"""Readers and writers of the three formats: round trips, validation messages, atomic writes."""

import pickle
from pathlib import Path

import numpy as np
import pytest
from evo.tools import file_interface

from hcm.errors import FormatError, HCMInputError
from hcm.fixtures import make_prediction, make_sequence
from hcm.io import atomic
from hcm.io.dataset import Dataset, read_camera, read_sequence, write_sequence
from hcm.io.observations import ObservedTrack, SequenceObservations, Slam, read_observations, write_observations
from hcm.io.predictions import read_prediction, write_prediction
from hcm.io.tum import read_tum
from hcm.io.validate import load_npz


def test_dataset_round_trip(tiny_dataset):
    root, seqs = tiny_dataset
    ds = Dataset(root)
    assert ds.sequence_names == [s.name for s in seqs]
    back = ds.sequence(seqs[0].name)
    assert back.meta == seqs[0].meta
    assert np.array_equal(back.camera.K, seqs[0].camera.K)
    for a, b in zip(back.people, seqs[0].people):
        for key, value in a.arrays().items():
            assert np.array_equal(value, getattr(b, key)), key
    assert back.people[0].frames.dtype == np.int64 and back.people[0].joint_visible.dtype == bool


def test_same_seed_same_bytes(tmp_path):
    for name in ("a", "b"):
        write_sequence(tmp_path / name, make_sequence(np.random.default_rng(3), "seq_00000"))
    for f in ("meta.json", "camera.npz", "people.npz", "camera_tum.txt"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_tum_round_trip_and_evo_reads_it(tiny_dataset):
    root, seqs = tiny_dataset
    path = root / seqs[0].name / "camera_tum.txt"
    ts, R_cw, t_cw = read_tum(path)
    assert np.allclose(R_cw, seqs[0].camera.R_cw, atol=1e-8) and np.allclose(t_cw, seqs[0].camera.t_cw, atol=1e-7)
    traj = file_interface.read_tum_trajectory_file(str(path))
    assert np.allclose(traj.positions_xyz, seqs[0].camera.centers, atol=1e-8)
    assert np.allclose(ts, np.arange(seqs[0].n_frames) / 30.0, atol=1e-6)


def rewrite(path: Path, **changes):
    data = load_npz(path)
    for k, v in changes.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    atomic.write_npz(path, data)


@pytest.mark.parametrize("key,make_value,message", [
    ("p0_joints_world", lambda n: np.zeros((5, 24, 3)), r"key 'p0_joints_world': expected shape \(Ti=\d+, 24, 3\), got \(5, 24, 3\)"),
    ("p1_bbox", lambda n: np.full((n, 4), np.nan), r"key 'p1_bbox': expected finite values"),
    ("p0_frames", lambda n: np.arange(100, 100 + n), r"key 'p0_frames': expected frame indices inside the ground truth \[0, 30\)"),
    ("p0_joint_visible", lambda n: np.zeros((n, 24)), r"key 'p0_joint_visible': expected dtype bool"),
    ("p1_contacts", None, r"key 'p1_contacts': expected present, got missing"),
])
def test_people_validation_names_file_and_key(tiny_dataset, key, make_value, message):
    root, seqs = tiny_dataset
    path = root / seqs[0].name / "people.npz"
    n = len(seqs[0].people[int(key[1])].frames)
    rewrite(path, **{key: None if make_value is None else make_value(n)})
    with pytest.raises(FormatError, match=message) as info:
        read_sequence(root / seqs[0].name)
    assert str(path) in str(info.value)


def test_camera_validation(tiny_dataset):
    root, seqs = tiny_dataset
    path = root / seqs[0].name / "camera.npz"
    data = load_npz(path)
    bad = data["R_cw"].copy()
    bad[3] *= 1.1
    rewrite(path, R_cw=bad)
    with pytest.raises(FormatError, match="key 'R_cw': expected rotation matrices"):
        read_camera(path)
    rewrite(path, R_cw=data["R_cw"], K=data["K"][:-1])
    with pytest.raises(FormatError, match=r"key 'R_cw': expected shape \(T=29, 3, 3\), got \(30, 3, 3\)"):
        read_camera(path)
    with pytest.raises(FormatError, match=r"camera.npz: key 'K': expected shape \(T=31, 3, 3\)"):
        read_camera(path, n_frames=31)


def test_meta_validation(tiny_dataset):
    root, seqs = tiny_dataset
    meta = root / seqs[0].name / "meta.json"
    meta.write_text('{"seed": 1}')
    with pytest.raises(FormatError, match="meta.json: key 'scene': expected present"):
        read_sequence(root / seqs[0].name)
    meta.write_text("{not json")
    with pytest.raises(FormatError, match="meta.json: expected valid JSON"):
        read_sequence(root / seqs[0].name)


def test_prediction_round_trip_and_validation(tmp_path, rng):
    seq = make_sequence(rng, "seq_00000", n_frames=20)
    pred = make_prediction(seq, rng, with_gt_person=True)
    path = tmp_path / "seq_00000.npz"
    write_prediction(path, pred)
    back = read_prediction(path, n_frames=20, n_people=2)
    assert [t.gt_person for t in back.tracks] == [0, 1] and back.has_camera
    with pytest.raises(FormatError, match=r"key 'R_cw': expected shape \(T=10, 3, 3\), got \(20, 3, 3\)"):
        read_prediction(path, n_frames=10)
    rewrite(path, t_cw=None)
    with pytest.raises(FormatError, match="key 't_cw': expected present together with its pair"):
        read_prediction(path)
    rewrite(path, R_cw=None)
    with pytest.raises(FormatError, match=r"t10_frames': expected frame indices inside the ground truth \[0, 10\)"):
        read_prediction(path, n_frames=10)
    with pytest.raises(FormatError, match=r"t11_gt_person': expected a person index in \[0, 1\)"):
        read_prediction(path, n_people=1)
    rewrite(path, t10_joints_world=np.zeros((3, 24, 3)))
    with pytest.raises(FormatError, match=r"t10_joints_world': expected shape \(Tk=\d+, 24, 3\), got \(3, 24, 3\)"):
        read_prediction(path)
    rewrite(path, t10_joints_world=None)
    with pytest.raises(FormatError, match="t10_joints_world': expected present"):
        read_prediction(path)


def test_observations_round_trip_and_validation(tmp_path, rng):
    T = 12
    track = ObservedTrack(3, np.arange(2, 10), np.tile([1.0, 2, 30, 60], (8, 1)), rng.random((8, 24, 3)),
                          rng.standard_normal((8, 3)), rng.standard_normal((8, 23, 3)), rng.standard_normal((8, 3)),
                          rng.random((8, 6)))
    slam = Slam(R_wc=np.tile(np.eye(3), (T, 1, 1)), t_wc=rng.standard_normal((T, 3)),
                points=rng.standard_normal((5, 3)), point_obs=np.array([[0, 4, 10.5, 20.0], [11, 0, 1.0, 2.0]]),
                registered=np.ones(T, bool))
    write_observations(tmp_path / "seq_00000", SequenceObservations("seq_00000", [track], slam, {"slam": "simulated"}))
    back = read_observations(tmp_path / "seq_00000", n_frames=T)
    assert back.meta == {"slam": "simulated"} and np.array_equal(back.tracks[0].keypoints_2d, track.keypoints_2d)
    with pytest.raises(FormatError, match=r"slam.npz: key 'R_wc': expected shape \(T=20, 3, 3\), got \(12, 3, 3\)"):
        read_observations(tmp_path / "seq_00000", n_frames=20)
    with pytest.raises(FormatError, match=r"t3_frames': expected frame indices inside the ground truth \[0, 5\)"):
        read_observations(tmp_path / "seq_00000", n_frames=5)


def _observations_with_intrinsics(tmp_path, rng, T=12) -> tuple[Path, SequenceObservations]:
    track = ObservedTrack(3, np.arange(2, 10), np.tile([1.0, 2, 30, 60], (8, 1)), rng.random((8, 24, 3)),
                          rng.standard_normal((8, 3)), rng.standard_normal((8, 23, 3)), rng.standard_normal((8, 3)),
                          rng.random((8, 6)))
    slam = Slam(R_wc=np.tile(np.eye(3), (T, 1, 1)), t_wc=rng.standard_normal((T, 3)),
                points=rng.standard_normal((5, 3)), point_obs=np.array([[0, 4, 10.5, 20.0]]))
    K = np.tile(np.array([[500.0, 0, 160], [0, 500, 90], [0, 0, 1]]), (T, 1, 1))
    K[:, 0, 0] += np.arange(T)  # a zoom: per-frame intrinsics
    obs = SequenceObservations("seq_00000", [track], slam, {"body_model": "anny"}, K=K, image_size=(320, 180))
    write_observations(tmp_path / "seq_00000", obs)
    return tmp_path / "seq_00000", obs


def test_observations_intrinsics_round_trip(tmp_path, rng):
    seq_dir, obs = _observations_with_intrinsics(tmp_path, rng)
    back = read_observations(seq_dir)  # T from intrinsics.npz
    assert back.n_frames == 12 and np.array_equal(back.K, obs.K) and back.K.dtype == np.float64
    assert back.image_size == (320, 180) and back.meta == {"body_model": "anny"}
    data = load_npz(seq_dir / "intrinsics.npz")
    assert data["image_size"].dtype == np.int64 and data["image_size"].tolist() == [320, 180]
    assert read_observations(seq_dir, n_frames=12).n_frames == 12
    # The intrinsics fix T: they must agree with the dataset's length when one is given.
    with pytest.raises(FormatError, match=r"intrinsics.npz: key 'K': expected shape \(T=20, 3, 3\), got \(12, 3, 3\)"):
        read_observations(seq_dir, n_frames=20)
    # Observations without intrinsics: K None, n_frames None; a rewrite without K removes the old file.
    write_observations(seq_dir, SequenceObservations("seq_00000", obs.tracks, obs.slam, obs.meta))
    assert not (seq_dir / "intrinsics.npz").exists()
    bare = read_observations(seq_dir)
    assert bare.K is None and bare.image_size is None and bare.n_frames is None


@pytest.mark.parametrize("key, value, message", [
    ("K", lambda K: K[:, :2], r"intrinsics.npz: key 'K': expected shape \(T=12, 3, 3\), got \(12, 2, 3\)"),
    ("K", lambda K: np.where(np.arange(12)[:, None, None] == 4, np.nan, K),
     r"intrinsics.npz: key 'K': expected finite values, got 9 NaN/inf entries"),
    ("K", lambda K: -K, r"intrinsics.npz: key 'K': expected pinhole intrinsics"),
    ("image_size", lambda s: np.array([320.0, 180.0]), r"intrinsics.npz: key 'image_size': expected dtype integer"),
    ("image_size", lambda s: np.array([320, 0]), r"intrinsics.npz: key 'image_size': expected \(width, height\) > 0"),
])
def test_observations_intrinsics_validation(tmp_path, rng, key, value, message):
    seq_dir, _ = _observations_with_intrinsics(tmp_path, rng)
    data = dict(load_npz(seq_dir / "intrinsics.npz"))
    data[key] = value(data[key])
    atomic.write_npz(seq_dir / "intrinsics.npz", data)
    with pytest.raises(FormatError, match=message):
        read_observations(seq_dir)


def test_observations_intrinsics_bound_slam_and_tracks(tmp_path, rng):
    seq_dir, obs = _observations_with_intrinsics(tmp_path, rng)
    data = dict(load_npz(seq_dir / "intrinsics.npz"))
    atomic.write_npz(seq_dir / "intrinsics.npz", {**data, "K": data["K"][:9]})  # 9 frames: the track reaches 9
    with pytest.raises(FormatError, match=r"t3_frames': expected frame indices inside the ground truth \[0, 9\)"):
        read_observations(seq_dir)
    atomic.write_npz(seq_dir / "intrinsics.npz", {**data, "K": data["K"][:11]})
    with pytest.raises(FormatError, match=r"slam.npz: key 'R_wc': expected shape \(T=11, 3, 3\), got \(12, 3, 3\)"):
        read_observations(seq_dir)
    (seq_dir / "intrinsics.npz").unlink()
    with pytest.raises(FormatError, match=r"intrinsics.npz: expected an existing .npz file"):
        from hcm.io.observations import read_intrinsics
        read_intrinsics(seq_dir / "intrinsics.npz")


def test_errors_survive_pickling():
    """Errors cross process boundaries (hcm-baseline --workers): they must come back as they were raised."""
    from evaluation.evaluate import EvaluationInputError

    e = FormatError("OBS/seq_00000/intrinsics.npz", "K", "finite values", "3 NaN/inf entries")
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is FormatError and str(back) == str(e)
    assert (back.file, back.key, back.expected, back.got) == (e.file, e.key, e.expected, e.got)
    e2 = FormatError("x.npz", None, "an existing .npz file")
    assert str(pickle.loads(pickle.dumps(e2))) == "x.npz: expected an existing .npz file"
    h = pickle.loads(pickle.dumps(HCMInputError("--workers: expected at least 1, got 0")))
    assert type(h) is HCMInputError and str(h) == "--workers: expected at least 1, got 0"
    ev = pickle.loads(pickle.dumps(EvaluationInputError(["a: one", "b: two"])))
    assert ev.problems == ["a: one", "b: two"] and str(ev) == "a: one\nb: two"


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    path = tmp_path / "x.json"
    atomic.write_json(path, {"a": 1})
    with pytest.raises(RuntimeError):
        with atomic.atomic_open(path, "w") as f:
            f.write('{"half": ')
            raise RuntimeError("interrupted")
    assert path.read_text() == '{\n  "a": 1\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]  # no temporary left behind
    with pytest.raises(TypeError, match="dtype object"):
        atomic.write_npz(tmp_path / "o.npz", {"bad": np.array([{}], dtype=object)})


def test_unreadable_npz(tmp_path):
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(FormatError, match="broken.npz: expected a readable pickle-free .npz file"):
        load_npz(tmp_path / "broken.npz")
    with pytest.raises(FormatError, match="expected an existing .npz file, got no such file"):
        load_npz(tmp_path / "missing.npz")


@pytest.mark.parametrize("umask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_writes_honour_the_umask(tmp_path, umask, expected):
    import os
    import stat

    from hcm.io.atomic import write_json, write_npz

    before = os.umask(umask)
    try:
        write_json(tmp_path / "a.json", {"x": 1})
        write_npz(tmp_path / "b.npz", {"x": np.zeros(2)})
    finally:
        os.umask(before)
    for name in ("a.json", "b.npz"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == expected, name


@pytest.mark.parametrize("name", ["..", "seq_00000/../..", "/etc", "seq_1", "x"])
def test_an_index_whose_sequence_name_is_not_a_folder_name_is_refused(tmp_path, name):
    from hcm.io.dataset import write_index

    write_index(tmp_path, sequences=[{"name": "seq_00000"}, {"name": name}],
                generator={"name": "test", "version": "0", "config": {}})
    with pytest.raises(FormatError, match=r"index.json: key 'sequences': expected a sequence name: seq_ and five"):
        Dataset(tmp_path)
    write_index(tmp_path, sequences=[{"name": "seq_00000"}, {"name": "seq_00001"}],
                generator={"name": "test", "version": "0", "config": {}})
    assert Dataset(tmp_path).sequence_names == ["seq_00000", "seq_00001"]


def test_a_text_file_named_npz_and_a_file_named_as_a_folder_are_told_as_such(tmp_path):
    text = tmp_path / "x.npz"
    text.write_text("not an archive\n")
    with pytest.raises(FormatError, match=r"x.npz: expected a readable pickle-free .npz file, got a file that is "
                                          r"not a zip archive \(an .npz is one\)"):
        load_npz(text)
    with pytest.raises(FormatError, match=r"x.npz: expected a dataset folder with index.json, got a file, not a folder"):
        Dataset(text)
    with pytest.raises(FormatError, match=r"nope: expected a dataset folder with index.json, got no such folder"):
        Dataset(tmp_path / "nope")


@pytest.mark.parametrize("relative, why", [
    ("/etc/passwd", "the absolute path"), ("../x.usd", "which leaves it"), ("a/../../x.usd", "which leaves it"),
    (".", "the folder itself"), ("a/..", "the folder itself"), ("", "''"), ("a\0b", "'a"), (None, "None"),
    (3, "3"),
])
def test_resolve_inside_refuses_what_leaves_the_folder(tmp_path, relative, why):
    from hcm.io.validate import resolve_inside

    with pytest.raises(FormatError) as err:
        resolve_inside(tmp_path, relative, file="spec.json", key="scene.path")
    msg = str(err.value)
    assert msg.startswith(f"spec.json: key 'scene.path': expected a relative path inside {tmp_path}, got "), msg
    assert why in msg.split(", got ", 1)[1] and "\n" not in msg


def test_resolve_inside_joins_names_that_stay_inside(tmp_path):
    from hcm.io.validate import resolve_inside

    assert resolve_inside(tmp_path, "city.usd", file="f", key="k") == tmp_path / "city.usd"
    assert resolve_inside(tmp_path, "./cmu/../cmu/01_01.npz", file="f", key="k") == tmp_path / "cmu" / "01_01.npz"


def test_openexr_prints_nothing_of_its_own_on_a_damaged_file(tmp_path, capfd):
    """Issue 16: OpenEXR's own lines reached the terminal (its C core on fd 2, its binding on stdout).
    A damaged depth file gives the project's one-line FormatError, the library's reason in it, and
    nothing on stdout or stderr; a good file reads back with nothing printed either."""
    from hcm.io.frames import read_depth_exr, write_depth_exr

    depth = np.random.default_rng(0).uniform(1, 9, (200, 300)).astype(np.float32)
    write_depth_exr(tmp_path / "d.exr", depth)
    data = (tmp_path / "d.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[:30000])
    with pytest.raises(FormatError) as err:
        read_depth_exr(tmp_path / "cut.exr")
    msg = str(err.value)
    assert msg.startswith(f"{tmp_path / 'cut.exr'}: expected a readable OpenEXR file, got ") and "\n" not in msg
    assert "(OpenEXR: (EXR_ERR_BAD_CHUNK_LEADER)" in msg  # the library's own reason, in the one line
    np.testing.assert_array_equal(read_depth_exr(tmp_path / "d.exr"), depth)
    # The generator's reader of Blender's passes too (generator/render/depth.py).
    from generator.render.depth import read_exr_depth

    with pytest.raises(FormatError, match=r"cut.exr: expected a readable OpenEXR file, .*\(OpenEXR: "):
        read_exr_depth(tmp_path / "cut.exr")
    assert capfd.readouterr() == ("", "")


def test_an_object_array_is_named_by_its_key_and_not_unpickled(tmp_path):
    """Reliability table: numpy refuses the whole archive; the one line names the key that holds the pickle."""
    path = tmp_path / "p.npz"
    np.savez(path, track_ids=np.arange(2), t0_bbox=np.array([{"x": 1}], dtype=object))
    with pytest.raises(FormatError, match=r"p.npz: key 't0_bbox': expected a plain array .*, got an object array"):
        load_npz(path)


def test_a_file_that_cannot_be_opened_is_told_with_the_reason(tmp_path, monkeypatch):
    """Reliability table: an unreadable index.json was a PermissionError traceback, an unreadable .npz was
    called "not a zip archive". (Root reads every file, so the refusal of open() is simulated.)"""
    from hcm.io import validate

    np.savez(tmp_path / "a.npz", x=np.zeros(2))
    (tmp_path / "a.json").write_text("{}")

    def refuse(path, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(validate, "open", refuse, raising=False)
    with pytest.raises(FormatError, match=r"a.npz: expected a readable pickle-free .npz file, got PermissionError: "
                                          r"Permission denied$"):
        load_npz(tmp_path / "a.npz")
    with pytest.raises(FormatError, match=r"a.json: expected a readable JSON file, got PermissionError: Permission denied$"):
        validate.load_json(tmp_path / "a.json")


def test_out_paths_under_a_file_or_onto_a_folder_are_refused_before_any_work(tmp_path):
    """Reliability table: ``--out FILE/ds`` of hcm-generate, hcm-perceive and hcm-baseline were tracebacks
    (NotADirectoryError) after the run had started; an output file onto a folder likewise."""
    from hcm.io.validate import check_out_file, check_out_folder

    (tmp_path / "taken").write_text("keep me")
    with pytest.raises(FormatError, match=r"taken/ds/deeper: expected a folder for the dataset \(--out\), got a path under "
                                          r"the file .*taken$"):
        check_out_folder(tmp_path / "taken" / "ds" / "deeper", "the dataset")
    with pytest.raises(FormatError, match=r"expected a file for the report \(--json\), got an existing folder$"):
        check_out_file(tmp_path, "the report", flag="--json")
    with pytest.raises(FormatError, match=r"got a path under the file .*taken$"):
        check_out_file(tmp_path / "taken" / "r.json", "the report")
    assert check_out_folder(tmp_path / "new" / "ds", "the dataset") == tmp_path / "new" / "ds"
    assert check_out_file(tmp_path / "new" / "r.json", "the report") == tmp_path / "new" / "r.json"
    assert (tmp_path / "taken").read_text() == "keep me"


def test_atomic_write_to_a_place_that_takes_no_file_is_one_input_error(tmp_path):
    """Reliability table: a folder, or a file where a folder should be, was an OSError traceback."""
    (tmp_path / "taken").write_text("keep me")
    with pytest.raises(HCMInputError, match=r"expected a file to write, got an existing folder$"):
        atomic.write_json(tmp_path, {"a": 1})
    with pytest.raises(HCMInputError, match=r"taken/x.json: expected a place to write a file, got "
                                            r"(FileExistsError|NotADirectoryError)"):
        atomic.write_json(tmp_path / "taken" / "x.json", {"a": 1})
    assert (tmp_path / "taken").read_text() == "keep me"


def test_a_folder_where_a_file_was_expected_is_told_as_a_folder(tmp_path):
    """Reliability table (issue 16, finding 8, the other way round): a folder given for a file was "no such file"."""
    from hcm.io.frames import read_depth_exr
    from hcm.io.validate import load_json

    for name, read in (("x.npz", load_npz), ("x.json", load_json), ("x.exr", read_depth_exr)):
        (tmp_path / name).mkdir()
        with pytest.raises(FormatError, match=rf"{name}: expected .*, got a folder, not a file$"):
            read(tmp_path / name)


def test_seed_problem_is_one_range_and_one_message_for_every_command():
    import numpy as np

    from hcm.errors import seed_problem

    for ok in (0, 7, 2**64 - 1, np.int64(3), np.uint64(2**63)):
        assert seed_problem(ok) is None
    assert seed_problem(-1) == "--seed: expected an integer in [0, 2**64), got -1"
    assert seed_problem(2**64) == f"--seed: expected an integer in [0, 2**64), got {2**64}"
    assert seed_problem(np.int64(-2)) == "--seed: expected an integer in [0, 2**64), got -2"
    assert seed_problem(1.5) == "--seed: expected an integer in [0, 2**64), got 1.5"
    assert seed_problem(True) is not None and seed_problem("3") is not None
    assert seed_problem(-1, flag="TrainConfig.seed").startswith("TrainConfig.seed: ")
