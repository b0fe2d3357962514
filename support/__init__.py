"""The bottom room: what every layer stands on and no layer is about.

`config` (validated parameter dataclasses and their TOML loading), `native` (C extensions built
with cffi, and the cache-folder rules every writer shares) and `kernels` (the one RK4 step and
ZOH discretization every simulator uses). It imports nothing else of the suite.
"""
