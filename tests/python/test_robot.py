"""Robot description loader: values, strictness, DH kinematics."""

import math
from pathlib import Path

import numpy as np
import pytest

from fjrobot.robot import RobotDescriptionError, dh_transform, forward_kinematics, load_robot, parse_robot
from plant_fixtures import scara_plant  # noqa: F401  (fixture)
from scara_toml import SCARA_TOML

SHIPPED_SCARA = Path(__file__).resolve().parents[2] / "flexible-robot" / "robots" / "scara.toml"

# docs/MODEL.md §1 tables, as (kind, theta, d, a, alpha), (m, com, xx, yy, zz, xy, xz, yz)
TABLE1 = [
    ("revolute", 0.0, 0.0, 0.6, 0.0),
    ("revolute", 0.0, 0.0, 0.4, math.pi),
    ("prismatic", 0.0, 0.0, 0.0, 0.0),
    ("revolute", 0.0, 0.08, 0.0, 0.0),
]
TABLE2 = [
    (26.14, (-0.318, 0, 0), 0.0939, 1.3441, 1.3996, 0, 0.0051, 0),
    (19.1, (-0.274, 0, 0), 0.1947, 0.6156, 0.5144, 0.0001, -0.0187, 0.0001),
    (2.35, (0, 0, -0.298), 0.0695, 0.0695, 0.0002, 0, 0, 0),
    (0.38, (0, 0, -0.039), 0.0002, 0.0002, 4.3e-5, 0, 0, 0),
]
TABLE3 = dict(v_max=42.0, R=1.6, Kb=0.26, Km=0.26, L=0.001, J=0.0002, B=0.001, r=0.01, K=750.0)


