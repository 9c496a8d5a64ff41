"""The controller: a receding-horizon MPC that tracks a Trajectory over the kinematic bicycle model.

Model (highway-env's ``Vehicle.step``, which drives the ego, integrated the same way,
forward Euler at ``dt``): state ``z = (x, y, psi, v)`` [m, m, rad, m/s], inputs
``u = (delta, a)`` [rad, m/s^2], slip ``beta = atan(lr / L tan(delta))`` with the centre of
mass halfway along the car (``lr = L / 2``)::

    x' = v cos(psi + beta)    y' = v sin(psi + beta)    psi' = v sin(beta) / lr    v' = a

Each solve is one QP (LTV-MPC): the model is linearised along a nominal trajectory (the
last solution shifted by a step and rolled out from the current state), and the QP is
solved by OSQP, warm-started from the last solution, its sparsity fixed so that only the
matrices' values are updated. Costs: lateral and heading error against the path point
nearest each nominal state, speed error against the reference (the path's speed profile,
capped by a comfortable stop at the stop point), inputs and input changes. Hard bounds:
steering, steering rate, acceleration, jerk (the first step's change measured from the
last applied input). Soft (slack, heavily weighted): speed >= 0 and, on Stop, the
distance driven (the sum of ``v dt``) <= the stop point. The distance driven is never
less than the progress along the path, and unlike a bound on the progress along the
path's tangent it cannot be met by steering off the path.

Frame: the ego frame of the current step, the ego at (0, 0) heading +x; the path is
given in that frame.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import osqp
from scipy import sparse

from php_cli.world import geometry as geo

NX, NU = 4, 2  # state (x, y, psi, v) and input (delta, a) sizes


@dataclass(frozen=True)
class MPCConfig:
    horizon: int = 20  # steps
    dt: float = 0.1  # step [s] (the simulator's)
    length: float = 4.8  # car length; lr = length / 2 (highway-env's bicycle model) [m]
    steer_max: float = math.pi / 4  # |delta| bound (the project's actuator clip) [rad]
    steer_rate_max: float = 1.5  # |d delta / dt| bound [rad/s]
    acc_min: float = -6.0  # [m/s^2] (the project's actuator clip)
    acc_max: float = 3.0  # [m/s^2]
    jerk_max: float = 15.0  # |d a / dt| bound [m/s^3]
    a_stop: float = 3.0  # the speed reference brakes to a stop point at this [m/s^2]
    w_lateral: float = 4.0  # per m^2 of lateral error
    w_heading: float = 8.0  # per rad^2 of heading error
    w_speed: float = 1.0  # per (m/s)^2 of speed error
    w_steer: float = 1.0  # per rad^2 of steering
    w_acc: float = 0.02  # per (m/s^2)^2 of acceleration
    w_steer_rate: float = 2.0  # per (rad/s)^2 of steering rate
    w_jerk: float = 0.01  # per (m/s^3)^2 of jerk
    w_slack: float = 1000.0  # per m^2 (and per m, linear) of soft-constraint violation
    max_iter: int = 400  # OSQP iterations per solve
    eps: float = 1e-3  # OSQP absolute and relative tolerance

    def to_dict(self) -> dict:
        return asdict(self)


def bicycle_step(z: np.ndarray, u: np.ndarray, dt: float, lr: float) -> np.ndarray:
    """One Euler step of the model for states (..., 4) and inputs (..., 2)."""
    x, y, psi, v = np.moveaxis(z, -1, 0)
    beta = np.arctan(0.5 * np.tan(u[..., 0]))
    return np.stack(
        [
            x + v * np.cos(psi + beta) * dt,
            y + v * np.sin(psi + beta) * dt,
            psi + v * np.sin(beta) / lr * dt,
            v + u[..., 1] * dt,
        ],
        axis=-1,
    )


class _Pattern:
    """A sparse matrix with fixed (row, col) entries whose values change: COO order in, CSC data out."""

    def __init__(self, rows: list[int], cols: list[int], shape: tuple[int, int]) -> None:
        self.rows, self.cols = np.array(rows), np.array(cols)
        probe = sparse.coo_matrix((np.arange(1, len(rows) + 1, dtype=float), (self.rows, self.cols)), shape).tocsc()
        assert probe.nnz == len(rows), "duplicate entries in a sparsity pattern"
        self.perm = probe.data.astype(int) - 1
        self.csc = probe

    def matrix(self, values: np.ndarray) -> sparse.csc_matrix:
        m = self.csc.copy()
        m.data = np.asarray(values, float)[self.perm]
        return m

    def data(self, values: np.ndarray) -> np.ndarray:
        return np.asarray(values, float)[self.perm]


class MPC:
    """Receding-horizon tracking controller; one :meth:`solve` per control step."""

    def __init__(self, config: MPCConfig | None = None) -> None:
        self.cfg = config or MPCConfig()
        self.lr = self.cfg.length / 2
        n = self.cfg.horizon
        self.n = n
        # Variable layout: z_1..z_N, u_0..u_{N-1}, stop slack s_1..s_N, speed slack w_1..w_N.
        self.iz, self.iu = 0, NX * n
        self.i_ss, self.i_ws = NX * n + NU * n, NX * n + NU * n + n
        self.nvar = self.i_ws + n
        self._build_patterns()
        self._w_rate = np.array([self.cfg.w_steer_rate, self.cfg.w_jerk]) / self.cfg.dt**2
        self._p_inputs = self._input_costs()
        stop_rows = []
        for k in range(1, n + 1):
            stop_rows += [self.cfg.dt] * (k - 1) + [-1.0]
        inputs = [1.0] * (NU * n) + [1.0] * NU + [1.0, -1.0] * (NU * (n - 1))
        self._a_fixed = np.array(inputs + stop_rows + [1.0] * (4 * n))  # A's values after the dynamics
        self.solver: osqp.OSQP | None = None
        self.u_plan = np.zeros((n, NU))  # last solution's inputs
        self.last_status = ""

    def reset(self) -> None:
        """Forget the last solution (a new episode)."""
        self.solver = None
        self.u_plan = np.zeros((self.n, NU))

    def _z(self, k: int, i: int) -> int:  # state i of z_k, k = 1..N
        return self.iz + NX * (k - 1) + i

    def _u(self, k: int, i: int) -> int:  # input i of u_k, k = 0..N-1
        return self.iu + NU * k + i

    def _build_patterns(self) -> None:
        n = self.n
        # P (upper triangle): per step an (x, y) block, psi, v; inputs with their change couplings; slacks.
        pr, pc = [], []
        for k in range(1, n + 1):
            x, y = self._z(k, 0), self._z(k, 1)
            pr += [x, x, y, self._z(k, 2), self._z(k, 3)]
            pc += [x, y, y, self._z(k, 2), self._z(k, 3)]
        for k in range(n):
            for i in range(NU):
                pr.append(self._u(k, i))
                pc.append(self._u(k, i))
                if k > 0:
                    pr.append(self._u(k - 1, i))
                    pc.append(self._u(k, i))
        for j in range(2 * n):
            pr.append(self.i_ss + j)
            pc.append(self.i_ss + j)
        self.P = _Pattern(pr, pc, (self.nvar, self.nvar))
        # A: dynamics (4N rows), input bounds (2N), input changes (2N), stop (N), slacks >= 0 (2N), speed (N).
        ar, ac = [], []
        row = 0
        self.dyn_rows = row
        for k in range(n):  # z_{k+1} - A_k z_k - B_k u_k = c_k
            r = row + NX * k
            for i in range(NX):
                ar.append(r + i)
                ac.append(self._z(k + 1, i))
            if k > 0:
                for i, j in ((0, 2), (0, 3), (1, 2), (1, 3), (2, 3)):
                    ar.append(r + i)
                    ac.append(self._z(k, j))
                for i in range(NX):
                    ar.append(r + i)
                    ac.append(self._z(k, i))
            for i in range(3):
                ar.append(r + i)
                ac.append(self._u(k, 0))
            ar.append(r + 3)
            ac.append(self._u(k, 1))
        row += NX * n
        self.box_rows = row
        for k in range(n):
            for i in range(NU):
                ar.append(row + NU * k + i)
                ac.append(self._u(k, i))
        row += NU * n
        self.rate_rows = row
        for k in range(n):
            for i in range(NU):
                ar.append(row + NU * k + i)
                ac.append(self._u(k, i))
                if k > 0:
                    ar.append(row + NU * k + i)
                    ac.append(self._u(k - 1, i))
        row += NU * n
        self.stop_rows = row
        for k in range(1, n + 1):  # dt (v_1 + ... + v_{k-1}) - s_k <= bound
            r = row + k - 1
            for j in range(1, k):
                ar.append(r)
                ac.append(self._z(j, 3))
            ar.append(r)
            ac.append(self.i_ss + k - 1)
        row += n
        self.slack_rows = row
        for j in range(2 * n):
            ar.append(row + j)
            ac.append(self.i_ss + j)
        row += 2 * n
        self.speed_rows = row
        for k in range(1, n + 1):  # v_k + w_k >= 0
            ar += [row + k - 1, row + k - 1]
            ac += [self._z(k, 3), self.i_ws + k - 1]
        row += n
        self.nrows = row
        self.A = _Pattern(ar, ac, (self.nrows, self.nvar))

    def _input_costs(self) -> np.ndarray:
        """P's values for the inputs and slacks (constant): w u^2 + w_rate (u_k - u_{k-1})^2, w_slack s^2."""
        cfg, n = self.cfg, self.n
        w_in = np.array([cfg.w_steer, cfg.w_acc])
        pv: list[float] = []
        for k in range(n):
            for i in range(NU):
                # u_k appears in its own change and, inside the horizon, in the next one.
                pv.append(2 * (w_in[i] + self._w_rate[i] * (2.0 if k < n - 1 else 1.0)))
                if k > 0:
                    pv.append(-2 * self._w_rate[i])
        return np.array(pv + [2 * cfg.w_slack] * (2 * n))

    def solve(
        self,
        path: np.ndarray,
        speed_profile: np.ndarray,
        speed: float,
        stop_distance: float | None,
        prev_action: tuple[float, float],
    ) -> dict:
        """Controls for this step: ``{'steering' [rad], 'acceleration' [m/s^2]}``.

        :param path: (K, 2) [m] in the current ego frame, ordered ahead, K >= 2
        :param speed_profile: (K,) target speed at each path point [m/s]
        :param speed: the ego's speed [m/s]
        :param stop_distance: stop point as arc length from ``path[0]`` [m]; None: no stop
        :param prev_action: the input applied on the last step (steering [rad], acceleration [m/s^2])
        """
        cfg, n, dt, lr = self.cfg, self.n, self.cfg.dt, self.lr
        reach = (max(speed, 5.0) + 10.0) * n * dt  # farther than the horizon can drive [m]
        cum = geo.cumulative_length(path)
        keep = max(int(np.searchsorted(cum, reach)) + 1, 2)
        path, profile = _extend(path[:keep], np.asarray(speed_profile, float)[:keep], reach)
        cum = geo.cumulative_length(path)
        z0 = np.array([0.0, 0.0, 0.0, max(speed, 0.0)])
        u_prev = np.asarray(prev_action, float)

        # Nominal: the last plan shifted by one step, rolled out from the current state.
        u_nom = np.vstack([self.u_plan[1:], self.u_plan[-1:]])
        u_nom[:, 0] = np.clip(u_nom[:, 0], -cfg.steer_max, cfg.steer_max)
        z_nom = _rollout(z0, u_nom, dt, lr)

        # Reference: the path point nearest each nominal position.
        s_ref, _ = geo.project(path, z_nom[1:, :2])
        p_ref = geo.interpolate(path, s_ref)
        psi_ref = geo.interpolate_heading(path, s_ref)
        psi_ref = np.unwrap(np.concatenate([[0.0], psi_ref]))[1:]
        v_ref = np.interp(s_ref, cum, profile)
        if stop_distance is not None:
            room = np.maximum(stop_distance - s_ref, 0.0)
            v_ref = np.minimum(v_ref, np.sqrt(2 * cfg.a_stop * room))
        norm = np.stack([-np.sin(psi_ref), np.cos(psi_ref)], axis=-1)

        # Linearisation at the nominal (z_k, u_k), k = 0..N-1.
        zk, uk = z_nom[:-1], u_nom
        psi, v, delta = zk[:, 2], zk[:, 3], uk[:, 0]
        tan_d = np.tan(delta)
        beta = np.arctan(0.5 * tan_d)
        dbeta = 0.5 / np.cos(delta) ** 2 / (1 + 0.25 * tan_d**2)
        c, s = np.cos(psi + beta), np.sin(psi + beta)
        a_x_psi, a_x_v = -v * s * dt, c * dt
        a_y_psi, a_y_v = v * c * dt, s * dt
        a_psi_v = np.sin(beta) / lr * dt
        b_x, b_y = -v * s * dbeta * dt, v * c * dbeta * dt
        b_psi = v * np.cos(beta) * dbeta / lr * dt
        f = bicycle_step(zk, uk, dt, lr)
        az = np.zeros((n, NX, NX))  # the Jacobian A_k
        az[:, 0, 2], az[:, 0, 3], az[:, 1, 2], az[:, 1, 3], az[:, 2, 3] = a_x_psi, a_x_v, a_y_psi, a_y_v, a_psi_v
        az += np.eye(NX)
        bz = np.zeros((n, NX, NU))
        bz[:, 0, 0], bz[:, 1, 0], bz[:, 2, 0], bz[:, 3, 1] = b_x, b_y, b_psi, dt
        c_k = f - np.einsum("kij,kj->ki", az, zk) - np.einsum("kij,kj->ki", bz, uk)

        # A values, in the pattern's order (see _build_patterns).
        first = np.array([1.0] * NX + [-bz[0, 0, 0], -bz[0, 1, 0], -bz[0, 2, 0], -dt])
        rest = np.empty((n - 1, 17))
        rest[:, :NX] = 1.0
        rest[:, 4:9] = -az[1:, [0, 0, 1, 1, 2], [2, 3, 2, 3, 3]]
        rest[:, 9:13] = -1.0  # -A_k's diagonal (the Jacobian has none)
        rest[:, 13:16] = -bz[1:, :3, 0]
        rest[:, 16] = -dt
        av = np.concatenate([first, rest.ravel(), self._a_fixed])

        # Bounds.
        lo = np.empty(self.nrows)
        hi = np.empty(self.nrows)
        rhs = c_k.copy()
        rhs[0] += az[0] @ z0
        lo[: NX * n] = hi[: NX * n] = rhs.ravel()
        r = self.box_rows
        lo[r : r + NU * n] = np.tile([-cfg.steer_max, cfg.acc_min], n)
        hi[r : r + NU * n] = np.tile([cfg.steer_max, cfg.acc_max], n)
        r = self.rate_rows
        rate = np.array([cfg.steer_rate_max * dt, cfg.jerk_max * dt])
        lo[r : r + NU * n] = np.tile(-rate, n)
        hi[r : r + NU * n] = np.tile(rate, n)
        lo[r : r + NU] += u_prev
        hi[r : r + NU] += u_prev
        r = self.stop_rows
        lo[r : r + n] = -np.inf
        if stop_distance is None:
            hi[r : r + n] = np.inf
        else:
            hi[r : r + n] = stop_distance - z0[3] * dt
        r = self.slack_rows
        lo[r : r + 2 * n], hi[r : r + 2 * n] = 0.0, np.inf
        r = self.speed_rows
        lo[r : r + n], hi[r : r + n] = 0.0, np.inf

        # Cost 1/2 x'Px + q'x from sums of w (a.x - b)^2.
        w_lat = np.full(n, cfg.w_lateral)
        w_lat[-1] *= 2.0  # terminal
        states = np.empty((n, 5))
        states[:, 0] = 2 * w_lat * norm[:, 0] ** 2
        states[:, 1] = 2 * w_lat * norm[:, 0] * norm[:, 1]
        states[:, 2] = 2 * w_lat * norm[:, 1] ** 2
        states[:, 3] = 2 * cfg.w_heading
        states[:, 4] = 2 * cfg.w_speed
        pv = np.concatenate([states.ravel(), self._p_inputs])
        b = np.einsum("kj,kj->k", norm, p_ref)
        qz = np.stack(
            [
                -2 * w_lat * b * norm[:, 0],
                -2 * w_lat * b * norm[:, 1],
                -2 * cfg.w_heading * psi_ref,
                -2 * cfg.w_speed * v_ref,
            ],
            axis=-1,
        )
        q = np.concatenate([qz.ravel(), np.zeros(NU * n), np.full(2 * n, cfg.w_slack)])
        q[self.iu : self.iu + NU] += -2 * self._w_rate * u_prev

        px, ax = self.P.data(pv), self.A.data(av)
        if self.solver is None:
            self.solver = osqp.OSQP()
            self.solver.setup(
                self.P.matrix(pv), q, self.A.matrix(av), lo, hi,
                verbose=False, warm_starting=True, polishing=False,
                max_iter=cfg.max_iter, eps_abs=cfg.eps, eps_rel=cfg.eps,
            )  # fmt: skip
        else:
            self.solver.update(q=q, l=lo, u=hi, Px=px, Ax=ax)
        x0 = np.concatenate([z_nom[1:].ravel(), u_nom.ravel(), np.zeros(2 * n)])
        self.solver.warm_start(x=x0)
        res = self.solver.solve(raise_error=False)
        self.last_status = str(res.info.status)
        if res.x is None or not np.all(np.isfinite(res.x)):
            u = u_nom  # no solution: keep the last plan, within the bounds below
        else:
            u = res.x[self.iu : self.iu + NU * n].reshape(n, NU)
        # The QP's bounds hold to its tolerance; clip to them exactly.
        steer = float(np.clip(u[0, 0], u_prev[0] - rate[0], u_prev[0] + rate[0]))
        acc = float(np.clip(u[0, 1], u_prev[1] - rate[1], u_prev[1] + rate[1]))
        steer = float(np.clip(steer, -cfg.steer_max, cfg.steer_max))
        acc = float(np.clip(acc, cfg.acc_min, cfg.acc_max))
        u = u.copy()
        u[0] = steer, acc
        self.u_plan = u
        return {"steering": steer, "acceleration": acc}


def _rollout(z0: np.ndarray, u: np.ndarray, dt: float, lr: float) -> np.ndarray:
    """States (N+1, 4) from ``z0`` under inputs ``u`` (N, 2), speed kept >= 0 (scalar maths: N is small)."""
    out = np.empty((len(u) + 1, NX))
    x, y, psi, v = (float(c) for c in z0)
    out[0] = x, y, psi, v
    for k, (delta, a) in enumerate(u.tolist()):
        beta = math.atan(0.5 * math.tan(delta))
        x += v * math.cos(psi + beta) * dt
        y += v * math.sin(psi + beta) * dt
        psi += v * math.sin(beta) / lr * dt
        v = max(v + a * dt, 0.0)
        out[k + 1] = x, y, psi, v
    return out


def _extend(path: np.ndarray, profile: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """The path extended straight beyond its end by ``length`` m (the profile keeps its last value)."""
    d = path[-1] - path[-2]
    d = d / max(np.linalg.norm(d), 1e-9)
    return np.vstack([path, path[-1] + length * d]), np.append(profile, profile[-1])
