"""The native plugin movingmass.hydrodynamics (mjplugin/): configuration from the model only (no
state behind mjData::plugin_data), refusals, and the optional terms (current, damping, lift/drag,
buoyancy engine) against numpy twins written here from mjplugin/README.md's equations.

- pickled MjData (original deleted), and the copy stepped in child processes ("spawn", "fork"):
  bit-identical to an untouched copy; the risky runs are subprocesses, so a crash is a failure;
- mujoco.rollout over two models of different hull size: each bit-identical to serial stepping;
- one instance on two bodies, and every bad value of every new attribute, refused at compile;
- each new term: qfrc_passive(with) - qfrc_passive(without) = the twin's wrench, ~1e-12 relative;
- every new attribute absent: the forces and accelerations of the plugin before these terms
  existed, bit for bit; a vehicle drifting with the current feels buoyancy only.

Tolerances: the twins do the plugin's arithmetic in another order; both are within a few ulp of
the largest number that enters a result, so 1e-12 of that scale leaves a ~100x margin.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import movingmass  # noqa: E402,F401  (loads the plugin library)
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

ROUND_OFF = 1e-12
PLUGIN = "movingmass.hydrodynamics"
LIBRARY = "libmovingmass_hydro" + (".dylib" if sys.platform == "darwin" else ".so")


def _library() -> Path:
    return Path(movingmass.__file__).resolve().parent / LIBRARY


def _registered() -> bool:
    try:
        compile_model(hull_xml({"density": "1025"}))
        return True
    except ValueError as err:
        if "unrecognized plugin" in str(err) or "unknown plugin" in str(err):
            return False
        raise


@pytest.fixture(scope="module", autouse=True)
def plugin_loaded():
    if os.environ.get("MOVINGMASS_NO_PLUGIN", "").strip() not in ("", "0"):
        pytest.skip("MOVINGMASS_NO_PLUGIN is set")
    if not _registered():  # the package's loader may be mid-move; load the library directly
        if not _library().is_file():
            pytest.fail(f"the native plugin is not built: {_library()}")
        mujoco.mj_loadPluginLibrary(str(_library()))
    assert _registered()


# ----- MJCF (mjplugin/README.md's snippet) ------------------------------------------------------

def _num(x) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(x))


def _upper21(theta) -> np.ndarray:
    return np.array([theta[r, c] for r in range(6) for c in range(r, 6)])


def random_theta(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(6, 6))
    return a @ a.T * 5.0 + np.diag([1.0, 2.0, 3.0, 20.0, 30.0, 40.0])


THETA = random_theta(7)
TODAY = {"density": "1025", "volume": "0.0706858347", "centre": "0.01 -0.02 0.03",
         "added_inertia": _num(_upper21(THETA))}  # explicit numbers: the twins know them

SITE_POS = (0.1, -0.02, 0.3)
ENGINE = ('<general name="engine" dyntype="integrator" site="tank" gainprm="0" '
          'ctrllimited="true" ctrlrange="-0.001 0.001" actlimited="true" '
          'actrange="-0.005 0.005"/>')


def hull_xml(config: dict, size=(0.15, 0.15, 0.75), actuators: str = "", site: bool = True,
             extra_bodies: str = "", plugin_tag: str = '<plugin instance="hull_hydro"/>',
             flags: str = "") -> str:
    keys = "".join(f'<config key="{k}" value="{v}"/>' for k, v in config.items())
    site_xml = f'<site name="tank" pos="{_num(SITE_POS)}"/>' if site else ""
    return f"""
