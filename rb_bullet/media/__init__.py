"""Media: cameras, colors, rendered frames, MP4 video, and the recorders of builds and walks.

Rendering a frame (``frames``) needs a ``sim.world.World``; cameras, colors
and video need no engine.
"""
