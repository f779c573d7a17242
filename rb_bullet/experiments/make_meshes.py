"""Write the bundled scenarios' meshes (``scenarios/meshes/*.obj``) from ``rb_bullet.core.terrain``.

    python tools/make_meshes.py            # rewrite them
    python tools/make_meshes.py --check    # exit 1 if a file differs from what this script makes

The meshes are closed and outward-oriented; lengths in sphere radii, z up.
``stairs.obj``: a floor (top z = 0) climbing four steps of rise 2 and run 6
up +x from x = 6 (the top landing at z = 8, x = 30 to 36), 30 wide.
``boulders.obj``: a 50 x 50 field (top z = 0) with 12 rounded boulders
(seed 0), one heightfield solid with nodes every radius.
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..cli import Parser
from ..core import terrain

ROOT = Path(".")  # the checkout: its commands run from its root (an installed package is elsewhere)

MESHES = {
    "stairs.obj": lambda: terrain.stairs(steps=4, rise=2.0, run=6.0, width=30.0, start=6.0, back=20.0),
    "boulders.obj": lambda: terrain.boulders(n=12, half=25.0, seed=0, res=1.0),
}


def main(argv=None) -> int:
    """The command: write the bundled meshes, or with ``--check`` compare them."""
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the files instead of writing them")
    ap.add_argument("--out", type=Path, default=ROOT / "scenarios" / "meshes", help="the folder")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    stale = []
    for name, make in MESHES.items():
        text = terrain.obj_text(*make())
        path = args.out / name
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(name)
            continue
        path.write_text(text)
        print(f"wrote {path} ({text.count(chr(10) + 'f ')} triangles)")
    if stale:
        print(f"out of date: {', '.join(stale)} (run python tools/make_meshes.py)", file=sys.stderr)
        return 1
    return 0

