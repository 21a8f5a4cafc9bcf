"""``benchmarks/realism.py`` (docs/rendering.md, "A real-detector probe"): its box conversion and its
matching rule, by hand."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "realism.py"


@pytest.fixture(scope="module")
def realism():
    spec = importlib.util.spec_from_file_location("realism", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["realism"] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("realism", None)


def test_a_hog_window_becomes_the_box_of_the_person_inside_it(realism):
    # the 64x128 window holds a 40x96 person at its centre
    assert np.allclose(realism.person_boxes([[0, 0, 64, 128]]), [[12, 16, 52, 112]])
    assert np.allclose(realism.person_boxes([[100, 50, 128, 256]]), [[124, 82, 204, 274]])
    assert realism.person_boxes(np.zeros((0, 4))).shape == (0, 4)


def test_matching_is_one_to_one_and_ignores_people_too_small_to_count(realism):
    a, b = [0, 0, 10, 20], [100, 0, 110, 20]
    small = [200, 0, 205, 10]
    # one detection on a, one on nothing: 1 right, 1 wrong, b missed
    assert realism.match_frame(np.array([a, [50, 50, 60, 70]]), np.array([a, b]), np.zeros((0, 4))) == (1, 1, 1)
    # two detections on one person: one matches, the other is a false positive
    assert realism.match_frame(np.array([a, a]), np.array([a]), np.zeros((0, 4))) == (1, 1, 0)
    # a detection on a person too small to count is neither right nor wrong
    assert realism.match_frame(np.array([small]), np.array([a]), np.array([small])) == (0, 0, 1)
    # IoU exactly 0.5 matches (x 0-10 against 0-20 at the same height: 10/20)
    assert realism.match_frame(np.array([[0, 0, 20, 20]]), np.array([[0, 0, 10, 20]]), np.zeros((0, 4))) == (1, 0, 0)
    assert realism.match_frame(np.array([[0, 0, 21, 20]]), np.array([[0, 0, 10, 20]]), np.zeros((0, 4))) == (0, 1, 1)
    assert realism.match_frame(np.zeros((0, 4)), np.zeros((0, 4)), np.zeros((0, 4))) == (0, 0, 0)


def test_the_detector_ships_with_opencv(realism):
    hog = realism.hog_detector()  # no download: the INRIA model is inside opencv-python-headless
    found, _ = hog.detectMultiScale(np.zeros((160, 96, 3), np.uint8))
    assert len(found) == 0  # an empty frame has nobody


def test_people_luma_column_says_the_band(realism):
    assert realism._luma([np.array([0.1, 0.5]), np.array([0.6])]) == "0.500"
    assert realism._luma([np.array([0.05, 0.1, 0.2])]) == "0.100 (out of band)"
    assert realism._luma([]) == "—"


def test_people_found_and_motion_kinds(realism):
    a, b = [0, 0, 10, 20], [100, 0, 110, 20]
    found, fp = realism.match_people(np.array([b, [50, 50, 60, 70]]), np.array([a, b]), np.zeros((0, 4)))
    assert found.tolist() == [False, True] and fp == 1
    assert realism.match_frame(np.array([b, [50, 50, 60, 70]]), np.array([a, b]), np.zeros((0, 4))) == (1, 1, 1)
    assert realism.motion_kind("builtin/walk_curved/6392fc13e74d-skel408b32fb") == "walk"
    assert realism.motion_kind("builtin/jog/ab12") == "run"
    assert realism.motion_kind("builtin/turn_in_place/ab12") == "in place"
    assert realism.motion_kind("cmu/02_01") == "other"


def test_a_person_cut_by_the_image_edge_does_not_count(realism):
    assert realism.in_picture(np.array([10, 5, 100, 300]), 640, 360)
    assert not realism.in_picture(np.array([10, 5, 100, 359.5]), 640, 360)  # feet below the picture
    assert not realism.in_picture(np.array([-0.5, 5, 100, 300]), 640, 360)
