"""One description of a control surface (rudder, elevator, wing) and where a model carries it.

A :class:`SurfaceDescription` holds what the force of one lifting surface needs: its axes and
the force coefficients of the hull's lift/drag model (docs/hydrodynamics.md, section 12), in the
frame of the surface's own body, a child of the hull (the body's origin is the surface's point;
a hinge on that body, through its origin, is the deflection). Like
:class:`~movingmass.mujoco.hydro.HydroDescription` it is validated once, in its constructor, and
written in one format, ``key -> value`` strings named like the attributes of the native plugin
``movingmass.surface`` (mjplugin/README.md, "Control surfaces"), with two carriers:

* the plugin backend: the ``<config>`` of a ``movingmass.surface`` instance on the surface body;
* the callback backend: the same pairs as ``key=value;key=value`` in a custom text
  ``movingmass_surface:<surface body>``.

:func:`model_surfaces` reads either back from a compiled model.
"""

from __future__ import annotations

import dataclasses
import functools
import re
from typing import NamedTuple

import mujoco
import numpy as np

from movingmass.errors import short as _short
from movingmass.mujoco.hydro import (_DECIMAL, COEFFICIENTS, _plugin_config, check_lift_drag,
                                     lift_drag_config, text_config)
from movingmass.params import ALPHA_RANGE, BETA_RANGE, SURFACE_COEFFICIENTS

__all__ = ["PLUGIN_NAME", "TEXT_PREFIX", "FORCE_COEFFICIENTS", "ATTRIBUTES", "SurfaceDescription",
           "SurfaceBody", "model_surfaces", "is_surface_body", "add_surfaces", "surfaces_to_texts",
           "xml_surfaces_to_texts", "write_template_surfaces"]

PLUGIN_NAME = "movingmass.surface"
TEXT_PREFIX = "movingmass_surface:"
# The force coefficients of the hull's model (the scenario's, one list); a surface's force acts
# at its point, so it has no moment coefficients (its moment about the hull is r x F).
FORCE_COEFFICIENTS = SURFACE_COEFFICIENTS
# in the order mjplugin/surface.c registers them (kAttributes)
ATTRIBUTES = ("forward_axis", "down_axis", *FORCE_COEFFICIENTS, "alpha_range", "beta_range")


@dataclasses.dataclass(frozen=True, eq=False)
class SurfaceDescription:
    """One lifting surface, in its body's frame, SI units.

    forward_axis, down_axis: (3,) orthonormal f and n (lift acts in the f-n plane, side force
    along s = n x f); coefficients: (12,) in hydro.COEFFICIENTS order, the five of
    FORCE_COEFFICIENTS [kg/m, per rad or rad^2] free and the moment ones 0; alpha_range,
    beta_range: (2,) [rad], as the hull's (Leonard & Graver's form up to the start, the flat
    plate from the end on). Raises ValueError naming the field.
    """

    forward_axis: np.ndarray = (1.0, 0.0, 0.0)
    down_axis: np.ndarray = (0.0, 0.0, 1.0)
    coefficients: np.ndarray = (0.0,) * 12
    alpha_range: np.ndarray = ALPHA_RANGE
    beta_range: np.ndarray = BETA_RANGE

    def __post_init__(self):
        check_lift_drag(self)
        moments = [k for k, v in zip(COEFFICIENTS, self.coefficients)
                   if v and k not in FORCE_COEFFICIENTS]
        if moments:
            raise ValueError(f"a surface carries forces only; {moments} must be 0 (its moment is "
                             f"r x F about the hull)")

    @functools.cached_property
    def starboard_axis(self) -> np.ndarray:
        """s = n x f."""
        return np.cross(self.down_axis, self.forward_axis)

    @functools.cached_property
    def has_lift_drag(self) -> bool:
        return bool(np.any(self.coefficients != 0.0))

    @classmethod
    def from_coefficients(cls, coefficients: dict, **kwargs) -> "SurfaceDescription":
        """From a {name: value} of FORCE_COEFFICIENTS (absent: 0)."""
        unknown = sorted(set(coefficients) - set(FORCE_COEFFICIENTS))
        if unknown:
            raise ValueError(f"unknown surface coefficient(s) {unknown}; known: "
                             f"{list(FORCE_COEFFICIENTS)}")
        return cls(coefficients=[float(coefficients.get(k, 0.0)) for k in COEFFICIENTS], **kwargs)

    def config(self) -> dict[str, str]:
        """The plugin attributes, 17 significant digits; defaults left out."""
        return lift_drag_config(self)

    def text(self) -> str:
        """The callback's carrier: ``key=value;key=value``."""
        return ";".join(f"{k}={v}" for k, v in self.config().items())

    @classmethod
    def from_config(cls, config: dict) -> "SurfaceDescription":
        """Parse plugin attributes (strings), with the rules of HydroDescription.from_config."""
        unknown = sorted(set(config) - set(ATTRIBUTES))
        if unknown:
            raise ValueError(f"unknown attribute(s) {unknown}; known: {list(ATTRIBUTES)}")
        def numbers(key, count, default):
            text = config.get(key, "").strip()
            if not text:
                return default
            tokens = text.split()
            if not all(_DECIMAL.fullmatch(tok) for tok in tokens):
                raise ValueError(f"{key} must be decimal numbers, got {_short(text)}")
            if len(tokens) != count:
                raise ValueError(f"{key} must have {count} numbers, got {len(tokens)}")
            return [float(tok) for tok in tokens]

        return cls.from_coefficients(
            {k: numbers(k, 1, [0.0])[0] for k in FORCE_COEFFICIENTS},
            forward_axis=numbers("forward_axis", 3, [1.0, 0.0, 0.0]),
            down_axis=numbers("down_axis", 3, [0.0, 0.0, 1.0]),
            alpha_range=numbers("alpha_range", 2, list(ALPHA_RANGE)),
            beta_range=numbers("beta_range", 2, list(BETA_RANGE)))

    @classmethod
    def from_text(cls, text: str) -> "SurfaceDescription":
        """Parse the callback's ``key=value;...`` carrier."""
        return cls.from_config(text_config(text))


