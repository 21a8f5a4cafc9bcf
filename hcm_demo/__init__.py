"""``make demo``: the whole pipeline, generate → perceive → direct baseline → evaluate → leaderboard.

It sits above the four packages because it drives all of them (docs/architecture.md); ``evaluation``
itself imports only ``hcm``. ``python -m hcm_demo --out demo_out`` runs it.
"""

from hcm_demo.demo import main, run

__all__ = ["main", "run"]
