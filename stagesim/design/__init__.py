"""Stage design files: the mechanism graph in TOML, parsed strictly into frozen dataclasses.

A design is the single source of truth from which every model is built. Every number is SI (m, kg, s, N,
Pa, V, C, rad); names ending in ``_hz`` are in Hz. The file declares named parameters and expressions
(:mod:`.expressions`), stage-wide tables (:mod:`.components`), and the mechanism: parts, flexures,
stacks, sensors and axes, directly or through reusable templates (:mod:`.templates`); :mod:`.parse`
reads and checks it into a :class:`StageDesign` whose mechanism is a :class:`MechanismSpec`
(:mod:`.mechanism`); :mod:`.write` writes it back and edits it by key. The format is documented in
docs/model.md.
"""

from stagesim.design.components import (
    DRIVE_MODES, LOOP_FORMULATIONS, CapacitiveSensor, ChargeAmplifier, DampingSpec, MaterialSpec, PiezoHysteresis,
    PiezoStack, SimulationSpec, quantity,
)
from stagesim.design.mechanism import (
    FLEXURE_KINDS, FRAME, PART_ROLES, AxisDecl, FlexureSpec, MechanismSpec, PartSpec, SensorSpec, Shape, StackSpec,
)
from stagesim.design.parse import design_from_dict, load_design, loads_design
from stagesim.design.schema import StageDesign
from stagesim.design.write import (
    design_to_dict, design_to_toml, lookup_key, numeric_keys, replace_key, with_part_model,
)

__all__ = [
    "DRIVE_MODES", "LOOP_FORMULATIONS", "CapacitiveSensor", "ChargeAmplifier", "DampingSpec", "MaterialSpec",
    "PiezoHysteresis", "PiezoStack", "SimulationSpec", "quantity", "FLEXURE_KINDS", "FRAME", "PART_ROLES", "AxisDecl",
    "FlexureSpec", "MechanismSpec", "PartSpec", "SensorSpec", "Shape", "StackSpec", "design_from_dict", "load_design",
    "loads_design", "StageDesign", "design_to_dict", "design_to_toml", "lookup_key", "numeric_keys", "replace_key",
    "with_part_model",
]
