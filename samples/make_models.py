"""Regenerate the bundled sample models (deterministic: same code, same bytes).

    python samples/make_models.py

demo.ply: a flanged bushing, a surface of revolution with a bore, chamfers and a fillet,
so the demo figure shows silhouettes, creases, smooth shading and self-occlusion.
"""

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "vecillus" / "data"


def bushing(sections=96):
    # (radius, height) profile, counter-clockwise, closed: bore 6, shaft 10, flange 18.
    fillet = [(10 + 2 - 2 * np.cos(a), 4 + 2 - 2 * np.sin(a)) for a in np.linspace(np.pi / 2, 0, 7)[1:-1]]
    profile = [(6, 0), (17, 0), (18, 1), (18, 3), (17, 4), (12, 4), *fillet,
               (10, 6), (10, 19), (9, 20), (7, 20), (6, 19)]
    profile = np.array(profile + [profile[0]], dtype=float)
    mesh = trimesh.creation.revolve(profile, sections=sections)
    return mesh


def main():
    DATA.mkdir(parents=True, exist_ok=True)
    m = bushing()
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    (DATA / "demo.ply").write_bytes(trimesh.exchange.ply.export_ply(m, encoding="binary"))
    print(f"demo.ply: {len(m.faces)} faces")


if __name__ == "__main__":
    main()
