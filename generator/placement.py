"""Person placement (the paper's appendix, "HCM dataset generation"): people are added one at a time;
each gets a motion from the ``test`` split, and its heading (yaw about +Z) and horizontal offset are
optimised so that its whole trajectory stays in the scene's navigable area and keeps ``clearance``
metres from every earlier person at every frame; the root then follows the terrain.

    placement = place_people(scene, ProceduralMotions(n_frames=90), rng, n_people=4)
    placement.people[i].transl            # (T, 3) world pelvis translation (SMPL semantics)

Transform of a motion by yaw ``θ`` about the vertical line through ``pivot`` (its mean pelvis xy)
followed by a horizontal ``offset`` (all in world coordinates, +Z up):

    R_new      = R_z(θ) @ R_old                                   (global_orient)
    pelvis_new = R_z(θ) @ (pelvis_old - pivot) + pivot + offset,   pelvis = rest_joints[0] + transl
    pelvis_new.z += terrain height under the stance foot          (per frame: see terrain_lift)

so every joint moves rigidly with the pelvis (``body_pose`` is local and unchanged). For Anny the rest
pelvis is the origin and ``transl`` is the pelvis. See ``docs/scenes.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

import numpy as np
from scipy.optimize import minimize

from hcm.body import MID_PHENOTYPE, BodyModel, get_body_model, sample_phenotype
from hcm.conventions import FOOT_JOINTS
from hcm.body.phenotype import check_phenotype
from hcm.errors import HCMInputError
from hcm.geometry import axis_angle_to_matrix, matrix_to_axis_angle
from hcm.motion.core import Motion
from hcm.motion.ground import put_on_ground

#: Walking-type families the default procedural source draws from.
DEFAULT_FAMILIES = ("walk_straight", "walk_curved", "stop_and_go", "wave_while_walking", "walk_backwards",
                    "side_step", "turn_in_place", "stand_sway", "jog")
#: Joints used while optimising (pelvis, head, wrists, ankles, knees, shoulders, elbows, feet);
#: every joint is checked when a candidate is verified.
_OPT_JOINTS = (0, 15, 20, 21, 7, 8, 4, 5, 16, 17, 18, 19, 10, 11)
#: Joints and frame stride of the first, coarse screening of random candidates.
_SCREEN_JOINTS = (0, 15, 20, 21, 7, 8)
_SCREEN_STRIDE = 4
_SAFETY = 0.05  # metres of slack the optimiser aims for beyond the hard limits


def _rz(theta) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


# --------------------------------------------------------------------------------------------- motion sources
class MotionSource(Protocol):
    """``source(rng, rest_joints (24, 3)) -> (motion, description)``: a new ``test``-split motion for a
    body with that skeleton, and a JSON-serialisable description of how it was made."""

    def __call__(self, rng: np.random.Generator, rest_joints: np.ndarray) -> tuple[Motion, dict]: ...


@dataclass
class ProceduralMotions:
    """Procedural clips (``hcm.motion.procedural``) planned on the person's own skeleton: a family and a
    seed are drawn from ``rng`` until the clip's split is ``test`` (at most ``max_draws`` draws)."""

    families: tuple[str, ...] = DEFAULT_FAMILIES
    n_frames: int = 90
    fps: float = 30.0
    max_draws: int = 500

    def __post_init__(self) -> None:
        from hcm.motion.procedural import FAMILIES

        bad = [f for f in self.families if f not in FAMILIES]
        if bad or not self.families:
            raise HCMInputError(f"families: expected a non-empty subset of {FAMILIES}, got {self.families!r}")
        if int(self.n_frames) != self.n_frames or self.n_frames < 2:
            raise HCMInputError(f"n_frames: expected an integer >= 2, got {self.n_frames!r}")

    def __call__(self, rng: np.random.Generator, rest_joints: np.ndarray) -> tuple[Motion, dict]:
        for _ in range(self.max_draws):
            family = str(self.families[int(rng.integers(len(self.families)))])
            seed = int(rng.integers(0, 2**63 - 1))
            desc = {"kind": "procedural", "family": family, "seed": seed, "n_frames": int(self.n_frames),
                    "fps": float(self.fps)}
            motion = self.build(desc, rest_joints)
            if motion.split == "test":
                return motion, desc
        raise HCMInputError(f"ProceduralMotions: no test-split clip in {self.max_draws} draws of {self.families}")

    @staticmethod
    def build(desc: dict, rest_joints: np.ndarray) -> Motion:
        """Rebuild the clip a description names (the same arrays as when it was drawn)."""
        from hcm.motion.procedural import sample

        return sample(desc["family"], np.random.default_rng(desc["seed"]), n_frames=desc["n_frames"],
                      fps=desc["fps"], rest_joints=rest_joints)


