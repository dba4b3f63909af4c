"""The plant: ABA forward dynamics with joint friction and the table contact (an external force on
the tool's parent joint), one step at a time; ``euler`` (semi-implicit) or ``rk4``. Exact-sign
Coulomb friction is set-valued in each step (joints that would reverse stop: maximal
dissipation). Equation of motion in docs/design.md, integrators in docs/simulator.md.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.friction.law import CoulombViscous, FrictionModel
from forceobs.sim.contact import Table

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

INTEGRATORS = ("euler", "rk4")


class Plant:
    """Forward dynamics of a robot touching a table.

    Args:
        robot: The robot (its model is used as the true plant).
        frame: Index of the contact frame (its origin is the contact point).
        table: The table, or ``None`` for free motion.
        friction: True joint friction, or ``None``.
    """

    def __init__(self, robot: Robot, frame: int, table: Table | None,
                 friction: FrictionModel | None) -> None:
        self.model = model = robot.model
        self.data = model.createData()
        self.jdata = model.createData()
        self.frame = frame
        self.joint = model.frames[frame].parentJoint
        self.jMf = model.frames[frame].placement
        self._zero3 = np.zeros(3)
        self.contact = table.kernel(self._zero3) if table is not None else None
        if table is not None:
            n_, o_ = table.normal, table.origin.copy()
            self._height = lambda p: float(n_ @ (p - o_))
        self._tool_velocity = np.zeros(3)
        self.fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            self.fext.append(pin.Force.Zero())
        self._zero_force = pin.Force.Zero()
        self.same_space = model.nq == model.nv
        self.friction = friction
        # exact-sign Coulomb levels solved per step (None: no set-valued part), the joints they
        # act on and the viscous coefficients beside them
        self.coulomb: np.ndarray | None = None
        self.sticky = np.zeros(model.nv, bool)
        self.viscous = np.zeros(model.nv)
        self.offset: np.ndarray | float = 0.0
        # explicit friction as ``v -> tau_f(v) - offset`` (None: zero), every lookup bound once
        self._fric: Callable[[np.ndarray], np.ndarray] | None = \
            None if friction is None else friction.torque
        if isinstance(friction, CoulombViscous):
            Fc, Fv, self.offset = friction.Fc.copy(), friction.Fv.copy(), friction.F0.copy()
            self._fric = friction.dissipative()
            if friction.velocity_scale == 0 and (Fc > 0).any():
                # exact sign: the Coulomb part is a set-valued stick/slip force solved per step
                # (_coulomb_step); only the viscous part stays explicit
                self._fric = friction.scaled(fc=0.0).dissipative()
                self.sticky = Fc > 0
                self.coulomb, self.viscous = Fc, Fv
        self.force = self._zero3
        self.in_contact = False
        self.stick_steps = 0
        self._update: Callable[[np.ndarray, np.ndarray], None] = \
            self._make_update() if self.contact is not None else _no_contact

    # ------------------------------------------------------------------ contact
    def update_contact(self, q: np.ndarray, v: np.ndarray) -> None:
        """Contact force at state ``(q, v)`` into :attr:`force` / :attr:`fext` (world axes)."""
        if self.contact is not None:
            self._update(q, v)

    def _make_update(self) -> Callable[[np.ndarray, np.ndarray], None]:
        """The contact update with every lookup bound once (needs a table)."""
        assert self.contact is not None, "a contact update needs a table"
        model, data, fid, joint = self.model, self.data, self.frame, self.joint
        fk, ufp, gfv = pin.forwardKinematics, pin.updateFramePlacement, pin.getFrameVelocity
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        Force, act = pin.Force, self.jMf.act
        contact, fext, zero3, zero_force = self.contact, self.fext, self._zero3, self._zero_force

        def update(q: np.ndarray, v: np.ndarray) -> None:
            fk(model, data, q, v)
            oMf = ufp(model, data, fid)
            vel = gfv(model, data, fid, lwa).linear
            self._tool_velocity = vel
            f, self.in_contact = contact(oMf.translation, vel)
            if f is zero3:
                if self.force is not zero3:
                    fext[joint] = zero_force
                    self.force = zero3
                return
            self.force = f
            # point force at the frame origin: in frame axes, then moved to the parent joint
            fext[joint] = act(Force(f @ oMf.rotation, zero3))

        return update

    def tau_ext(self, q: np.ndarray) -> np.ndarray:
        """True external joint torque ``J^T [f; 0]`` in N m for the current :attr:`force`."""
        if self.force is self._zero3:
            return np.zeros(self.model.nv)
        J = pin.computeFrameJacobian(self.model, self.jdata, q, self.frame,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return J[:3].T @ self.force

    # ------------------------------------------------------------------ friction
    def explicit_friction(self, v: np.ndarray) -> np.ndarray:
        """Friction torque that is evaluated as a function of ``v`` (all but stiction)."""
        if self._fric is None:
            return np.zeros_like(v)
        return self._fric(v) + self.offset

    def _coulomb_step(self, q: np.ndarray, v: np.ndarray, tau_other: np.ndarray, h: float
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Coulomb torque ``f`` and ``v+`` of one semi-implicit step (set-valued friction)."""
        coulomb = self.coulomb
        assert coulomb is not None, "the set-valued step needs exact-sign Coulomb friction"
        s = np.sign(v)
        f = coulomb * s
        a = pin.aba(self.model, self.data, q, v, tau_other - f, self.fext)
        v_new = v + h * a
        s_new = np.sign(v_new)
        sticky = self.sticky
        if np.array_equal(s_new[sticky], s[sticky]) and s[sticky].all():
            return f, v_new
        self.stick_steps += 1
        Minv = pin.computeMinverse(self.model, self.data, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        A = h * Minv
        v_free = v_new + A @ f
        f = _box_friction(A, v_free, coulomb, sticky, s_new)
        return f, v_free - A @ f

    # ------------------------------------------------------------------ fast path
    def euler_interval(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int
                       ) -> tuple[np.ndarray, np.ndarray]:
        """``n`` semi-implicit Euler steps under a held torque (the lean inner loop).

        The contact at ``(q, v)`` must be current (:meth:`update_contact`). When the tool is
        more than 1 mm above the table at the start, and too slow to close that gap within the
        interval, the contact checks of the interval are skipped.
        """
        model, data, fext, same, aba = self.model, self.data, self.fext, self.same_space, pin.aba
        update = self._update
        check = self.contact is not None and not self._far(h * n)
        tau_c = tau - self.offset
        fric, coulomb = self._fric, self.coulomb
        if coulomb is None:
            for i in range(n):
                if i and check:
                    update(q, v)
                v = v + h * aba(model, data, q, v, tau_c if fric is None else tau_c - fric(v),
                                fext)
                q = q + h * v if same else pin.integrate(model, q, h * v)
            return q, v
        sign, umin, sticky, Fv = np.sign, np.minimum.reduce, self.sticky, self.viscous
        all_sticky = bool(sticky.all())
        base = None      # tau - F0 - Fc sign(v): constant while no joint changes direction
        for i in range(n):
            if i and check:
                update(q, v)
            if base is None:
                base = tau_c - coulomb * sign(v)
            v_new = v + h * aba(model, data, q, v, base - Fv * v, fext)
            prod = v_new * v
            if (umin(prod) if all_sticky else umin(prod[sticky])) <= 0.0:
                _, v_new = self._coulomb_step(q, v, tau_c - Fv * v, h)
                base = None
            v = v_new
            q = q + h * v if same else pin.integrate(model, q, h * v)
        return q, v

    def _far(self, horizon: float) -> bool:
        """Tool at least 1 mm above the table and unable to reach it within ``horizon`` s."""
        if self.in_contact or self.contact is None:
            return False
        oMf = self.data.oMf[self.frame]
        height = self._height(oMf.translation)
        speed = float(np.linalg.norm(self._tool_velocity))
        return height > 1e-3 and speed * horizon < 0.5 * height

    # ------------------------------------------------------------------ steps
    def _advance(self, q: np.ndarray, v: np.ndarray, h: float) -> np.ndarray:
        if self.same_space:
            return q + h * v
        return pin.integrate(self.model, q, h * v)

    def euler(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, fresh: bool = False
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One semi-implicit Euler step; returns ``q+, v+`` and the friction torque used.

        ``fresh``: the contact at ``(q, v)`` was already computed (:meth:`update_contact`).
        """
        if not fresh:
            self.update_contact(q, v)
        tf = self.explicit_friction(v)
        if self.coulomb is not None:
            f, v_new = self._coulomb_step(q, v, tau - tf, h)
            tf = tf + f
        else:
            v_new = v + h * pin.aba(self.model, self.data, q, v, tau - tf, self.fext)
        return self._advance(q, v_new, h), v_new, tf

    def rk4(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, fresh: bool = False
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step (contact at each stage, Coulomb torque held from the step start)."""
        if not fresh:
            self.update_contact(q, v)
        f: np.ndarray | float = 0.0
        stuck = None
        if self.coulomb is not None:
            f, v_eu = self._coulomb_step(q, v, tau - self.explicit_friction(v), h)
            stuck = self.sticky & (v_eu == 0.0)   # joints the friction holds over this step
        model, data, fext = self.model, self.data, self.fext
        tf0 = self.explicit_friction(v) + f

        def acc(qs: np.ndarray, vs: np.ndarray, first: bool = False) -> np.ndarray:
            if not first:
                self.update_contact(qs, vs)
            tf = tf0 if first else self.explicit_friction(vs) + f
            return pin.aba(model, data, qs, vs, tau - tf, fext).copy()

        force0, fext0, contact0 = self.force, self.fext[self.joint], self.in_contact
        k1v, k1a = v, acc(q, v, True)
        q2, v2 = self._advance(q, k1v, 0.5 * h), v + 0.5 * h * k1a
        k2a = acc(q2, v2)
        q3, v3 = self._advance(q, v2, 0.5 * h), v + 0.5 * h * k2a
        k3a = acc(q3, v3)
        q4, v4 = self._advance(q, v3, h), v + h * k3a
        k4a = acc(q4, v4)
        v_new = v + h / 6.0 * (k1a + 2 * k2a + 2 * k3a + k4a)
        if stuck is not None and stuck.any():
            v_new[stuck] = 0.0
        dq = (k1v + 2 * v2 + 2 * v3 + v4) / 6.0
        # restore the start-of-step contact (what a log at this instant shows)
        self.force, self.in_contact = force0, contact0
        self.fext[self.joint] = fext0
        return self._advance(q, dq, h), v_new, tf0


def _no_contact(q: np.ndarray, v: np.ndarray) -> None:
    """The contact update of free motion: nothing touches."""


def _box_friction(A: np.ndarray, v_free: np.ndarray, fmax: np.ndarray, sticky: np.ndarray,
                  s_guess: np.ndarray) -> np.ndarray:
    """Coulomb torques ``f``, ``|f| <= fmax``, with ``v+ = v_free - A f`` (maximal dissipation).

    Active set: joints in ``S`` stick (``v+_j = 0``), the others slide with ``f_j = fmax_j
    sign(v+_j)``. Falls back to projected Gauss-Seidel if the set does not settle.
    """
    n = len(v_free)
    f = fmax * s_guess
    S = sticky & ((s_guess == 0) | (np.sign(v_free) != s_guess))
    for _ in range(2 * n + 2):
        free = ~S
        if S.any():
            rhs = v_free[S] - A[np.ix_(S, free)] @ f[free]
            f[S] = np.linalg.solve(A[np.ix_(S, S)], rhs)
        v_new = v_free - A @ f
        over = S & (np.abs(f) > fmax)
        wrong = sticky & ~S & (np.sign(v_new) * np.sign(f) < 0)
        if not over.any() and not wrong.any():
            return f
        if over.any():
            j = np.flatnonzero(over)[np.argmax(np.abs(f[over]) - fmax[over])]
            f[j] = fmax[j] * np.sign(f[j])
            S[j] = False
        if wrong.any():
            S[np.flatnonzero(wrong)] = True
    # projected Gauss-Seidel on 0.5 f^T A f - f^T v_free over the box
    for _ in range(200):
        delta = 0.0
        for j in range(n):
            if not sticky[j]:
                continue
            fj = min(max(f[j] + (v_free[j] - A[j] @ f) / A[j, j], -fmax[j]), fmax[j])
            delta = max(delta, abs(fj - f[j]))
            f[j] = fj
        if delta < 1e-12:
            break
    return f
