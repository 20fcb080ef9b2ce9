"""The outer loop of Section V-A.2 as a public class: position in, attitude and thrust out.

:class:`PositionController` wraps the core's ``slflc._core.PositionController`` (three axis
laws combined by eqs. 39-41, the total tilt limit and the thrust limits, all in C++). It is built
from plain values (a law, the axes' parameters, a mass in kg, a tilt limit in degrees, thrust
limits as ratios of m g), takes numpy arrays and returns a :class:`PositionCommand` holding the
attitude as a quaternion and as Euler angles, and the thrust. Nothing here computes a control
law: every number of a command comes from the core.

Frames are the core's: world z up, body x forward, y left, z up (FLU); the attitude is
R = Rz(yaw) Ry(pitch) Rx(roll), body to world, so positive pitch accelerates +x and positive
roll accelerates -y. :mod:`slflc.vehicle.frames` converts to MAVLink's NED / FRD.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import Any, Mapping

import numpy as np

from slflc import _core
from slflc.core.laws import LAW_PARAMS, LAWS, make_params
from slflc.core.errors import InputError
from slflc.core.parameters import declarations
from slflc.scenario import checks, configuration
from slflc.scenario.schema import Scenario

GRAVITY = _core.standard_gravity
_DECLARED = {p["name"]: p for p in declarations("ControllerSettings")}
MASS_MAX = 1e4  # kg, the core's mass_max (the outer loop serves any vehicle, not only the scenario's)
TILT_MAX_DEG_LIMIT = _DECLARED["tilt_max_deg"]["hi"]  # deg, as controller.tilt_max_deg
THRUST_MAX_RATIO_LIMIT = _DECLARED["thrust_max_ratio"]["hi"]  # as controller.thrust_max_ratio


@dataclass(frozen=True, eq=False)
class PositionCommand:
    """One step's attitude-and-thrust command (read-only; the arrays are not writeable).

    Attributes
    ----------
    quaternion : numpy.ndarray, shape (4,)
        The commanded attitude (w, x, y, z), body to world, of R = Rz(yaw) Ry(pitch) Rx(roll).
    roll, pitch, yaw : float
        The commanded attitude in rad; ``yaw`` is the reference's yaw, passed through.
    euler : numpy.ndarray, shape (3,)
        (roll, pitch, yaw) in rad.
    thrust : float
        The collective thrust along body z in N (eq. 41), inside the thrust limits.
    thrust_ratio : float
        ``thrust`` / (m g), with the controller's model mass.
    acceleration_command : numpy.ndarray, shape (3,)
        The three axes' commands (desired accelerations a_x, a_y, a_z in m/s^2, in the frame
        aligned with the vehicle's yaw) that eqs. 39-41 turned into this command.
    tilt_limited : bool
        The total tilt limit acted on this step.
    thrust_limited : bool
        A thrust limit acted on this step.
    status : slflc.StepStatus
        ``StepStatus.ok``, or why the step was rejected; a rejected step holds the last
        command (and its flags) and leaves the controller's state untouched.
    """

    quaternion: np.ndarray
    roll: float
    pitch: float
    yaw: float
    euler: np.ndarray
    thrust: float
    thrust_ratio: float
    acceleration_command: np.ndarray
    tilt_limited: bool
    thrust_limited: bool
    status: _core.StepStatus

    @property
    def rejected(self) -> bool:
        """True when the step was rejected and this is the held command."""
        return self.status != _core.StepStatus.ok


def _read_only(values) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise InputError(f"{name}: must be a number (got {value!r})")
    return float(value)


def _in_range(name: str, value: Any, low: float, high: float, *, low_open: bool,
              high_open: bool, unit: str = "") -> float:
    """``value`` as a float inside the interval, else an InputError naming ``name`` and it."""
    x = _number(name, value)
    above = x > low if low_open else x >= low
    below = x < high if high_open else x <= high
    if not (math.isfinite(x) and above and below):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise InputError(f"{name}: must be in {interval}{unit} (got {value!r})")
    return x


def _vector(name: str, value: Any) -> list[float]:
    """A (3,) array of numbers as a list of floats; NaN and Inf pass (the core rejects them)."""
    try:
        array = np.asarray(value)
    except Exception:  # ragged sequences and the like
        raise InputError(f"{name}: must be an array of shape (3,) (got {value!r})") from None
    if array.dtype.kind not in "iuf":
        raise InputError(f"{name}: must be an array of 3 real numbers (got {value!r})")
    if array.shape != (3,):
        raise InputError(f"{name}: must be an array of shape (3,) (got shape {array.shape})")
    return array.astype(float).tolist()


def _axis(law: str, name: str, value: Any):
    """One axis' core parameters: None (the law's defaults), a mapping of fields for
    :func:`slflc.make_params`, or parameters it made."""
    if value is None or isinstance(value, Mapping):
        try:
            return make_params(law, value or {})
        except InputError as exc:
            raise InputError(f"{name}.{exc}") from None
    if not isinstance(value, LAW_PARAMS[law]):
        raise InputError(f"{name}: must be a mapping of {law} fields or {LAW_PARAMS[law].__name__} "
                         f"from slflc.make_params({law!r}, ...) (got {type(value).__name__})")
    try:
        _core.check_params(value)
    except ValueError as exc:
        raise InputError(f"{name}.{exc}") from None
    return value


class PositionController:
    """The outer loop: three axis laws (x -> pitch, y -> roll, z -> thrust) and eqs. 39-41.

    Parameters
    ----------
    law : str
        The axes' law: a key of ``slflc._core.laws`` ('flc', 'sl_flc', 'pid_equivalent', ...).
    x, y, z : mapping or law parameters, optional
        Each axis' parameters: a mapping of the law's fields (e.g. ``{"k1": 4.5, "k2": 4.0}``),
        passed to :func:`slflc.make_params`, or the parameters it returned. None: the law's
        defaults.
    mass : float
        The controller's model mass in kg, in (0, 1e4].
    tilt_max_deg : float, default 35
        The total tilt limit (angle between the thrust axis and the vertical) in degrees, in
        (0, 80).
    thrust_min_ratio : float, default 0.1
        The lowest thrust as a ratio of m g, in [0, 1).
    thrust_max_ratio : float or None, default 1.95
        The highest thrust as a ratio of m g, in (1, 5]; None: no upper bound.
    body_rate_terms : bool, default True
        Use eq. 35's body-rate terms (q w - r v, ...) in eqs. 39-41.

    Raises
    ------
    slflc.core.errors.InputError
        A value outside its range; the one-line message names the argument (``x.k1: ...`` for
        an axis field) and the range.

    See Also
    --------
    from_scenario : the same controller configured from a scenario's controller section.

    Examples
    --------
    >>> import numpy as np, slflc
    >>> pc = slflc.PositionController("flc", x={"k1": 4.5, "k2": 4.0},
    ...                               y={"k1": 4.7, "k2": 4.1}, z={"k1": 8.0, "k2": 3.8},
    ...                               mass=1.875)
    >>> cmd = pc.update(np.zeros(3), np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 0.0]))
    >>> round(cmd.thrust_ratio, 12), cmd.quaternion.tolist()
    (1.0, [1.0, 0.0, 0.0, 0.0])
    """

    def __init__(self, law: str, x: Any = None, y: Any = None, z: Any = None, *, mass: float,
                 tilt_max_deg: float = 35.0, thrust_min_ratio: float = 0.1,
                 thrust_max_ratio: float | None = 1.95, body_rate_terms: bool = True) -> None:
        if not isinstance(law, str) or law not in LAWS:
            raise InputError(f"law: must be one of {', '.join(LAWS)} (got {law!r})")
        mass = _in_range("mass", mass, 0.0, MASS_MAX, low_open=True, high_open=False, unit=" kg")
        tilt_max_deg = _in_range("tilt_max_deg", tilt_max_deg, 0.0, TILT_MAX_DEG_LIMIT,
                                 low_open=True, high_open=True, unit=" deg")
        thrust_min_ratio = _in_range("thrust_min_ratio", thrust_min_ratio, 0.0, 1.0,
                                     low_open=False, high_open=True)
        if thrust_max_ratio is not None:
            thrust_max_ratio = _in_range("thrust_max_ratio", thrust_max_ratio, 1.0,
                                         THRUST_MAX_RATIO_LIMIT, low_open=True, high_open=False)
        if not isinstance(body_rate_terms, bool):
            raise InputError(f"body_rate_terms: must be True or False (got {body_rate_terms!r})")
        axes = [_axis(law, name, value) for name, value in zip("xyz", (x, y, z))]

        params = _core.PositionControllerParams()
        params.mass = mass
        params.gravity = GRAVITY
        params.tilt_max = math.radians(tilt_max_deg)
        params.thrust_min = thrust_min_ratio * mass * GRAVITY
        params.thrust_max = (math.nan if thrust_max_ratio is None  # NaN: no upper bound
                             else thrust_max_ratio * mass * GRAVITY)
        params.body_rate_terms = body_rate_terms
        try:
            core = _core.PositionController(params, *axes)
        except ValueError as exc:  # the core's own check, a backstop of the ones above
            raise InputError(str(exc)) from None
        self._setup(law, core, mass, tilt_max_deg, thrust_min_ratio, thrust_max_ratio,
                    body_rate_terms)

    @classmethod
    def from_scenario(cls, scenario, law: str) -> "PositionController":
        """The position controller that flies ``law`` in ``scenario``.

        Parameters
        ----------
        scenario : slflc.scenario.schema.Scenario
            Its ``controller`` section gives the gains, the tilt and thrust limits and the model
            mass (the vehicle's when unset), exactly as :func:`slflc.sim.flight.simulate` uses them.
        law : str
            a key of ``slflc._core.laws`` ('flc', 'sl_flc', 'pid_equivalent', ...).

        Returns
        -------
        PositionController

        Raises
        ------
        slflc.core.errors.InputError
            An unknown law, or parameters the core refuses (the message names the field).
        """
        if not isinstance(scenario, Scenario):
            raise InputError(f"scenario: must be a slflc.scenario.schema.Scenario (got {type(scenario).__name__})")
        if not isinstance(law, str) or law not in LAWS:
            raise InputError(f"law: must be one of {', '.join(LAWS)} (got {law!r})")
        c = scenario.controller
        self = cls.__new__(cls)
        self._setup(law, checks.position_controller(scenario, law), configuration.model_mass(scenario),
                    c.tilt_max_deg, c.thrust_min_ratio, c.thrust_max_ratio, c.body_rate_terms)
        return self

    def _setup(self, law, core, mass, tilt_max_deg, thrust_min_ratio, thrust_max_ratio,
               body_rate_terms) -> None:
        self._law = law
        self._core = core
        self._mass = float(mass)
        self._tilt_max_deg = float(tilt_max_deg)
        self._thrust_min_ratio = float(thrust_min_ratio)
        self._thrust_max_ratio = None if thrust_max_ratio is None else float(thrust_max_ratio)
        self._body_rate_terms = bool(body_rate_terms)

    def update(self, position, velocity, attitude, reference_position, reference_velocity=None,
               reference_acceleration=None, *, rates=None, acceleration=None,
               reference_yaw: float = 0.0, dt: float = 0.01) -> PositionCommand:
        """One step of the outer loop.

        Parameters
        ----------
        position, velocity : array_like, shape (3,)
            The vehicle's estimated world position (m) and velocity (m/s), z up.
        attitude : array_like, shape (3,)
            The vehicle's estimated (roll, pitch, yaw) in rad; its yaw sets the frame the axes
            work in, and roll and pitch the body velocities of the body-rate terms.
        reference_position : array_like, shape (3,)
            The set-point's world position (m).
        reference_velocity, reference_acceleration : array_like, shape (3,), optional
            Its velocity (m/s) and acceleration (m/s^2, the feed-forward of eq. 4); None: zero.
        rates : array_like, shape (3,), optional
            The body rates (p, q, r) in rad/s for the body-rate terms; None: zero.
        acceleration : array_like, shape (3,), optional
            The measured world acceleration (m/s^2, z up; e.g. the accelerometer's specific force
            rotated to the world, gravity removed), which INDI flies on; None (or NaN): not
            measured, the axes estimate it from the velocity.
        reference_yaw : float, default 0
            The commanded yaw in rad (passed through to the command).
        dt : float, default 0.01
            The time since the last step in s, in [1e-5, 1].

        Returns
        -------
        PositionCommand
            The command. A NaN, Inf or beyond-range (1e6) input, or a dt outside its range, is
            not an error: the core rejects the step, holds its last command (level at the
            clamped m g before any step) and says why in ``status``; a command is never NaN.

        Raises
        ------
        slflc.core.errors.InputError
            An argument that is not an array of shape (3,) of real numbers (or, for
            ``reference_yaw`` and ``dt``, not a number).
        """
        zero = (0.0, 0.0, 0.0)
        estimate = _core.VehicleEstimate()
        estimate.position = _vector("position", position)
        estimate.velocity = _vector("velocity", velocity)
        estimate.roll, estimate.pitch, estimate.yaw = _vector("attitude", attitude)
        estimate.rates = zero if rates is None else _vector("rates", rates)
        if acceleration is not None:
            estimate.acceleration = _vector("acceleration", acceleration)
        reference = _core.PositionReference()
        reference.position = _vector("reference_position", reference_position)
        if reference_velocity is not None:
            reference.velocity = _vector("reference_velocity", reference_velocity)
        if reference_acceleration is not None:
            reference.acceleration = _vector("reference_acceleration", reference_acceleration)
        reference.yaw = _number("reference_yaw", reference_yaw)
        return self._command(self._core.update(estimate, reference, _number("dt", dt)))

    def _command(self, c) -> PositionCommand:
        return PositionCommand(
            quaternion=_read_only(_core.quaternion_from_euler(c.roll, c.pitch, c.yaw)),
            roll=c.roll, pitch=c.pitch, yaw=c.yaw,
            euler=_read_only((c.roll, c.pitch, c.yaw)),
            thrust=c.thrust,
            thrust_ratio=c.thrust / (self._mass * GRAVITY),
            acceleration_command=_read_only(c.axis_commands),
            tilt_limited=c.tilt_limited, thrust_limited=c.thrust_limited, status=c.status,
        )

    def reset(self) -> None:
        """Forget everything learnt and held: the axes' state, the last command and the count
        of rejected steps; the parameters stay."""
        self._core.reset()

    @property
    def law(self) -> str:
        """The axes' law."""
        return self._law

    @property
    def mass(self) -> float:
        """The model mass (kg) of eq. 41."""
        return self._mass

    @property
    def tilt_max_deg(self) -> float:
        """The total tilt limit in degrees."""
        return self._tilt_max_deg

    @property
    def thrust_limits(self) -> tuple[float, float]:
        """(lowest, highest) thrust in N; the highest is inf when unbounded."""
        high = self._thrust_max_ratio
        # the same products as the core's parameters, to the last bit
        return (self._thrust_min_ratio * self._mass * GRAVITY,
                math.inf if high is None else high * self._mass * GRAVITY)

    @property
    def body_rate_terms(self) -> bool:
        """Whether eqs. 39-41 use the body-rate terms."""
        return self._body_rate_terms

    @property
    def gains(self) -> np.ndarray:
        """The axes' current gains, shape (2, 3): row 0 the position gains k1 (k_x, k_y, k_z),
        row 1 the velocity gains k2 (k_u, k_v, k_w); SL-FLC's change as it learns."""
        return np.array(self._core.gains, dtype=float).reshape(2, 3)

    @property
    def disturbance_estimates(self) -> np.ndarray:
        """The axes' disturbance estimates d_hat (m/s^2), shape (3,): x, y, z."""
        return np.array(self._core.disturbance_estimates, dtype=float)

    @property
    def rejected(self) -> int:
        """How many steps were rejected since construction or the last reset."""
        return self._core.rejected

    def __repr__(self) -> str:
        high = "none" if self._thrust_max_ratio is None else f"{self._thrust_max_ratio:g}"
        return (f"PositionController({self._law!r}, mass={self._mass:g} kg, "
                f"tilt_max={self._tilt_max_deg:g} deg, thrust=[{self._thrust_min_ratio:g}, "
                f"{high}] m g)")
