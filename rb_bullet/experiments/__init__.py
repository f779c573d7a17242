"""Experiments: sweeps (serial, local processes or Dask), the analysis of
their records, the paper's Table 1, and the gait's test worlds and piles.

These modules import no engine at import time; runs call ``rb_bullet.sim``.
"""
