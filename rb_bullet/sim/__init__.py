"""The Bullet side: the world, the gait executor and the build loop.

The world is one Bullet client with the environment and the frozen robots;
the gait executor (``climber``) moves a robot under joint control.

Everything the loop decides without the engine lives in ``rb_bullet.core``.
"""
