"""Bad design files on the command line: exit code 2 and one line naming the key (issue 12 acceptance).

Each case edits a bundled design file's text (the first layout, models/yong2009_mixed.toml), runs ``stagesim modes FILE`` through the real entry point
(:func:`stagesim.cli.main`, which builds the stage), and checks that the error is one line naming the key
the user wrote, never a traceback.
"""

import pytest

from stagesim.cli import main

from conftest import MIXED_TOML

TEXT = MIXED_TOML.read_text()  # edits of the first layout (models/yong2009_mixed.toml): fast to build


def _replace(old: str, new: str) -> str:
    assert TEXT.count(old) == 1, f"the first-layout file must hold {old!r} exactly once"
    return TEXT.replace(old, new)


# (what, edited file text, key named in the message)
CASES = [
    ("unknown parameter", _replace('u_bar1 = "-P - pair_length"', 'u_bar1 = "-P - pair_lenght"'), "parameters.u_bar1"),
    ("cyclic parameters", _replace('P = "P2 / 2"', 'P = "u_g0 / 2"'), "parameters."),
    ("division by zero", _replace('P = "P2 / 2"', 'P = "P2 / (P2 - P2)"'), "parameters.P"),
    ("a flexure joining a part that does not exist",
     _replace('parent = "lever"\nchild = "drive_bar"', 'parent = "lever"\nchild = "drive_barr"'),
     "templates.axis.flexures.output_hinge@x_.child"),
    ("overlapping parts", _replace("overhang = 0.002", "overhang = 0.03"), "templates.axis.parts.lever@"),
    ("an unknown key", _replace('name = "piezo"\npart = "stack"', 'name = "piezo"\npart = "stack"\nstifness = 1e8'),
     "templates.axis.stacks.piezo@x_.stifness"),
    ("an axis without a sensor", _replace('name = "x"\nstack = "x_piezo"\nsensor = "x_sensor"',
                                          'name = "x"\nstack = "x_piezo"'), "axes.x.sensor"),
    ("impossible notch (t >= 2R)", _replace("t_hinge = 0.00139", "t_hinge = 0.007"), "thickness"),
    ("impossible leaf pair (spacing <= t)", _replace("pair_spacing = 0.01", "pair_spacing = 0.0005"), "spacing"),
    ("not TOML", TEXT + "\n[[[", "bad.toml: not valid TOML"),
]


@pytest.mark.parametrize("text, key", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_design_exits_2_with_one_line_naming_the_key(tmp_path, capsys, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["modes", str(path), "-n", "3"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert key in err


def _without_supports() -> str:
    # Both guide supports and the guide pair removed from the template: the guide bar floats.
    text = TEXT
    for name in ("guide_support_pos", "guide_support_neg", "guide_pair"):
        start = text.index(f'[[templates.flexures]]\nname = "{name}"')
        end = text.index("\n\n", start) + 2
        text = text[:start] + text[end:]
    return text


def _stack_off_its_part() -> str:
    # The stack pushes the lever directly, its tip 2R short of it (the pad and input hinge removed).
    text = TEXT
    start = text.index('[[templates.flexures]]\nname = "input_hinge"')
    text = text[:start] + text[text.index("\n\n", start) + 2:]
    start = text.index('[[templates.parts]]\n# The stack')
    text = text[:start] + text[text.index('name = "stack"\n', start) + len('name = "stack"\n') + 1:]
    return text.replace('name = "piezo"\npart = "stack"', 'name = "piezo"\npart = "lever"')


@pytest.mark.parametrize("text, key, fragment", [
    (_without_supports(), "templates.axis.parts.guide_bar@x_", "not connected to the frame"),
    (_stack_off_its_part(), "templates.axis.stacks.piezo@x_.tip", "must be on its part"),
], ids=["a part not connected to the frame", "a stack tip off its part"])
def test_graph_errors_on_the_command_line(tmp_path, capsys, text, key, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["statics", str(path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert key in err and fragment in err