<mujoco model="hull">
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">{flags}</option>
  <extension>
    <plugin plugin="{PLUGIN}">
      <instance name="hull_hydro">{keys}</instance>
    </plugin>
  </extension>
  <worldbody>
    <body name="hull">
      <freejoint/>
      {plugin_tag}
      <geom type="ellipsoid" size="{_num(size)}" contype="0" conaffinity="0"/>
      <inertial pos="0 0 0.01" mass="62.45" diaginertia="7.31 7.31 0.562"/>
      {site_xml}
      <body name="mass">
        <inertial pos="0 0 0" mass="10" diaginertia="1e-6 1e-6 1e-6"/>
        <joint name="mx" type="slide" axis="1 0 0"/>
        <joint name="mz" type="slide" axis="0 0 1"/>
        <site name="mass_site"/>
      </body>
    </body>
    {extra_bodies}
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>"""


def compile_model(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


def random_state(m, d, rng, wind_scale: float = 0.0) -> None:
    q = rng.normal(size=4)
    d.qpos[:] = 0
    d.qpos[0:3] = rng.normal(size=3)
    d.qpos[3:7] = q / np.linalg.norm(q)
    d.qpos[7:9] = rng.uniform(-0.1, 0.1, size=2)
    d.qvel[:] = rng.normal(size=m.nv) * 0.5
    if m.na:
        d.act[:] = rng.uniform(-0.005, 0.005, size=m.na)
    m.opt.wind[:] = rng.normal(size=3) * wind_scale


# ----- numpy twins of the equations (mjplugin/README.md), independent of the C code --------------

def relative(qvel, R, wind):
    """xi_r = (Omega, v_r), v_r = R^T (v_w - c)."""
    return qvel[3:6], R.T @ (qvel[0:3] - wind)


def twin_ideal(theta, om, v):
    mom = theta @ np.r_[om, v]
    jd = theta @ np.r_[np.zeros(3), np.cross(om, v)]
    tau = np.cross(mom[:3], om) + np.cross(mom[3:], v) + jd[:3]
    f = np.cross(mom[3:], om) + jd[3:]
    return tau, f


def twin_buoyancy(rho, vol, centre, g, R):
    F = -rho * vol * np.asarray(g)
    return F, np.cross(centre, R.T @ F)


def twin_damping(dl, dq, om, v):
    nu = np.r_[om, v]
    w = -dl * nu - dq * np.abs(nu) * nu
    return w[:3], w[3:]


K_NAMES = ("K_D0", "K_D", "K_beta", "K_L0", "K_L", "K_MR", "K_p", "K_M0", "K_M", "K_q", "K_MY",
           "K_r")


ALPHA_RANGE = (np.pi / 6, 5 * np.pi / 18)   # the plugin's default alpha_range, beta_range: 30, 50 deg
BETA_RANGE = (np.pi / 6, 5 * np.pi / 18)


def twin_weight(x, start, end):
    """Leonard & Graver's share (docs/hydrodynamics.md section 7): 1, then 1 - (35 t^4 - 84 t^5 +
    70 t^6 - 20 t^7), then 0, with t = (|x| - start) / (end - start)."""
    t = min(max((abs(x) - start) / (end - start), 0.0), 1.0)
    return 1 - (35 * t ** 4 - 84 * t ** 5 + 70 * t ** 6 - 20 * t ** 7)


def twin_lift(K, fax, nax, om, v, alpha_range=ALPHA_RANGE, beta_range=BETA_RANGE):
    sax = np.cross(nax, fax)
    vf, vs, vn = v @ fax, v @ sax, v @ nax
    V = np.sqrt(vf ** 2 + vs ** 2 + vn ** 2)
    if V == 0:
        return np.zeros(3), np.zeros(3)
    a = np.arctan2(vn, vf)
    b = np.arcsin(np.clip(vs / V, -1, 1))
    rbc = np.array([[np.cos(a) * np.cos(b), -np.cos(a) * np.sin(b), -np.sin(a)],
                    [np.sin(b), np.cos(b), 0.0],
                    [np.sin(a) * np.cos(b), -np.sin(a) * np.sin(b), np.cos(a)]])
    rates = np.array([om @ fax, om @ sax, om @ nax])
    # Leonard & Graver's
    D = (K["K_D0"] + K["K_D"] * a ** 2) * V ** 2
    SF = K["K_beta"] * b * V ** 2
    L = (K["K_L0"] + K["K_L"] * a) * V ** 2
    T1 = (K["K_MR"] * b + K["K_p"] * rates[0]) * V ** 2
    T2 = (K["K_M0"] + K["K_M"] * a + K["K_q"] * rates[1]) * V ** 2
    T3 = (K["K_MY"] * b + K["K_r"] * rates[2]) * V ** 2
    Fc = rbc @ np.array([-D, SF, -L])
    Tc = rbc @ np.array([T1, T2, T3])
    # the full envelope, in the flow frame
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    D = (K["K_D0"] + K["K_D"] * sa ** 2 * cb ** 2) * V ** 2
    SF = K["K_beta"] * sb * cb * V ** 2
    L = cb ** 2 * ca * (K["K_L0"] + K["K_L"] * sa * cb) * V ** 2
    T = [K["K_MR"] * sb * V ** 2, cb ** 2 * (K["K_M0"] * ca + K["K_M"] * sa) * V ** 2,
         K["K_MY"] * sb * cb * V ** 2]
    Fe = rbc @ np.array([-D, SF, -L])
    Te = rbc @ np.array(T) + np.array([K["K_p"], K["K_q"], K["K_r"]]) * rates * V ** 2
    w = twin_weight(a, *alpha_range) * twin_weight(b, *beta_range)
    basis = np.stack([fax, sax, nax])  # rows f, s, n
    return basis.T @ (w * Tc + (1 - w) * Te), basis.T @ (w * Fc + (1 - w) * Fe)


def to_qfrc(R, tau, f):
    """A body wrench (tau, f) about the body origin as the free joint's generalized force."""
    return np.r_[R @ f, tau]


