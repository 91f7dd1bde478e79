"""Animation (paper §4.3, issue 14): keyed place settings over frames, the per-frame compile,
the per-frame POV-Ray files and the frame renderer with GIF/MP4 assembly.

    keys.py     `animate { frames N fps F }` and keyed values (`height 0.4 at 0, 0.6 at 23`)
    compile.py  every frame's placements (unchanged ones once) -> .pov, .ini, per-frame .inc
    frames.py   `scenec render --frames`: a pool of povray processes, then GIF and MP4
"""
