"""Case files: every named error is raised before any work, with the field in its message."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from sphfem.case import CaseError, load_case
from sphfem.cli import app

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

GOOD = """
name = "t"
end_time = 0.1
[tank]
length = 0.3
height = 0.2
[fluid]
[[fluid.blocks]]
x = [0.0, 0.3]
y = [0.0, 0.1]
[resolution]
spacing = 0.005
"""


def write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def error_of(tmp_path, text):
    with pytest.raises(CaseError) as exc:
        load_case(write(tmp_path, text))
    return str(exc.value)


def test_good_case_loads_with_defaults(tmp_path):
    case = load_case(write(tmp_path, GOOD))
    assert case.scheme.alpha == 0.2 and case.scheme.beta == 1.0 and case.scheme.xsph == 0.05
    assert case.scheme.delta_sph == 0.0
    assert case.h == pytest.approx(1.33 * 0.005)
    # c0 default: 10 sqrt(2 g H) for H = 0.1 m
    assert case.sound_speed == pytest.approx(10 * (2 * 9.81 * 0.1) ** 0.5)


def test_unknown_key_is_named(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("spacing = 0.005", "spacing = 0.005\nspaceing = 1"))
    assert "resolution.spaceing: unknown key" in msg


def test_negative_spacing_is_named_with_range(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("spacing = 0.005", "spacing = -0.005"))
    assert "resolution.spacing" in msg and "greater than 0" in msg


def test_water_outside_tank_is_named(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("x = [0.0, 0.3]", "x = [0.0, 0.4]"))
    assert "fluid.blocks[0].x = [0.0, 0.4]: water outside the tank" in msg
    assert "0 <= x <= 0.3" in msg


def test_missing_record_file_is_named(tmp_path):
    text = GOOD + '[motion.x]\ntype = "record"\nfile = "nowhere.dat"\n'
    msg = error_of(tmp_path, text)
    assert "motion.x.record.file" in msg and "record file not found" in msg
    assert "nowhere.dat" in msg


def test_record_shorter_than_the_run_is_named(tmp_path):
    write(tmp_path, "0 0\n0.01 0\n0.02 0\n0.03 0\n", "short.dat")
    text = GOOD + '[motion.x]\ntype = "record"\nfile = "short.dat"\n'
    msg = error_of(tmp_path, text)
    assert "motion.x.file" in msg and "before end_time" in msg


def test_scheme_parameter_out_of_range_is_named(tmp_path):
    msg = error_of(tmp_path, GOOD + "[scheme]\ncfl = 1.5\n")
    assert "scheme.cfl" in msg and "less than or equal to 1" in msg


def test_probe_outside_tank_is_named(tmp_path):
    msg = error_of(tmp_path, GOOD + "[probes.pressure]\nlid = [0.1, 0.5]\n")
    assert "probes.pressure.lid" in msg and "outside the tank" in msg


def test_missing_case_file():
    with pytest.raises(CaseError, match="case file not found"):
        load_case("/nonexistent/case.toml")


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_examples_are_valid(path):
    case = load_case(path)
    assert case.end_time > 0


def test_command_line_settings_change_the_case_and_name_their_mistakes():
    """`--set KEY=VALUE` (sphfem run, sphfem check): a dotted path through tables and arrays
    of tables, a TOML value; the rest of the case stays as the file has it."""
    gate = EXAMPLES / "antoci_gate.toml"
    case = load_case(
        gate,
        settings=[
            "solids.0.material.young=6e6",
            "end_time=0.1",
            'solids.0.material.plane="stress"',
        ],
    )
    assert (case.solids[0].material.young, case.end_time) == (6e6, 0.1)
    assert case.solids[0].material.plane == "stress"
    as_file = load_case(gate)
    assert case.solids[1] == as_file.solids[1] and case.fluid == as_file.fluid
    for setting, message in (
        (
            "solids.2.length=0.1",
            r"--set solids\.2\.length: solids holds 2 entries, allowed indices 0 to 1",
        ),
        ("end_time", r"--set takes KEY=VALUE"),
        ("end_time=soon", r"--set end_time: 'soon' is not a TOML value"),
        ("end_time.unit=1", r"--set end_time\.unit: end_time is a value, not a table"),
        ("solids.0.material.yung=1e6", r"solids\[0\]\.material\.yung: unknown key"),
        ("end_time=-1", r"end_time: Input should be greater than 0"),
    ):
        with pytest.raises(CaseError, match=message):
            load_case(gate, settings=[setting])
    res = CliRunner().invoke(app, ["check", str(gate), "--set", "solids.0.material.young=6e6"])
    assert res.exit_code == 0 and "young = 6000000.0" in res.output


def test_self_weight_buckling_warning():
    """Greenhill: a clamped column of weight q per length buckles above
    L = (7.837 EI / q)^(1/3) (Timoshenko & Gere 2.10). The paper's 3 mm baffle in plane
    strain, E = 2e6 Pa: 55.2 mm at steel's 7850 kg/m^3 (80 mm: warned, naming the density
    that stands), 107 mm at 1100 (not warned); hanging from its clamp, never."""
    from sphfem.case import self_weight_buckling_height

    example = EXAMPLES / "headline_baffle.toml"
    soft = ["solids.0.material.young=2e6"]
    steel = load_case(example, settings=[*soft, "solids.0.material.density=7850"])
    ei = 2e6 * 0.003**3 / 12 / (1 - 0.3**2)
    greenhill = (7.837 * ei / (7850 * 9.81 * 0.003)) ** (1 / 3)
    assert abs(greenhill - 0.0552) < 1e-4
    assert self_weight_buckling_height(steel.solids[0], 9.81) == pytest.approx(greenhill)
    (warning,) = steel.warnings()
    assert "solids[0] (baffle)" in warning and "55.2 mm" in warning
    # the density named is the one at which the critical height is the baffle's
    bound = float(warning.split("below ")[1].split(" kg")[0])
    assert bound == pytest.approx(7850 * (greenhill / 0.08) ** 3, rel=1e-3)
    light = load_case(example, settings=[*soft, "solids.0.material.density=1100"])
    assert light.warnings() == []
    hanging = load_case(
        example,
        settings=[*soft, "solids.0.material.density=7850", 'solids.0.clamp="end"'],
    )
    assert hanging.warnings() == []


def test_a_sound_speed_below_ten_free_falls_is_warned_and_below_1_mm_s_refused():
    """Weakly compressible SPH stands for a liquid while (v / c0)^2 stays under 1 %, v
    the fastest free fall sqrt(2 g H): the headline tank's 0.1 m of water falls at 1.40
    m/s, so c0 = 15 m/s passes and 10 m/s is warned (2 % compression, named). A sound
    speed under 1 mm/s is refused before any work (it underflowed Tait's B at 1e-300)."""
    example = EXAMPLES / "headline_tank.toml"
    fall = (2 * 9.81 * 0.1) ** 0.5
    assert load_case(example).warnings() == []
    (warning,) = load_case(example, settings=["fluid.sound_speed=10"]).warnings()
    assert "fluid.sound_speed = 10 m/s" in warning and f"{10 * fall:.3g} m/s" in warning
    assert f"{100 * fall**2 / 100:.3g} %" in warning
    with pytest.raises(
        CaseError, match=r"fluid.sound_speed: Input should be greater than or equal to 0.001"
    ):
        load_case(example, settings=["fluid.sound_speed=1e-300"])