@dataclass
class MotionPool:
    """Draws from a fixed list of motions, keeping those of the ``test`` split."""

    motions: Sequence[Motion]

    def __post_init__(self) -> None:
        self._test = [i for i, m in enumerate(self.motions) if m.split == "test"]
        if not self._test:
            raise HCMInputError(f"motions: expected at least one motion of the 'test' split among {len(self.motions)}")

    def __call__(self, rng: np.random.Generator, rest_joints: np.ndarray) -> tuple[Motion, dict]:
        i = self._test[int(rng.integers(len(self._test)))]
        return self.motions[i], {"kind": "pool", "index": int(i), "id": self.motions[i].id}


# --------------------------------------------------------------------------------------------- results
def _arr(d, key, shape) -> np.ndarray:
    a = np.asarray(d[key], dtype=np.float64)
    if a.shape[1:] != shape:
        want = ", ".join(map(str, shape))
        raise HCMInputError(f"placed person: key {key!r}: expected shape (T, {want}), got {a.shape}")
    return a


@dataclass
class PlacedPerson:
    """One placed person.

    Attributes:
        motion_id, motion_source: the motion and how to rebuild it.
        yaw: heading change about +Z, radians; pivot: ``(x, y)`` it turns about (mean pelvis xy of the clip);
        offset: ``(x, y)`` added after the turn.
        phenotype: ``(6,)`` Anny shape.
        fps: frame rate.
        global_orient ``(T, 3)``, body_pose ``(T, 23, 3)``, transl ``(T, 3)``: the placed motion, world frame,
        terrain included.
    """

    motion_id: str
    motion_source: dict
    yaw: float
    pivot: tuple[float, float]
    offset: tuple[float, float]
    phenotype: tuple[float, ...]
    fps: float
    global_orient: np.ndarray
    body_pose: np.ndarray
    transl: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.transl.shape[0])

    def to_dict(self) -> dict:
        return {"motion_id": self.motion_id, "motion_source": dict(self.motion_source), "yaw": float(self.yaw),
                "pivot": [float(v) for v in self.pivot], "offset": [float(v) for v in self.offset],
                "phenotype": [float(v) for v in self.phenotype], "fps": float(self.fps),
                "global_orient": self.global_orient.tolist(), "body_pose": self.body_pose.tolist(),
                "transl": self.transl.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> PlacedPerson:
        return cls(d["motion_id"], dict(d["motion_source"]), float(d["yaw"]), tuple(d["pivot"]), tuple(d["offset"]),
                   tuple(d["phenotype"]), float(d["fps"]), _arr(d, "global_orient", (3,)),
                   _arr(d, "body_pose", (23, 3)), _arr(d, "transl", (3,)))


@dataclass
class Attempt:
    """One try at placing person ``person`` with a motion: ``outcome`` is ``placed`` or ``infeasible``;
    ``min_clearance`` (metres, to earlier people; ``inf`` for the first) and ``outside`` (share of
    joint positions outside the navigable area) describe the best candidate found. In ``to_dict`` an
    infinite ``min_clearance`` is written as ``null``."""

    person: int
    motion_id: str
    motion_source: dict
    outcome: str
    min_clearance: float
    outside: float

    def to_dict(self) -> dict:
        return {"person": int(self.person), "motion_id": self.motion_id, "motion_source": dict(self.motion_source),
                "outcome": self.outcome,
                "min_clearance": None if math.isinf(self.min_clearance) else float(self.min_clearance),
                "outside": float(self.outside)}

    @classmethod
    def from_dict(cls, d: dict) -> Attempt:
        mc = d["min_clearance"]
        return cls(int(d["person"]), d["motion_id"], dict(d["motion_source"]), d["outcome"],
                   math.inf if mc is None else float(mc), float(d["outside"]))


@dataclass
class Placement:
    """All placed people of a sequence and every attempt made (``focus`` and ``group_radius``: see
    :func:`place_people`)."""

    scene_id: str
    clearance: float
    focus: tuple[float, float] = (0.0, 0.0)
    group_radius: float | None = None
    people: list[PlacedPerson] = field(default_factory=list)
    attempts: list[Attempt] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"scene_id": self.scene_id, "clearance": float(self.clearance),
                "focus": [float(v) for v in self.focus],
                "group_radius": None if self.group_radius is None else float(self.group_radius),
                "people": [p.to_dict() for p in self.people], "attempts": [a.to_dict() for a in self.attempts]}

    @classmethod
    def from_dict(cls, d: dict) -> Placement:
        gr = d["group_radius"]
        return cls(d["scene_id"], float(d["clearance"]), tuple(d["focus"]), None if gr is None else float(gr),
                   [PlacedPerson.from_dict(p) for p in d["people"]],
                   [Attempt.from_dict(a) for a in d["attempts"]])


