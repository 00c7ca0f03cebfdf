"""The robot catalog and the robot files read by ``resolve``."""

import json
import math
import pathlib
import re

import numpy as np
import pytest
from helpers import assert_close

import ftws

SQ2 = math.sqrt(2)
SYMBOLS = {
    "L_s": math.sqrt(2 / 3),
    "L_l": SQ2,
    "L_a": math.sqrt(1 - 1 / SQ2),
    "L_b": 1 / SQ2,
    "L_c": 1.0,
    "L_d": math.sqrt(1 + 1 / SQ2),
}
# family: (number of designs, failures, k_opt (sigma = 1), design distance), from Ben-Gharbia et al. 2014
FAMILIES = {
    "bg2014-3r": (4, 1, 1 / math.sqrt(3), math.sqrt(2 / 3)),
    "bg2014-4r": (14, 2, math.sqrt((1 - 1 / SQ2) / 2), 1 / SQ2),
}
BG_NAMES = [f"{family}-{i}" for family, (count, *_) in FAMILIES.items() for i in range(1, count + 1)]


def family_of(name):
    return name.rsplit("-", 1)[0]


# ----------------------------------------------------------- the entries
def test_names():
    bg = sorted(name for name in ftws.catalog if name.startswith(("bg2014-3r", "bg2014-4r")))
    assert bg == sorted(BG_NAMES)
    for name in [f"equal-{n}r" for n in range(3, 9)] + ["pk1996-5dof"]:
        assert name in ftws.catalog
    assert isinstance(ftws.catalog["pk1996-5dof"].robot, ftws.DH)
    assert ftws.catalog["pk1996-5dof"].robot.n_joints == 5
    assert_close(ftws.catalog["equal-4r"].robot.lengths, [1, 1, 1, 1])


@pytest.mark.parametrize("name", BG_NAMES)
def test_entry_is_optimal_at_its_design_configuration(name):
    """K_k at design_q is k_opt, and |p| there is design_distance."""
    entry = ftws.catalog[name]
    count, failures, k_opt, distance = FAMILIES[family_of(name)]
    assert entry.failures == failures
    assert_close(entry.k_opt, k_opt)
    assert_close(entry.design_distance, distance)
    q = np.asarray(entry.design_q)
    assert q.shape == (entry.robot.n_joints,)
    assert_close(ftws.fault_tolerance(entry.robot, q, failures), k_opt)
    assert_close(ftws.distance(entry.robot, q), distance)


@pytest.mark.parametrize("name", BG_NAMES)
def test_description_states_the_link_lengths(name):
    entry = ftws.catalog[name]
    links = re.match(r"planar \dR \(([^)]*)\)", entry.description).group(1).split(", ")
    assert_close(entry.robot.lengths, [SYMBOLS[s] for s in links])
    assert "\n" not in entry.description


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_catalog_is_the_enumeration_named_by_the_papers_numbers(family):
    jac = ftws.optimal_jacobian_3r() if family.endswith("3r") else ftws.optimal_jacobian_4r()
    count, failures, *_ = FAMILIES[family]
    designs = ftws.enumerate_designs(jac, failures)
    assert len(designs) == count
    reach = [ftws.catalog[f"{family}-{i}"].robot.reach() for i in range(1, count + 1)]
    assert np.all(np.diff(reach) > -1e-12)
    for d in designs:
        entry = ftws.catalog[f"{family}-{d.paper_number}"]
        assert_close(entry.robot.lengths, d.lengths)
        assert_close(entry.design_q, d.design_q)


def test_first_and_last_4r_entries():
    """Ben-Gharbia et al. 2014: by reach, design 1 is (L_a, L_a, L_a, L_b) and design 14 is (L_d, L_d, L_d, L_b)."""
    s = SYMBOLS
    assert_close(ftws.catalog["bg2014-4r-1"].robot.lengths, [s["L_a"]] * 3 + [s["L_b"]])
    assert_close(ftws.catalog["bg2014-4r-14"].robot.lengths, [s["L_d"]] * 3 + [s["L_b"]])
    assert_close(ftws.catalog["bg2014-3r-1"].robot.lengths, [s["L_s"]] * 3)
    assert_close(ftws.catalog["bg2014-3r-4"].robot.lengths, [s["L_l"], s["L_l"], s["L_s"]])


def test_entries_without_a_design_keep_defaults():
    assert ftws.catalog["equal-5r"].design_q is None
    assert ftws.CatalogEntry("x", ftws.Planar([1, 1, 1])).design_q is None


# ------------------------------------------------------------- resolve
def test_resolve_names_and_planar_specs():
    assert ftws.resolve("bg2014-3r-2") is ftws.catalog["bg2014-3r-2"]
    entry = ftws.resolve("planar:1.0,0.8,0.5")
    assert_close(entry.robot.lengths, [1.0, 0.8, 0.5])
    with pytest.raises(ValueError, match="unknown robot 'no-such-arm'"):
        ftws.resolve("no-such-arm")
    with pytest.raises(TypeError):
        ftws.resolve(3)


