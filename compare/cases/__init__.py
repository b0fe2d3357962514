"""The experiments and what they are measured with: both papers' figures in one registry
(`experiments`), their reference waveforms (`references`), the heartbeat's shape variants
(`heartbeat`) and the tracking-error metrics (`metrics`).

Owns the definitions every other room refers to by name; imports only the layers below
`compare` (plants, laws, circuits, discrete) and no other room.
"""
