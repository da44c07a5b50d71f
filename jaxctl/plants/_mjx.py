r"""Plants backed by a MuJoCo MJX model (``mujoco.mjx``): MJCF in, a discrete jaxctl plant out.

MJX is MuJoCo's physics pipeline written in JAX, so a step jits, vmaps over a batch and differentiates
like any jaxctl plant. :class:`MJXPlant` wraps an ``mjx.Model`` as a discrete plant with sample time
``dt = opt.timestep`` (one MuJoCo step per plant sample):

- state ``x = (qpos, qvel, act)`` ``(n_x,) = (nq + nv + na,)`` (generalised positions, velocities and
  actuator activations, in the model's units: m and rad, m/s and rad/s);
- input ``u = ctrl`` ``(n_u,) = (nu,)``, one entry per ``<actuator>`` in MJCF order; what an entry does
  is the actuator's (a ``<motor>`` applies ``gear * ctrl``; ``ctrlrange`` clips when the actuator is
  ``ctrllimited``);
- disturbance ``d = qfrc_applied`` ``(n_d,) = (nv,)``, a generalised force added on every step (``None``
  means zeros);
- output ``y = x``.

MuJoCo, not this module, integrates: the MJCF's ``<option integrator=...>`` (``Euler``, MuJoCo's default
semi-implicit Euler, or ``RK4``) and ``timestep`` define the step. Everything in ``mjx.Data`` other than
``(qpos, qvel, act, ctrl, qfrc_applied, time)`` starts each step from the template made once by
``mjx.make_data`` (so, unlike a C MuJoCo loop, the constraint solver's warm start is not carried over;
it changes nothing for models without constraints, such as the cart-pole).

Bringing your own MJCF
----------------------
1. Write (or take) an MJCF file. Its joints define ``x`` (``qpos`` in joint order, then ``qvel``, then
   ``act``; :attr:`MJXPlant.state_names` lists them), its ``<actuator>`` entries define ``u`` (in order;
   ``input_names``), and ``<option timestep integrator>`` define the step. Give bodies explicit
   ``<inertial>`` elements (or rely on geom densities), and set ``damping``/``armature``/``frictionloss``
   to what your model has: MuJoCo's defaults are zero, but many published MJCFs add them. Disable
   contacts you do not need (``<flag contact="disable"/>``): collision detection dominates MJX's step.
2. Build the plant::

       plant = MJXPlant.from_xml("my_robot.xml")          # a path (meshes resolve relative to it)
       plant = MJXPlant.from_xml(xml_text, timestep=1e-3)  # or the XML text; override the step
       plant = MJXPlant.from_model(mj_model)               # or a compiled mujoco.MjModel

   ``mjx.put_model`` raises ``NotImplementedError`` for features MJX does not support.
3. Use it like any discrete jaxctl plant: ``plant.dynamics(x, u)`` (alias ``plant.step``),
   ``plant.rollout(x0, us)`` (a ``lax.scan``), ``jaxctl.simulate(plant, controller, x0, steps=...)``, and
   ``jax.jit(jax.vmap(...))`` over a batch. Pass the plant as a jit argument (not a closure) when its
   values change: a new ``plant.replace(model=plant.model.replace(body_mass=...))`` or an MJCF of the same
   structure reuses the compiled program (fields MuJoCo derives when it compiles the MJCF, such as
   ``body_subtreemass``, are not recomputed). Expect seconds of compile time per program.

Notes: for quaternion joints (``free``, ``ball``) ``qpos`` has more entries than ``qvel``, so
``n_x != 2 nv`` and ``x + dx`` is not a valid perturbation (use ``mujoco.mj_integratePos``-like maps).
The floating dtype is the model's: float64 when ``jax_enable_x64`` was on when the plant was built,
float32 otherwise; ``x``, ``u`` and ``d`` are cast to it. MJX relies on standard dtype promotion, so the
step runs under ``jax.numpy_dtype_promotion("standard")`` even when strict promotion is on. Arrays you
commit to a device yourself (``jax.device_put(x, device)``) make jit compile a second program (jit keys
on committed inputs); fresh ``jnp`` arrays and the plant's own outputs share one.

Requires the optional packages ``mujoco`` and ``mujoco-mjx`` (imported when a plant is built).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import os
import sys
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._plant import Plant, pytree_dataclass, static_field

__all__ = ["CARTPOLE_MJCF", "MJXPlant", "cartpole_mjx"]

CARTPOLE_MJCF = str(Path(__file__).parent / "assets" / "cartpole.xml")
"""Path of the shipped cart-pole MJCF (``jaxctl/plants/assets/cartpole.xml``)."""


def _import_mujoco():
    """``(mujoco, mujoco.mjx)``. mujoco-mjx prints "Failed to import warp" (twice, harmless without a
    GPU) on stdout when first imported; that goes to stderr here, so that stdout stays parseable."""
    try:
        with contextlib.redirect_stdout(sys.stderr):
            import mujoco
            from mujoco import mjx
    except ImportError as err:  # pragma: no cover - exercised only without mujoco
        raise ImportError(
            "MJXPlant needs the optional packages mujoco and mujoco-mjx: pip install mujoco mujoco-mjx"
        ) from err
    return mujoco, mjx


def _state_names(mujoco, m) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names of the ``qpos``/``qvel`` entries from the joint names (``joint``, ``joint[i]`` when wider)."""
    qpos_width = {
        mujoco.mjtJoint.mjJNT_FREE: 7,
        mujoco.mjtJoint.mjJNT_BALL: 4,
        mujoco.mjtJoint.mjJNT_SLIDE: 1,
        mujoco.mjtJoint.mjJNT_HINGE: 1,
    }
    qvel_width = {k: {7: 6, 4: 3, 1: 1}[v] for k, v in qpos_width.items()}
    pos, vel = [], []
    for j in range(m.njnt):
        name = m.joint(j).name or f"joint{j}"
        kind = mujoco.mjtJoint(int(m.jnt_type[j]))
        npos, nvel = qpos_width[kind], qvel_width[kind]
        pos += [name] if npos == 1 else [f"{name}[{i}]" for i in range(npos)]
        vel += [f"{name}_dot"] if nvel == 1 else [f"{name}_dot[{i}]" for i in range(nvel)]
    return tuple(pos), tuple(vel)