def check_against_spec_tables(robot):
    assert robot.n == 4
    np.testing.assert_array_equal(robot.gravity, [0.0, 0.0, -9.81])
    for j, (kind, th, d, a, al), (m, com, xx, yy, zz, xy, xz, yz) in zip(robot.joints, TABLE1, TABLE2):
        assert j.kind == kind
        assert (j.theta, j.d, j.a) == (th, d, a)
        assert j.alpha == pytest.approx(al, abs=1e-15)
        assert j.link.mass == m
        np.testing.assert_array_equal(j.link.com, com)
        np.testing.assert_array_equal(j.link.inertia, [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        for key, val in TABLE3.items():
            assert getattr(j.motor, key) == val, key


def test_tests_copy_matches_spec_tables(scara):
    check_against_spec_tables(scara)


def test_shipped_scara_matches_spec_tables():
    if not SHIPPED_SCARA.is_file():
        pytest.skip(f"{SHIPPED_SCARA} not written yet")
    check_against_spec_tables(load_robot(SHIPPED_SCARA))


def test_motor_param_vector(scara):
    np.testing.assert_array_equal(scara.motor_param("K"), [750.0] * 4)
    np.testing.assert_array_equal(scara.masses, [26.14, 19.1, 2.35, 0.38])
    with pytest.raises(KeyError):
        scara.motor_param("nope")


def test_dh_joint_variable_placement(scara):
    j1, j2, j3, j4 = scara.joints
    assert j1.dh(0.3) == (0.3, 0.0, 0.6, 0.0)
    assert j3.dh(0.05) == (0.0, 0.05, 0.0, 0.0)
    assert j4.dh(-1.0) == (-1.0, 0.08, 0.0, 0.0)


def _mutate(text, old, new):
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    "old,new,match",
    [
        ('kind = "prismatic"', 'kind = "helical"', "kind"),
        ("mass = 2.35", "mas = 2.35", "missing key|unknown key"),
        ("Km = 0.26\n", "", "missing key"),
        ("Kb = 0.26", "Kb = 0.26\nKt = 0.26", "unknown key"),
        ("com = [0.0, 0.0, -0.298]", "com = [0.0, -0.298]", "3 numbers"),
        ("K = 750.0", 'K = "750"', "number"),
        ("xx = 0.0695, yy = 0.0695", "xx = -0.0695, yy = 0.0695", "semi-definite"),
        ("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0]", "gravity"),
        ("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, -9.81]\ncolour = 1", "unknown key"),
        ('name = "SCARA of the paper (Tables 1-3)"\n', "", "missing key"),
    ],
)
def test_strict_parsing_rejects(old, new, match):
    with pytest.raises(RobotDescriptionError, match=match):
        parse_robot(_mutate(SCARA_TOML, old, new))


@pytest.mark.parametrize(
    "old,new,match",
    [
        ("mass = 2.35", "mass = -2.35", r"joint 3 link\.mass: -2\.35 is below its minimum 0 \(FMI m\[3\]\)"),
        ("R = 1.6", "R = 0.0", r"joint 1 motor\.R: 0\.0 is below its minimum 2\.2\d*e-308 \(FMI R\[1\]\)"),
    ],
)
def test_physical_rules_come_from_the_plant_model_description(old, new, match, scara_plant):
    """The rules are the Plant FMU's declared minima (one table on the Rust side), not a copy."""
    from fjrobot.robot import parameter_minima

    minima = parameter_minima(scara_plant.path)
    assert minima["K[1]"] > 0.0 and minima["Km[1]"] == 0.0 and minima["m[1]"] == 0.0
    text = _mutate(SCARA_TOML, old, new)
    parse_robot(text)  # structurally fine
    with pytest.raises(RobotDescriptionError, match=match):
        parse_robot(text, minima=minima)
    # Km = 0 (no electro-mechanical coupling) is allowed, as the plant allows it.
    parse_robot(_mutate(SCARA_TOML, "Km = 0.26", "Km = 0.0"), minima=minima)


def test_invalid_toml_and_empty_joints(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("gravity = [0, 0, -9.81\n")
    with pytest.raises(RobotDescriptionError, match="invalid TOML"):
        load_robot(p)
    with pytest.raises(RobotDescriptionError, match="non-empty"):
        parse_robot('name = "empty"\ngravity = [0.0, 0.0, -9.81]\njoints = []\n')


def test_integer_values_accepted():
    r = parse_robot(_mutate(SCARA_TOML, "K = 750.0", "K = 750"))
    assert r.joints[0].motor.K == 750.0 and isinstance(r.joints[0].motor.K, float)


def test_dh_transform_is_the_product_of_elementary_transforms(rng):
    def Rz(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def Rx(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def T(x, y, z):
        m = np.eye(4)
        m[:3, 3] = (x, y, z)
        return m

    for _ in range(20):
        th, d, a, al = rng.uniform(-3, 3, 4)
        expected = Rz(th) @ T(0, 0, d) @ T(a, 0, 0) @ Rx(al)
        np.testing.assert_allclose(dh_transform(th, d, a, al), expected, atol=1e-14)


def test_scara_forward_kinematics_by_hand(scara):
    # q = 0: frame 1 at (0.6, 0, 0); frame 2 at (1.0, 0, 0) with z2 down; d3 along z2 (down);
    # frame 4 a further 0.08 along z3 = z2 (down).
    Ts = forward_kinematics(scara, [0.0, 0.0, 0.1, 0.0])
    np.testing.assert_allclose(Ts[0][:3, 3], [0.6, 0, 0], atol=1e-15)
    np.testing.assert_allclose(Ts[1][:3, 3], [1.0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(Ts[1][:3, 2], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(Ts[2][:3, 3], [1.0, 0, -0.1], atol=1e-15)
    np.testing.assert_allclose(Ts[3][:3, 3], [1.0, 0, -0.18], atol=1e-15)
    # q1 = 90 deg, q2 = 90 deg: elbow at (0, 0.6), end at (-0.4, 0.6)
    Ts = forward_kinematics(scara, [math.pi / 2, math.pi / 2, 0.0, 0.0])
    np.testing.assert_allclose(Ts[1][:3, 3], [-0.4, 0.6, 0], atol=1e-14)


def test_the_voltage_limit_reads_under_its_older_name_u_max():
    """docs/MODEL.md §7: `motor.v_max`, formerly `u_max`, which still reads (as in Rust)."""
    old = SCARA_TOML.replace("v_max = 42.0", "u_max = 42.0")
    assert old != SCARA_TOML
    assert [j.motor for j in parse_robot(old).joints] == [j.motor for j in parse_robot(SCARA_TOML).joints]
    with pytest.raises(RobotDescriptionError, match="older name of v_max"):
        parse_robot(SCARA_TOML.replace("v_max = 42.0", "v_max = 42.0\nu_max = 42.0", 1))


def test_the_shipped_ur5_parses_here_as_in_rust():
    r = load_robot(Path(__file__).resolve().parents[2] / "flexible-robot" / "robots" / "ur5.toml")
    assert r.name == "UR5" and len(r.joints) == 6
    assert all(j.motor.v_max == 48.0 for j in r.joints)