def random_axes(rng):
    fax = rng.normal(size=3)
    fax /= np.linalg.norm(fax)
    nax = rng.normal(size=3)
    nax -= (nax @ fax) * fax
    nax /= np.linalg.norm(nax)
    return fax, nax


def random_lift(rng) -> dict:
    return {k: rng.normal() * 10 for k in K_NAMES}


# ----- (i) pickles and child processes: no state behind pointers --------------------------------

_CHILD = r'''
import os, pickle, sys
os.environ.setdefault("MUJOCO_GL", "egl")
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
import numpy as np
import movingmass
import mujoco
if not os.environ.get("TPC_SKIP_LOAD"):
    try:
        mujoco.MjModel.from_xml_string(XML)
    except ValueError:
        mujoco.mj_loadPluginLibrary(LIB)
NSTEP = 200

def step(m, d):
    for _ in range(NSTEP):
        mujoco.mj_step(m, d)
    return np.concatenate([d.qpos, d.qvel, d.act, d.qacc, d.qfrc_passive])

def child(payload):
    import mujoco as mj
    try:
        mj.MjModel.from_xml_string(XML)
    except ValueError:
        mj.mj_loadPluginLibrary(LIB)
    m, d = pickle.loads(payload)
    return step(m, d)

def main():
    m = mujoco.MjModel.from_xml_string(XML)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    q = rng.normal(size=4)
    d.qpos[3:7] = q / np.linalg.norm(q)
    d.qvel[:] = rng.normal(size=m.nv) * 0.5
    d.act[:] = 0.002
    d.ctrl[:] = 0.0005
    mujoco.mj_forward(m, d)
    untouched = pickle.loads(pickle.dumps(d))
    copy = pickle.loads(pickle.dumps(d))
    payload = pickle.dumps((m, d))
    del d
    import gc; gc.collect()
    junk = [mujoco.MjData(m) for _ in range(3)]  # reuse the freed memory
    expect = step(m, untouched)
    got = step(m, copy)
    assert np.array_equal(got, expect), ("pickled copy", np.abs(got - expect).max())
    for method in sys.argv[1:]:
        ctx = mp.get_context(method)
        # (a worker that dies raises BrokenProcessPool here instead of hanging like mp.Pool)
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
            got = pool.submit(child, payload).result(timeout=120)
        assert np.array_equal(got, expect), (method, np.abs(got - expect).max())
    print("OK", *sys.argv[1:])

if __name__ == "__main__":
    main()
'''


@pytest.mark.parametrize("methods", [(), ("spawn",), ("fork",)], ids=["same", "spawn", "fork"])
def test_pickled_data_steps_like_an_untouched_copy(tmp_path, methods):
    if "fork" in methods and sys.platform != "linux":
        pytest.skip("fork is only safe on Linux")
    cfg = dict(TODAY, damping_linear="1 2 3 4 5 6", K_D0="3", K_L="20", engine="engine")
    script = tmp_path / "child.py"
    script.write_text(f"XML = {hull_xml(cfg, actuators=ENGINE)!r}\nLIB = {str(_library())!r}\n"
                      + _CHILD)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    run = subprocess.run([sys.executable, str(script), *methods], capture_output=True, text=True,
                         timeout=240, env=env)
    assert run.returncode == 0 and "OK" in run.stdout, (run.returncode, run.stdout, run.stderr)


# ----- (ii) one rollout over two models: each uses its own configuration ------------------------

@pytest.mark.parametrize("config", ["auto", "explicit"])
def test_rollout_over_two_models_uses_each_models_config(config):
    from mujoco import rollout

    def cfg(vol):
        if config == "auto":
            return {"density": "1025", "damping_quadratic": "1 1 1 10 10 10"}
        return dict(TODAY, volume=repr(vol), damping_quadratic="1 1 1 10 10 10")

    m_a = compile_model(hull_xml(cfg(0.07), size=(0.15, 0.15, 0.75)))
    m_b = compile_model(hull_xml(cfg(0.09), size=(0.2, 0.25, 0.6)))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    rng = np.random.default_rng(5)
    states = []
    for m in (m_a, m_b):
        d = mujoco.MjData(m)
        random_state(m, d, rng)
        s = np.zeros(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, s, spec)
        states.append(s)
    states = np.array(states)
    nstep = 100
    out, _ = rollout.rollout([m_a, m_b], [mujoco.MjData(m_a)], states, nstep=nstep)
    for k, m in enumerate((m_a, m_b)):
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, states[k], spec)
        for _ in range(nstep):
            mujoco.mj_step(m, d)
        s = np.zeros(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, s, spec)
        assert np.array_equal(out[k, -1], s), (k, np.abs(out[k, -1] - s).max())
    assert not np.array_equal(out[0, -1], out[1, -1])


