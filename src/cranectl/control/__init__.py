"""Controllers: the protocol, PD/PID, anti-swing PID (4.9), the composition (4.7),
PD with FCMAC compensation (4.14), velocity estimation and baselines."""

from ._base import Controller
from .antiswing import CHAPTER_ANTISWING, AntiSwingPID, Composite, DampedComposite, SwingDamper
from .estimator import VelocityEstimator, WithVelocityEstimate
from .pid import CHAPTER_KD, CHAPTER_KI, CHAPTER_KP, GAIN_READINGS, PD, PID, chapter_gains

__all__ = [
    "CHAPTER_ANTISWING", "CHAPTER_KD", "CHAPTER_KI", "CHAPTER_KP", "PD", "PID",
    "GAIN_READINGS", "chapter_gains", "AntiSwingPID", "Composite", "Controller", "DampedComposite", "SwingDamper", "VelocityEstimator", "WithVelocityEstimate",
]
