"""The whole design: stage-wide tables, parameters, the mechanism graph, and the file it came from."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from stagesim.design.components import (
    CapacitiveSensor, ChargeAmplifier, DampingSpec, MaterialSpec, PiezoStack, SimulationSpec,
)
from stagesim.design.mechanism import MechanismSpec

__all__ = ["StageDesign", "TOP_LEVEL_KEYS"]

#: Keys the top level of a design file may hold.
TOP_LEVEL_KEYS = (
    "name", "reference", "plate_thickness", "hinge_model", "leaf_model", "notch_model", "parameters", "material", "piezo",
    "charge_amplifier", "sensor", "damping", "simulation", "frame", "parts", "flexures", "stacks", "sensors", "axes", "templates", "use",
)


@dataclass(frozen=True)
class StageDesign:
    """A complete stage design, evaluated (every number SI, every name resolved).

    Attributes
    ----------
    name : str
        Title of the design.
    reference : str
        Where the design comes from (a citation); free text.
    plate_thickness : float
        b [m]: the depth of every flexure, the extent of the plate's parts.
    hinge_model : str
        Default notch rotation model (:data:`stagesim.flexures.notch.ROTATION_MODELS`).
    leaf_model : str
        Default leaf model (:data:`stagesim.flexures.beam.LEAF_MODELS`).
    notch_model : str
        The notches' closed forms with their 3-D factors (``closed_3d``, the default:
        :mod:`stagesim.flexures.notch_3d`) or as they are (``closed``).
    material : MaterialSpec
        The plate's material.
    piezo : PiezoStack
        The default stack; each ``[[stacks]]`` entry may override its fields.
    charge_amplifier : ChargeAmplifier
    sensor : CapacitiveSensor
        The sensors' electronics (gain, noise), common to all sensors.
    damping : DampingSpec
    simulation : SimulationSpec
    parameters : dict
        Name -> value of every global parameter [SI].
    mechanism : MechanismSpec
        Parts, flexures, stacks, sensors and axes.
    source : dict
        (Every field has the defaults of a design file that leaves it out, so that code may build a
        design and its layout directly, as the tests' synthetic stages and the FEA specimens do;
        ``plate_thickness`` has none and must be set.) The design file as read (TOML data, expressions as written): what
        :func:`stagesim.design.design_to_toml` writes back and :func:`stagesim.design.replace_key` edits.
    """

    name: str = "stage"
    reference: str = ""
    plate_thickness: float = math.nan
    hinge_model: str = "paros_weisbord"
    leaf_model: str = "timoshenko_3d"
    notch_model: str = "closed_3d"
    material: MaterialSpec = field(default_factory=MaterialSpec)
    piezo: PiezoStack = field(default_factory=PiezoStack)
    charge_amplifier: ChargeAmplifier = field(default_factory=ChargeAmplifier)
    sensor: CapacitiveSensor = field(default_factory=CapacitiveSensor)
    damping: DampingSpec = field(default_factory=DampingSpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    parameters: dict = field(default_factory=dict)
    mechanism: MechanismSpec = field(default_factory=MechanismSpec)
    source: dict = field(default_factory=dict, repr=False)

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Declared axes, in file order."""
        return tuple(a.name for a in self.mechanism.axes)
