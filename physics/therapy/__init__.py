"""The negative-pressure therapy model: the moving suction head on the porohyperelastic forearm.

:class:`model.TherapyModel` (mesh, regions, conditions, the moving head of
:mod:`head`), :class:`protocol.Protocol` with the presets ``cyclic`` and ``continuous``
(:data:`protocol.PROTOCOLS`), and :func:`run.run_protocol` (the per-step table, the
summary, ParaView fields, checkpoint and progress). docs/model.md, Therapy model.
"""

from tissuebench.physics.therapy.model import MESH_LEVELS, TherapyModel, TherapySettings
from tissuebench.physics.therapy.protocol import (
    CONTINUOUS, CYCLIC, PROTOCOLS, Protocol, Timeline, protocol,
)
from tissuebench.physics.therapy.run import COLUMNS, TherapyResult, run_protocol, summarise

__all__ = ["COLUMNS", "CONTINUOUS", "CYCLIC", "MESH_LEVELS", "PROTOCOLS", "Protocol",
           "TherapyModel", "TherapyResult", "TherapySettings", "Timeline", "protocol",
           "run_protocol", "summarise"]
