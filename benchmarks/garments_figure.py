"""The same people painted only and with ``--garments``, side by side (docs/img/garments.png).

    python benchmarks/garments_figure.py [--out docs/img/garments.png] [--seed 0] [--frame 4]

Generates sequence 0 of ``hcm-generate --seed SEED --frames 8 --resolution 640x360 --quality preview
--people 1-3`` twice (with and without ``--garments``, in a temporary folder; about a minute each on 2
cores) and crops every person wearing a modelled garment at ``--frame``, from its mask, painted-only on
the left and with the mesh on the right.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def _generate(out: Path, seed: int, *extra: str) -> None:
    cmd = [sys.executable, "-m", "generator.cli", "--out", str(out), "--n", "1", "--seed", str(seed), "--frames", "8",
           "--resolution", "640x360", "--quality", "preview", "--people", "1-3", "--no-usd", "--quiet", *extra]
    subprocess.run(cmd, check=True)


def main() -> None:
    from PIL import Image

    from hcm.io.frames import frame_path, read_mask_png

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/img/garments.png"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frame", type=int, default=4)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        painted, worn = Path(tmp) / "painted", Path(tmp) / "garments"
        _generate(painted, args.seed)
        _generate(worn, args.seed, "--garments")
        seq = "seq_00000"
        meta = json.loads((worn / seq / "meta.json").read_text())
        tiles = []
        for i, person in enumerate(meta["people"]):
            if not person["look"].get("garment"):
                continue
            boxes = []
            for d in (painted, worn):
                ys, xs = np.nonzero(read_mask_png(frame_path(d / seq, "masks", args.frame)) == i + 1)
                if len(xs):
                    boxes.append((xs.min(), ys.min(), xs.max(), ys.max()))
            if len(boxes) < 2:
                continue  # not in the picture at that frame
            x0, y0 = (min(b[k] for b in boxes) - 8 for k in (0, 1))
            x1, y1 = (max(b[k] for b in boxes) + 8 for k in (2, 3))
            crops = [Image.open(frame_path(d / seq, "rgb", args.frame)).convert("RGB").crop((x0, y0, x1, y1))
                     for d in (painted, worn)]
            scale = max(1, round(300 / crops[0].height))
            tiles.append([c.resize((c.width * scale, c.height * scale), Image.NEAREST) for c in crops])
            print(f"person {i}: {person['look']['lower_kind']}, box {x0}-{x1} x {y0}-{y1} px")
    if not tiles:
        sys.exit(f"garments_figure: no person with a modelled garment is in frame {args.frame} of seed {args.seed}")
    width = sum(a.width + b.width + 24 for a, b in tiles)
    height = max(a.height for a, _ in tiles)
    sheet = Image.new("RGB", (width, height), (255, 255, 255))
    x = 0
    for a, b in tiles:
        sheet.paste(a, (x, 0))
        sheet.paste(b, (x + a.width + 4, 0))
        x += a.width + b.width + 24
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp_out = args.out.with_suffix(".tmp.png")
    sheet.save(tmp_out)
    tmp_out.replace(args.out)
    print(f"wrote {args.out} ({sheet.width}x{sheet.height}): painted only | --garments, per person")


if __name__ == "__main__":
    main()