# ----- (iii), (iv) refusals -----------------------------------------------------------------------

TWO_BODIES = ('<body name="hull2" pos="3 0 0"><freejoint/><plugin instance="hull_hydro"/>'
              '<geom type="ellipsoid" size="0.15 0.15 0.75" contype="0" conaffinity="0"/>'
              '<inertial pos="0 0 0.01" mass="62.45" diaginertia="7.31 7.31 0.562"/>'
              '<body><inertial pos="0 0 0" mass="10" diaginertia="1e-6 1e-6 1e-6"/>'
              '<joint type="slide" axis="1 0 0"/></body></body>')


def test_one_instance_on_two_bodies_is_refused():
    with pytest.raises(ValueError, match="instance 'hull_hydro' is attached to bodies 'hull' and "
                                         "'hull2'; give each hull its own instance"):
        compile_model(hull_xml(TODAY, extra_bodies=TWO_BODIES))


def _engine(**kw) -> str:
    attrs = dict(name="engine", dyntype="integrator", site="tank", gainprm="0",
                 ctrllimited="true", ctrlrange="-0.001 0.001", actlimited="true",
                 actrange="-0.005 0.005")
    attrs.update(kw)
    return "<general " + " ".join(f'{k}="{v}"' for k, v in attrs.items() if v is not None) + "/>"


