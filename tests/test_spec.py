"""Malformed specs raise vsa_pin exceptions whose messages name the file, the joint and the rule."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import vsa_pin
from vsa_pin import (
    SpecError,
    UnknownJointError,
    UnknownNameError,
    UrdfError,
    VsaPinError,
)

from .helpers import DATA, ROBOTS

PANDA_JOINTS = ", ".join(f"panda_joint{i}" for i in range(1, 8))
GOOD = """\
urdf: example-robot-data:panda
locked_joints: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
defaults:
  motor_inertia: 0.5
  spring: {type: linear, stiffness: 500.0}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def error_of(path: Path) -> VsaPinError:
    with pytest.raises(VsaPinError) as info:
        vsa_pin.load_robot(path)
    return info.value


def test_good_spec_loads(tmp_path):
    """A minimal spec (urdf, locked fingers, defaults) loads with the documented defaults."""
    r = vsa_pin.load_robot(write(tmp_path, GOOD))
    assert r.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    np.testing.assert_array_equal(r.link_damping, 0.0)
    np.testing.assert_array_equal(r.max_deflection, 0.5)
    np.testing.assert_array_equal(r.sigma, 0.0)


def test_unknown_joint_lists_the_joints(tmp_path):
    """A joint the URDF does not have is refused, naming the file and listing the valid joints."""
    p = write(tmp_path, GOOD + "joints:\n  panda_joint8: {motor_inertia: 1.0}\n")
    e = error_of(p)
    assert isinstance(e, UnknownJointError)
    assert str(e) == f"{p}: joints: unknown joint 'panda_joint8'; joints are: {PANDA_JOINTS}"
    assert e.valid == tuple(f"panda_joint{i}" for i in range(1, 8)) and e.file == str(p)


def test_unknown_locked_joint(tmp_path):
    """Locking a joint that does not exist lists the movable joints."""
    p = write(tmp_path, GOOD.replace("panda_finger_joint2: 0.0", "finger: 0.0"))
    e = error_of(p)
    assert isinstance(e, UnknownJointError)
    assert str(e).startswith(f"{p}: locked_joints: unknown joint 'finger'; joints are: panda_joint1, ")
    assert "panda_finger_joint2" in e.valid


def test_missing_urdf_file(tmp_path):
    """A URDF path that does not exist is reported with the path looked for."""
    p = write(tmp_path, GOOD.replace("example-robot-data:panda", "nothere.urdf"))
    e = error_of(p)
    assert isinstance(e, UrdfError)
    assert str(e) == (
        f"{p}: urdf 'nothere.urdf': file not found (looked for {tmp_path / 'nothere.urdf'}); "
        "or use example-robot-data:NAME for a shipped arm"
    )


def test_unknown_shipped_arm_lists_the_arms(tmp_path):
    """An unknown example-robot-data name lists the arms that are shipped."""
    e = error_of(write(tmp_path, GOOD.replace(":panda", ":pandas")))
    assert isinstance(e, UnknownNameError)
    assert "unknown robot 'pandas'; robots are: " in str(e) and "ur5" in e.valid and "panda" in e.valid


def test_negative_stiffness(tmp_path):
    """A negative stiffness names the section and key, in defaults and in a joint entry."""
    p = write(tmp_path, GOOD.replace("stiffness: 500.0", "stiffness: -5"))
    e = error_of(p)
    assert isinstance(e, SpecError)
    assert str(e) == f"{p}: defaults.spring.stiffness: must be finite and > 0 (got -5)"
    p = write(tmp_path, GOOD + "joints:\n  panda_joint2: {spring: {type: linear, stiffness: -5}}\n")
    assert str(error_of(p)) == f"{p}: joint 'panda_joint2': spring.stiffness: must be finite and > 0 (got -5)"


def test_non_increasing_progressive_stiffness(tmp_path):
    """A progressive spring whose k_min exceeds k_max is refused."""
    spring = "{type: progressive, stiffness_min: 900, stiffness_max: 800, deflection_scale: 0.05}"
    p = write(tmp_path, GOOD + f"joints:\n  panda_joint3: {{spring: {spring}}}\n")
    assert str(error_of(p)) == (
        f"{p}: joint 'panda_joint3': spring.stiffness_min: stiffness_min (900 N m/rad) "
        "must not exceed stiffness_max (800 N m/rad)"
    )


TABLE = """\
joints:
  panda_joint7:
    sigma: {sigma}
    spring:
      type: table
      sigma: [0.0, 0.1]
      deflection: [0.0, 0.05, 0.1, 0.2]
      torque: [{row0}, {row1}]
"""