@pytest.mark.parametrize(
    "spec, match",
    [
        ("planar:1,,1,1", "length 2 is empty"),
        ("planar:1,1,1,", "length 4 is empty"),
        ("planar:", "at least one link length"),
        ("planar: , ", "length 1 is empty"),
        ("planar:1,x,1", "length 2 of '1,x,1' is 'x'"),
        ("planar:1,inf,1", "must be finite"),
        ("planar:1,-1,1", "link lengths must be >= 0"),
    ],
)
def test_planar_specs_take_one_number_per_entry(spec, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        ftws.resolve(spec)


def test_planar_specs_allow_spaces():
    assert_close(ftws.resolve("planar: 1.0 , 0.8,0.5 ").robot.lengths, [1.0, 0.8, 0.5])


@pytest.mark.parametrize(
    "typo, suggested",
    [
        ("bg2014-3r-l", "bg2014-3r-1"),
        ("equal4r", "equal-4r"),
        ("pk1996", "pk1996-5dof"),
        ("BG2014-4R-7", "bg2014-4r-7"),
        ("zzz", None),
    ],
)
def test_unknown_names_suggest_the_nearest_catalog_names(typo, suggested):
    with pytest.raises(ValueError, match=f"unknown robot '{typo}'") as info:
        ftws.resolve(typo)
    message = str(info.value)
    if suggested is None:
        assert "did you mean" not in message
    else:
        # the first suggestion is the intended name; every suggestion is a catalog name
        first = re.search(r"did you mean '([^']+)'", message)[1]
        assert first == suggested
        assert all(name in ftws.catalog for name in re.findall(r"'([^']+)'", message.split("did you mean")[1]))


def test_a_robot_file_entry_knows_its_file(tmp_path):
    path = tmp_path / "arm.toml"
    ftws.write_robot_file("equal-3r", path)
    assert ftws.resolve(str(path)).source == str(path)
    assert ftws.resolve(path).source == str(path)
    assert ftws.catalog["equal-3r"].source is None and ftws.resolve("planar:1,1").source is None


ROUND_TRIP = {
    "bg2014-4r-7": ftws.catalog["bg2014-4r-7"],
    "pk1996-5dof": ftws.catalog["pk1996-5dof"],
    "planar-pose": ftws.CatalogEntry(
        "planar-pose", ftws.Planar([1.0, 0.5, 0.25, 0.25], task="pose", length_scale=0.5), failures=1
    ),
    "dh-full-prismatic": ftws.CatalogEntry(
        "dh-full-prismatic",
        ftws.DH(
            d=[0.3, 0, 0, 0.1, 0, 0, 0],
            a=[0, 1, 0.5, 0, 0.2, 0, 0.1],
            alpha=[math.pi / 2, 0, -math.pi / 2, math.pi / 2, 0, 0.3, 0],
            offset=[0, 0.1, 0, 0, 0, 0, 0],
            prismatic=(False, False, True, False, False, False, False),
            prismatic_range=(-0.5, 0.5),
            task="full",
            length_scale=0.7,
        ),
        failures=1,
        k_opt=0.25,
        reference="made up",
        description='a "quoted" arm',
    ),
}


@pytest.mark.parametrize("suffix", [".json", ".toml"])
@pytest.mark.parametrize("name", sorted(ROUND_TRIP))
def test_robot_file_round_trip(tmp_path, name, suffix):
    entry = ROUND_TRIP[name]
    path = ftws.write_robot_file(entry, tmp_path / f"arm{suffix}")
    back = ftws.resolve(str(path))
    assert back.robot.describe() == entry.robot.describe()
    for field in ("name", "failures", "k_opt", "design_distance", "design_q", "reference", "description"):
        assert getattr(back, field) == getattr(entry, field), field
    assert ftws.resolve(pathlib.Path(path)).robot.describe() == entry.robot.describe()


def test_hand_written_toml_and_json_mean_the_same_dh_arm(tmp_path):
    """Degrees are converted, defaults filled in, and both formats give the DH arm built directly."""
    (tmp_path / "arm.toml").write_text(
        'name = "my-arm"\nfailures = 1\n\n[dh]\nd = [0, 0, 0, 0, 0]\na = [1, 1, 1, 1, 1]\n'
        "alpha_deg = [90, 0, 90, 0, 0]\n"
    )
    (tmp_path / "arm.json").write_text(
        json.dumps({"dh": {"d": [0] * 5, "a": [1] * 5, "alpha_deg": [90, 0, 90, 0, 0], "offset": None}})
    )
    direct = ftws.DH(d=[0] * 5, a=[1] * 5, alpha=[math.pi / 2, 0, math.pi / 2, 0, 0])
    toml_entry, json_entry = ftws.resolve(str(tmp_path / "arm.toml")), ftws.resolve(str(tmp_path / "arm.json"))
    assert toml_entry.name == "my-arm" and json_entry.name == "arm"
    for entry in (toml_entry, json_entry):
        assert entry.failures == 1 and entry.robot.task == "position"
        assert_close(entry.robot.alpha, direct.alpha, atol=1e-15)
        q = np.random.default_rng(0).uniform(-3, 3, (4, 5))
        assert_close(ftws.jacobian(entry.robot, q), ftws.jacobian(direct, q), atol=1e-15)


def test_planar_file(tmp_path):
    path = tmp_path / "three.toml"
    path.write_text("failures = 1\ndesign_q = [0.0, 1.0, 2.0]\n[planar]\nlengths = [2, 1.5, 0.5]\n")
    entry = ftws.resolve(str(path))
    assert entry.name == "three" and entry.design_q == (0.0, 1.0, 2.0)
    assert_close(entry.robot.lengths, [2, 1.5, 0.5])


BAD_FILES = [
    ("bad.json", "[1, 2]", "top level"),
    ("bad.json", '{"planar": ', "not valid JSON"),
    ("bad.toml", "planar = [", "not valid TOML"),
    ("bad.json", '{"planar": {"lengths": [1, 1, 1]}, "colour": 2}', "colour"),
    ("bad.json", '{"failures": 1}', "'dh' or 'planar'"),
    ("bad.json", '{"planar": {"lengths": [1, 1]}, "dh": {}}', "got both"),
    ("bad.json", '{"planar": {}}', "planar.lengths"),
    ("bad.json", '{"planar": {"lengths": "1,1"}}', "planar.lengths"),
    ("bad.json", '{"planar": {"lengths": [1, "x", 1]}}', r"planar.lengths\[1\]"),
    ("bad.json", '{"planar": {"lengths": [1, -1, 1]}}', "planar: link lengths must be >= 0"),
    ("bad.json", '{"planar": {"lengths": [1, 1, 1], "width": 2}}', "planar.width"),
    ("bad.json", '{"planar": {"lengths": [1, 1, 1]}, "failures": 2}', "failures must be between 1"),
    ("bad.json", '{"planar": {"lengths": [1, 1]}}', "not redundant: 2 joints for a 2-dimensional task"),
    ("bad.json", '{"planar": {"lengths": [1, 1, 1]}, "failures": "one"}', "failures must be an integer"),
    ("bad.json", '{"planar": {"lengths": [1, 1, 1]}, "task": "grasp"}', "grasp"),
    ("bad.json", '{"planar": {"lengths": [1, 1, 1]}, "design_q": [0, 1]}', "design_q must have 3"),
    ("bad.json", '{"planar": {"lengths": [1, 1, 1]}, "k_opt": NaN}', "k_opt"),
    ("bad.json", '{"planar": {"lengths": [1, 1, 1]}, "name": 7}', "name must be a string"),
    ("bad.json", '{"dh": {"a": [1], "alpha": [0]}}', "dh.d is missing"),
    ("bad.json", '{"dh": {"d": [0, 0, 0, 0], "a": [1, 1, 1, 1]}}', "dh.alpha"),
    ("bad.json", '{"dh": {"d": [0, 0, 0, 0], "a": [1, 1, 1], "alpha": [0, 0, 0, 0]}}', "dh.a must have 4"),
    (
        "bad.json",
        '{"dh": {"d": [0, 0, 0, 0], "a": [1, 1, 1, 1], "alpha": [0, 0, 0, 0], "alpha_deg": [0, 0, 0, 0]}}',
        "not both",
    ),
    (
        "bad.json",
        '{"dh": {"d": [0, 0, 0, 0], "a": [1, 1, 1, 1], "alpha": [0, 0, 0, 0], "prismatic": [1, 0, 0, 0]}}',
        "dh.prismatic",
    ),
    (
        "bad.json",
        '{"dh": {"d": [0, 0, 0, 0], "a": [1, 1, 1, 1], "alpha": [0, 0, 0, 0], '
        '"prismatic": [true, false, false, false]}}',
        "prismatic_range",
    ),
    (
        "bad.json",
        '{"dh": {"d": [0, 0, 0, 0], "a": [1, 1, 1, 1], "alpha": [0, 0, 0, 0]}, "task": "full"}',
        "length_scale",
    ),
    (
        "bad.json",
        '{"dh": {"d": [0, 0, 0, 0], "a": [1, 1, 1, 1], "alpha": [0, 0, 0, 0]}, "length_scale": -1}',
        "length_scale must be a finite number > 0",
    ),
    ("bad.json", b"\xff\xfe", "not valid JSON"),
]


@pytest.mark.parametrize("filename, text, match", BAD_FILES)
def test_malformed_files_name_the_file_and_the_problem(tmp_path, filename, text, match):
    path = tmp_path / filename
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ValueError, match=match) as info:
        ftws.resolve(str(path))
    assert str(path) in str(info.value)


def test_missing_or_unsupported_files(tmp_path):
    with pytest.raises(ValueError, match="cannot read") as info:
        ftws.resolve(str(tmp_path / "missing.toml"))
    assert "missing.toml" in str(info.value)
    yaml = tmp_path / "arm.yaml"
    yaml.write_text("planar: [1, 1, 1]")
    with pytest.raises(ValueError, match=".json or .toml"):
        ftws.resolve(str(yaml))
    with pytest.raises(ValueError, match=".json or .toml"):
        ftws.write_robot_file("equal-3r", tmp_path / "arm.yaml")
