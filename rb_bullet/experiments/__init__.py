"""Experiments: sweeps, the analysis of their records, the paper's Table 1, the test worlds.

Sweeps run serially, in local processes or on Dask; the gait's test worlds
include random piles of robots.

These modules import no engine at import time; runs call ``rb_bullet.sim``.
"""
