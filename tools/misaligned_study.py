"""Bridges with a misaligned far ledge, both robots: run the grid, pack archives, draw the figure.

    python tools/misaligned_study.py run --robot fireant3d --seeds 20 --out runs/misaligned-fireant3d.jsonl.gz
    python tools/misaligned_study.py pack docs/records/robots-misaligned.jsonl.gz runs/misaligned-*.jsonl.gz
    python tools/misaligned_study.py figure docs/records/robots-misaligned.jsonl.gz docs/figures/robots_misaligned.png

See ``rb_bullet.experiments.misaligned_study``.
"""
import sys

from rb_bullet.experiments.misaligned_study import main

if __name__ == "__main__":
    sys.exit(main())
