"""The flight stack one UAV runs: MPC tracker -> SE(3) controller -> multirotor dynamics.

The swarm loop calls :meth:`MultirotorVehicle.fly_to` with a new position goal (typically every
0.1 s, a few decimetres ahead, with the velocity it implies as feed-forward) and
:meth:`MultirotorVehicle.advance` to let simulated time pass.
Inside ``advance`` every physics step (default 200 Hz) runs, in order:

1. the MPC solve, when one is due (default 10 Hz, on the physics step grid);
2. the SE(3) controller on the current reference and true state -> motor commands;
3. one RK4 step of the dynamics (motor lag, drag, wind);
4. the reference propagated along the MPC plan by one physics step.

Steps 2-4 between two solves are ``swarmnet.core.flight_kernel.fly_steps``, plain Python
here (what a UAV process flies) and compiled in ``swarm sim``: the same operations.

Everything is seeded by the ``seed`` argument alone (the wind gusts are the only randomness),
so the same seed and the same calls give a bit-identical trajectory.
"""

from __future__ import annotations

import math

from swarmnet.core.control import GeometricController, control_constants
from swarmnet.core.dynamics import Multirotor, MultirotorState
from swarmnet.core.flight_kernel import Floats, fly_steps
from swarmnet.core.flight_params import FlightParams
from swarmnet.core.mpc import PRESETS, AxisPlanner, MpcTracker, PlannerFactory
from swarmnet.core.odometry import stream_seed
from swarmnet.core.types import Vec3

STREAM_FLIGHT = 4
"""The random stream of a UAV's flight stack (its wind gusts): ``stream_seed(scenario seed,
UAV id, STREAM_FLIGHT)``."""


def _finite_vec(name: str, v: Vec3) -> Vec3:
    out = (float(v[0]), float(v[1]), float(v[2]))
    if not all(math.isfinite(c) for c in out):
        raise ValueError(f"{name}: must be finite, got {v}")
    return out


