"""movingmass view: what it would open (the viewer itself needs a display)."""

import shutil
import subprocess
import sys

import numpy as np
import pytest

from movingmass.cli.view import prepare
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.plugin import load
from movingmass.scenario import load_scenario

pytestmark = pytest.mark.skipif(not load(), reason="needs the native plugin")


def test_model_name_opens_the_scene_at_home_as_plain_mujoco_loads_it():
    m, d, control = prepare("movingmass")
    assert control is None and m.nplugin == 1 and m.ncam >= 3
    np.testing.assert_array_equal(d.qvel, m.key_qvel[0])


def test_scenario_opens_at_its_initial_state_with_its_controller(tmp_path):
    path = "renders/scenarios/stable_descent.json"
    m, d, control = prepare(path)
    s = load_scenario(path)
    got = VehicleLayout(m).get_state(d)
    np.testing.assert_allclose(got.mass_position, s.initial.mass_position, rtol=0, atol=1e-15)
    np.testing.assert_allclose(control(0.0, got), -np.asarray(s.controller.K) * got.mass_position)


def test_bad_targets_and_no_display_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no model named 'nope'"):
        prepare("nope")
    env = {"PATH": "/usr/bin:/bin", "MUJOCO_GL": "egl"}   # no DISPLAY
    out = subprocess.run([sys.executable, "-m", "movingmass", "view"], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2 and "cannot open MuJoCo's viewer here" in out.stderr


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="needs Xvfb (Debian's xvfb) for a display")
def test_viewer_opens_on_a_virtual_display_and_a_signal_closes_it(tmp_path):
    """Under Xvfb the viewer opens and keeps running (here 8 s) until SIGTERM ends it at once."""
    import os
    import signal
    import time
    xvfb = subprocess.Popen(["Xvfb", ":77", "-screen", "0", "1024x768x24"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        env = {**os.environ, "DISPLAY": ":77", "MUJOCO_GL": "egl"}
        view = subprocess.Popen([sys.executable, "-m", "movingmass", "view",
                                 "renders/scenarios/stable_descent.json"], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        time.sleep(8.0)
        assert view.poll() is None, view.communicate()[1].decode()   # still open
        view.send_signal(signal.SIGTERM)
        view.wait(timeout=10)
        assert view.returncode == -signal.SIGTERM
    finally:
        xvfb.kill()


@pytest.mark.parametrize("target", [None, "movingmass", "glider", "renders/scenarios/stable_descent.json",
                                    "renders/scenarios/rogue_glide.json"])
def test_the_viewer_opens_on_the_tracking_camera(target):
    """Issue 18 item 26: MuJoCo's viewer opens on visual/global cameraid; at -1 (the free camera)
    it stayed where the hull started, and after 25 s showed only the seabed."""
    import mujoco
    m, _, _ = prepare(target)
    assert m.vis.global_.cameraid == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "follow") >= 0
    follow = m.vis.global_.cameraid
    assert m.cam_mode[follow] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM   # it follows the hull
