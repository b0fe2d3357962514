"""The experiments and what they are measured with: both papers' figures in one registry
(`experiments`), their reference waveforms (`references`), the error budget's and the gap's
variants (`variants`), the heartbeat's shape variants (`heartbeat`), the tracking-error
metrics (`metrics`), and what `verify` accepts a drawn board on (`acceptance`).

Owns the definitions every other room refers to by name; imports only the layers below
`compare` (plants, laws, circuits, discrete) and no other room. The registry names the Liu
experiments as ``'module:function'`` strings, loaded only when one runs.
"""