BAD = {
    # damping
    "damping negative": (dict(damping_linear="1 1 1 -1 1 1"), {},
                         r"damping_linear must be 6 finite numbers in \[0, 1e\+12\]"),
    "damping quadratic negative": (dict(damping_quadratic="0 0 0 0 0 -1e-3"), {},
                                   "damping_quadratic must be 6 finite numbers"),
    "damping wrong count": (dict(damping_linear="1 2 3"), {}, "damping_linear must be 6"),
    "damping nan": (dict(damping_linear="1 1 nan 1 1 1"), {}, "damping_linear must be 6"),
    "damping inf": (dict(damping_quadratic="1 1 inf 1 1 1"), {}, "damping_quadratic must be 6"),
    "damping huge": (dict(damping_linear="1 1 1e300 1 1 1"), {}, "damping_linear must be 6"),
    # axes
    "forward not unit": (dict(forward_axis="1 0.1 0"), {},
                         "forward_axis .* and down_axis .* must be orthonormal"),
    "down not unit": (dict(down_axis="0 0 2"), {}, "must be orthonormal"),
    "axes parallel": (dict(down_axis="1 0 0"), {}, "must be orthonormal"),
    "axes not orthogonal": (dict(forward_axis="0.6 0 0.8", down_axis="0 0.6 0.8"), {},
                            "must be orthonormal"),
    "axis wrong count": (dict(forward_axis="1 0"), {}, "forward_axis must be 3 finite numbers"),
    "axis nan": (dict(down_axis="0 nan 1"), {}, "down_axis must be 3 finite numbers"),
    # lift/drag coefficients
    "K_D0 nan": (dict(K_D0="nan"), {}, "K_D0 must be 1 finite number"),
    "K_L inf": (dict(K_L="inf"), {}, "K_L must be 1 finite number"),
    "K_r huge": (dict(K_r="1e300"), {}, r"K_r must be 1 finite number in \[-1e\+12, 1e\+12\]"),
    "K_beta two numbers": (dict(K_beta="1 2"), {}, "K_beta must be 1 finite number"),
    "K_MY not a number": (dict(K_MY="big"), {}, 'K_MY must be .* got "big"'),
    # where Leonard & Graver's form holds
    "alpha_range one number": (dict(alpha_range="0.3"), {}, r"alpha_range must be 2 finite numbers"),
    "alpha_range past pi": (dict(alpha_range="0.3 3.2"), {},
                            r"alpha_range must be 2 finite numbers in \[0, 3.14159\] \[rad\]"),
    "alpha_range negative": (dict(alpha_range="-0.1 0.5"), {}, "alpha_range must be 2 finite"),
    "alpha_range reversed": (dict(alpha_range="0.5 0.3"), {},
                             'alpha_range "0.5 0.3": the start must be below the end'),
    "alpha_range empty blend": (dict(alpha_range="0.5 0.5"), {}, "the start must be below the end"),
    "beta_range past pi/2": (dict(beta_range="0.3 1.6"), {},
                             r"beta_range must be 2 finite numbers in \[0, 1.5708\] \[rad\]"),
    "beta_range nan": (dict(beta_range="nan 1"), {}, "beta_range must be 2 finite numbers"),
    # engine
    "engine unknown": (dict(engine="pump"), {}, 'engine "pump": no actuator of that name'),
    "engine with force": (dict(engine="engine"), dict(actuators=_engine(gainprm="1")),
                          'engine "engine": the actuator must produce no force'),
    "engine with bias": (dict(engine="engine"),
                         dict(actuators=_engine(biastype="affine", biasprm="0 0 -1")),
                         "must produce no force"),
    "engine not integrator": (dict(engine="engine"),
                              dict(actuators=_engine(dyntype="none", actlimited=None,
                                                     actrange=None)),
                              'dyntype="integrator" with exactly one activation'),
    "engine on a joint": (dict(engine="engine"),
                          dict(actuators=_engine(site=None, joint="mx")),
                          "must act on a site of the hull body"),
    "engine site off the hull": (dict(engine="engine"),
                                 dict(actuators=_engine(site="mass_site")),
                                 "must act on a site of the hull body"),
    # overflow and underflow of the ideal-fluid numbers
    "density 1e308": (dict(density="1e308"), {}, "density = 1e\\+308 kg/m\\^3 is beyond the bound"),
    "density inf": (dict(density="inf"), {}, "density must be one positive number"),
    "density tiny": (dict(density="1e-200"), {},
                     "density = 1e-200 kg/m\\^3 and volume .* give a displaced mass"),
    "volume tiny": (dict(volume="1e-200"), {}, r"volume = 1e-200 m\^3 is outside"),
    "volume huge": (dict(volume="1e300"), {}, r"volume = 1e\+300 m\^3 is outside"),
    "volume nan": (dict(volume="nan"), {}, "volume must be one positive number"),
    "centre huge": (dict(centre="1e300 0 0"), {}, "centre .* each coordinate must satisfy"),
    "centre inf": (dict(centre="0 inf 0"), {}, "centre must be 3 numbers"),
    "auto volume, semi-axes 1e-160": (dict(volume="auto"), dict(size=(1e-160,) * 3),
                                      'volume="auto": the ellipsoid\'s semi-axes .* give V = 0'),
    "auto added inertia, semi-axes 1e-45": (
        dict(volume="0.07", added_inertia="auto"), dict(size=(1e-45, 2e-45, 3e-45)),
        'added_inertia="auto": .* give Theta entry .* not finite or below 1e-150'),
    "auto, semi-axes 1e200": (dict(volume="auto"), dict(size=(1e200,) * 3),
                              r"semi-axes .* must be in \(0, 1e\+06\] m"),
    # Entries past 1e36 (the scenario's bound) are refused before the eigenvalue test; at the
    # bound the test is still the scaled one.
    "indefinite theta 1e160": (
        dict(added_inertia=_num(_upper21(np.diag([1e160, 1e160, 1e160, 1e160, 1e160, -1e160])))),
        {}, "added_inertia entries must be at most 1e\\+36 in magnitude, but entry \\(0, 0\\) is 1e\\+160"),
    "indefinite theta 1e36": (
        dict(added_inertia=_num(_upper21(np.diag([1e36, 1e36, 1e36, 1e36, 1e36, -1e36])))),
        {}, "added_inertia must be positive semi-definite, but its smallest eigenvalue is -1e\\+36"),
    "indefinite theta 1e36, 36 numbers": (
        dict(added_inertia=_num(np.diag([1e36, 1e36, 1e36, 1e36, 1e36, -1e36]))),
        {}, "added_inertia must be positive semi-definite"),
    "theta nan": (dict(added_inertia=" ".join(["nan"] * 21)), {}, "added_inertia must be numbers"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_values_are_refused_with_a_message(case):
    changes, kw, message = BAD[case]
    cfg = dict(TODAY, **changes)
    with pytest.raises(ValueError, match=message):
        compile_model(hull_xml(cfg, **kw))


def test_good_engine_and_axes_compile():
    cfg = dict(TODAY, forward_axis="0.6 0 0.8", down_axis="-0.8 0 0.6", engine=" engine ",
               damping_linear="0 0 0 0 0 0", K_D0="1e12")
    compile_model(hull_xml(cfg, actuators=_engine()))


# ----- (v) numpy twins of every new term -----------------------------------------------------------

def _pair(cfg_with, cfg_without, **kw):
    return compile_model(hull_xml(cfg_with, **kw)), compile_model(hull_xml(cfg_without, **kw))


def _passive(m, d_state, wind):
    m.opt.wind[:] = wind
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.act[:] = d_state
    mujoco.mj_forward(m, d)
    return d


def _check(diff, twin, total_scale, label, errors):
    scale = max(np.abs(twin).max(), total_scale)
    err = np.abs(diff - twin).max() / scale
    errors.append(err)
    assert err <= ROUND_OFF, (label, err, diff, twin)


TERMS = ["damping", "lift", "engine", "current"]


@pytest.mark.parametrize("term", TERMS)
def test_new_term_matches_numpy_twin(term):
    rng = np.random.default_rng({"damping": 11, "lift": 12, "engine": 13, "current": 14}[term])
    errors = []
    for trial in range(20):
        dl = rng.uniform(0, 50, size=6)
        dq = rng.uniform(0, 50, size=6)
        fax, nax = random_axes(rng)
        K = random_lift(rng)
        kw = {"actuators": ENGINE}
        if term == "damping":
            extra = dict(damping_linear=_num(dl), damping_quadratic=_num(dq))
        elif term == "lift":
            extra = dict(forward_axis=_num(fax), down_axis=_num(nax),
                         **{k: repr(v) for k, v in K.items()})
        elif term == "engine":
            extra = dict(engine="engine")
        else:  # every term on; the "term" is the current itself
            extra = dict(damping_linear=_num(dl), damping_quadratic=_num(dq), forward_axis=_num(fax),
                         down_axis=_num(nax), engine="engine", **{k: repr(v) for k, v in K.items()})
        m_with = compile_model(hull_xml(dict(TODAY, **extra), **kw))
        m_without = compile_model(hull_xml(TODAY if term != "current" else dict(TODAY, **extra),
                                           **kw))
        d0 = mujoco.MjData(m_with)
        random_state(m_with, d0, rng)
        wind = rng.normal(size=3) * 0.7
        state = (d0.qpos.copy(), d0.qvel.copy(), d0.act.copy())
        a = _passive(m_with, state, wind)
        b = _passive(m_without, state, wind if term != "current" else np.zeros(3))
        R = a.xmat[1].reshape(3, 3)
        om, v = relative(a.qvel, R, wind)
        if term == "damping":
            twin = to_qfrc(R, *twin_damping(dl, dq, om, v))
        elif term == "lift":
            twin = to_qfrc(R, *twin_lift(K, fax, nax, om, v))
        elif term == "engine":
            F = -1025 * a.act[0] * m_with.opt.gravity
            twin = np.r_[F, np.cross(SITE_POS, R.T @ F)]
        else:
            om0, v0 = relative(a.qvel, R, np.zeros(3))
            twin = np.zeros(6)
            for sign, (o, vv) in ((1, (om, v)), (-1, (om0, v0))):
                twin += sign * (to_qfrc(R, *twin_ideal(THETA, o, vv))
                                + to_qfrc(R, *twin_damping(dl, dq, o, vv))
                                + to_qfrc(R, *twin_lift(K, fax, nax, o, vv)))
            # and the whole wrench at once: ideal + buoyancy + damping + lift + engine
            F = -1025 * a.act[0] * m_with.opt.gravity
            whole = (to_qfrc(R, *twin_ideal(THETA, om, v)) + to_qfrc(R, *twin_damping(dl, dq, om, v))
                     + to_qfrc(R, *twin_lift(K, fax, nax, om, v)) + np.r_[F, np.cross(SITE_POS, R.T @ F)])
            Fb, Tb = twin_buoyancy(1025, float(TODAY["volume"]), np.array([0.01, -0.02, 0.03]),
                                   m_with.opt.gravity, R)
            whole += np.r_[Fb, Tb]
            _check(a.qfrc_passive[:6], whole, np.abs(a.qfrc_passive).max(), "whole", errors)
        diff = a.qfrc_passive[:6] - b.qfrc_passive[:6]
        scale = max(np.abs(a.qfrc_passive).max(), np.abs(b.qfrc_passive).max())
        _check(diff, twin, scale, term, errors)
        assert np.array_equal(a.qfrc_passive[6:], b.qfrc_passive[6:])
    print(f"{term}: max relative error {max(errors):.2e}")


def test_lift_is_zero_at_zero_relative_speed_and_beta_is_clamped():
    """V = 0: every lift/drag term is 0 (no nan); v_r along the starboard axis: beta = pi/2."""
    K = {k: 1.0 for k in K_NAMES}
    cfg = dict(TODAY, **{k: "1" for k in K_NAMES})
    m_with, m_without = _pair(cfg, TODAY)
    for vel in ((0, 0, 0), (0, 3, 0), (0, -2, 0)):
        state = (np.r_[0, 0, 0, 1, 0, 0, 0, 0, 0], np.r_[vel, 0.1, 0.2, 0.3, 0, 0], np.zeros(0))
        a, b = _passive(m_with, state, np.zeros(3)), _passive(m_without, state, np.zeros(3))
        twin = to_qfrc(np.eye(3), *twin_lift(K, np.array([1.0, 0, 0]), np.array([0, 0, 1.0]),
                                             np.array([0.1, 0.2, 0.3]), np.array(vel, float)))
        diff = a.qfrc_passive[:6] - b.qfrc_passive[:6]
        assert np.all(np.isfinite(a.qfrc_passive))
        np.testing.assert_allclose(diff, twin, rtol=0, atol=ROUND_OFF * max(1, np.abs(twin).max()))


@pytest.mark.parametrize("ranges", [((0.1, 0.3), (0.2, 0.5)), ((0.0, np.pi), (0.0, np.pi / 2)),
                                    ((2.0, 3.0), (1.0, 1.5))])
def test_lift_at_every_angle_matches_its_twin_in_each_zone(ranges):
    """Configured ranges, velocities picked in each zone: Leonard & Graver's (|alpha| and |beta|
    below the starts), the blend, the full envelope (past an end), flow from behind (|alpha| near
    pi, either side of the cut), and purely sideways flow (beta = +-pi/2, alpha undefined)."""
    rng = np.random.default_rng(21)
    (a0, a1), (b0, b1) = ranges
    cfg = dict(TODAY, alpha_range=_num(ranges[0]), beta_range=_num(ranges[1]))
    errors = []
    for trial in range(40):
        K = random_lift(rng)
        fax, nax = random_axes(rng)
        extra = dict(forward_axis=_num(fax), down_axis=_num(nax), **{k: repr(v) for k, v in K.items()})
        m_with, m_without = _pair(dict(cfg, **extra), TODAY)
        sax = np.cross(nax, fax)
        zone = trial % 5
        if zone == 4:
            a, b = rng.uniform(-np.pi, np.pi), np.pi / 2 * rng.choice([-1, 1])
        else:
            lo_hi = [(0, a0), (a0, a1), (a1, np.pi), (np.pi - 1e-9, np.pi)][zone]
            a = rng.uniform(*lo_hi) * rng.choice([-1, 1])
            b = rng.uniform(*[(0, b0), (b0, b1), (0, np.pi / 2), (0, b0)][zone]) * rng.choice([-1, 1])
        V = rng.uniform(0.1, 2.0)
        v_body = V * (np.cos(a) * np.cos(b) * fax + np.sin(b) * sax + np.sin(a) * np.cos(b) * nax)
        om = rng.normal(size=3)
        state = (np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(m_with.nq - 7)], np.r_[v_body, om, np.zeros(m_with.nv - 6)],
                 np.zeros(m_with.na))
        x, y = _passive(m_with, state, np.zeros(3)), _passive(m_without, state, np.zeros(3))
        twin = to_qfrc(np.eye(3), *twin_lift(K, fax, nax, om, v_body, ranges[0], ranges[1]))
        _check(x.qfrc_passive[:6] - y.qfrc_passive[:6], twin,
               max(np.abs(x.qfrc_passive).max(), np.abs(y.qfrc_passive).max()), "lift zones", errors)
    print(f"lift zones: max relative error {max(errors):.2e}")


def test_engine_follows_the_gravity_flag():
    cfg = dict(TODAY, engine="engine")
    m_with = compile_model(hull_xml(cfg, actuators=ENGINE, flags='<flag gravity="disable"/>'))
    m_without = compile_model(hull_xml(TODAY, actuators=ENGINE,
                                       flags='<flag gravity="disable"/>'))
    state = (np.r_[0, 0, 0, 1, 0, 0, 0, 0, 0], np.r_[0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0, 0], [0.004])
    a, b = _passive(m_with, state, np.zeros(3)), _passive(m_without, state, np.zeros(3))
    assert np.array_equal(a.qfrc_passive, b.qfrc_passive)


# ----- (vi) every new attribute absent: the forces of the plugin before they existed --------------

# qfrc_passive and qacc of hull_xml(TODAY) at the state of _golden_state(), computed by the plugin
# as of commit 5e052b6 (before the current and the new terms), MuJoCo 4.0.1, Linux x86_64, -O2.
GOLDEN_QFRC = [
    '0x1.e37df08f072fep+0', '0x1.40005f7a1977ep+0', '0x1.62db06081dcfdp+9', '0x1.898c37679a86ep+4',
    '-0x1.379fc61348c11p+3', '-0x1.790350c9882acp+3', '0x0.0p+0', '0x0.0p+0',
]
GOLDEN_QACC = [
    '0x1.ac307132590b5p-5', '0x1.39d8a89e76680p-2', '0x1.dbc59805b8b00p-6', '0x1.33c1c7f6a22b2p+0',
    '-0x1.6ae15b8e31c8fp+0', '-0x1.b5629224b8f96p+0', '0x1.f46870fa7b66fp+1', '0x1.03a60d2cd2f6cp+1',
]


def _golden_state(m):
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2026)
    random_state(m, d, rng)
    return d


