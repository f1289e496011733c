"""Regenerate the meshes of the worked assembly example (deterministic: same code, same bytes).

    python samples/assembly/make_parts.py

Each part is modelled in its own coordinates (Z up, millimetres) and placed by scene.yaml:

- plate.stl   base plate, a box 100 x 60 x 8 with its top face at z = 8
- bushing.ply flanged bushing (surface of revolution): bore 6, body 10, flange 16, 22 tall
- shaft.ply   shaft, a cylinder of radius 5.9 along +Z from z = 0 to 72, chamfered ends (metal)
- pulley.ply  V-groove pulley (surface of revolution) with a hub, bore 6, outer radius 26
- bolt.stl    hex-head bolt: washer and hexagonal head (across corners 13) above z = 0,
              a round shank below
"""

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent


def revolve(profile, sections=72):
    """A closed surface of revolution about Z from a closed (radius, height) profile."""
    p = np.array(list(profile) + [profile[0]], dtype=float)
    return trimesh.creation.revolve(p, sections=sections)


def plate():
    m = trimesh.creation.box(extents=[100, 60, 8])
    m.apply_translation([0, 0, 4])
    return m


def bushing():
    fillet = [(10 + 2 - 2 * np.cos(a), 6 + 2 - 2 * np.sin(a)) for a in np.linspace(np.pi / 2, 0, 6)[1:-1]]
    return revolve([(6, 0), (15, 0), (16, 1), (16, 5), (15, 6), (12, 6), *fillet, (10, 8),
                    (10, 21), (9, 22), (7, 22), (6, 21)])


def shaft():
    return revolve([(0, 0), (4.9, 0), (5.9, 1), (5.9, 71), (4.9, 72), (0, 72)], sections=48)


def pulley():
    # hub 10..26 high at radius 9.5, web, rim with a 40-degree V groove
    return revolve([(6, 0), (9.5, 0), (9.5, 4), (20, 4), (20, 2), (26, 2), (26, 4), (21.5, 9),
                    (26, 14), (26, 16), (20, 16), (20, 12), (9.5, 12), (9.5, 18), (6, 18)], sections=96)


def bolt():
    # its own z = 0 is the seat: the washer sits on the surface, the shank goes below it
    head = trimesh.creation.cylinder(radius=6.5, height=5, sections=6)
    head.apply_translation([0, 0, 0.8 + 2.5])
    washer = revolve([(0, 0), (8, 0), (8, 0.8), (0, 0.8)], sections=48)
    shank = trimesh.creation.cylinder(radius=3.5, height=12, sections=24)
    shank.apply_translation([0, 0, -6])
    return trimesh.util.concatenate([head, washer, shank])


def main():
    parts = {"plate.stl": plate(), "bushing.ply": bushing(), "shaft.ply": shaft(),
             "pulley.ply": pulley(), "bolt.stl": bolt()}
    for name, m in parts.items():
        assert m.is_watertight and m.is_winding_consistent, name
        if name.endswith(".stl"):
            data = trimesh.exchange.stl.export_stl(m)
        else:
            data = trimesh.exchange.ply.export_ply(m, encoding="binary")
        (HERE / name).write_bytes(data)
        print(f"{name}: {len(m.faces)} faces, {len(data)} bytes")


if __name__ == "__main__":
    main()