class PlacementError(HCMInputError):
    """No placement found within ``max_tries``; ``attempts`` lists every try."""

    def __init__(self, message: str, attempts: list[Attempt]):
        super().__init__(message)
        self.attempts = attempts


# --------------------------------------------------------------------------------------------- geometry
#: Metres of foot height over which the terrain lift shifts from one foot to the other (see terrain_lift).
FOOT_WEIGHT_SCALE = 0.02


def terrain_lift(feet_xy: np.ndarray, feet_z: np.ndarray, terrain_height: Callable) -> np.ndarray:
    """Per-frame lift ``(T,)`` that puts the stance foot on the terrain.

    ``feet_xy (T, F, 2)`` are the placed foot joints' ground positions and ``feet_z (T, F)`` their heights
    over the flat ground the clip was made on. The lift is the terrain height under the feet, weighted by
    ``exp(-(z - z_lowest) / FOOT_WEIGHT_SCALE)``: the foot bearing the weight (the lowest) decides, and the
    weight passes smoothly to the other foot as it comes down, so the root does not jump.
    """
    T, F = feet_z.shape
    h = np.asarray(terrain_height(feet_xy.reshape(-1, 2)), dtype=np.float64).reshape(T, F)
    w = np.exp(-(feet_z - feet_z.min(axis=1, keepdims=True)) / FOOT_WEIGHT_SCALE)
    return (w * h).sum(axis=1) / w.sum(axis=1)


