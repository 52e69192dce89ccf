"""A built stage: design, layout, compiled model and its linear system, from a TOML design or MJCF file."""

from __future__ import annotations

import re

from dataclasses import dataclass
from pathlib import Path

import mujoco
import scipy.linalg

from stagesim.annotations import AxisInfo, Mechanism, model_mechanism
from stagesim.design import PiezoStack, StageDesign, load_design
from stagesim.exceptions import AnalysisError, DesignError, ModelError
from stagesim.kinetic import body_energy
from stagesim.layout import Layout, build_layout
from stagesim.linear import LinearSystem, linear_system
from stagesim.mjcf import ModelInfo, build_model

__all__ = ["Stage", "build_stage", "load_stage", "check_supported", "FREE_MODE_RATIO"]


@dataclass(frozen=True)
class Stage:
    """Everything derived from one design. `design`, `layout`, `info` and `spec` are None for an MJCF file.

    `mechanism` (axes, part roles) is read from the model, so it is there for an MJCF file too.
    """

    model: mujoco.MjModel
    linear: LinearSystem
    design: StageDesign | None = None
    layout: Layout | None = None
    info: ModelInfo | None = None
    spec: mujoco.MjSpec | None = None
    mechanism: Mechanism | None = None

    def __post_init__(self):
        if self.mechanism is None:
            object.__setattr__(self, "mechanism", model_mechanism(self.model))

    @property
    def axes(self) -> tuple[AxisInfo, ...]:
        """The declared axes, in design-file order."""
        return self.mechanism.axes

    @property
    def axis_names(self) -> tuple[str, ...]:
        return self.mechanism.axis_names

    def axis(self, name: str) -> AxisInfo:
        """The axis called `name` (KeyError naming the known ones)."""
        return self.mechanism.axis(name)

    def stack_spec(self, axis: str) -> PiezoStack:
        """Specification of the stack that drives `axis` (stroke, rails, hysteresis).

        Raises :class:`ModelError` for a stage loaded from MJCF, which does not carry it.
        """
        if self.layout is None:
            raise ModelError("this stage was loaded from MJCF; its stack specifications are in the design file")
        stack = self.layout.stack(self.mechanism.axis(axis).stack)
        return stack.spec if stack.spec is not None else self.design.piezo

    def xml(self) -> str:
        """The MJCF text of the stage. MuJoCo writes 6 significant digits; the timestep is written exactly
        (``repr``), since the plugins' update rates need it to divide their periods (1.66667e-06 s would
        make 15 steps 25.00005 us)."""
        if self.spec is None:
            raise ModelError("this stage was loaded from MJCF; it has no spec to write")
        text = self.spec.to_xml()
        exact = f'timestep="{float(self.model.opt.timestep)!r}"'
        return re.sub(r'(<option\b[^>]*?)\btimestep="[^"]*"', lambda m: m.group(1) + exact, text, count=1)


#: A mode whose squared frequency is below this fraction of the highest one has no stiffness [-]:
#: round-off of the reduced stiffness matrix is ~1e-16 of its largest entry, the softest real mode of a
#: flexure stage ~1e-7 of its stiffest (sub-kHz against ~100 kHz).
FREE_MODE_RATIO = 1e-12


def check_supported(model: mujoco.MjModel, linear: LinearSystem, design: StageDesign) -> None:
    """DesignError if the mechanism can move without deforming a flexure (a flexure missing).

    The lowest eigenvalue of (T^T K T, T^T M T) is compared with the highest; the free mode is named by
    the part and motion component with most of its kinetic energy.
    """
    Kr, Mr = linear.reduced_stiffness, linear.reduced_mass
    w2, x = scipy.linalg.eigh(Kr, Mr)
    if w2[0] > FREE_MODE_RATIO * w2[-1]:
        return
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    energy = body_energy(model, data, linear.basis @ x[:, 0], model_mechanism(model))
    part, motion = max(energy, key=energy.get)
    raise DesignError("flexures", f"the mechanism has a zero-stiffness mode: part {part!r} moves freely "
                                  f"(mostly {motion}): a flexure is missing")


def build_stage(design: StageDesign) -> Stage:
    """Layout, MJCF model and linear system of `design`; DesignError if the mechanism is not supported."""
    layout = build_layout(design)
    model, info, spec = build_model(layout)
    linear = linear_system(model)
    check_supported(model, linear, design)
    return Stage(model=model, linear=linear, design=design, layout=layout, info=info, spec=spec)


def load_stage(path: str | Path) -> Stage:
    """Stage from a ``.toml`` design file or an ``.xml`` MJCF file written by ``stagesim build``."""
    path = Path(path)
    if path.suffix.lower() == ".xml":
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except (ValueError, OSError) as err:
            raise DesignError("model", f"cannot load MJCF file {str(path)!r}: {err}") from err
        try:
            model_mechanism(model)
        except AnalysisError as err:  # a model of someone else's: bad input, not an internal failure
            raise DesignError("model", f"{str(path)!r}: {err}") from None
        return Stage(model=model, linear=linear_system(model))
    return build_stage(load_design(path))