def test_absent_new_attributes_give_the_old_forces_bit_for_bit():
    """Zeros, default axes and no engine written explicitly = absent = the old plugin."""
    zero = dict(TODAY, damping_linear="0 0 0 0 0 0", damping_quadratic="0 0 0 0 0 0",
                forward_axis="1 0 0", down_axis="0 0 1", engine="", **{k: "0" for k in K_NAMES})
    m_old = compile_model(hull_xml(TODAY, actuators=ENGINE))
    m_zero = compile_model(hull_xml(zero, actuators=ENGINE))
    rng = np.random.default_rng(3)
    for _ in range(10):
        d = mujoco.MjData(m_old)
        random_state(m_old, d, rng)
        m_old.opt.wind[:] = 0
        state = (d.qpos.copy(), d.qvel.copy(), d.act.copy())
        a, b = _passive(m_old, state, np.zeros(3)), _passive(m_zero, state, np.zeros(3))
        assert np.array_equal(a.qfrc_passive, b.qfrc_passive)
        assert np.array_equal(a.qacc, b.qacc)
        # and the twin of the old equations (ideal fluid + buoyancy, no current)
        R = a.xmat[1].reshape(3, 3)
        om, v = relative(a.qvel, R, np.zeros(3))
        Fb, Tb = twin_buoyancy(1025, float(TODAY["volume"]), np.array([0.01, -0.02, 0.03]),
                               m_old.opt.gravity, R)
        twin = to_qfrc(R, *twin_ideal(THETA, om, v)) + np.r_[Fb, Tb]
        np.testing.assert_allclose(a.qfrc_passive[:6], twin, rtol=0,
                                   atol=ROUND_OFF * np.abs(a.qfrc_passive).max())


