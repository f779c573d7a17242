"""Media: cameras, colors, rendered frames, MP4 video, the recorders of builds and walks, and the 3D view.

Rendering a frame (``frames``) needs a ``sim.world.World``; cameras, colors
and video need no engine, nor does the 3D view of a finished run (``scene``,
``gltf``: structure.glb, ``page``: view.html with the three.js in ``viewer/``).
"""