def table_spec(tmp_path, sigma="0.05", row0="[0, 6, 14, 40]", row1="[0, 10, 22, 60]") -> Path:
    return write(tmp_path, GOOD + TABLE.format(sigma=sigma, row0=row0, row1=row1))


def test_table_row_of_the_wrong_length(tmp_path):
    """A torque row with fewer values than deflections is refused, naming the row."""
    p = table_spec(tmp_path, row1="[0, 10, 22]")
    assert str(error_of(p)) == f"{p}: joint 'panda_joint7': spring.torque[1]: has 3 values but deflection has 4"


def test_table_row_not_increasing(tmp_path):
    """A torque row that is not strictly increasing is refused."""
    p = table_spec(tmp_path, row0="[0, 6, 5, 40]")
    assert str(error_of(p)) == (
        f"{p}: joint 'panda_joint7': spring.torque[0]: must be strictly increasing (got [0.0, 6.0, 5.0, 40.0])"
    )


def test_sigma_outside_the_table(tmp_path):
    """σ outside the tabulated range is refused at load and when set at run time."""
    p = table_spec(tmp_path, sigma="0.3")
    assert str(error_of(p)) == (
        f"{p}: joint 'panda_joint7': sigma: sigma 0.3 rad is outside the range [0, 0.1] rad of the table spring"
    )
    r = vsa_pin.load_robot(table_spec(tmp_path))
    with pytest.raises(SpecError) as info:
        r.sigma = {"panda_joint7": 0.2}
    assert str(info.value) == (
        "joint 'panda_joint7': sigma: sigma 0.2 rad is outside the range [0, 0.1] rad of the table spring"
    )
    assert r.sigma[6] == 0.05


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (GOOD + "joint: {}\n", "unknown top-level key 'joint'; top-level keys are: base, defaults, description, environment, gravity, joints, "
         "locked_joints, name, package_dirs, urdf"),
        (GOOD + "joints:\n  panda_joint1: {stifness: 3}\n", "joint 'panda_joint1': unknown joint key 'stifness'; "
         "joint keys are: end_stops, holding_torque, link_damping, max_deflection, max_motor_speed, max_motor_torque, motor, motor_damping, motor_friction, motor_inertia, pair, sigma, spring, "
         "stiffness_motor"),
        (GOOD.replace("stiffness: 500.0", "k: 500.0"), "defaults.spring: unknown linear spring key 'k'; "
         "linear spring keys are: stiffness"),
        (GOOD.replace("type: linear", "type: cubic"), "defaults.spring.type: unknown spring type 'cubic'; "
         "spring types are: antagonistic, linear, passive, progressive, table, tension"),
    ],
    ids=["top", "joint", "spring", "spring-type"],
)
def test_unknown_keys(tmp_path, text, message):
    """Unknown keys at every level are refused and the valid keys listed."""
    p = write(tmp_path, text)
    e = error_of(p)
    assert isinstance(e, UnknownNameError)
    assert str(e) == f"{p}: {message}"


def test_yaml_syntax_error(tmp_path):
    """A YAML syntax error gives the file, line and column, without a YAML traceback."""
    p = write(tmp_path, "urdf: example-robot-data:panda\ndefaults: {motor_inertia: 0.5\n")
    e = error_of(p)
    assert isinstance(e, SpecError)
    assert str(e).startswith(f"{p}: YAML syntax error at line 3, column 1: ")


def test_missing_spring_and_inertia(tmp_path):
    """A joint left without a spring or motor inertia is named, with where to give one."""
    p = write(tmp_path, GOOD.replace("  spring: {type: linear, stiffness: 500.0}\n", ""))
    assert str(error_of(p)) == (
        f"{p}: joint 'panda_joint1': spring: has no spring; give one under 'defaults' or 'joints', or lock the joint"
    )
    p = write(tmp_path, GOOD.replace("  motor_inertia: 0.5\n", ""))
    assert str(error_of(p)) == (
        f"{p}: joint 'panda_joint1': motor_inertia: has no motor_inertia [kg m^2]; "
        "give one under 'defaults' or 'joints'"
    )


def test_negative_damping_and_deflection(tmp_path):
    """Damping must be ≥ 0 and max_deflection > 0."""
    p = write(tmp_path, GOOD + "  link_damping: -0.1\n")
    assert str(error_of(p)) == f"{p}: defaults.link_damping: must be >= 0 N m s/rad (got -0.1)"
    p = write(tmp_path, GOOD + "joints:\n  panda_joint4: {max_deflection: 0}\n")
    assert str(error_of(p)) == f"{p}: joint 'panda_joint4': max_deflection: must be > 0 rad (got 0)"


