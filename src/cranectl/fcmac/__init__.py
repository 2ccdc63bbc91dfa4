"""Fuzzy CMAC compensator (Chapter 4, Sections 4.2, 4.4, 4.5) and Albus's classic CMAC.

Pure numpy; no plant model. :class:`FCMAC` is the chapter's network (Gaussian receptive
fields (4.18), normalised product firing, Takagi output (4.4)-(4.5)) with the learning
laws of Theorem 4.1 (4.19, ``law="weights"``) and Theorem 4.2 (4.32, ``law="full"``),
signs derived from the Lyapunov function (4.22) rather than copied (see
:mod:`cranectl.fcmac._fcmac`). :class:`AlbusCMAC` is the crisp, tiled CMAC baseline. :class:`TiledFCMAC` is the general
FCMAC of Section 4.2 (quantisation, blocks, shifted layers, selection ``lambda_q``), sparse
and compiled (:mod:`cranectl.fcmac._tiled`).
"""

from ._albus import AlbusCMAC, AlbusConfig, AlbusParams, active_cells
from ._fcmac import (
    FCMAC,
    S_CLIP,
    FCMACConfig,
    FCMACParams,
    forward,
    gradients,
    init_params,
    scale,
    update,
)
from ._tiled import TiledConfig, TiledFCMAC, TiledParams

__all__ = [
    "FCMAC", "S_CLIP", "AlbusCMAC", "AlbusConfig", "AlbusParams", "FCMACConfig", "FCMACParams",
    "TiledConfig", "TiledFCMAC", "TiledParams", "active_cells", "forward", "gradients",
    "init_params", "scale", "update",
]
