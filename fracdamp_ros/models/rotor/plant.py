"""The spinning rotor as a streaming plant (what the ROS node steps): the
rotor of ``models.rotor.physics`` under its unbalances, stepped by ``RotorPlant``
(``models.rotor.stepping``) at a speed commanded while it runs (``LiveSpeed``: a
speed command ramps at the drive's limit, a torque accelerates the spin's
inertia), with proximity probes and a keyphasor.

Its coordinates, as the node names them: per node ``x_<n>``, ``y_<n>`` (m)
and ``rx_<n>``, ``ry_<n>`` (rad: α, the rotation about x, and β, about y),
then ``spin`` (position φ wrapped to [0, 2π), velocity Ω).  A probe at
angle θ (rad from x towards y) reads x cos θ + y sin θ of its node.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ...core.plant import Advance, Description, Drawing
from .physics import Rotor, RotorModes, rotor_modes
from .stepping import ROTOR_SUBSTEPS, LiveSpeed, RotorPlant

TWO_PI = 2 * math.pi


class Probe(NamedTuple):
    name: str
    node: int
    angle: float          # rad from x towards y


class RotorNodePlant:
    """``rotor`` under ``unbalances`` [(node, m e (kg m), phase (rad))],
    read by ``probes`` [Probe], from rest at ``speed`` (rad/s); speed
    commands ramp at ``max_accel`` (rad/s²) within [0, ``max_speed``].
    ``modes_step``: the relative change of speed after which the modes are
    outdated (:meth:`modes_outdated`)."""

    def __init__(self, rotor: Rotor, unbalances=(), probes=(), *, speed: float = 0.0, max_accel: float = 100.0,
                 max_speed: float = 1e4, dt: float = 1e-3, substeps: int = ROTOR_SUBSTEPS, history: str = "soe",
                 form: str = "caputo", band: float = 20.0, max_energy: float = 1e12, n_modes: int = 8,
                 modes_step: float = 0.01, bearing_names=None, build_ahead: bool = False):
        self.rotor, self.dt = rotor, float(dt)
        self._worker, self._may_build_ahead = None, bool(build_ahead)
        self.unbalances, self.probes = list(unbalances), list(probes)
        self.n_modes, self.modes_step = int(n_modes), float(modes_step)
        self.bearing_names = tuple(bearing_names or (f"b{j}" for j in range(len(rotor.bearings))))
        self._make = dict(dt=dt, substeps=substeps, history=history, form=form, band=band)
        self._speed0, self._limits = float(speed), (float(max_accel), float(max_speed))
        self._max_energy = float(max_energy)
        end = rotor.node_dofs(rotor.n_nodes - 1)
        # the DOFs read at every step: the end's x, y, then each probe node's x, y
        self._dofs = [end[0], end[1]] + [d for p in self.probes for d in rotor.node_dofs(p.node)[:2]]
        ang = np.array([p.angle for p in self.probes])
        self._probe_dir = np.column_stack((np.cos(ang), np.sin(ang)))        # (P, 2)
        self.reset()

    # -- the integrator ------------------------------------------------------
    def reset(self) -> None:
        """Back to rest at the launch speed, history cleared, loads zeroed."""
        self.spin = LiveSpeed(self._speed0, *self._limits)
        self.stepper = RotorPlant(self.rotor, self.unbalances, self.spin, max_energy=self._max_energy, **self._make)
        self.stepper.ig.prepare(record_dofs=self._dofs)     # the first steps do not build the block powers
        if self._worker is not None:
            self.stepper.build_ahead(self._worker, self._dofs)
        self.force = np.zeros(self.rotor.N)

    def pace(self, real_time: bool) -> None:
        """Told how the node paces it: in a free real-time run (and
        ``build_ahead``) the speed bands' step maps are built ahead in a
        worker process, so that no step waits for one; otherwise each is
        built here when first needed (deterministic)."""
        if real_time and self._may_build_ahead and self._worker is None:
            import weakref

            from .stepping import MapWorker
            self._worker = MapWorker()
            weakref.finalize(self, self._worker.close)     # its process ends with the plant (a lifecycle cleanup)
            self.stepper.build_ahead(self._worker, self._dofs)
        elif not real_time and self._worker is not None:
            self._worker.close()
            self._worker = None
            self.stepper.build_ahead(None)

    @property
    def integrator(self):
        return self.stepper.ig

    @property
    def substeps(self) -> int:
        return self.stepper.ig.substeps

    @property
    def max_energy(self) -> float:
        return self._max_energy

    @max_energy.setter
    def max_energy(self, value: float) -> None:
        self._max_energy = self.stepper.ig.max_energy = float(value)

    def history_info(self) -> dict:
        st = self.stepper
        extra = {"step_maps_built": st.maps_built, "step_maps_built_ahead": st.maps_ahead}
        return {**st.ig.history_info(), "extra": extra}

    # -- inputs ----------------------------------------------------------------
    def command_joints(self, joints, kinds, values) -> None:
        """Commands on the coordinates (indices into the description's joint
        names): an ``effort`` on x/y is a force (N), on rx/ry a moment (N m),
        on ``spin`` a motor torque (N m: I_p Ω̇ = T); a ``velocity`` on
        ``spin`` is a speed command (rad/s), ramped at the drive's limit."""
        spin = self.rotor.N
        for j, kind, value in zip(joints, kinds, values):
            if j == spin:
                if kind == "velocity":
                    self.spin.command_speed(self.t, value)
                else:
                    self.spin.command_accel(self.t, value / self.rotor.polar_inertia)
            else:
                f = self.force.copy()
                f[j] = value
                self.force = f

    # -- a change of parameters, as the node makes it ----------------------------
    def prepare_change(self, cfg):
        """The live rotor parameters of ``cfg`` (a ``params.PlantConfig``): speed, ramp limit, modes step."""
        r = cfg.rotor
        return r.speed, r.max_accel, r.modes_step

    def apply_change(self, prepared) -> None:
        speed, max_accel, self.modes_step = prepared
        if max_accel != self.spin.max_accel:
            self.spin.set_max_accel(self.t, max_accel)
        if speed != self._speed0:        # rotor.speed changed: a speed command
            self._speed0 = speed
            self.spin.command_speed(self.t, speed)

    # -- modes: at the present speed --------------------------------------------
    def modes_system(self, cfg=None):
        """What the modes are solved for: the rotor at the present speed."""
        return self.rotor, self.speed

    def solve_modes(self, system, n, start=None):
        """The modes at the system's speed, continued from ``start`` (the
        previous ones, at a nearby speed) when given."""
        rotor, speed = system
        return rotor_modes(rotor, speed, n, shapes=True, start=start if isinstance(start, RotorModes) else None)

    def modes_point(self) -> float:
        """What the modes depend on as it runs: the speed (rad/s)."""
        return self.speed

    def modes_outdated(self, speed: float) -> bool:
        """The speed has moved by more than ``modes_step`` (relative, of at
        least 1 rad/s) from ``speed``, the one the modes were last asked at."""
        return abs(self.speed - speed) > self.modes_step * max(abs(speed), 1.0)

    # -- stepping ----------------------------------------------------------------
    def advance(self, n: int, at=()) -> Advance:
        """n steps with the held loads and the commanded speed: every step's
        end (x, y), bearing forces, probe readings and keyphasor, and the
        state (with φ, Ω) after each step of ``at``."""
        rec = self.stepper.record(n, self._dofs, at=at, F=self.force)
        t, N = rec.t, self.rotor.N
        phi = self.spin.angles(t) % TWO_PI
        u_at = v_at = rec.states
        if len(at):
            k = np.asarray(at, int) - 1
            u_at = np.column_stack((rec.states[:, :N], phi[k]))
            v_at = np.column_stack((rec.states[:, N:], self.spin.speeds(t[k])))
        return Advance(t, rec.u[:, :2], rec.support_force, u_at, v_at, self._probe_rows(phi, rec.u[:, 2:]),
                       rec.u[:, 2:])

    def _probe_rows(self, phi, xy) -> np.ndarray:
        """(n, P + 1): each probe's reading (m) and the keyphasor φ (rad, wrapped)."""
        P = len(self.probes)
        reading = np.einsum("npk,pk->np", xy.reshape(-1, P, 2), self._probe_dir) if P else np.zeros((phi.size, 0))
        return np.column_stack((reading, phi))

    @property
    def n_steps(self) -> int:
        return self.stepper.ig.n

    @property
    def t(self) -> float:
        return self.stepper.ig.t

    @property
    def speed(self) -> float:
        return self.spin.speed(self.t)

    @property
    def u(self) -> np.ndarray:
        return np.append(self.stepper.ig.u, self.spin.angle(self.t) % TWO_PI)

    @property
    def v(self) -> np.ndarray:
        return np.append(self.stepper.ig.v, self.speed)

    @property
    def end_displacement(self) -> np.ndarray:
        return self.stepper.ig.u[self._dofs[:2]].copy()

    def probe_readings(self):
        """(readings and keyphasor, x and y of the probes' nodes) now."""
        xy = self.stepper.ig.u[self._dofs[2:]]
        return self._probe_rows(np.array([self.spin.angle(self.t) % TWO_PI]), xy[None, :])[0], xy

    def bearing_forces(self) -> np.ndarray:
        return self.stepper.ig.support_forces()

    # -- what the node needs to know --------------------------------------------
    def describe(self, bearing_names=None) -> Description:
        r, g = self.rotor, self.rotor.geom
        names = tuple(bearing_names or self.bearing_names)
        joints = tuple(f"{q}_{i}" for i in range(r.n_nodes) for q in ("x", "y", "rx", "ry")) + ("spin",)
        loads = ("force", "force", "moment", "moment") * r.n_nodes + ("torque",)
        inputs = (("joints", "loads on the coordinates, a speed or torque on spin, by joint name", len(joints)),)
        outputs = (("end_displacement", "m", (2,)), ("bearing_forces", "N", (2 * len(names),)),
                   ("state", "m, rad; m/s, rad/s", (2, len(joints))), ("markers", "m", (r.n_nodes,)),
                   ("probes", "m; rad", (len(self.probes) + 1,)))
        x = g.nodes_x
        drawing = Drawing(x, float(g.diameter), x[[n for n, _ in r.bearings]],
                          disks=tuple((float(x[n]), d) for n, d in r.disks),
                          probes=tuple((p.name, float(x[p.node])) for p in self.probes), spinning=True)
        return Description(name="rotor", frame="rotor", end_x=float(g.length), joint_names=joints,
                           n_nodes=r.n_nodes, bearing_names=names, inputs=inputs, outputs=outputs,
                           markers=drawing, has_modes=True, live_params=("rotor.",), joint_loads=loads,
                           velocity_joints=(("spin", self.spin.max_speed),),
                           force_labels=tuple(f"{n}_{q}" for n in names for q in ("x", "y")),
                           probe_names=tuple(p.name for p in self.probes) + ("keyphasor",), modes_follow=True)