class SurfaceBody(NamedTuple):
    """A surface as a compiled model holds it: name, body (the surface body), hull (its parent),
    dof (the hull's free joint's first dof), hinge (the deflection joint, -1: none), kind
    ("plugin" or "callback") and its description."""

    name: str
    body: int
    hull: int
    dof: int
    hinge: int
    kind: str
    description: SurfaceDescription


def _geometry(m: mujoco.MjModel, body: int, name: str):
    """(hull, dof, hinge) of a surface body, with the plugin's rules (mjplugin/surface.c)."""
    hull = int(m.body_parentid[body])
    jnt = int(m.body_jntadr[hull])
    if (hull == 0 or m.body_parentid[hull] != 0 or m.body_jntnum[hull] != 1
            or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE):
        raise ValueError(f"surface body {name!r}: the surface body's parent must be the hull: a "
                         f"child of the world with a free joint as its only joint")
    hinge = -1
    if m.body_jntnum[body] == 1:
        j = int(m.body_jntadr[body])
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or np.any(m.jnt_pos[j] != 0):
            raise ValueError(f"surface body {name!r}: the deflection joint must be a hinge through "
                             f"the body origin (pos \"0 0 0\")")
        hinge = j
    elif m.body_jntnum[body] > 1:
        raise ValueError(f"surface body {name!r}: it takes no joint (a fixed surface) or one "
                         f"hinge (its deflection), got {int(m.body_jntnum[body])}")
    return hull, int(m.jnt_dofadr[jnt]), hinge


def is_surface_body(m: mujoco.MjModel, body: int) -> bool:
    """Whether body ``body`` carries a surface (either carrier), without parsing it."""
    instance = int(m.body_plugin[body])
    if instance >= 0:
        return _is_surface_instance(m, instance)
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or ""
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXT, TEXT_PREFIX + name) >= 0


