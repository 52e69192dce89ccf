"""Shared fixtures: the bundled default stage (the reference stage, models/yong2009.toml) and the first
inferred layout of it (models/yong2009_mixed.toml, rigid parts: fast to build, and the stage that tests of
the machinery pinned their numbers on), each built once per test session."""

import importlib
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Condensed elastic parts (stagesim.elastic) are cached; the tests keep theirs in the checkout (ignored
# by git), not in the user's cache, so that a clean clone computes them once and later runs reuse them.
os.environ.setdefault("STAGESIM_CACHE", str(ROOT / ".cache" / "stagesim"))
DEFAULT_TOML = ROOT / "models" / "yong2009.toml"


def scripts_module(name: str):
    """A module of scripts/ (they import each other by bare name, as when run from there)."""
    scripts = str(ROOT / "scripts")
    if scripts not in sys.path:
        sys.path.insert(0, scripts)
    return importlib.import_module(name)
DEFAULT_XML = ROOT / "models" / "yong2009.xml"
#: The first inferred layout of the reference stage (the default until issue 14): rigid parts, modes mixed.
MIXED_TOML = ROOT / "models" / "yong2009_mixed.toml"


@pytest.fixture(scope="session")
def default_design():
    from stagesim.design import load_design

    return load_design(DEFAULT_TOML)


@pytest.fixture(scope="session")
def default_stage(default_design):
    from stagesim.stage import build_stage

    return build_stage(default_design)


@pytest.fixture(scope="session")
def default_modes(default_stage):
    from stagesim.modes import compute_modes

    return compute_modes(default_stage.model, default_stage.linear, 20)


@pytest.fixture(scope="session")
def default_statics(default_stage):
    from stagesim.statics import compute_statics

    return compute_statics(default_stage)


@pytest.fixture(scope="session")
def mixed_design():
    from stagesim.design import load_design

    return load_design(MIXED_TOML)


@pytest.fixture(scope="session")
def mixed_stage(mixed_design):
    from stagesim.stage import build_stage

    return build_stage(mixed_design)


@pytest.fixture(scope="session")
def mixed_modes(mixed_stage):
    from stagesim.modes import compute_modes

    return compute_modes(mixed_stage.model, mixed_stage.linear, 20)


@pytest.fixture(scope="session")
def mixed_statics(mixed_stage):
    from stagesim.statics import compute_statics

    return compute_statics(mixed_stage)
