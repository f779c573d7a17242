"""rb_bullet: FireAnt3D swarms self-assembling with ReactiveBuild, in PyBullet.

Importing the package connects to nothing and imports no physics engine.
"""
__version__ = "0.3.3"
