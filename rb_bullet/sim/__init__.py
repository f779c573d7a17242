"""The Bullet side: the world (one client, the environment, frozen robots),
the gait executor (a robot climbing under joint control) and the build loop.

Everything the loop decides without the engine lives in ``rb_bullet.core``.
"""
