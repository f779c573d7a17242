"""The engine-free core: what a simulation computes without a physics engine.

Robot geometry and its URDF text, environments, kinematics, flip prediction
and the climbing policy, the structure, the truss FEM, recruitment, the
scenario configuration, and a run's output files. Nothing here imports
PyBullet (a test imports every module of this package with it blocked).
"""