class MultirotorVehicle:
    """One simulated UAV with its own flight stack. Starts hovering at ``position``."""

    def __init__(
        self,
        params: FlightParams,
        position: Vec3,
        seed: int,
        *,
        planner: PlannerFactory = AxisPlanner,
    ) -> None:
        """``planner`` makes the MPC's axis planners (a test hands in one that fails)."""
        self.params = params
        start = _finite_vec("position", position)
        self.body = Multirotor(params.multirotor, params.wind, seed)
        hover = params.multirotor.hover_motor_speed
        self.body.reset(MultirotorState(start, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0),
                                        (0.0, 0.0, 0.0), (hover,) * 4))  # fmt: skip
        horizontal, vertical = PRESETS[params.preset]
        self.mpc = MpcTracker(params.mpc, horizontal, vertical, start, planner=planner)
        self.controller = GeometricController(params.control, params.multirotor)
        self.dt = 1.0 / params.physics_rate_hz
        self._steps_per_mpc = round(params.physics_rate_hz / params.mpc_rate_hz)
        self.steps = 0
        self.body._prepare(self.dt)
        wind = params.wind
        lims = self.mpc.limits
        plan = (
            params.mpc.step_s, self.dt, self.dt * self.dt / 2.0, self.dt * self.dt * self.dt / 6.0,
            self.body._gust_phi, self.body._gust_kick, *(lim.j_max for lim in lims),
            *(lim.v_max for lim in lims), *(lim.a_max for lim in lims), *wind.steady,
        )  # fmt: skip
        self.constants: tuple[Floats, Floats, Floats] = (
            self.body.constants,
            control_constants(params.control, params.multirotor, params.yaw),
            tuple(float(x) for x in plan),
        )
        """The constants of ``fly_steps``: body, controller, plan and clock."""
        self.acceleration: Vec3 = (0.0, 0.0, 0.0)
        """True acceleration over the last physics step (velocity difference / dt), m/s^2."""

    @property
    def time(self) -> float:
        """Simulated seconds since creation."""
        return self.steps * self.dt

    @property
    def position(self) -> Vec3:
        """True position, m."""
        b = self.body
        return (b.px, b.py, b.pz)

    @property
    def velocity(self) -> Vec3:
        """True velocity, m/s."""
        b = self.body
        return (b.vx, b.vy, b.vz)

    @property
    def attitude(self) -> tuple[Vec3, Vec3, Vec3]:
        """Rotation matrix body -> world, row-major."""
        return self.body.rotation()

    @property
    def reference(self) -> tuple[Vec3, Vec3, Vec3, Vec3]:
        """The MPC reference (position, velocity, acceleration, jerk) tracked now."""
        return self.mpc.reference

    @property
    def goal(self) -> Vec3:
        """The last position given to :meth:`fly_to`."""
        return self.mpc.goal

    @property
    def setpoint(self) -> Vec3:
        """The point tracked now: the goal, moved along the feed-forward velocity (if any)."""
        return self.mpc.setpoint

    def fly_to(self, target: Vec3, velocity: Vec3 | None = None) -> None:
        """Set a new position goal; the MPC plans towards it (within the preset limits).

        Without ``velocity`` the UAV stops and holds at ``target``. With ``velocity`` (m/s,
        world frame) it follows the moving setpoint ``target + velocity * tau`` (``tau`` from
        this call), as the swarm loop needs when it sends ``p + v_new`` with
        ``velocity = v_new / loop_dt`` every loop. A setpoint not refreshed keeps moving for
        ``MpcParams.feedforward_timeout_s`` (1 s) and is then held. The velocity is clipped
        to the preset's limits. Raises ValueError for a non-finite target or velocity.
        """
        goal = _finite_vec("target", target)
        feedforward = None if velocity is None else _finite_vec("velocity", velocity)
        self.mpc.set_goal(goal, feedforward)

    def advance(self, duration: float) -> None:
        """Simulate ``duration`` seconds, a whole number of physics steps."""
        n = round(duration * self.params.physics_rate_hz)
        if not (math.isfinite(duration) and duration >= 0.0) or abs(n * self.dt - duration) > 1e-9:
            raise ValueError(
                f"duration: must be a non-negative multiple of {self.dt} s, got {duration}"
            )
        per_mpc = self._steps_per_mpc
        while n:
            if self.steps % per_mpc == 0:
                self.mpc.solve()
            chunk = min(n, per_mpc - self.steps % per_mpc)
            self._fly(chunk)
            n -= chunk

    def kernel_inputs(self, steps: int) -> tuple[Floats, Floats, list[float], Floats, Floats,
                                                 Floats, list[list[float]]]:  # fmt: skip
        """``fly_steps``'s state arguments for the next ``steps`` steps: body, gust, the
        gusts' draws (made now), integral, reference, clock and plans."""
        body, mpc = self.body, self.mpc
        ref, plan_age, command_age = mpc.kernel_state()
        draws = body.gust_draws(steps)
        clock = (plan_age, command_age, body.time)
        return body.as_tuple(), body.gust, draws, self.controller.integral, ref, clock, mpc.plans

    def kernel_outputs(
        self, done: int, body: Floats, gust: Floats, integral: Floats, thrust: float,
        ref: Floats, clock: Floats, v_before: Floats,
    ) -> None:  # fmt: skip
        """Take back ``fly_steps``'s results (``done`` steps); raises ``NumericalError`` if
        the state became non-finite."""
        if not done:
            return
        b = self.body
        b.set_tuple(body)
        b.gust, b.time = (gust[0], gust[1], gust[2]), clock[2]
        self.controller.integral = (integral[0], integral[1], integral[2])
        self.controller.last_thrust = thrust
        self.mpc.set_kernel_state(ref, clock[0], clock[1])
        self.steps += done
        dt = self.dt
        # The last step's velocity change (the only one anybody reads).
        self.acceleration = ((b.vx - v_before[0]) / dt, (b.vy - v_before[1]) / dt,
                             (b.vz - v_before[2]) / dt)  # fmt: skip
        b._check_finite()

    def _fly(self, steps: int) -> None:
        """``steps`` physics steps with no MPC solve among them (``fly_steps``)."""
        out = fly_steps(steps, *self.kernel_inputs(steps), *self.constants)
        self.kernel_outputs(*out)


def seeded_vehicle(
    params: FlightParams, position: Vec3, seed: int, uav_id: int
) -> MultirotorVehicle:
    """UAV ``uav_id``'s multirotor at ``position`` in a scenario of seed ``seed`` (its own
    random stream): what a UAV process and ``swarm sim`` both fly."""
    return MultirotorVehicle(params, position, seed=stream_seed(seed, uav_id, STREAM_FLIGHT))
