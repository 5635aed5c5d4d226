"""Geometry TOML files: strict validation with one-line errors, round trip, the example file."""

from pathlib import Path

import pytest

import gyroviz.geometry as G
from gyroviz.cli import main
from gyroviz.errors import ParameterError

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path, text):
    path = tmp_path / "g.toml"
    path.write_text(text)
    return path


def test_example_file_is_the_default_device():
    geometry, operation = G.load_toml(ROOT / "docs" / "device.toml")
    assert geometry == G.Geometry() and operation == G.Operation()


def test_round_trip(tmp_path):
    g = G.Geometry(plate_x=380.0, proof_mass_height=0.0)
    op = G.Operation(Q1=2000.0, sense_bias=12.5)
    assert G.load_toml(write(tmp_path, G.to_toml(g, op))) == (g, op)


def test_partial_file_keeps_defaults(tmp_path):
    g, op = G.load_toml(write(tmp_path, "[geometry]\nplate_x = 450\n"))
    assert g == G.Geometry(plate_x=450.0) and op == G.Operation()


@pytest.mark.parametrize("text, words", [
    ("[geometry]\nplate_z = 3\n", ["unknown geometry key 'plate_z'", "allowed:", "plate_x"]),
    ("[operation]\nQ3 = 3\n", ["unknown operation key 'Q3'", "Q1"]),
    ("plate_x = 3\n", ["unknown table or key 'plate_x'", "[geometry]"]),
    ("[geometry]\nplate_x = 'big'\n", ["geometry.plate_x='big'", "finite number"]),
    ("[geometry]\nplate_x = true\n", ["geometry.plate_x=True", "finite number"]),
    ("[geometry]\nplate_x = nan\n", ["geometry.plate_x=nan", "finite number"]),
    ("[geometry]\nthickness = -20\n", ["geometry.thickness=-20", "> 0 um"]),
    ("[geometry]\ngap = 0\n", ["geometry.gap=0", "> 0 um"]),
    ("[geometry]\nproof_mass_height = -1\n", ["geometry.proof_mass_height=-1", ">= 0"]),
    ("[geometry]\nplate_x = 600\n", ["geometry.plate_x=600 um does not fit", "frame_inner_x = 520"]),
    ("[geometry]\nplate_y = 580\n", ["geometry.plate_y=580 um does not fit", "inner bars"]),
    ("[geometry]\nproof_mass_x = 400\n", ["geometry.proof_mass_x=400 um does not fit", "plate_x"]),
    ("[geometry]\nproof_mass_height = 10\n", ["proof_mass_height=10 um does not fit", "thickness"]),
    ("[geometry]\nproof_mass_height = 400\n", ["proof_mass_height=400 um does not fit", "substrate_thickness"]),
    ("[geometry]\nanchor_spacing = 50\n", ["anchor_spacing=50 um does not fit", "anchor_size"]),
    ("[operation]\nQ1 = 0\n", ["operation.Q1=0", "> 0"]),
    ("[operation]\ndrive_bias = -3\n", ["operation.drive_bias=-3", ">= 0 V"]),
    ("[geometry\n", ["is not valid TOML"]),
])
def test_bad_files_are_refused_with_one_line(tmp_path, text, words):
    with pytest.raises(ParameterError, match="g.toml") as info:
        G.load_toml(write(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message and "g.toml" in message
    for w in words:
        assert w in message


def test_missing_file():
    with pytest.raises(ParameterError, match="does not exist"):
        G.load_toml("/nonexistent/g.toml")


def test_dataclass_validates_directly():
    with pytest.raises(ParameterError, match="geometry.frame_width=0"):
        G.Geometry(frame_width=0)
    with pytest.raises(ParameterError, match="unknown geometry key 'foo'"):
        G.Geometry().replace(foo=1.0)


def test_cli_prints_one_line_and_exits_2(tmp_path, capsys):
    path = write(tmp_path, "[geometry]\nplate_x = 600\n")
    assert main(["device", "--geometry", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gyroviz device: error: geometry.plate_x=600") and "\n" not in err
    assert main(["mesh", "--geometry", str(path), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()


def test_unreachable_operating_points_are_refused():
    with pytest.raises(ParameterError, match="operation.drive_bias=500 V pulls the drive mode in"):
        G.design(operation=G.Operation(drive_bias=500.0))
    # a sense mode below the drive cannot be tuned up by a bias
    with pytest.raises(ParameterError, match="operation.sense_bias cannot tune"):
        G.design(G.Geometry(frame_inner_y=700.0))