def surfaces_to_texts(spec: mujoco.MjSpec, keep: bool = True) -> None:
    """Move every movingmass.surface instance of ``spec`` to its callback carrier (a custom text
    ``movingmass_surface:<body>``, the same attributes), for the backends whose hull is the
    callback's, so that the readable Python computes every term; ``keep=False`` (no
    hydrodynamics): drop them."""
    for instance in list(spec.plugins):
        if instance.plugin_name != PLUGIN_NAME:
            continue
        bodies = [b for b in spec.bodies if b.plugin.active and b.plugin.name == instance.name]
        for body in bodies:
            if keep:
                text = SurfaceDescription.from_config(dict(instance.config)).text()
                spec.add_text(name=TEXT_PREFIX + body.name, data=text)
            body.plugin.active = False
            body.plugin.name = ""
        spec.delete(instance)
    if not keep:   # and those already carried as texts (a template read without the library)
        for text in list(spec.texts):
            if text.name.startswith(TEXT_PREFIX):
                spec.delete(text)


def xml_surfaces_to_texts(xml: str) -> str:
    """MJCF text with its movingmass.surface instances moved to callback texts: for MuJoCo without
    the plugin library, which refuses to parse an instance it does not know. Each instance's
    ``<config>`` pairs become the text of the body whose ``<plugin instance=.../>`` names it (the
    nearest ``<body name=...>`` before it with no other body opened in between)."""
    texts = []

    def convert(mo):
        for name, body in re.findall(r'<instance\s+name="([^"]+)"\s*>(.*?)</instance>', mo.group(0), re.S):
            config = dict(re.findall(r'<config\s+key="([^"]+)"\s+value="([^"]*)"\s*/>', body))
            texts.append((name, SurfaceDescription.from_config(config).text()))
        return ""

    xml = re.sub(r'<plugin\s+plugin="' + re.escape(PLUGIN_NAME) + r'"\s*>.*?</plugin>', convert, xml,
                 flags=re.S)
    custom = []
    for name, text in texts:
        use = re.compile(r'<body\s[^>]*name="([^"]+)"[^>]*>(?:(?!<body[\s>]).)*?(<plugin\s+instance="'
                         + re.escape(name) + r'"\s*/>)', re.S)
        mo = use.search(xml)
        if mo is None:
            raise ValueError(f"surface instance {name!r} is used by no body")
        xml = xml[:mo.start(2)] + xml[mo.end(2):]
        custom.append(f'<text name="{TEXT_PREFIX}{mo.group(1)}" data="{text}"/>')
    if custom:
        xml = re.sub(r"</mujoco>\s*$", "<custom>" + "".join(custom) + "</custom></mujoco>", xml)
    return xml


def model_surfaces(m: mujoco.MjModel, carriers=("plugin", "callback")) -> tuple[SurfaceBody, ...]:
    """Every surface of a compiled model carried by one of ``carriers``, in body order.

    Raises ValueError naming the body for a malformed carrier or a body the plugin would refuse.
    """
    out = []
    for body in range(1, m.nbody):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or ""
        instance = int(m.body_plugin[body])
        kind = None
        if instance >= 0:
            if "plugin" in carriers and _is_surface_instance(m, instance):
                kind = "plugin"
        elif "callback" in carriers:
            text = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXT, TEXT_PREFIX + name)
            if text >= 0:
                kind = "callback"
        if kind is None:
            continue
        try:
            if kind == "plugin":
                desc = SurfaceDescription.from_config(_plugin_config(m, instance, ATTRIBUTES))
            else:
                adr, size = m.text_adr[text], m.text_size[text]
                desc = SurfaceDescription.from_text(
                    bytes(m.text_data[adr:adr + size]).split(b"\0")[0].decode())
        except ValueError as exc:
            raise ValueError(f"surface body {name!r}: {exc}") from None
        out.append(SurfaceBody(name, body, *_geometry(m, body, name), kind, desc))
    return tuple(out)


_PROBE = """<mujoco><extension><plugin plugin="movingmass.surface"><instance name="probe"/>
</plugin></extension><worldbody><body name="hull"><freejoint/><geom size="0.1"/>
<body name="surface"><plugin instance="probe"/></body></body></worldbody></mujoco>"""


_SLOT: list = []   # the slot, once known (a failed probe is not remembered: it is retried)


def _surface_slot() -> int:
    """The plugin slot MuJoCo gave movingmass.surface in this process (-1: not registered).
    The bindings have no lookup by name; a one-surface probe model tells it (compiled once, with
    the project's Python callbacks suspended, as every compile must be)."""
    if not _SLOT:
        from movingmass.mujoco.model import compile_spec   # (model.py imports this module)
        try:
            _SLOT.append(int(compile_spec(mujoco.MjSpec.from_string(_PROBE)).plugin[0]))
        except ValueError:   # the library is not loaded: no instance can be a surface
            return -1
    return _SLOT[0]


