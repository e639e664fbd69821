"""OMPL 2.0 (PyPI ``ompl``) on a `rtcjax.search.problem.Problem`: the peer of the batched RRT and KPIECE.

`OmplProblem(problem)` builds an OMPL ``control.SimpleSetup`` from the very values the batched
planners search with, so both sides solve one problem:

* state: the full system state ``x = [qpos, qvel]`` (nx,) packed into an OMPL compound space
  (`StateLayout`) whose distance is the problem's `Metric`: gripper (x, y) weight 1, yaw
  ``w_yaw``, the tracked object's (x, y) ``w_obj``, the rest of x (objects, fingers, velocities)
  weight 0; its bounds are the problem's `StateSampler` box, so OMPL samples the same states;
* controls: the problem's `ControlSpace` box (ch. 3 reaching: |vx|, |vy|, |ω| ≤ 0.05), the fingers
  held at its opening, each control held the propagator's duration (OMPL: step size = duration,
  one step per control);
* propagation: `MjStepPropagator`, the Python function OMPL calls once per propagation: native
  MuJoCo ``mj_step`` on one ``MjData`` for the model's ``steps_per_knot`` steps, judged with the
  problem propagator's `Validity`, region and mask from the same sensors (objects inside the
  shelf region, the gripper's ``static_*`` wall sensors at every step, no divergence). OMPL
  checks states, not motions, so an invalid motion's result is marked (NaN) and refused;
* goal: the problem's goal as a ``GoalSampleableRegion`` (satisfied ⇔ distance 0), its own
  ``satisfied`` and ``distance`` called on each state; RRT's goal-bias samples come from
  ``goal.sample``, drawn once;
* KPIECE1's default projection: `rtcjax.search.problem.projection` (gripper x, y, yaw), 0.05 cells.

Limits of the 2.0.1 Python bindings met here (also in benchmarks/RESULTS.md, session 10):

* ``Planner.params()`` returns an unbound C++ type (``ompl::base::ParamSet``) and raises, so no
  planner parameter is reachable by name;
* ``KPIECE1`` exposes no setters: goal bias (0.05; the thesis code set 0.1), border fraction (0.8),
  close-sample count and projection stay at OMPL's defaults (the projection must be the space's
  default); the benchmark gives the batched KPIECE the same goal bias and border fraction;
* ``SimpleDirectedControlSampler`` has no bound constructor, so OMPL's RRT always tries one random
  control per extension (k = 1); the batched planners' best-of-m is set to m = 1 for a like
  comparison unless asked otherwise;
* ``ProjectionEvaluator.setCellSizes`` has only the per-dimension overload, which fails
  ("Dimension 0 is not defined") until the projection is set up; cell sizes are set after
  ``SimpleSetup.setup()``;
* ``StateSpace.distance`` cannot be overridden from Python (the metric is built from weighted
  components; yaw is a bounded real component, not wrapped, as the sampler's yaw is ±π/2);
* ``RNG.setSeed`` takes effect once per process, before any sampler exists, so every seeded run
  needs a fresh process (`benchmarks/kinodynamic_peer.py` runs OMPL in spawned workers);
* nanobind reports leaked instances at interpreter exit (harmless noise on stderr).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

CELL = 0.05   # m (and rad): KPIECE's projection cells (thesis)


def ompl_available() -> bool:
    try:
        from ompl import base, control  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class StateLayout:
    """Where each entry of ``x`` (nx,) lives in the OMPL compound state.

    Components: 0 gripper (x, y); 1 gripper yaw; 2 the tracked object's (x, y) (only when the
    metric tracks one); last: every remaining entry of x.
    """

    xy: np.ndarray       # (2,) indices into x
    yaw: np.ndarray      # (1,)
    tracked: np.ndarray  # (2,) or (0,)
    rest: np.ndarray
    nx: int

    @classmethod
    def of(cls, bm, slot: int = -1) -> "StateLayout":
        idx = bm.idx
        xy, yaw = np.asarray(idx.robot_qpos[:2], int), np.asarray(idx.robot_qpos[2:], int)
        tracked = np.asarray(idx.obj_qpos[slot, :2], int) if slot >= 0 else np.zeros(0, int)
        used = set(xy.tolist()) | set(yaw.tolist()) | set(tracked.tolist())
        return cls(xy, yaw, tracked, np.array([i for i in range(bm.nx) if i not in used], int), bm.nx)

    @property
    def parts(self) -> list[np.ndarray]:
        return [p for p in (self.xy, self.yaw, self.tracked, self.rest) if len(p)]

    def write(self, x, s) -> None:
        """Put state ``x`` (nx,) into the OMPL compound state ``s``."""
        x = np.asarray(x, float)
        for i, p in enumerate(self.parts):
            s[i][0 : len(p)] = x[p].tolist()

    def read(self, s) -> np.ndarray:
        """(nx,) state of the OMPL compound state ``s``."""
        x = np.empty(self.nx)
        for i, p in enumerate(self.parts):
            x[p] = s[i][0 : len(p)]
        return x


class MjStepPropagator:
    """One propagation at a time on native MuJoCo: ``step(x, u) -> (x_next (nx,), valid)``.

    x (nx,) full state, u (4,) control, held ``bm.knot_dt`` s as ``bm.steps_per_knot`` calls of
    ``mujoco.mj_step`` from a reset ``MjData`` (as the batched native propagator starts each
    simulation); validity as ``propagator`` (a `rtcjax.search.space.Propagator`) judges it.
    ``count``: propagations; ``engine_s``: wall seconds spent in them.
    """

    def __init__(self, propagator):
        self.bm, self.validity = propagator.bm, propagator.validity
        self.region, self.mask = np.asarray(propagator.region), np.asarray(propagator.mask)
        self.data = mujoco.MjData(self.bm.model)
        self.count, self.engine_s = 0, 0.0

    def step(self, x, u) -> tuple[np.ndarray, bool]:
        from rtcjax.dynamics.types import diverged, to_ctrl
        from rtcjax.search.space import outside_region

        t0 = time.perf_counter()
        bm, d, v = self.bm, self.data, self.validity
        m = bm.model
        x = np.asarray(x, float)
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:] = x[: bm.nq], x[bm.nq :]
        d.ctrl[:] = to_ctrl(np.asarray(u, float))
        warn0 = sum(w.number for w in d.warning)
        ss, fs = bm.idx.sens_static, bm.idx.sens_force
        touched, force = False, 0.0
        for _ in range(bm.steps_per_knot):
            mujoco.mj_step(m, d)
            touched = touched or bool(d.sensordata[ss].max() > 0.5)
            if v.force_limit is not None:
                f = np.sqrt((d.sensordata[fs] ** 2).sum(-1))
                force = max(force, float(np.where(self.mask, f, 0.0).max()))
        xn = np.concatenate([d.qpos, d.qvel])
        unstable = bool(diverged(d.qpos, d.qvel)) or sum(w.number for w in d.warning) > warn0
        valid = not (unstable or bool(outside_region(xn[bm.idx.obj_qpos], self.region, self.mask)))
        if v.walls:
            valid = valid and not touched
        if v.force_limit is not None:
            valid = valid and force <= v.force_limit
        self.count += 1
        self.engine_s += time.perf_counter() - t0
        return xn, valid


def goal_functions(problem):
    """(satisfied(x) -> bool, distance(x) -> float) of the problem's goal for one state x (nx,): its own
    ``satisfied`` and ``distance`` on a batch of one (a `ReachGoal` is jit-compiled: ~0.15 ms a state)."""
    bm, goal = problem.bm, problem.goal
    ri, oi = bm.idx.robot_qpos, bm.idx.obj_qpos
    return (lambda x: bool(np.asarray(goal.satisfied(x[None, ri], x[None][:, oi]))[0]),
            lambda x: float(np.asarray(goal.distance(x[None, ri], x[None][:, oi]))[0]))


@dataclass
class OmplResult:
    """One OMPL planning run. controls (T, 4), states (T+1, nx): the solution (empty when unsolved)."""

    planner: str
    solved: bool
    planning_time_s: float       # wall s of SimpleSetup.solve (OMPL's clock): time to the first solution when solved
    propagations: int
    tree_size: int               # vertices of the planner's data
    goal_distance: float         # m: the goal distance of the best state found
    controls: np.ndarray
    states: np.ndarray

    @property
    def propagations_per_s(self) -> float:
        return self.propagations / max(self.planning_time_s, 1e-9)


class OmplProblem:
    """A `rtcjax.search.problem.Problem` as an OMPL ``control.SimpleSetup`` (see the module's notes).

    goal_samples: how many goal states ``problem.goal.sample`` draws (once) for RRT's goal bias;
    key: the jax key of those samples.
    """

    def __init__(self, problem, goal_samples: int = 256, key=None):
        import jax
        from ompl import base as ob
        from ompl import control as oc

        from rtcjax.search.problem import projection

        self.problem = problem
        bm, metric, smp, cs = problem.bm, problem.metric, problem.sampler, problem.controls
        self.layout = L = StateLayout.of(bm, metric.slot)
        self.prop = MjStepPropagator(problem.propagator)
        self.opening = float(cs.opening)
        self.start = np.asarray(problem.start, float)
        self.satisfied, self.distance = goal_functions(problem)

        def real(lo, hi):
            rv = ob.RealVectorStateSpace(len(lo))
            b = ob.RealVectorBounds(len(lo))
            for i, (a, c) in enumerate(zip(lo, hi)):
                b.setLow(i, float(a))
                b.setHigh(i, float(c))
            rv.setBounds(b)
            return rv

        space = ob.CompoundStateSpace()
        space.addSubspace(real(smp.box[0::2], smp.box[1::2]), 1.0)
        space.addSubspace(real([-smp.yaw_max], [smp.yaw_max]), float(metric.w_yaw))
        if len(L.tracked):
            ob_box = smp.object_box or (bm.scenes[0].shelf.x_min, bm.scenes[0].shelf.x_max,
                                        bm.scenes[0].shelf.y_min, bm.scenes[0].shelf.y_max)
            space.addSubspace(real(ob_box[0::2], ob_box[1::2]), float(metric.w_obj))
        space.addSubspace(real([-1e3] * len(L.rest), [1e3] * len(L.rest)), 0.0)

        class GripperProjection(ob.ProjectionEvaluator):
            def getDimension(self):
                return 3

            def project(self, s, out):
                out[0:3] = projection(np.array([s[0][0], s[0][1], s[1][0]]))

        self._proj = GripperProjection(space)
        space.registerDefaultProjection(self._proj)

        cspace = oc.RealVectorControlSpace(space, 3)
        cb = ob.RealVectorBounds(3)
        for i, h in enumerate(cs.high):
            cb.setLow(i, -float(h))
            cb.setHigh(i, float(h))
        cspace.setBounds(cb)
        self.space, self.cspace = space, cspace
        self.ss = ss = oc.SimpleSetup(cspace)
        self.si = si = ss.getSpaceInformation()
        ss.setStatePropagator(self._propagate)
        ss.setStateValidityChecker(self._valid)
        si.setPropagationStepSize(bm.knot_dt)
        si.setMinMaxControlDuration(1, 1)

        st = si.allocState()
        L.write(self.start, st)
        ss.setStartState(st)

        key = jax.random.PRNGKey(0) if key is None else key
        r0, o0 = problem.robot_objects(self.start)
        feats = np.asarray(problem.goal.sample(key, goal_samples, r0, o0))
        pool = np.repeat(self.start[None], len(feats), axis=0)
        pool[:, bm.idx.robot_qpos] = feats[:, :3]
        if metric.slot >= 0:
            pool[:, bm.idx.obj_qpos[metric.slot, :2]] = feats[:, 3:5]
        satisfied, distance = self.satisfied, self.distance

        class Goal(ob.GoalSampleableRegion):
            def __init__(self, si):
                super().__init__(si)
                self.setThreshold(1e-9)   # satisfied ⇔ distanceGoal 0 ⇔ the problem's goal test
                self.i = 0

            def distanceGoal(self, s):
                x = L.read(s)
                if not np.all(np.isfinite(x)):
                    return float("inf")
                return 0.0 if satisfied(x) else max(distance(x), 1e-6)

            def sampleGoal(self, s):
                L.write(pool[self.i % len(pool)], s)
                self.i += 1

            def maxSampleCount(self):
                return len(pool)

        self._goal = Goal(si)
        ss.setGoal(self._goal)

    def _propagate(self, start, control, duration, result):
        x = self.layout.read(start)
        xn, ok = self.prop.step(x, np.array([control[0], control[1], control[2], self.opening]))
        if not ok:
            xn[self.layout.rest[0]] = np.nan   # the validity checker refuses marked states
        self.layout.write(xn, result)

    def _valid(self, s) -> bool:
        return bool(np.all(np.isfinite(self.layout.read(s))))

    def solve(self, planner: str, time_limit: float, goal_bias: float = 0.1) -> OmplResult:
        """Plan with OMPL's ``RRT`` (goal bias ``goal_bias``) or ``KPIECE1`` until solved or ``time_limit`` s."""
        from ompl import base as ob
        from ompl import control as oc

        if planner not in ("rrt", "kpiece"):
            raise ValueError(f"unknown OMPL planner {planner!r}; choose rrt or kpiece")
        ss, si = self.ss, self.si
        ss.clear()
        if planner == "rrt":
            p = oc.RRT(si)
            p.setGoalBias(goal_bias)
        else:
            p = oc.KPIECE1(si)      # goal bias: OMPL's default 0.05 (no setter in the bindings)
        ss.setPlanner(p)
        ss.setup()
        for i in range(3):          # settable only once set up (see the module's notes)
            self._proj.setCellSizes(i, CELL)
        c0 = self.prop.count
        ss.solve(float(time_limit))
        t = float(ss.getLastPlanComputationTime())
        solved = bool(ss.haveExactSolutionPath())
        pd = ob.PlannerData(si)
        ss.getPlannerData(pd)
        controls, states, gdist = np.zeros((0, 4)), self.start[None], float("nan")
        if ss.haveSolutionPath():
            path = ss.getSolutionPath()
            xs = [self.layout.read(s) for s in path.getStates()]
            gdist = float(self._goal.distanceGoal(path.getStates()[-1]))
            if solved:
                states = np.array(xs)
                controls = np.array([[c[0], c[1], c[2], self.opening] for c in path.getControls()]).reshape(-1, 4)
        return OmplResult(planner, solved, t, self.prop.count - c0, int(pd.numVertices()), gdist, controls, states)


def seed_ompl(seed: int) -> None:
    """Seed OMPL's RNG; effective only before any OMPL sampler exists in this process."""
    from ompl import util as ou

    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)


def quiet_ompl() -> None:
    """Silence OMPL's info messages (warnings and errors still print)."""
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)


__all__ = ["ompl_available", "StateLayout", "MjStepPropagator", "goal_functions", "OmplResult", "OmplProblem",
           "seed_ompl", "quiet_ompl", "CELL"]
