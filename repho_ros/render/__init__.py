"""Videos of HOI sequences with MuJoCo's offscreen renderer (``repho render``, ``repho demo``).

``frames.py`` draws the frames (one panel per sequence, side by side, contacts coloured, frame
counter and validity mask), ``video.py`` writes them as mp4 / gif (imageio + imageio-ffmpeg) and picks
an OpenGL backend for MuJoCo (EGL, then OSMesa) in a worker process.
"""
