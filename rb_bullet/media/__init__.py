"""Media: cameras, colors, rendered frames, MP4 video and the recorders of
builds and walks. Rendering a frame needs a ``sim.world.World``.
"""
