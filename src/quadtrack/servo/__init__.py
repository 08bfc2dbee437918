"""The spherical visual servo: virtual camera, super-twisting observer (and woSTO), reference law."""

from quadtrack.servo.ibvs_controller import IbvsConfig, IbvsController, IbvsOutput
from quadtrack.servo.reference_law import ReferenceCommand, ReferenceLaw, ReferenceLawConfig
from quadtrack.servo.super_twisting_observer import (
    StoConfig,
    SuperTwistingObserver,
    VelocityObserver,
    ZeroVelocityObserver,
    make_observer,
)
from quadtrack.servo.virtual_camera import VirtualCamera, VirtualFeatures, VirtualPointsConfig
from quadtrack.state import FEATURE_OFFSETS, BaseState

__all__ = [
    "FEATURE_OFFSETS", "BaseState", "IbvsConfig", "IbvsController", "IbvsOutput", "ReferenceCommand",
    "ReferenceLaw", "ReferenceLawConfig", "StoConfig", "SuperTwistingObserver", "VelocityObserver",
    "VirtualCamera", "VirtualFeatures", "VirtualPointsConfig", "ZeroVelocityObserver", "make_observer",
]
