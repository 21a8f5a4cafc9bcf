"""Figures for docs/body.md: the HCM-24 joints on the Anny mesh, and the vertex body-part labels.

    .venv/bin/python -m hcm.body.figures docs/img
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection

from hcm.body import MID_PHENOTYPE, PART_NAMES, get_body_model  # noqa: E402
from hcm.conventions import HCM24_JOINT_NAMES, HCM24_PARENTS  # noqa: E402


def _figure(**kwargs) -> Figure:
    """A figure on an Agg canvas of its own: no pyplot, no global backend switch."""
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _draw_mesh(ax, verts: np.ndarray, faces: np.ndarray, axes: tuple[int, int], depth_axis: int, depth_sign: float,
               face_colors: np.ndarray | None = None) -> None:
    # Painter's algorithm: far triangles first; shade by the normal's facing to show the shape.
    # depth_sign * depth grows towards the camera.
    tri = verts[faces]
    order = np.argsort(depth_sign * tri[:, :, depth_axis].mean(1))  # far (small sign·depth) first
    tri = tri[order]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    shade = 0.35 + 0.6 * np.abs(n[:, depth_axis])
    if face_colors is None:
        colors = np.stack([shade * 0.85, shade * 0.85, shade * 0.9, np.full_like(shade, 1.0)], axis=1)
    else:
        colors = face_colors[order].copy()
        colors[:, :3] *= shade[:, None]
    ax.add_collection(PolyCollection(tri[:, :, list(axes)], facecolors=colors, edgecolors="none"))


def joints_figure(path: Path, phenotype: np.ndarray = MID_PHENOTYPE) -> None:
    """Front (-Y looking at the body) and side (+X) views of the T-pose with the 24 joints."""
    body = get_body_model("anny")
    out = body.forward(phenotype, np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3)))
    v, j, f = out.vertices[0], out.joints[0], body.faces
    fig = _figure(figsize=(14, 8))
    axs = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2.2, 1]})
    # Front view: looking along +Y at the body's front; side view: looking along -X at its left.
    views = [("front (camera at -Y, the body's left on the right)", (0, 2), 1, -1.0),
             ("left side (camera at +X, facing left)", (1, 2), 0, 1.0)]
    for ax, (title, axes, depth_axis, sign) in zip(axs, views):
        _draw_mesh(ax, v, f, axes, depth_axis, sign)
        for c, p in enumerate(HCM24_PARENTS):
            if p >= 0:
                ax.plot(j[[p, c], axes[0]], j[[p, c], axes[1]], "-", color="tab:blue", lw=1.5, zorder=3)
        ax.scatter(j[:, axes[0]], j[:, axes[1]], s=22, color="tab:red", zorder=4)
        if axes == (0, 2):
            for i, name in enumerate(HCM24_JOINT_NAMES):
                dx = 0.012 if j[i, 0] >= 0 else -0.012
                ax.annotate(f"{i}", (j[i, 0], j[i, 2]), xytext=(j[i, 0] + dx, j[i, 2] + 0.012), fontsize=8,
                            color="darkred", zorder=5)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_title(title)
        ax.set_xlabel("x [m]" if axes[0] == 0 else "y [m]")
        ax.set_ylabel("z [m]")
        ax.grid(alpha=0.3)
    legend = "\n".join(f"{i:2d} {n}" for i, n in enumerate(HCM24_JOINT_NAMES))
    fig.text(0.005, 0.5, legend, fontsize=7, family="monospace", va="center")
    fig.suptitle("HCM-24 joints on the Anny body (MID_PHENOTYPE, zero pose = T-pose, facing -Y)")
    fig.tight_layout(rect=(0.07, 0, 1, 0.97))
    fig.savefig(path, dpi=110)


def parts_figure(path: Path, phenotype: np.ndarray = MID_PHENOTYPE) -> None:
    """Front view of the T-pose coloured by vertex body-part label."""
    body = get_body_model("anny")
    out = body.forward(phenotype, np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3)))
    v, f, labels = out.vertices[0], body.faces, body.vertex_labels
    cmap = matplotlib.colormaps["tab20"].resampled(len(PART_NAMES))
    face_label = labels[f[:, 0]]
    colors = cmap(face_label)
    fig = _figure(figsize=(13, 6.5))
    axs = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2.2, 1]})
    for ax, (axes, depth_axis, sign) in zip(axs, [((0, 2), 1, -1.0), ((1, 2), 0, 1.0)]):
        _draw_mesh(ax, v, f, axes, depth_axis, sign, face_colors=colors)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.axis("off")
    handles = [Rectangle((0, 0), 1, 1, color=cmap(i)) for i in range(len(PART_NAMES))]
    fig.legend(handles, PART_NAMES, loc="lower center", ncol=len(PART_NAMES), fontsize=8)
    fig.suptitle("Vertex body-part labels (dominant skinning bone), for clothing materials")
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    fig.savefig(path, dpi=100)


def main() -> None:
    ap = argparse.ArgumentParser(description="Write docs/img/body_joints.png and body_parts.png")
    ap.add_argument("out_dir", type=Path)
    args = ap.parse_args()
    args.out_dir.mkdir(parents=True, exist_ok=True)
    joints_figure(args.out_dir / "body_joints.png")
    parts_figure(args.out_dir / "body_parts.png")


if __name__ == "__main__":
    main()
