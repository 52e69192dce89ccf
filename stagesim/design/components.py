"""Stage-wide tables of a design file: material, piezo stack, amplifier, sensor, damping, simulation.

Each table is a frozen dataclass whose fields are the TOML keys; field metadata give the unit, whether
the value must be positive, and a short description. :mod:`stagesim.design.tables` parses them strictly
(unknown keys, wrong types and non-physical values are :class:`~stagesim.exceptions.DesignError` errors naming
the dotted key, the value and its unit); numeric fields may also be expressions of the design's
parameters (:mod:`stagesim.design.expressions`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from stagesim.materials import Material, material_by_name

__all__ = [
    "MaterialSpec", "PiezoHysteresis", "PiezoStack", "ChargeAmplifier", "CapacitiveSensor", "DampingSpec",
    "SimulationSpec", "DRIVE_MODES", "LOOP_FORMULATIONS", "PART_MODELS", "FLEXURE_MASS_MODELS",
    "PART_MESH_REFINEMENT_MAX", "quantity",
]

#: Amplifier drive modes (``charge_amplifier.drive``).
DRIVE_MODES = ("charge", "voltage")


def quantity(unit: str, *, positive: bool = True, doc: str = "") -> dict:
    """Field metadata of a numeric design key: its unit, whether it must be > 0, a description."""
    return {"unit": unit, "positive": positive, "doc": doc}


_q = quantity


@dataclass(frozen=True)
class MaterialSpec:
    """Material by preset name, each property optionally overridden [SI]."""

    preset: str = "Al 7075-T6"
    youngs_modulus: float | None = field(default=None, metadata=_q("Pa"))
    poisson_ratio: float | None = field(default=None, metadata=_q("-", positive=False))
    density: float | None = field(default=None, metadata=_q("kg/m^3"))
    yield_strength: float | None = field(default=None, metadata=_q("Pa"))
    fatigue_strength: float | None = field(default=None, metadata=_q("Pa"))

    def resolve(self) -> Material:
        """The preset with the overrides applied."""
        base = material_by_name(self.preset, "material.preset")
        overrides = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name != "preset" and getattr(self, f.name) is not None
        }
        material = dataclasses.replace(base, **overrides) if overrides else base
        material.validate("material")
        return material


@dataclass(frozen=True)
class PiezoHysteresis:
    """Rate-independent hysteresis of the stack: two Prandtl-Ishlinskii operators (docs/drive.md).

    Each operator has ``plays`` play operators with thresholds spread evenly over half the stack's
    voltage range and weights falling linearly with threshold; its total play weight is the one free
    number (:func:`stagesim.drive.hysteresis.uniform_operator`). The dielectric operator maps stack voltage
    to charge / capacitance (bypassed by charge drive); the residual operator maps charge / capacitance
    to the displacement-producing voltage (present with both drives). 0 means no hysteresis. The default
    stage's values are calibrated to Yong et al. 2009, Fig. 8 by ``scripts/calibrate_hysteresis.py``.
    """

    plays: int = field(default=10, metadata=_q("-", doc="play operators per Prandtl-Ishlinskii operator"))
    dielectric_weight: float = field(
        default=0.0, metadata=_q("-", positive=False, doc="total play weight, voltage -> charge")
    )
    residual_weight: float = field(
        default=0.0, metadata=_q("-", positive=False, doc="total play weight, charge -> displacement")
    )

    def linear_weight(self, total_weight: float) -> float:
        """Weight w_0 of the linear part of an operator with this many plays and total play weight [-].

        With play weights w_i proportional to rho_i = 1 - (i + 1/2)/n, a full-range cycle keeping its span
        gives w_0 = 1 - W sum(rho_i^2) / sum(rho_i) (:func:`stagesim.drive.hysteresis.uniform_operator`).
        """
        rho = [1.0 - (i + 0.5) / self.plays for i in range(self.plays)]
        return 1.0 - total_weight * sum(r * r for r in rho) / sum(rho)


@dataclass(frozen=True)
class PiezoStack:
    """Piezoelectric stack actuator; defaults are the PI P-888.50 of Yong et al. 2009, Table I."""

    model: str = "PI P-888.50"
    free_stroke: float = field(default=15e-6, metadata=_q("m", doc="nominal displacement at rated voltage"))
    rated_voltage: float = field(default=100.0, metadata=_q("V"))
    stiffness: float = field(default=200e6, metadata=_q("N/m"))
    resonance_hz: float = field(default=70e3, metadata=_q("Hz", doc="unloaded, one end fixed"))
    length: float = field(default=18e-3, metadata=_q("m"))
    width: float = field(default=10e-3, metadata=_q("m"))
    height: float = field(default=10e-3, metadata=_q("m"))
    voltage_min: float = field(default=0.0, metadata=_q("V", positive=False))
    voltage_max: float = field(default=100.0, metadata=_q("V"))
    hysteresis: PiezoHysteresis = field(default_factory=PiezoHysteresis)

    @property
    def force_per_volt(self) -> float:
        """Blocked force per volt k_piezo dL0 / V_rated [N/V] (3000 N at 100 V for the P-888.50)."""
        return self.stiffness * self.free_stroke / self.rated_voltage

    @property
    def moving_mass(self) -> float:
        """Lumped tip mass m = k_piezo / (2 pi f_r)^2 [kg] that puts the stack alone at its resonance."""
        return self.stiffness / (2.0 * math.pi * self.resonance_hz) ** 2


@dataclass(frozen=True)
class ChargeAmplifier:
    """Charge amplifier of Yong et al. 2009, Sec. III: 126 uC/V, equivalent voltage gain 10.

    ``drive`` selects charge drive (the paper's) or voltage drive (the same amplifier as a voltage
    amplifier of gain ``voltage_gain``, Fig. 8's comparison); ``current_limit`` is the output current
    limit |dq/dt| of either (an assumption, docs/drive.md: Sec. V limits the 400 Hz scans to 15 um "to
    ascertain that the current limit of the charge amplifier is not exceeded").
    """

    charge_gain: float = field(default=126e-6, metadata=_q("C/V"))
    voltage_gain: float = field(default=10.0, metadata=_q("V/V"))
    drive: str = "charge"
    current_limit: float = field(default=1.0, metadata=_q("A", doc="output current limit"))

    @property
    def load_capacitance(self) -> float:
        """Stack capacitance C_p = charge_gain / voltage_gain [F] at which both gains agree.

        An amplifier of charge gain g_q with an "equivalent voltage gain" g_v puts g_q r on a capacitance
        that then holds g_v r volts: C_p = g_q / g_v = 126 uC/V / 10 = 12.6 uF for the paper's amplifier.
        """
        return self.charge_gain / self.voltage_gain


@dataclass(frozen=True)
class CapacitiveSensor:
    """Capacitive displacement sensor (ADE 8810): static gain 2.5 um/V (Yong et al. 2009, Sec. III)."""

    gain: float = field(default=2.5e-6, metadata=_q("m/V"))
    # The paper gives no noise figure for the sensors; 1 nm RMS white noise is an assumption of the order of
    # capacitive gauges at a 10 kHz bandwidth (docs/model.md). Used by the noise-excited experiments.
    noise_rms: float = field(default=1e-9, metadata=_q("m", positive=False, doc="white measurement noise, RMS"))


@dataclass(frozen=True)
class DampingSpec:
    """Structural damping of the flexures as stiffness-proportional viscous damping.

    Every flexure joint gets damping c = beta k with beta = loss_factor / (2 pi reference_hz), so a mode
    at the reference frequency has damping ratio zeta = loss_factor / 2 and higher modes proportionally
    more.
    """

    loss_factor: float = field(default=0.008, metadata=_q("-", positive=False))
    reference_hz: float = field(default=2730.0, metadata=_q("Hz"))

    @property
    def beta(self) -> float:
        """Stiffness-proportional damping coefficient [s]."""
        return self.loss_factor / (2.0 * math.pi * self.reference_hz)


#: How flexures that close a kinematic loop enter the MuJoCo model (``simulation.loops``).
LOOP_FORMULATIONS = ("spring", "weld")
#: Whether parts are rigid bodies or elastic (``simulation.parts``).
PART_MODELS = ("elastic", "rigid")
#: How an elastic part's body follows its nodes (``simulation.part_inertia``): ``"guyan"``, the body at
#: the mean motion of the static shapes; ``"static"``, that mean motion plus the part's static
#: deformation under its own rigid-body inertia loads (:mod:`stagesim.condensed`).
PART_INERTIA_MODELS = ("guyan", "static")
#: Where each half of a flexure's mass goes on the part it joins (``simulation.flexure_mass``).
FLEXURE_MASS_MODELS = ("ends", "centre")
#: Largest ``simulation.part_mesh_refinement``: 4 times the default condensation mesh (8 elements across
#: each flexure stub, 1 mm elements, 12 layers) is already a fine 3-D FEA of a part.
PART_MESH_REFINEMENT_MAX = 4.0


@dataclass(frozen=True)
class SimulationSpec:
    """Time integration of the MuJoCo model.

    ``timestep`` absent (the default) chooses the largest stable and accurate timestep of the built
    model (:func:`stagesim.timestep.choose_timestep`, docs/model.md), an integer fraction of the
    period of ``sample_rate_hz`` so that the sampled plugins (IRC controller, drive, ADC/DAC at the
    paper's 40 kHz) update on exact steps. ``loops`` selects how loop-closing flexures are modelled:
    ``"spring"`` (compiled 6-DOF spring-damper elements between the two bodies, the default) or
    ``"weld"`` (a ghost body carrying the flexure's joints, welded to the real body; kept for
    comparison). ``parts`` selects whether the parts are ``"elastic"`` (their own compliance between
    the points where they are joined, condensed from a 3-D FEA of each part: :mod:`stagesim.elastic`,
    the default) or ``"rigid"``; a part's own ``elastic`` key overrides it. ``flexure_mass`` says where
    each part carries its half of a flexure's mass: ``"ends"`` (the default: at the flexure's end on
    that part, the lumped-mass placement of a beam element; docs/model.md §3) or ``"centre"`` (at the
    flexure's own centroid, as if the whole flexure moved with each part: the placement the reference
    stage was derived with). ``part_mesh_refinement`` refines the mesh each elastic part is condensed
    with (:data:`stagesim.elastic.PART_MESH`, refined by :meth:`stagesim.fea.mesh.MeshSettings.refined`:
    that many times the elements across each flexure stub and the layers, the element size divided by
    it), 1 to :data:`PART_MESH_REFINEMENT_MAX`: a convergence check of the elastic model's numbers (the
    first build at a new refinement condenses every part again). ``part_inertia`` says how an elastic
    part's body follows its nodes: ``"static"`` (the default: the mean motion of the part's static shapes
    plus the part's static deformation under its own rigid-body inertia loads with its nodes held, a 6x6
    compliance in series between the nodes and the body: :mod:`stagesim.condensed`, docs/model.md
    section 8) or ``"guyan"`` (the mean motion alone: Guyan condensation, the model before issue 13's
    interior compliance).
    """

    timestep: float | None = field(default=None, metadata=_q("s"))
    gravity: bool = True
    loops: str = "spring"
    sample_rate_hz: float = field(default=40e3, metadata=_q("Hz", doc="rate of the sampled electronics"))
    parts: str = "elastic"
    flexure_mass: str = "ends"
    part_mesh_refinement: float = field(default=1.0, metadata=_q("-", doc="refinement of the parts' condensation mesh"))
    part_inertia: str = "static"
