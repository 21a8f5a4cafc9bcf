"""The sequence spec (generator/spec.py): seeding, JSON round trip, rebuilding, and the constraints the
issue asks of every drawn sequence (clearance, camera above the terrain, dolly zoom)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from generator.cameras import HEURISTICS, camera_from_dict
from generator.cameras.dolly_zoom import image_height
from generator.placement import ProceduralMotions, min_pair_distance, place_people
from generator.scenes import Scene
from generator.spec import (
    GeneratorConfig, make_spec, read_spec, realize, sequence_seed, stage_rng, write_spec,
)
from hcm.body import get_body_model
from hcm.errors import FormatError, HCMInputError
from hcm.geometry import camera_centers
from hcm.io.atomic import file_sha256

SMALL = dict(n_frames=24, width=160, height=90, people=(1, 3))


def test_sequence_seed_is_stable_across_runs_and_versions():
    # Fixed values: a change here silently changes every published dataset.
    assert sequence_seed(0, 0) == sequence_seed(0, 0)
    assert len({sequence_seed(s, i) for s in range(3) for i in range(50)}) == 150
    assert 0 <= sequence_seed(7, 3) < 2**63
    assert sequence_seed(0, 0) == 211139045243467678


def test_same_config_and_index_give_the_same_spec_bytes():
    config = GeneratorConfig(seed=3, **SMALL)
    a, b = make_spec(config, 1), make_spec(config, 1)
    assert a.to_json() == b.to_json()
    assert make_spec(config, 2).to_json() != a.to_json()
    assert make_spec(GeneratorConfig(seed=4, **SMALL), 1).to_json() != a.to_json()


def test_spec_round_trips_through_json(tmp_path):
    spec = make_spec(GeneratorConfig(seed=1, **SMALL), 0)
    write_spec(tmp_path / "spec.json", spec)
    back = read_spec(tmp_path / "spec.json")
    assert back.to_json() == spec.to_json()
    assert json.loads(spec.to_json())["schema"] == "hcm-spec/1"


def test_realize_rebuilds_exactly_what_placement_placed():
    config = GeneratorConfig(seed=5, **SMALL)
    spec = make_spec(config, 0)
    attempt = spec.attempts[-1]["attempt"]
    scene = Scene.from_dict(spec.scene)
    rng = stage_rng(spec.seed, attempt, "people")
    n_people = int(rng.integers(config.people[0], config.people[1] + 1))  # as make_spec draws it
    assert n_people == len(spec.people)
    placement = place_people(scene, ProceduralMotions(n_frames=config.n_frames), rng, n_people=n_people,
                             clearance=0.6)
    content = realize(spec)
    for placed, person in zip(placement.people, content.people):
        assert np.array_equal(placed.transl, person.transl)
        assert np.array_equal(placed.global_orient, person.global_orient)
        assert np.array_equal(placed.body_pose, person.body_pose)
    assert content.camera.n_frames == config.n_frames


def test_the_config_body_model_reaches_placement_and_realisation(monkeypatch):
    """No backend is hard-coded in drawing or placement: the config's body model is the one whose joints
    are placed, recorded in the spec, and used again when the spec is realised."""
    import generator.placement
    import generator.spec

    anny = get_body_model("anny")
    asked: list[str] = []

    def recording(name="anny", **kwargs):
        asked.append(name)
        return anny  # stands in for the other model: what matters is which name is asked for

    monkeypatch.setattr(generator.spec, "get_body_model", recording)
    monkeypatch.setattr(generator.placement, "get_body_model", recording)
    spec = make_spec(GeneratorConfig(seed=2, body_model="smpl", **SMALL), 0)
    assert spec.body_model == "smpl" and asked and set(asked) == {"smpl"}
    asked.clear()
    realize(spec)
    assert asked and set(asked) == {"smpl"}
    asked.clear()
    place_people(Scene.from_dict(spec.scene), ProceduralMotions(n_frames=24), np.random.default_rng(0),
                 n_people=1, body_model="smpl")
    assert asked == ["smpl"]
    # The default stays Anny, and a name that is no body model is refused with the option's name.
    assert GeneratorConfig().body_model == "anny"
    assert make_spec(GeneratorConfig(seed=2, **SMALL), 0).body_model == "anny"
    with pytest.raises(HCMInputError, match="body-model"):
        GeneratorConfig(body_model="mano")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_drawn_sequences_keep_clearance_and_cameras_above_the_terrain(seed):
    config = GeneratorConfig(seed=seed, n_frames=30, width=320, height=180, people=(2, 4))
    content = realize(make_spec(config, 0))
    body = get_body_model("anny")
    joints = [body.joints(p.phenotype, p.global_orient, p.body_pose, p.transl) for p in content.people]
    for i in range(len(joints)):
        for j in range(i):
            assert min_pair_distance(joints[i][None, ..., :2], joints[j][..., :2]).min() >= 0.6 - 1e-9
    centres = camera_centers(content.camera.R_cw, content.camera.t_cw)
    ground = content.scene.terrain_height(centres[:, :2])
    assert np.all(centres[:, 2] > ground + 0.25)


def test_dolly_zoom_sequences_change_focal_and_hold_the_image_height():
    config = GeneratorConfig(seed=0, n_frames=60, width=320, height=180, camera="dolly_zoom", people=(1, 2))
    spec = make_spec(config, 0)
    content = realize(spec)
    f = content.camera.K[:, 0, 0]
    assert f.max() / f.min() >= 1.5
    cam = camera_from_dict(spec.camera)
    p = content.people[cam.person]
    joints = get_body_model("anny").joints(p.phenotype, p.global_orient, p.body_pose, p.transl)
    h = image_height(content.camera, joints)
    assert np.all(np.abs(h / np.median(h) - 1.0) <= 0.05)
    # Only the dolly zoom changes K; the other heuristics keep it fixed.
    assert [k for k, cls in HEURISTICS.items() if cls.ZOOMS] == ["dolly_zoom"]


def test_bad_config_and_bad_spec_are_refused(tmp_path):
    with pytest.raises(HCMInputError, match="--people"):
        GeneratorConfig(people=(3, 2))
    with pytest.raises(HCMInputError, match="--camera"):
        GeneratorConfig(camera="drone")
    with pytest.raises(HCMInputError, match="--motions"):
        GeneratorConfig(motions=str(tmp_path / "nowhere"))
    (tmp_path / "folder.json").mkdir()  # reliability table: a folder given as the spec was "no such file"
    with pytest.raises(FormatError, match="folder.json: expected a sequence spec .*, got a folder, not a file"):
        read_spec(tmp_path / "folder.json")
    bad = tmp_path / "spec.json"
    bad.write_text('{"schema": "hcm-spec/0"}')
    with pytest.raises(FormatError, match="schema"):
        read_spec(bad)
    spec = make_spec(GeneratorConfig(seed=0, **SMALL), 0).to_dict()
    del spec["camera"]
    bad.write_text(json.dumps(spec))
    with pytest.raises(FormatError, match="camera"):
        read_spec(bad)


@pytest.mark.parametrize("key, value, message", [
    ("n_frames", "eight", "key 'n_frames': expected an integer >= 1, got 'eight'"),
    ("n_frames", 0, "key 'n_frames': expected an integer >= 1, got 0"),
    ("fps", None, "key 'fps': expected a frame rate > 0, got None"),
    ("width", 8.5, "key 'width': expected an integer >= 1, got 8.5"),
    ("people", {}, "key 'people': expected a list of one or more people, got {}"),
    ("people", [], "key 'people': expected a list of one or more people, got []"),
    ("people", ["walk"], "key 'people.0': expected a person's spec, got TypeError"),
    ("camera_target", 5, "key 'camera_target': expected an integer in [0, 1), got 5"),
])
def test_a_bad_spec_value_is_named_by_its_key_before_a_worker_starts(tmp_path, capsys, key, value, message):
    """Reliability table: ``"n_frames": "eight"`` was "expected a well-formed sequence spec, got ValueError:
    invalid literal for int()", naming no key; ``"people": {}`` passed the reader and failed in the worker
    (exit 1, "joints_world must hold at least one person")."""
    from generator.cli import main as generate_main

    spec = make_spec(GeneratorConfig(seed=0, **{**SMALL, "people": (1, 1)}), 0).to_dict()
    spec[key] = value
    bad = tmp_path / "spec.json"
    bad.write_text(json.dumps(spec))
    with pytest.raises(FormatError) as err:
        read_spec(bad)
    assert str(err.value).startswith(f"{bad}: {message}"), str(err.value)
    assert generate_main(["--from-spec", str(bad), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert capsys.readouterr().err.strip().startswith(f"hcm-generate: {bad}: {message}")
    assert not (tmp_path / "out").exists()


def test_a_rerun_compares_the_recorded_settings_without_opening_their_paths(tmp_path, capsys):
    """index.json's generator.config names the --scenes files of the first run: paths from a file. A
    rerun compares them as recorded; it used to rebuild the config, which checked them on the disk and
    called a scene file moved since a bad --scenes."""
    from generator.cli import main as generate_main
    from hcm.io.dataset import write_index

    out = tmp_path / "ds"
    moved = str(tmp_path / "moved" / "yard.usda")
    write_index(out, sequences=[], generator={"name": "hcm-bench", "version": "0",
                                              "config": {**GeneratorConfig(n_frames=8, width=160, height=90).to_dict(),
                                                         "scenes": [moved]}})
    assert generate_main(["--out", str(out), "--n", "1", "--frames", "8", "--resolution", "160x90", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds a dataset made with other settings (scenes: " in err[0] and moved in err[0], err
    assert sorted(p.name for p in out.iterdir()) == ["index.json"]


@pytest.mark.parametrize("name", ["..", ".", "seq_0001/../..", "/tmp/x", "seq_0001", "seq_00001/", "", 3])
def test_a_spec_name_that_is_not_a_sequence_folder_is_refused_before_anything_is_written(tmp_path, capsys, name):
    from generator.cli import main as generate_main

    spec = make_spec(GeneratorConfig(seed=0, **SMALL), 0).to_dict()
    spec["name"] = name
    bad = tmp_path / "spec.json"
    bad.write_text(json.dumps(spec))
    with pytest.raises(FormatError, match=r"spec.json: key 'name': expected a sequence name: seq_ and five or more"):
        read_spec(bad)
    out = tmp_path / "out"
    assert generate_main(["--from-spec", str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "key 'name': expected a sequence name" in err[0], err
    assert not out.exists()
    spec["name"] = "seq_123456"  # more than five digits is a name (a dataset past 99,999 sequences)
    bad.write_text(json.dumps(spec))
    assert read_spec(bad).name == "seq_123456"


def test_motions_from_a_folder_are_windows_of_test_split_files(tmp_path, monkeypatch):
    from hcm.motion import save_motion
    from hcm.motion.procedural import sample

    folder = tmp_path / "motions"
    folder.mkdir()
    kept = 0
    for seed in range(12):
        m = sample("walk_curved", np.random.default_rng(seed), n_frames=60, fps=30.0)
        save_motion(folder / f"clip_{seed}.npz", m)
        kept += m.split == "test"
    assert kept > 0
    config = GeneratorConfig(seed=0, motions=str(folder), **SMALL)
    spec = make_spec(config, 0)
    for p in spec.people:
        src = p.motion_source
        # The file by its path inside the --motions folder, not its place (docs/user_scenes.md).
        assert src["kind"] == "file" and (folder / src["path"]).is_file() and "/" not in src["path"]
        assert 0 <= src["start"] <= 60 - SMALL["n_frames"]
    content = realize(spec)
    assert content.people[0].transl.shape == (SMALL["n_frames"], 3)
    # Read back from a spec file elsewhere, the files are looked for beside it, then in HCM_ASSET_PATH.
    monkeypatch.delenv("HCM_ASSET_PATH", raising=False)
    write_spec(tmp_path / "elsewhere" / "spec.json", spec)
    with pytest.raises(FormatError, match="motion_source.path.*no such file"):
        realize(read_spec(tmp_path / "elsewhere" / "spec.json"))
    monkeypatch.setenv("HCM_ASSET_PATH", str(folder))
    np.testing.assert_array_equal(realize(read_spec(tmp_path / "elsewhere" / "spec.json")).people[0].transl,
                                  content.people[0].transl)
    # A path that climbs out of the folders is refused, whatever it names.
    d = spec.to_dict()
    d["people"][0]["motion_source"]["path"] = "../" + folder.name + "/" + spec.people[0].motion_source["path"]
    (tmp_path / "elsewhere" / "spec.json").write_text(json.dumps(d))
    with pytest.raises(FormatError, match="people.0.motion_source.path.*which leaves it"):
        realize(read_spec(tmp_path / "elsewhere" / "spec.json"))
    # A motion file edited after the spec was made is refused, naming the file and the expected hash only.
    path = folder / spec.people[0].motion_source["path"]
    path.write_bytes(path.read_bytes() + b"\0")
    with pytest.raises(HCMInputError, match=path.name) as err:
        realize(spec)
    assert spec.people[0].motion_source["sha256"] in str(err.value) and file_sha256(path) not in str(err.value)


def test_random_cameras_cover_every_heuristic_about_equally():
    from generator.spec import camera_order

    config = GeneratorConfig(seed=0, **SMALL)
    firsts = [camera_order(config, i, np.random.default_rng(i))[0] for i in range(14)]
    assert sorted(firsts) == sorted(list(HEURISTICS) * 2)
    order = camera_order(config, 3, np.random.default_rng(0))
    assert sorted(order) == sorted(HEURISTICS)
    assert camera_order(GeneratorConfig(seed=0, camera="orbit", **SMALL), 3, np.random.default_rng(0)) == ["orbit"]
