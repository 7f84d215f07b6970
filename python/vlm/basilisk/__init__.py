"""vlm and Basilisk: vlm's thrusters inside a Basilisk simulation, and the datasheet's export
to Basilisk's own thruster effector.

- :class:`VlmThrusters` (:mod:`vlm.basilisk.thrusters`): a Basilisk module (a Python
  ``sysModel.SysModel``) that reads Basilisk's ``THRArrayOnTimeCmdMsg`` (what
  ``thrFiringRemainder`` or ``thrFiringSchmitt`` write), drives vlm's valves with it, advances
  vlm's propulsion-only mode by the task step and writes the step's exact mean force and torque
  for an ``extForceTorque`` effector, and a ``THROutputMsg`` per thruster. The whole valve,
  chamber, chip and tank physics runs inside Basilisk's loop.
- :func:`export`, :func:`write`, :func:`read`, :func:`thruster_config`, :func:`pulse_impulses`
  (:mod:`vlm.basilisk.datasheet`): the thruster datasheet as a Basilisk ``THRSimConfig`` with
  its ramps, for Basilisk's own effector when vlm itself is not in the loop.

Basilisk (the ``basilisk`` extra: ``pip install 'vlm-propulsion[basilisk]'``) is imported only
when one of these needs it, so that ``import vlm`` and ``import vlm.basilisk`` stay light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from vlm.basilisk.datasheet import FORMAT, export, pulse_impulses, read, thruster_config, write

if TYPE_CHECKING:
    from vlm.basilisk.thrusters import VlmThrusters

__all__ = ["FORMAT", "VlmThrusters", "export", "pulse_impulses", "read", "thruster_config", "write"]


def __getattr__(name: str) -> Any:
    # VlmThrusters subclasses Basilisk's SysModel, so its module imports Basilisk: only on use.
    if name == "VlmThrusters":
        from vlm.basilisk.thrusters import VlmThrusters

        return VlmThrusters
    raise AttributeError(f"module 'vlm.basilisk' has no attribute {name!r}")
