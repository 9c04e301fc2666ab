"""Identification from measured logs: excitation design, LuGre friction with the load term, rigid body.

Modules: :mod:`.logs` (format, validation), :mod:`.excite` (experiment design), :mod:`.friction`,
:mod:`.rigid`, :mod:`.report` (identified.toml, identification.json, report.html), :mod:`.synthetic`
(a realistic rigid-joint log for tests), :mod:`.cli` (``flexjoint excite``, ``flexjoint identify``).
"""
