"""The experiments and what they are measured with: both papers' figures in one registry
(`experiments`), their reference waveforms (`references`), the error budget's and the gap's
variants (`variants`), the heartbeat's shape variants (`heartbeat`), the tracking-error
metrics (`metrics`), and what `verify` accepts a drawn board on (`acceptance`).

Owns the definitions every other room refers to by name; imports only the layers below
`compare` (plants, laws, circuits, discrete) and no other room: the registry of both papers'
experiments, which needs the Liu system's functions, is assembled above, in `compare.run.registry`.
"""
