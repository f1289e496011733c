"""Writes tests/data/assembly.step: a small STEP assembly (AP214) of three named parts, each
at its own placement, for the tests of STEP assemblies (parts, names, placements).

Run once with a CAD kernel that is not a dependency of vecillus (build123d, OpenCASCADE):
    python3 -m pip install build123d && python3 tests/data/make_assembly_step.py
The parts, in millimetres:
- "plate": a 40 x 30 x 5 box, its lower corner at the origin;
- "pin": a cylinder of radius 4, 20 high, placed standing on the plate at (10, 15, 5);
- "block": a 10 x 10 x 8 box, placed on the plate with its lower corner at (25, 10, 5).
"""

from pathlib import Path

from build123d import Box, Compound, Cylinder, Location, Align, export_step

plate = Box(40, 30, 5, align=(Align.MIN, Align.MIN, Align.MIN))
plate.label = "plate"
pin = Cylinder(4, 20, align=(Align.CENTER, Align.CENTER, Align.MIN))
pin.label = "pin"
pin.location = Location((10, 15, 5))
block = Box(10, 10, 8, align=(Align.MIN, Align.MIN, Align.MIN))
block.label = "block"
block.location = Location((25, 10, 5))
assembly = Compound(label="assembly", children=[plate, pin, block])
out = Path(__file__).resolve().parent / "assembly.step"
export_step(assembly, str(out))
print(out, out.stat().st_size, "bytes")