def _is_surface_instance(m: mujoco.MjModel, instance: int) -> bool:
    """Whether plugin instance ``instance`` is a movingmass.surface."""
    return int(m.plugin[instance]) == _surface_slot()


def _deflection_quat(sf) -> np.ndarray:
    """The body quaternion of surface ``sf``'s fixed deflection (identity without one)."""
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    if sf.deflection is not None:
        mujoco.mju_axisAngle2Quat(quat, np.asarray(sf.deflection["axis"], dtype=float),
                                  float(sf.deflection["angle"]))
    return quat


def _description(sf) -> SurfaceDescription:
    return SurfaceDescription.from_coefficients(
        sf.coefficients, forward_axis=sf.forward_axis, down_axis=sf.down_axis,
        alpha_range=sf.alpha_range, beta_range=sf.beta_range)


def write_template_surfaces(spec: mujoco.MjSpec, hull, surfaces) -> tuple:
    """Write each of ``surfaces`` that names a surface body the template ``spec`` already carries
    on ``hull`` (models/slocum's rudder) into that body: its point (body pos) and its description
    (the carrier the template has, plugin instance or callback text), the body's hinge kept, so
    that a scenario's vehicle describes the template's surface (the reference flies it) and the
    model flies the scenario's numbers. Call before the carriers move (surfaces_to_texts).
    Returns the surfaces left for :func:`add_surfaces`. Raises ValueError naming
    vehicle.surfaces[i] for a fixed deflection on a hinged surface (the hinge is its deflection).
    """
    rest = []
    for i, sf in enumerate(surfaces):
        body = spec.body(sf.name)
        instance = None
        if body is not None and body.plugin.active:
            instance = next((p for p in spec.plugins if p.name == body.plugin.name
                             and p.plugin_name == PLUGIN_NAME), None)
        text = spec.text(TEXT_PREFIX + sf.name) if body is not None else None
        if body is None or body.parent.name != hull.name or (instance is None and text is None):
            rest.append(sf)
            continue
        if sf.deflection is not None and sf.deflection["angle"] != 0.0 and len(body.joints):
            raise ValueError(f"vehicle.surfaces[{i}] ({sf.name!r}) turns on the model's hinge "
                             f"{body.joints[0].name!r}: its deflection is the hinge's (give "
                             f"deflection null or angle 0 here)")
        body.pos = np.asarray(sf.position, dtype=float)
        body.quat = _deflection_quat(sf)
        desc = _description(sf)
        if instance is not None:
            instance.config = desc.config()
        else:
            text.data = desc.text()
    return tuple(rest)


def add_surfaces(spec: mujoco.MjSpec, hull, surfaces, hydro: str) -> None:
    """Give the hull body of ``spec`` one child body per :class:`movingmass.params.Surface`, named
    as the surface, at its position, turned by its fixed deflection (no joint, no mass), with its
    description: a ``movingmass.surface`` instance for hydro "plugin", a custom text
    ``movingmass_surface:<name>`` for the callback backends ("callback", "mujoco_fluid").

    With hydro "none" (no water) the bodies carry nothing. Raises ValueError (naming
    vehicle.surfaces[i].name) if the model already has a body so named.
    """
    if not surfaces:
        return
    if hydro == "plugin":
        spec.activate_plugin(PLUGIN_NAME)
    for i, sf in enumerate(surfaces):
        if spec.body(sf.name) is not None:
            raise ValueError(f"vehicle.surfaces[{i}].name {sf.name!r} is already a body of the "
                             f"model; give the surface another name")
        body = hull.add_body(name=sf.name, pos=np.asarray(sf.position, dtype=float), quat=_deflection_quat(sf))
        desc = _description(sf)
        if hydro == "none":
            continue
        if hydro == "plugin":
            instance = spec.add_plugin(name=f"{sf.name}_surface", plugin_name=PLUGIN_NAME,
                                       active=True)
            instance.config = desc.config()
            body.plugin.name = instance.name
            body.plugin.active = True
        else:
            spec.add_text(name=TEXT_PREFIX + sf.name, data=desc.text())

