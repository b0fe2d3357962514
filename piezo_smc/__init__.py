"""piezo-smc: the installed namespace of the suite's layers.

The layers live in the top-level folders `plants/`, `laws/`, `circuits/`, `discrete/` and
`compare/`; pyproject's ``package-dir`` installs them as ``piezo_smc.plants`` ...
``piezo_smc.compare``, so they cannot collide with PyPI's packages of the same names
(`compare`, `laws`, `circuits`, `discrete`) in a user's environment. Beside this file, one link per
layer (``compare -> ../compare``) lets static tools, which do not run the install's import hook,
find each module by its path.
"""
