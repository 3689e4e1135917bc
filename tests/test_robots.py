"""The robot descriptions: one place for every robot-specific name, and the generated G1 model."""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from dbfc_gym.errors import ConfigurationError
from dbfc_gym.model import g1_mjcf
from dbfc_gym.model.robots import G1, ROBOTS, robot_spec

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTIONS = {"dbfc_gym/model/robots.py", "dbfc_gym/model/g1_mjcf.py", "dbfc_gym/model/g1_keyframes.py"}
"""Where robot-specific names may appear: the descriptions and the G1 generator."""


def _robot_names() -> set[str]:
    names = set()
    for spec in ROBOTS.values():
        names |= {spec.root_body, spec.torso_frame, spec.torso_body, spec.push_body, spec.floor, *spec.hands}
        names |= {spec.stand_keyframe, spec.hold_keyframe, *spec.sole_sites}
    return names


def test_no_robot_specific_name_outside_the_descriptions() -> None:
    names = _robot_names()
    offenders = []
    for folder in ("dbfc_gym", "envs", "agents", "benchmarks"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = str(path.relative_to(ROOT))
            if rel in DESCRIPTIONS:
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names:
                    offenders.append(f"{rel}:{node.lineno} {node.value!r}")
    assert not offenders, "robot-specific names outside the robot descriptions:\n" + "\n".join(offenders)


def test_unknown_robot_is_a_clear_error() -> None:
    assert robot_spec("g1") is G1
    with pytest.raises(ConfigurationError, match="unknown robot"):
        robot_spec("atlas")


def test_g1_model_is_flat_torque_controlled_and_frictionless() -> None:
    text = G1.xml_path.read_text()
    assert not re.search(r"<(include|default|mesh)\b|class=", text)
    model = mujoco.MjModel.from_xml_path(str(G1.xml_path))
    assert (model.nq, model.nv, model.nu) == (36, 35, 29)
    assert float(np.sum(model.body_mass)) == pytest.approx(33.34, abs=0.01)
    assert model.opt.timestep == 0.002 and model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    np.testing.assert_array_equal(model.dof_frictionloss, 0.0)
    # Torque motors: gear 1, no bias, ctrl limited to the joint's actuator force range.
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)
    np.testing.assert_array_equal(model.actuator_biasprm, 0.0)
    np.testing.assert_array_equal(model.actuator_ctrlrange, model.jnt_actfrcrange[model.actuator_trnid[:, 0]])
    legs = model.actuator_ctrlrange[:6, 1]
    np.testing.assert_array_equal(legs, [88, 139, 88, 139, 50, 50])


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_keyframes_put_the_soles_flat_on_the_floor(name: str) -> None:
    spec = ROBOTS[name]
    model = mujoco.MjModel.from_xml_path(str(spec.xml_path))
    data = mujoco.MjData(model)
    for key in (spec.stand_keyframe, spec.hold_keyframe):
        mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
        mujoco.mj_forward(model, data)
        for site in spec.sole_sites:
            assert abs(data.site(site).xpos[2]) < 1e-5
            assert data.site(site).xmat[8] > 1.0 - 1e-9  # z axis up: the sole is flat
        soles = np.array([data.site(s).xpos for s in spec.sole_sites])
        assert np.all(np.abs(data.subtree_com[0][:2] - soles[:, :2].mean(axis=0)) < 0.05)


@pytest.mark.skipif(
    importlib.util.find_spec(g1_mjcf.SOURCE_PACKAGE) is None, reason="the G1 source package is not installed"
)
def test_g1_asset_regenerates_byte_identical_from_its_source() -> None:
    assert g1_mjcf.regenerates_identically()