def transform_motion(motion: Motion, yaw: float, pivot, offset, *, terrain_height: Callable | None = None,
                     rest_pelvis=(0.0, 0.0, 0.0), feet: np.ndarray | None = None,
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(global_orient (T, 3), body_pose (T, 23, 3), transl (T, 3))`` of ``motion`` turned by ``yaw``
    about the vertical through ``pivot (2,)``, moved by ``offset (2,)``, and (if ``terrain_height`` is
    given) lifted per frame by the terrain under the feet: ``feet (T, F, 3)`` are the clip's foot joints
    before the turn (see :func:`terrain_lift`); without them, the terrain under the pelvis.
    ``rest_pelvis (3,)`` is ``rest_joints[0]`` (SMPL semantics: pelvis = rest_pelvis + transl)."""
    R = _rz(float(yaw))
    go = matrix_to_axis_angle(R @ axis_angle_to_matrix(motion.global_orient))
    r0 = np.asarray(rest_pelvis, dtype=np.float64)
    piv = np.array([pivot[0], pivot[1], 0.0])
    off = np.array([offset[0], offset[1], 0.0])
    pelvis = (motion.transl + r0 - piv) @ R.T + piv + off
    if terrain_height is not None:
        if feet is None:
            pelvis[:, 2] += terrain_height(pelvis[:, :2])
        else:
            feet_xy = (feet[..., :2] - piv[:2]) @ R[:2, :2].T + piv[:2] + off[:2]
            pelvis[:, 2] += terrain_lift(feet_xy, feet[..., 2], terrain_height)
    return go, motion.body_pose.copy(), pelvis - r0


def place_motion(motion: Motion, phenotype, yaw: float, pivot, offset, terrain_height: Callable, *,
                 body_model: str | BodyModel = "anny") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The world ``(global_orient, body_pose, transl)`` of a raw clip placed as :func:`place_people` placed
    it: put on the ground for this body (``phenotype (6,)`` of ``body_model``, a name or a ``BodyModel``:
    the one placement used), turned, moved, lifted by the terrain. Used to rebuild a placed person from its
    description (a sequence spec stores no arrays)."""
    body = _body(body_model)
    p = np.asarray(phenotype, dtype=np.float64)
    rest = body.rest_joints(p)
    grounded = put_on_ground(motion, rest, floor_z=float(body.rest_sole_z(p)))
    feet = body.joints(p, grounded.global_orient, grounded.body_pose, grounded.transl)[:, list(FOOT_JOINTS)]
    return transform_motion(grounded, yaw, pivot, offset, terrain_height=terrain_height, rest_pelvis=rest[0],
                            feet=feet)


def _body(body_model: str | BodyModel) -> BodyModel:
    """A body model given by name (``hcm.body.get_body_model``) or as an instance."""
    return get_body_model(body_model) if isinstance(body_model, str) else body_model


def _horizontal(J_xy: np.ndarray, pivot: np.ndarray, theta: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Joints ``(T, K, 2)`` turned by each ``theta (N,)`` about ``pivot`` and centred at ``centre (N, 2)``:
    ``(N, T, K, 2)``."""
    c, s = np.cos(theta), np.sin(theta)
    q = J_xy - pivot
    x = c[:, None, None] * q[None, ..., 0] - s[:, None, None] * q[None, ..., 1]
    y = s[:, None, None] * q[None, ..., 0] + c[:, None, None] * q[None, ..., 1]
    return np.stack([x, y], -1) + centre[:, None, None, :]


def min_pair_distance(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Per-frame least horizontal distance ``(..., T)`` between joints ``A (..., T, K, 2)`` and
    ``B (T, L, 2)`` (frames beyond the shorter clip are ignored: pass equal ``T``)."""
    dx = A[..., :, None, 0] - B[..., None, :, 0]
    dy = A[..., :, None, 1] - B[..., None, :, 1]
    return np.sqrt((dx * dx + dy * dy).min(axis=(-1, -2)))


# --------------------------------------------------------------------------------------------- placement
def _penalty(H: np.ndarray, others: list[np.ndarray], margin, clearance: float) -> np.ndarray:
    """Penalty ``(N,)`` of candidate joint sets ``H (N, T, K, 2)``."""
    N = H.shape[0]
    m = margin(H.reshape(-1, 2)).reshape(H.shape[:-1])
    pen = (np.maximum(_SAFETY - m, 0.0) ** 2).sum(axis=(1, 2))
    for O in others:
        T = min(H.shape[1], O.shape[0])
        d = min_pair_distance(H[:, :T], O[:T])
        pen = pen + (np.maximum(clearance + _SAFETY - d, 0.0) ** 2).sum(axis=1)
    return pen.reshape(N)


def place_people(scene, motions, rng: np.random.Generator, *, n_people: int, phenotypes=None,
                 clearance: float = 0.6, max_tries: int = 10, n_candidates: int = 256, n_refine: int = 4,
                 group_radius: float | None = 8.0, population: str = "adult",
                 body_model: str | BodyModel = "anny") -> Placement:
    """Place ``n_people`` people in ``scene`` one at a time.

    Args:
        scene: a :class:`~generator.scenes.Scene` (or anything with ``terrain_height``, ``is_navigable``,
            ``navigable_margin`` and ``id``).
        motions: a :class:`MotionSource` (e.g. :class:`ProceduralMotions`) or a sequence of ``Motion``
            (drawn from, ``test`` split only).
        rng: the only source of randomness.
        n_people: 1 or more.
        phenotypes: ``(n_people, 6)`` shapes; ``None`` draws them with ``sample_phenotype(rng)``.
        clearance: least horizontal distance, metres, between any joint of a person and any joint of
            each earlier person, at every common frame.
        max_tries: motions tried per person before giving up.
        n_candidates: random (heading, centre) candidates per motion; the best ``n_refine`` are refined
            with Nelder–Mead on the penalty.
        group_radius: every person's trajectory centre (mean pelvis xy) lies within this many metres of
            one focus point (a random navigable cell centre, drawn once), so the group can share a shot;
            ``None``: anywhere in the navigable area.
        body_model: the body whose joints are placed (a ``hcm.body.get_body_model`` name or a
            ``BodyModel``); the sequence spec's ``body_model``, so that realising the spec places the same joints.

    Returns:
        A :class:`Placement`; every pelvis and joint position lies in the navigable area.

    Raises:
        PlacementError (an ``HCMInputError``): a person could not be placed in ``max_tries`` motions;
        its ``attempts`` list every try.
    """
    if not isinstance(rng, np.random.Generator):
        raise HCMInputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    if int(n_people) != n_people or n_people < 1:
        raise HCMInputError(f"n_people: expected an integer >= 1, got {n_people!r}")
    if not (clearance >= 0.0):
        raise HCMInputError(f"clearance: expected metres >= 0, got {clearance!r}")
    if int(max_tries) != max_tries or max_tries < 1:
        raise HCMInputError(f"max_tries: expected an integer >= 1, got {max_tries!r}")
    source = MotionPool(list(motions)) if isinstance(motions, (list, tuple)) else motions
    if not callable(source):
        raise HCMInputError("motions: expected a MotionSource callable or a sequence of Motion")
    if phenotypes is None:
        phen = sample_phenotype(rng, population=population, size=int(n_people))
    else:
        phen = np.asarray(phenotypes, dtype=np.float64)
        if phen.shape != (n_people, len(MID_PHENOTYPE)):
            raise HCMInputError(f"phenotypes: expected shape ({n_people}, {len(MID_PHENOTYPE)}), got {phen.shape}")
        check_phenotype(phen, name="phenotypes")
    body = _body(body_model)
    nav = scene.navigable
    free = nav.centers()[nav.cells]
    if len(free) == 0:
        raise HCMInputError(f"scene {scene.id}: has no navigable area")
    if group_radius is not None and not (group_radius > 0):
        raise HCMInputError(f"group_radius: expected metres > 0 or None, got {group_radius!r}")
    focus = free[int(rng.integers(len(free)))]
    radius = math.inf if group_radius is None else float(group_radius)
    # Candidate centres: cell centres a cell inside the disc, so the jitter keeps them in it.
    near = free[np.hypot(*(free - focus).T) <= radius - nav.cell]
    if len(near) == 0:
        near = focus[None]
    margin = scene.navigable_margin
    result = Placement(scene.id, float(clearance), tuple(float(v) for v in focus),
                       None if group_radius is None else float(group_radius))
    placed_xy: list[np.ndarray] = []  # (T, 24, 2) per placed person
    for k in range(int(n_people)):
        p = phen[k]
        rest = body.rest_joints(p)
        sole = float(body.rest_sole_z(p))
        for _ in range(int(max_tries)):
            raw, desc = source(rng, rest)
            if raw.split != "test":
                raise HCMInputError(f"motions: source returned {raw.id!r} of split {raw.split!r}, expected 'test'")
            motion = put_on_ground(raw, rest, floor_z=sole)
            J = body.joints(p, motion.global_orient, motion.body_pose, motion.transl)  # (T, 24, 3)
            pivot = J[:, 0, :2].mean(axis=0)
            ok, theta, centre, minc, outside = _solve(J[..., :2], pivot, placed_xy, margin, scene.is_navigable,
                                                      near, nav.cell, clearance, rng, n_candidates, n_refine,
                                                      focus, radius)
            result.attempts.append(Attempt(k, raw.id, desc, "placed" if ok else "infeasible", minc, outside))
            if not ok:
                continue
            offset = centre - pivot
            go, bp, tr = transform_motion(motion, theta, pivot, offset, terrain_height=scene.terrain_height,
                                          rest_pelvis=rest[0], feet=J[:, list(FOOT_JOINTS)])  # = place_motion
            result.people.append(PlacedPerson(raw.id, desc, float(theta), tuple(float(v) for v in pivot),
                                              tuple(float(v) for v in offset), tuple(float(v) for v in p),
                                              float(motion.fps), go, bp, tr))
            placed_xy.append(_horizontal(J[..., :2], pivot, np.array([theta]), centre[None])[0])
            break
        else:
            tried = [a for a in result.attempts if a.person == k]
            raise PlacementError(
                f"place_people: person {k} of n_people={n_people} could not be placed in scene {scene.id!r} "
                f"after max_tries={max_tries} motions (best: min clearance "
                f"{max(a.min_clearance for a in tried):.2f} m of {clearance} m, least share outside the "
                f"navigable area {min(a.outside for a in tried):.3f})", result.attempts)
    return result


def _check(Hk: np.ndarray, others: list[np.ndarray], is_nav, clearance: float) -> tuple[bool, float, float]:
    """Exact test of one candidate ``Hk (T, 24, 2)``: all joints navigable, clearance at every frame."""
    outside = float(1.0 - is_nav(Hk.reshape(-1, 2)).mean())
    minc = np.inf
    for O in others:
        T = min(Hk.shape[0], O.shape[0])
        minc = min(minc, float(min_pair_distance(Hk[:T], O[:T]).min()))
    return outside == 0.0 and minc >= clearance, minc, outside


def _solve(J_xy, pivot, others, margin, is_nav, free, cell, clearance, rng, n_candidates, n_refine, focus, radius):
    """Random restarts then Nelder–Mead over (yaw, centre x, centre y); returns the first candidate
    that passes :func:`_check`, else the best one's figures."""
    opt = J_xy[:, list(_OPT_JOINTS)]
    sub = J_xy[::_SCREEN_STRIDE, list(_SCREEN_JOINTS)]
    others_opt = [O[:, list(_OPT_JOINTS)] for O in others]
    others_sub = [O[::_SCREEN_STRIDE, list(_SCREEN_JOINTS)] for O in others]
    theta = rng.uniform(-np.pi, np.pi, n_candidates)
    centre = free[rng.integers(len(free), size=n_candidates)] + rng.uniform(-0.5, 0.5, (n_candidates, 2)) * cell
    pen = _penalty(_horizontal(sub, pivot, theta, centre), others_sub, margin, clearance)
    order = np.argsort(pen, kind="stable")[:n_refine]
    best = (False, 0.0, centre[order[0]], -np.inf, 1.0)
    for i in order:
        x0 = np.array([theta[i], centre[i, 0], centre[i, 1]])

        def f(x):
            H = _horizontal(opt, pivot, np.array([x[0]]), np.array([x[1:]]))
            far = max(math.hypot(x[1] - focus[0], x[2] - focus[1]) - radius, 0.0) if radius < math.inf else 0.0
            return float(_penalty(H, others_opt, margin, clearance)[0]) + 100.0 * far ** 2

        if pen[i] > 0.0:
            res = minimize(f, x0, method="Nelder-Mead",
                           options={"xatol": 1e-3, "fatol": 1e-8, "maxiter": 300,
                                    "initial_simplex": x0 + np.vstack([np.zeros(3), np.diag([0.3, 1.0, 1.0])])})
            x = res.x if res.fun <= pen[i] else x0
        else:
            x = x0
        Hk = _horizontal(J_xy, pivot, np.array([x[0]]), np.array([x[1:]]))[0]
        ok, minc, outside = _check(Hk, others, is_nav, clearance)
        ok = ok and math.hypot(x[1] - focus[0], x[2] - focus[1]) <= radius
        if ok:
            yaw = float(np.arctan2(np.sin(x[0]), np.cos(x[0])))
            return True, yaw, np.asarray(x[1:], dtype=np.float64), minc, outside
        if (outside, -minc) < (best[4], -best[3]):
            best = (False, 0.0, np.asarray(x[1:]), minc, outside)
    return best