@pytest.mark.skipif(sys.platform != "linux" or platform.machine() != "x86_64",
                    reason="golden numbers are from Linux x86_64 (other compilers may fuse ops)")
def test_absent_new_attributes_equal_the_previous_plugin_golden_numbers():
    m = compile_model(hull_xml(TODAY, actuators=ENGINE))
    d = _golden_state(m)
    m.opt.wind[:] = 0
    mujoco.mj_forward(m, d)
    got_qfrc = [float(x).hex() for x in d.qfrc_passive]
    got_qacc = [float(x).hex() for x in d.qacc]
    assert got_qfrc == GOLDEN_QFRC
    assert got_qacc == GOLDEN_QACC


# ----- (vii) drifting with the current: buoyancy only ------------------------------------------

def test_vehicle_drifting_with_the_current_feels_buoyancy_only():
    rng = np.random.default_rng(17)
    fax, nax = random_axes(rng)
    cfg = dict(TODAY, damping_linear="5 5 5 50 50 50", damping_quadratic="1 1 1 100 100 100",
               forward_axis=_num(fax), down_axis=_num(nax),
               **{k: repr(v) for k, v in random_lift(rng).items()})
    m = compile_model(hull_xml(cfg))
    for _ in range(10):
        c = rng.normal(size=3)
        d = mujoco.MjData(m)
        random_state(m, d, rng)
        d.qvel[0:3] = c
        d.qvel[3:6] = 0
        m.opt.wind[:] = c
        mujoco.mj_forward(m, d)
        R = d.xmat[1].reshape(3, 3)
        Fb, Tb = twin_buoyancy(1025, float(TODAY["volume"]), np.array([0.01, -0.02, 0.03]),
                               m.opt.gravity, R)
        np.testing.assert_allclose(d.qfrc_passive[:6], np.r_[Fb, Tb], rtol=0,
                                   atol=ROUND_OFF * np.abs(Fb).max())
        assert np.all(d.qfrc_passive[6:] == 0)


# ----- the cache follows the model: edited attribute bytes and "auto" geoms are re-parsed ---------

def _forces(m, seed=23):
    d = mujoco.MjData(m)
    random_state(m, d, np.random.default_rng(seed))
    m.opt.wind[:] = 0
    mujoco.mj_forward(m, d)
    return np.concatenate([d.qfrc_passive, d.qacc])


def test_edited_model_is_reparsed():
    """Changing a model after it has been stepped (its density bytes, its ellipsoid's size for
    "auto") gives exactly the forces of a model compiled with the new values: the per-thread
    cache compares the attribute bytes and the geom it was derived from, not just the pointer."""
    m = compile_model(hull_xml({"density": "1025"}))
    before = _forces(m)
    m.plugin_attr[:4] = np.frombuffer(b"1035", dtype=np.uint8)
    assert np.array_equal(_forces(m), _forces(compile_model(hull_xml({"density": "1035"}))))
    m.geom_size[0] = (0.2, 0.15, 0.7)
    edited = _forces(m)
    fresh = _forces(compile_model(hull_xml({"density": "1035"}, size=(0.2, 0.15, 0.7))))
    assert np.array_equal(edited, fresh)
    assert not np.array_equal(edited, before)
