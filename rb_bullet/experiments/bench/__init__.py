"""The benchmarks (``tools/bench.py``, ``rb-bullet bench``).

``cli.main`` runs the sections registered in ``common.SECTIONS``.
"""