def test_missing_spec_file(tmp_path):
    """A spec path that does not exist raises SpecError naming it."""
    e = error_of(tmp_path / "none.yaml")
    assert str(e) == f"{tmp_path / 'none.yaml'}: spec file not found"


def test_floating_base_is_refused():
    """A URDF whose root joint floats is refused with a message saying why."""
    with pytest.raises(UrdfError) as info:
        vsa_pin.VSARobot.from_dict(
            {"urdf": "floating.urdf", "defaults": {"motor_inertia": 0.1, "spring": {"type": "linear", "stiffness": 10}}},
            base_dir=DATA,
        )
    assert str(info.value) == (
        "urdf 'floating.urdf': joint 'base_joint' is a floating base (JointModelFreeFlyer); vsa_pin models "
        "fixed-base arms whose elastic joints are revolute, continuous or prismatic: lock it or remove it from the URDF"
    )


def test_broken_urdf_says_what_is_wrong(tmp_path):
    """A URDF Pinocchio cannot parse raises UrdfError naming the spec, the URDF and what is wrong in it (here: cut off)."""
    p = write(tmp_path, GOOD.replace("example-robot-data:panda", str(DATA / "broken.urdf")))
    e = error_of(p)
    assert isinstance(e, UrdfError)
    assert str(e) == f"{p}: urdf '{DATA / 'broken.urdf'}': not well-formed XML: no element found at line 5, column 1"


MINIMAL_JOINT = '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit effort="1" velocity="1"/></joint>'
BROKEN_URDFS = [
    ("", 'the file is empty: a URDF is an XML file whose root element is <robot name="...">'),
    ('<robot name="x"><link name="a"/>', "not well-formed XML: no element found at line 1, column 33"),
    ('<model name="x"/>', 'its root element is <model>, not <robot>: a URDF describes one robot inside <robot name="...">'),
    ("<robot/>", 'the <robot> element has no name attribute: write <robot name="my_arm">'),
    ('<robot name="x"/>', "no <link> element: a URDF describes at least one link (and joints between links)"),
    ('<robot name="x"><link name="a"/><link/></robot>', "<link> number 2 (after link 'a') has no name attribute"),
    ('<robot name="x"><link name="a"/><link name="a"/></robot>', "link 'a' is defined twice"),
    ('<robot name="x"><link name="a"/><link name="b"/>' + MINIMAL_JOINT.replace(' name="j"', "") + "</robot>",
     "<joint> number 1 has no name attribute"),
    ('<robot name="x"><link name="a"/><link name="b"/>' + MINIMAL_JOINT.replace(' type="revolute"', "") + "</robot>",
     "joint 'j' has no type attribute; URDF joint types are: continuous, fixed, floating, planar, prismatic, revolute"),
    ('<robot name="x"><link name="a"/><link name="b"/>' + MINIMAL_JOINT.replace("revolute", "hinge") + "</robot>",
     "joint 'j' has the type 'hinge'; URDF joint types are: continuous, fixed, floating, planar, prismatic, revolute"),
    ('<robot name="x"><link name="a"/><link name="b"/>' + MINIMAL_JOINT.replace('<parent link="a"/>', "") + "</robot>",
     "joint 'j' has no <parent link=\"...\"> element"),
    ('<robot name="x"><link name="a"/><link name="b"/>' + MINIMAL_JOINT.replace('child link="b"', 'child link="c"') + "</robot>",
     "joint 'j': its child link 'c' is not a <link> of the file; links are: 'a', 'b'"),
    ('<robot name="x"><link name="a"/><link name="b"/>' + MINIMAL_JOINT.replace('<limit effort="1" velocity="1"/>', "") + "</robot>",
     "joint 'j' (revolute) has no <limit> element: a revolute joint needs <limit lower=\"...\" upper=\"...\" effort=\"...\" velocity=\"...\"/>"),
    ('<robot name="x"><link name="a"/><link name="b"/>' + MINIMAL_JOINT.replace(' effort="1"', "") + "</robot>",
     "joint 'j' (revolute): its <limit> has no effort attribute"),
    ('<robot name="x"><link name="a"/><link name="b"/>' + MINIMAL_JOINT + MINIMAL_JOINT.replace('"j"', '"k"') + "</robot>",
     "link 'b' is the child of two joints ('j' and 'k'): a URDF is a tree, one parent per link"),
    ('<robot name="x"><link name="a"/><link name="b"/><link name="c"/>' + MINIMAL_JOINT + "</robot>",
     "the links form no single tree: links without a parent joint: 'a', 'c'; a URDF is one tree of links from one root link"),
    ('<robot name="x"><link name="a"/></robot>',
     "the URDF has no movable joint (revolute, continuous or prismatic): nothing to make elastic"),
]