def _uncommitted(tree):
    """``tree`` with its arrays moved to uncommitted default-device arrays.

    ``mjx.put_model``/``make_data`` commit their arrays to a device. jit keys its cache on which
    arguments are committed, and the outputs of a call with any committed argument are committed, so a
    rollout fed first a fresh ``jnp`` array (uncommitted) and then its own output (committed) compiled
    twice. With uncommitted leaves, fresh arrays and returned ones hit the same compiled program.
    """
    return jax.tree.map(lambda a: jnp.asarray(np.asarray(a)) if isinstance(a, jax.Array) else a, tree)


@pytree_dataclass
class MJXPlant(Plant):
    """A discrete plant that steps an MJX model: ``x[k+1] = mjx.step(model, data(x[k], u[k], d[k]))``.

    Build one with :meth:`from_xml` or :meth:`from_model` (or :func:`cartpole_mjx`); see the module
    docstring for the state, input and disturbance layout and how to bring your own MJCF.

    Attributes:
        model: the ``mjx.Model`` (a pytree; its arrays are leaves, so ``jit``/``vmap``/``grad`` over
            model parameters work).
        data: the ``mjx.Data`` template from ``mjx.make_data`` that each step starts from.
        dt: ``model.opt.timestep`` in s (static; one plant sample is one MuJoCo step).
        state_names: names of the ``x`` entries (``qpos`` from the joint names, ``qvel`` as
            ``name_dot``, then ``act[i]``), static.
        input_names: actuator names, static.

    Example:
        >>> import jax, jax.numpy as jnp
        >>> from jaxctl.plants import cartpole_mjx
        >>> plant = cartpole_mjx()  # doctest: +SKIP
        >>> x0, us = jnp.array([0.0, 0.1, 0.0, 0.0]), jnp.zeros((100, 1))  # pole tilted 0.1 rad, no force
        >>> xs = jax.jit(plant.rollout)(x0, us)  # doctest: +SKIP
        >>> xs.shape  # doctest: +SKIP
        (101, 4)
    """

    model: Any
    data: Any
    dt: float = static_field()
    state_names: tuple[str, ...] = static_field(default=())
    input_names: tuple[str, ...] = static_field(default=())

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_model(cls, mj_model, timestep: float | None = None, *, impl: str = "jax") -> MJXPlant:
        """Plant from a compiled ``mujoco.MjModel`` (copied, not modified).

        Args:
            mj_model: the MuJoCo model.
            timestep: overrides ``opt.timestep`` (s) when given; must be positive.
            impl: MJX implementation passed to ``mjx.put_model`` (``"jax"``: pure JAX, differentiable,
                runs on any JAX device).

        Raises:
            ValueError: for a non-positive timestep or a model without degrees of freedom.
        """
        mujoco, mjx = _import_mujoco()
        if not isinstance(mj_model, mujoco.MjModel):
            raise ValueError(f"mj_model must be a mujoco.MjModel, got {type(mj_model).__name__}")
        m = copy.copy(mj_model)
        if timestep is not None:
            if not float(timestep) > 0:
                raise ValueError(f"timestep must be positive, got {timestep}")
            m.opt.timestep = float(timestep)
        if not m.opt.timestep > 0:
            raise ValueError(f"the model's opt.timestep must be positive, got {m.opt.timestep}")
        if m.nv == 0:
            raise ValueError("the model has no degrees of freedom (nv = 0)")
        model = _uncommitted(mjx.put_model(m, impl=impl))
        data = _uncommitted(mjx.make_data(model, impl=impl))
        pos, vel = _state_names(mujoco, m)
        act = tuple(f"act[{i}]" for i in range(m.na))
        inputs = tuple(m.actuator(i).name or f"actuator{i}" for i in range(m.nu))
        return cls(model, data, float(m.opt.timestep), pos + vel + act, inputs)

    @classmethod
    def from_xml(
        cls,
        xml: str | os.PathLike,
        timestep: float | None = None,
        *,
        assets: dict[str, bytes] | None = None,
        impl: str = "jax",
    ) -> MJXPlant:
        """Plant from MJCF: a file path or the XML text itself (text starting with ``<``).

        Args:
            xml: path of an MJCF file (meshes and includes resolve relative to it) or an MJCF string.
            timestep: overrides ``<option timestep>`` (s) when given.
            assets: for an XML string, ``{file name: bytes}`` of the files it references.
            impl: MJX implementation (see :meth:`from_model`).

        Raises:
            ValueError: for a missing file or MJCF that MuJoCo cannot compile (MuJoCo's message).
        """
        mujoco, _ = _import_mujoco()
        text = isinstance(xml, str) and xml.lstrip().startswith("<")
        try:
            if text:
                mj_model = mujoco.MjModel.from_xml_string(xml, assets or {})
            else:
                path = Path(xml)
                if not path.is_file():
                    raise ValueError(f"no MJCF file at {path}")
                mj_model = mujoco.MjModel.from_xml_path(str(path), assets or {})
        except ValueError as err:
            raise ValueError(f"could not load MJCF: {err}") from err
        return cls.from_model(mj_model, timestep, impl=impl)

    # ------------------------------------------------------------------ sizes
    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def na(self) -> int:
        return int(self.model.na)

    @property
    def n_x(self) -> int:
        return self.nq + self.nv + self.na

    @property
    def n_u(self) -> int:
        return int(self.model.nu)

    @property
    def n_y(self) -> int:
        return self.n_x

    @property
    def n_d(self) -> int:
        return self.nv

    @property
    def dtype(self):
        """The model's floating dtype (that of ``data.qpos``)."""
        return self.data.qpos.dtype

    # ------------------------------------------------------------------ plant protocol
    def _check(self, name: str, a, n: int) -> jax.Array:
        a = jnp.asarray(a)
        if a.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},), got {a.shape}; vmap for a batch")
        return a.astype(self.dtype)

    def to_data(self, x, u, t=0.0, d=None):
        """The ``mjx.Data`` for state ``x (n_x,)``, input ``u (n_u,)``, time ``t`` and force ``d (nv,)``."""
        x = self._check("x", x, self.n_x)
        nq, nv = self.nq, self.nv
        fields = {
            "qpos": x[:nq],
            "qvel": x[nq : nq + nv],
            "ctrl": self._check("u", u, self.n_u),
            "time": jnp.asarray(t).astype(self.data.time.dtype),
        }
        if self.na:
            fields["act"] = x[nq + nv :]
        if d is not None:
            fields["qfrc_applied"] = self._check("d", d, self.nv)
        return self.data.replace(**fields)

    def from_data(self, data) -> jax.Array:
        """The state ``x = (qpos, qvel, act)`` ``(n_x,)`` of an ``mjx.Data``."""
        parts = [data.qpos, data.qvel] + ([data.act] if self.na else [])
        return jnp.concatenate(parts).astype(self.dtype)

    def dynamics(self, x, u, t=0.0, d=None):
        """``x[k+1]`` after one MuJoCo step of ``dt``. Shapes: ``x (n_x,)``, ``u (n_u,)``, ``d (nv,)``
        or ``None`` -> ``(n_x,)``. Raises ``ValueError`` (at trace time) for wrong shapes."""
        _, mjx = _import_mujoco()
        data = self.to_data(x, u, t, d)
        with jax.numpy_dtype_promotion("standard"):  # MJX relies on implicit promotion (bool * float)
            data = mjx.step(self.model, data)
        return self.from_data(data)

    step = dynamics

    def output(self, x, u, t=0.0):
        """Full state, ``(n_x,)``."""
        return jnp.asarray(x)

    def rollout(self, x0, us, ds=None, t0=0.0):
        """Open-loop trajectory under the inputs ``us (T, n_u)`` (and forces ``ds (T, nv)``), one
        ``lax.scan``; returns ``(T + 1, n_x)``: ``x0`` then the state after each step (as trajax)."""
        us = jnp.asarray(us)
        if us.ndim != 2 or us.shape[1] != self.n_u:
            raise ValueError(f"us must have shape (T, {self.n_u}), got {us.shape}")
        x0 = self._check("x0", x0, self.n_x)
        ks = jnp.arange(us.shape[0])
        t0 = jnp.asarray(t0).astype(self.dtype)

        def body(x, inp):
            k, u, d = inp
            x = self.dynamics(x, u, t0 + k.astype(self.dtype) * self.dt, d)
            return x, x

        if ds is not None:
            ds = jnp.asarray(ds)
            if ds.shape != (us.shape[0], self.nv):
                raise ValueError(f"ds must have shape ({us.shape[0]}, {self.nv}), got {ds.shape}")
        _, xs = jax.lax.scan(body, x0, (ks, us, ds))
        return jnp.concatenate([x0[None], xs])

    def replace(self, **changes) -> MJXPlant:
        """A copy with some fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


def cartpole_mjx(timestep: float | None = None) -> MJXPlant:
    """The shipped cart-pole MJCF (:data:`CARTPOLE_MJCF`) as an :class:`MJXPlant`.

    The same system as :class:`jaxctl.plants.CartPole` with its defaults (cart ``M = 1`` kg, uniform pole
    ``m = 0.1`` kg of half-length ``l = 0.5`` m, ``g = 9.8`` m/s^2, frictionless, force on the cart),
    stepped by MuJoCo's semi-implicit Euler with ``dt = 0.01`` s unless ``timestep`` overrides it.

    Note the state order is MuJoCo's ``x = (p, theta, p_dot, theta_dot)`` (``qpos`` then ``qvel``), not
    ``CartPole``'s ``(p, p_dot, theta, theta_dot)``: ``x_cartpole = x_mjx[jnp.array([0, 2, 1, 3])]``.
    ``u = (F,)`` in N (motor, gear 1, unlimited), ``d = qfrc_applied = (force on the cart in N, torque on
    the pole in N m)``. Equilibrium: ``x = 0``, ``u = 0`` (upright, unstable).
    """
    return MJXPlant.from_xml(CARTPOLE_MJCF, timestep)