@pytest.mark.parametrize("text, rule", BROKEN_URDFS, ids=[f"urdf{i}" for i in range(len(BROKEN_URDFS))])
def test_malformed_urdf_names_what_is_missing(tmp_path, text, rule):
    """A spec on an empty or malformed URDF raises UrdfError saying what is missing or wrong, not the parser's raw error."""
    (tmp_path / "arm.urdf").write_text(text)
    p = write(tmp_path, "urdf: arm.urdf\ndefaults: {motor_inertia: 0.1, spring: {type: linear, stiffness: 10}}\n")
    e = error_of(p)
    assert isinstance(e, UrdfError)
    assert str(e) == f"{p}: urdf 'arm.urdf': {rule}"


def test_shipped_spec_path_outside_the_clone_suggests_its_name(tmp_path, monkeypatch):
    """load_robot("robots/panda.yaml") where there is no such file says the spec ships as "panda"; an unshipped name gets no hint."""
    monkeypatch.chdir(tmp_path)
    assert str(error_of(Path("robots/panda.yaml"))) == (
        f"robots/panda.yaml: spec file not found (looked for {tmp_path / 'robots' / 'panda.yaml'}); vsa_pin ships a spec "
        'of that name: give the name instead of the path (load_robot("panda"), vsa-pin check panda)'
    )
    assert str(error_of(Path("robots/my_arm.yaml"))) == "robots/my_arm.yaml: spec file not found"


def test_vector_of_the_wrong_length(panda):
    """A joint vector of the wrong length names the joints it needs."""
    with pytest.raises(VsaPinError) as info:
        panda.gravity(np.zeros(9))
    assert str(info.value) == f"q needs 7 values, one per joint ({PANDA_JOINTS}); got shape (9,)"


def test_name_keyed_vectors(panda):
    """A name-keyed mapping gives the same result as the vector; unknown or missing names are refused."""
    q = np.linspace(0.1, 0.7, 7)
    named = dict(zip(panda.joint_names, q))
    np.testing.assert_array_equal(panda.gravity(named), panda.gravity(q))
    with pytest.raises(UnknownJointError):
        panda.gravity({**named, "j8": 0.0})
    with pytest.raises(SpecError) as info:
        panda.gravity({"panda_joint1": 0.0})
    assert "gives no value for joints: panda_joint2," in str(info.value)


def test_gravity_can_be_set(tmp_path):
    """The spec's gravity vector replaces Pinocchio's default; zero gravity gives g(q) = 0."""
    r = vsa_pin.load_robot(write(tmp_path, GOOD + "gravity: [0, 0, 0]\n"))
    np.testing.assert_array_equal(r.gravity(np.full(7, 0.3)), 0.0)
    p = write(tmp_path, GOOD + "gravity: [0, 9.81]\n")
    assert str(error_of(p)) == f"{p}: gravity: must be a list [gx, gy, gz] in m/s^2 (got [0, 9.81])"


def test_from_dict_matches_the_file():
    """VSARobot.from_dict with the file's folder builds the same robot as load_robot."""
    import yaml

    data = yaml.safe_load((ROBOTS / "panda.yaml").read_text())
    a = vsa_pin.VSARobot.from_dict(data, base_dir=ROBOTS)
    b = vsa_pin.load_robot(ROBOTS / "panda.yaml")
    assert a.joints == b.joints


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ([1, 2], "a spec must be a mapping with the key 'urdf' (got list)"),
        ({"urdf": 5}, "urdf: needs 'urdf': a path to a URDF file or example-robot-data:NAME"),
        ({"urdf": "example-robot-data:panda", "defaults": {"motor_inertia": "heavy"}},
         "defaults.motor_inertia: must be a number (got 'heavy')"),
        ({"urdf": "example-robot-data:panda", "defaults": {"motor": "yes"}}, "defaults.motor: must be true or false (got 'yes')"),
        ({"urdf": "example-robot-data:panda", "joints": ["panda_joint1"]}, "joints: must be a mapping of keys to values (got list)"),
        ({"urdf": "example-robot-data:panda", "defaults": {"spring": {"type": "progressive", "stiffness_min": [[0.1, 100], [0.0, 200]],
                                                                   "stiffness_max": 900, "deflection_scale": 0.05}}},
         "defaults.spring.stiffness_min: sigma values must be strictly increasing (got [0.1, 0.0])"),
    ],
    ids=["not-a-mapping", "urdf-type", "number", "motor-flag", "joints-type", "sigma-pairs"],
)
def test_dict_spec_errors(spec, message):
    """Specs given as dicts get the same rules; with no file the message starts at the key."""
    with pytest.raises(SpecError) as info:
        vsa_pin.VSARobot.from_dict(spec)
    assert str(info.value) == message
