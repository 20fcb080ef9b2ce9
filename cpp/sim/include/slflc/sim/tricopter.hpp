// Rigid-body model of the paper's tilt-rotor tricopter (Section V-A, Table 1), its rotor and servo
// dynamics and its mixer; and of the fixed-rotor multirotors (quadrotor X, hexarotor X) beside it,
// with control allocation from their effectiveness matrix. The tricopter, whose rear rotor tilts,
// keeps its own closed-form wrench and exact mixer: the special case it is.
//
// Frames: world x, y horizontal, z up; body x forward, y left, z up (FLU); R = Rz(yaw) Ry(pitch)
// Rx(roll). With these, positive pitch accelerates +x and positive roll accelerates -y, as in
// eq. 35 of the paper.
//
// Geometry (documented choice): the tilting rear rotor 1 sits at x = -l1 on the centre line; the
// fixed front pair at x = +l3, y = -l2 (rotor 2, right, clockwise) and y = +l2 (rotor 3, left,
// counter-clockwise). Table 1's arms l1 = 0.284, l2 = 0.212, l3 = 0.092 m are read this way because
// front rotors at y = +-0.092 m would put 10-inch propellers 0.18 m apart, less than their 0.25 m
// diameter. Rotor 1 spins counter-clockwise about its axis (0, sin mu, cos mu): tilting it by mu
// gives the side force whose moment about the centre of mass cancels the net drag torque in yaw.
//
// Rotor speed is in revolutions per second: with Kf = 4.209e-4 N s^2 the take-off mass of
// 1.875 kg hovers at about 103 rev/s on the rear rotor and 129 rev/s (7,700 rpm) on the front pair;
// in rad/s the same Kf would hover at about 1,200 rpm, which is not a propeller of this size.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstring>

#include "slflc/position_controller.hpp"
#include "slflc/sim/parameters.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc::sim {

using slflc::standard_gravity;

inline constexpr double empty_mass_min = 0.3;  // kg: no vehicle (nor payload drop) leaves less

// Table 1's vehicle. Inertia (kg m^2) of a 1.9 kg tricopter with 0.3 m arms is a documented
// estimate; drag acts on the air-relative velocity.
#define SLFLC_TRICOPTER_PARAMETERS(P)                                                              \
    P(double, mass, empty_mass_min, 10.0, open_below, "kg", "take-off mass (payload drops change it)", 1.875) \
    P(double, empty_mass, empty_mass_min, 10.0, open_below_or_unset, "kg",                        \
      "mass without payload: no payload step goes below it (unset: only the 0.3 kg floor)", unset) \
    P(double, arm_rear, 0.02, 2.0, closed, "m", "l1: rear (tilting) rotor behind the centre", 0.284) \
    P(double, arm_lateral, 0.02, 2.0, closed, "m", "l2: front rotors either side", 0.212)          \
    P(double, arm_front, 0.0, 2.0, closed, "m", "l3: front rotors ahead of the centre", 0.092)     \
    P(double, arm_length, 0.02, 2.0, closed, "m",                                                 \
      "quad_x, hex_x: each rotor's distance from the centre", 0.246)                              \
    P(double, thrust_coefficient, 0.0, 1e-2, open_below, "N s^2", "Kf: thrust = Kf W^2, W in rev/s", \
      4.209e-4)                                                                                   \
    P(double, drag_torque_ratio, 0.0, 0.1, closed, "m", "Km/Kf: rotor drag torque = Km W^2", 0.02) \
    P(Vec3, inertia, 0.005, 1.0, closed, "kg m^2", "principal moments of inertia", 0.028, 0.034,  \
      0.055)                                                                                      \
    P(double, rotor_time_constant, 0.005, 0.15, closed, "s", "first-order rotor lag", 0.03)        \
    P(double, servo_time_constant, 0.005, 0.2, closed, "s", "first-order tilt-servo lag", 0.04)   \
    P(double, rotor_speed_min, 0.0, 100.0, closed, "rev/s", "idle speed", 15.0)                   \
    P(double, rotor_speed_max, 20.0, 1000.0, open_below, "rev/s", "full throttle", 170.0)         \
    P(double, tilt_max, 0.05, 1.2, closed, "rad", "servo travel of the rear rotor", 0.5)          \
    P(double, rotor_radius, 0.01, 1.0, open_below, "m", "propeller radius (for ground effect)", 0.127) \
    P(double, linear_drag, 0.0, 5.0, closed, "N/(m/s)", "rotor (induced) drag", 0.2)             \
    P(Vec3, quadratic_drag, 0.0, 10.0, closed, "N/(m/s)^2", "body drag per body axis", 0.02, 0.02, \
      0.03)

// The airframes the simulator flies, declared once: key (in scenarios and on the command line),
// label, rotor count and MAVLink MAV_TYPE (HEARTBEAT.type).
enum class Airframe : int { tricopter, quad_x, hex_x };
struct AirframeInfo {
    const char* key;
    const char* label;
    int rotors;
    int mav_type;
};
inline constexpr AirframeInfo airframes[] = {{"tricopter", "tilt-rotor tricopter", 3, 15},
                                             {"quad_x", "quadrotor X", 4, 2},
                                             {"hex_x", "hexarotor X", 6, 13}};
inline constexpr int airframe_count = sizeof(airframes) / sizeof(airframes[0]);
inline constexpr int max_rotors = 6;

struct TricopterParams {
    Airframe airframe = Airframe::tricopter;  // which geometry the declared fields describe
    SLFLC_TRICOPTER_PARAMETERS(SLFLC_PARAMETER_FIELD)
};
SLFLC_DECLARE_PARAMETERS(TricopterParams, "vehicle", SLFLC_TRICOPTER_PARAMETERS)
using VehicleParams = TricopterParams;

inline int rotor_count(const TricopterParams& p) noexcept {
    const int a = static_cast<int>(p.airframe);
    return a >= 0 && a < airframe_count ? airframes[a].rotors : 0;
}

// The presets of each airframe. The tricopter is Table 1's (the declared defaults). quad_x is
// PX4's Holybro X500 as its Gazebo model (PX4-Autopilot Tools/simulation/gz/models/x500) gives it:
// 2.0 kg, inertia 0.0217 / 0.0217 / 0.04 kg m^2, rotors at (+-0.174, +-0.174) m, motorConstant
// 8.54858e-6 N/(rad/s)^2 (3.375e-4 N s^2 with W in rev/s), momentConstant 0.016 m, 1000 rad/s
// (159.2 rev/s) at full throttle, timeConstantUp 0.0125 s. hex_x is PX4's Typhoon H480 Gazebo
// model (sitl_gazebo models/typhoon_h480): 2.02 kg, inertia 0.011 / 0.015 / 0.021 kg m^2, the same
// motorConstant, momentConstant 0.06 m, 1500 rad/s (238.7 rev/s), with a 0.24 m arm (half its
// 480 mm motor-to-motor diagonal). Drag, idle speed and propeller radius keep Table 1's values.
inline TricopterParams airframe_preset(Airframe a) noexcept {
    TricopterParams p;
    p.airframe = a;
    if (a == Airframe::quad_x) {
        p.mass = 2.0;
        p.inertia = {0.02166666666666667, 0.02166666666666667, 0.04};
        p.arm_length = 0.174 * 1.4142135623730951;
        p.thrust_coefficient = 8.54858e-6 * 39.47841760435743;  // (2 pi)^2
        p.drag_torque_ratio = 0.016;
        p.rotor_speed_max = 1000.0 / 6.283185307179586;
        p.rotor_time_constant = 0.0125;
    } else if (a == Airframe::hex_x) {
        p.mass = 2.02;
        p.inertia = {0.011, 0.015, 0.021};
        p.arm_length = 0.24;
        p.thrust_coefficient = 8.54858e-6 * 39.47841760435743;
        p.drag_torque_ratio = 0.06;
        p.rotor_speed_max = 1500.0 / 6.283185307179586;
        p.rotor_time_constant = 0.0125;
    }
    return p;
}

// How the real vehicle differs from the model its autopilot and the controller believe in: the
// trim errors that the paper's d_hat(0) compensates (eq. 51).
#define SLFLC_VEHICLE_ERROR_PARAMETERS(P)                                                        \
    P(double, thrust_model_error, -0.5, 0.5, closed, "",                                          \
      "relative error of the true Kf against the mixer's (-0.03 = 3 % weaker)", 0.0)             \
    P(double, roll_bias, -0.2, 0.2, closed, "rad", "autopilot level error in roll", 0.0)         \
    P(double, pitch_bias, -0.2, 0.2, closed, "rad", "autopilot level error in pitch", 0.0)
SLFLC_PARAMETER_STRUCT(VehicleErrors, "vehicle", SLFLC_VEHICLE_ERROR_PARAMETERS)

inline ConfigCheck check(const TricopterParams& p) noexcept {
    if (auto r = check_parameters(p); !r) return r;
    if (rotor_count(p) == 0)
        return config_error("vehicle.airframe", "must be one of the %d airframes (got %d)",
                            airframe_count, static_cast<int>(p.airframe));
    if (is_set(p.empty_mass) && !(p.mass >= p.empty_mass - 1e-9))
        return config_error("vehicle.empty_mass", "must not exceed the take-off mass %g kg (got %g)",
                            p.mass, p.empty_mass);
    if (!(p.rotor_speed_min < p.rotor_speed_max))
        return config_error("vehicle.rotor_speed_min", "must be below rotor_speed_max = %g (got %g)",
                            p.rotor_speed_max, p.rotor_speed_min);
    return {};
}

// The fixed-rotor layouts, in PX4's motor order (its airframe reference), as the angle of each
// arm from body +x toward body -y (FRD's clockwise-from-the-nose) and its spin: +1 clockwise
// seen from above (its drag torque turns the body +z), -1 counter-clockwise.
struct ArmLayout {
    double angle_deg;
    double spin;
};
inline constexpr ArmLayout quad_x_layout[4] = {{45, -1}, {225, -1}, {315, 1}, {135, 1}};
inline constexpr ArmLayout hex_x_layout[6] = {{90, 1},   {270, -1}, {330, 1},
                                              {150, -1}, {30, -1},  {210, 1}};

// The rotors' positions in the body frame.
inline Vec3 rotor_position(const TricopterParams& p, int i) noexcept {
    if (p.airframe == Airframe::tricopter) {
        if (i == 0) return {-p.arm_rear, 0.0, 0.0};
        return {p.arm_front, i == 1 ? -p.arm_lateral : p.arm_lateral, 0.0};
    }
    const ArmLayout& a = p.airframe == Airframe::quad_x ? quad_x_layout[i] : hex_x_layout[i];
    const double angle = a.angle_deg * 3.141592653589793 / 180.0;
    return {p.arm_length * std::cos(angle), -p.arm_length * std::sin(angle), 0.0};
}

// +1 where rotor i spins clockwise seen from above (its drag torque turns the body +z).
inline double rotor_spin(const TricopterParams& p, int i) noexcept {
    if (p.airframe == Airframe::tricopter) return i == 1 ? 1.0 : -1.0;
    return p.airframe == Airframe::quad_x ? quad_x_layout[i].spin : hex_x_layout[i].spin;
}

struct TricopterState {
    Vec3 position{};   // world
    Vec3 velocity{};   // world
    Quat attitude{};   // body -> world
    Vec3 rates{};      // body angular velocity (p, q, r)
    double tilt = 0.0;                   // rad (the tricopter's rear rotor; 0 otherwise)
    double rotor_speed[max_rotors] = {};  // rev/s (the airframe's first rotor_count)
};

struct ActuatorCommand {
    double rotor_speed[max_rotors] = {};
    double tilt = 0.0;
};

// What the environment adds: a world-frame force, the air velocity and a thrust factor per rotor
// (ground effect); filled by the disturbance models.
struct Environment {
    Vec3 external_force{};
    Vec3 wind{};
    double thrust_factor[max_rotors] = {1.0, 1.0, 1.0, 1.0, 1.0, 1.0};
};

struct BodyWrench {
    Vec3 force{};   // body
    Vec3 torque{};  // body
};

// Rotor thrusts and moments about the centre of mass (body frame).
// The rear rotor's axis (0, sin mu, cos mu) is passed as (sin_tilt, cos_tilt). Written out for
// the geometry above (rotor 1 at (-l1, 0, 0), rotors 2 and 3 at (l3, -+l2, 0)):
//   F = (0, T1 sin mu, T1 cos mu + T2 + T3)
//   tau_x = l2 (T3 - T2)
//   tau_y = l1 T1 cos mu - l3 (T2 + T3) - kappa T1 sin mu
//   tau_z = -l1 T1 sin mu - kappa T1 cos mu + kappa (T2 - T3)
// where kappa T is each rotor's drag torque (clockwise rotor 2 turns the body +z, the
// counter-clockwise rotors 1 and 3 turn it -z about their axes).
inline BodyWrench rotor_wrench(const TricopterParams& p, const double speed[3], double sin_tilt,
                               double cos_tilt, const double thrust_factor[3]) noexcept {
    const double kf = p.thrust_coefficient, kappa = p.drag_torque_ratio;
    const double T1 = kf * speed[0] * speed[0] * thrust_factor[0];
    const double T2 = kf * speed[1] * speed[1] * thrust_factor[1];
    const double T3 = kf * speed[2] * speed[2] * thrust_factor[2];
    const double side = T1 * sin_tilt, up = T1 * cos_tilt;
    BodyWrench w;
    w.force = {0.0, side, up + T2 + T3};
    w.torque = {p.arm_lateral * (T3 - T2), p.arm_rear * up - p.arm_front * (T2 + T3) - kappa * side,
                -p.arm_rear * side - kappa * up + kappa * (T2 - T3)};
    return w;
}

// Where each rotor sits and which way it spins, worked out once per vehicle (rotor_position()
// and rotor_spin(), whose trigonometry the integrator then never repeats).
struct RotorGeometry {
    Vec3 position[max_rotors] = {};
    double spin[max_rotors] = {};
};

inline RotorGeometry rotor_geometry(const TricopterParams& p) noexcept {
    RotorGeometry g;
    for (int i = 0, n = rotor_count(p); i < n; ++i) {
        g.position[i] = rotor_position(p, i);
        g.spin[i] = rotor_spin(p, i);
    }
    return g;
}

// The wrench of fixed, upright rotors at rotor_position() with rotor_spin(): each rotor's
// thrust T_i = Kf W_i^2 along body z at p_i = (x_i, y_i, 0), and its drag torque spin_i kappa T_i,
//   F = (0, 0, sum T_i),  tau = sum (y_i T_i, -x_i T_i, spin_i kappa T_i).
// For the tricopter's geometry at zero tilt this is rotor_wrench() (a test checks it).
inline BodyWrench fixed_rotor_wrench(const TricopterParams& p, const RotorGeometry& g, int rotors,
                                     const double speed[], const double thrust_factor[]) noexcept {
    BodyWrench w;
    for (int i = 0; i < rotors; ++i) {
        const double T = p.thrust_coefficient * speed[i] * speed[i] * thrust_factor[i];
        const Vec3 r = g.position[i];
        w.force.z += T;
        w.torque += Vec3{r.y * T, -r.x * T, g.spin[i] * p.drag_torque_ratio * T};
    }
    return w;
}

inline BodyWrench fixed_rotor_wrench(const TricopterParams& p, const double speed[],
                                     const double thrust_factor[]) noexcept {
    return fixed_rotor_wrench(p, rotor_geometry(p), rotor_count(p), speed, thrust_factor);
}

// The time derivative of every state component, laid out like the state.
using TricopterDerivative = TricopterState;

// Tilt geometry about a reference angle: sin and cos of the tilt are expanded to second order
// about tilt0 (one sincos per RK4 step instead of four; the error is below 1e-9 for the
// sub-millisecond steps used here, where the tilt moves by well under a milliradian).
struct TiltGeometry {
    double tilt0, s0, c0;
    explicit TiltGeometry(double tilt) noexcept : tilt0(tilt), s0(std::sin(tilt)), c0(std::cos(tilt)) {}
    void at(double tilt, double& s, double& c) const noexcept {
        const double d = tilt - tilt0, h = 0.5 * d * d;
        s = s0 + c0 * d - s0 * h;
        c = c0 - s0 * d - c0 * h;
    }
};

// What the integrator knows of an airframe at compile time: its rotors and whether one tilts.
// The state it integrates holds the airframe's own rotors only (the first state_size_of<A>
// doubles of a TricopterState), so the tricopter pays nothing for the hexarotor.
template <Airframe A>
inline constexpr int rotors_of = airframes[static_cast<int>(A)].rotors;
template <Airframe A>
inline constexpr int state_size_of = 14 + rotors_of<A>;

// Eqs. 34-35 in vector form (Newton-Euler), with rotor and servo first-order lags, for airframe A.
template <Airframe A>
inline TricopterDerivative airframe_derivative(const TricopterParams& p, const RotorGeometry& g,
                                               const TricopterState& s, const ActuatorCommand& u,
                                               const Environment& env,
                                               const TiltGeometry& tilt) noexcept {
    TricopterDerivative d;
    BodyWrench w;
    if constexpr (A == Airframe::tricopter) {
        double st, ct;
        tilt.at(s.tilt, st, ct);
        w = rotor_wrench(p, s.rotor_speed, st, ct, env.thrust_factor);
    } else {
        w = fixed_rotor_wrench(p, g, rotors_of<A>, s.rotor_speed, env.thrust_factor);
    }
    // rotation matrix body -> world from the (unit) quaternion
    const Quat& q = s.attitude;
    const double xx = q.x * q.x, yy = q.y * q.y, zz = q.z * q.z, xy = q.x * q.y, xz = q.x * q.z,
                 yz = q.y * q.z, wx = q.w * q.x, wy = q.w * q.y, wz = q.w * q.z;
    const double R[3][3] = {{1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)},
                            {2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)},
                            {2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)}};
    const Vec3 air = s.velocity - env.wind;
    const Vec3 air_body{R[0][0] * air.x + R[1][0] * air.y + R[2][0] * air.z,
                        R[0][1] * air.x + R[1][1] * air.y + R[2][1] * air.z,
                        R[0][2] * air.x + R[1][2] * air.y + R[2][2] * air.z};
    const Vec3 f{w.force.x - (p.quadratic_drag.x * std::fabs(air_body.x) + p.linear_drag) * air_body.x,
                 w.force.y - (p.quadratic_drag.y * std::fabs(air_body.y) + p.linear_drag) * air_body.y,
                 w.force.z - (p.quadratic_drag.z * std::fabs(air_body.z) + p.linear_drag) * air_body.z};
    const double inv_m = 1.0 / p.mass;
    d.position = s.velocity;
    d.velocity = {(R[0][0] * f.x + R[0][1] * f.y + R[0][2] * f.z + env.external_force.x) * inv_m,
                  (R[1][0] * f.x + R[1][1] * f.y + R[1][2] * f.z + env.external_force.y) * inv_m,
                  (R[2][0] * f.x + R[2][1] * f.y + R[2][2] * f.z + env.external_force.z) * inv_m -
                      standard_gravity};
    d.attitude = quaternion_rate(q, s.rates);
    const Vec3 J = p.inertia;
    const Vec3 net = w.torque - cross(s.rates, hadamard(J, s.rates));
    d.rates = {net.x / J.x, net.y / J.y, net.z / J.z};
    // u is already inside the actuator limits (rk4_step clamps it once per step)
    const double inv_rotor = 1.0 / p.rotor_time_constant;
    for (int i = 0; i < rotors_of<A>; ++i)
        d.rotor_speed[i] = (u.rotor_speed[i] - s.rotor_speed[i]) * inv_rotor;
    d.tilt = (u.tilt - s.tilt) / p.servo_time_constant;
    return d;
}

// Eqs. 34-35 for the airframe that `p` names.
inline TricopterDerivative tricopter_derivative(const TricopterParams& p, const TricopterState& s,
                                                const ActuatorCommand& u, const Environment& env,
                                                const TiltGeometry& tilt) noexcept {
    const RotorGeometry g = rotor_geometry(p);
    switch (p.airframe) {
        case Airframe::quad_x: return airframe_derivative<Airframe::quad_x>(p, g, s, u, env, tilt);
        case Airframe::hex_x: return airframe_derivative<Airframe::hex_x>(p, g, s, u, env, tilt);
        default: return airframe_derivative<Airframe::tricopter>(p, g, s, u, env, tilt);
    }
}

// The state as plain numbers: every component a double.
inline constexpr int state_size = 14 + max_rotors;
static_assert(sizeof(TricopterState) == state_size * sizeof(double), "state must be plain doubles");

// The state whose every component is f of the same component of each of `s`, for airframe A
// (the slots of rotors A lacks stay zero): the integrator's arithmetic, written on the fields
// themselves so that no stage copies the state into an array and back.
template <Airframe A, class F, class... S>
inline TricopterState componentwise(F f, const S&... s) noexcept {
    TricopterState r;
    r.position = {f(s.position.x...), f(s.position.y...), f(s.position.z...)};
    r.velocity = {f(s.velocity.x...), f(s.velocity.y...), f(s.velocity.z...)};
    r.attitude = {f(s.attitude.w...), f(s.attitude.x...), f(s.attitude.y...), f(s.attitude.z...)};
    r.rates = {f(s.rates.x...), f(s.rates.y...), f(s.rates.z...)};
    r.tilt = f(s.tilt...);
    for (int i = 0; i < rotors_of<A>; ++i) r.rotor_speed[i] = f(s.rotor_speed[i]...);
    return r;
}

inline ActuatorCommand within_limits(const TricopterParams& p, const ActuatorCommand& u) noexcept {
    ActuatorCommand c;
    for (int i = 0, n = rotor_count(p); i < n; ++i)
        c.rotor_speed[i] = std::clamp(u.rotor_speed[i], p.rotor_speed_min, p.rotor_speed_max);
    c.tilt = std::clamp(u.tilt, -p.tilt_max, p.tilt_max);
    return c;
}

// One fixed RK4 step of airframe A with the command and environment held; the quaternion is
// renormalised. The state components of rotors A lacks stay zero.
template <Airframe A>
inline TricopterState airframe_rk4_step(const TricopterParams& p, const RotorGeometry& geometry,
                                        const TricopterState& s, const ActuatorCommand& command,
                                        const Environment& env, double h) noexcept {
    const ActuatorCommand u = within_limits(p, command);
    const TiltGeometry g(s.tilt);
    const auto f = [&](const TricopterState& x) {
        return airframe_derivative<A>(p, geometry, x, u, env, g);
    };
    const auto stage = [&](const TricopterState& k, double step) {  // s + step k
        return componentwise<A>([step](double y, double d) { return y + step * d; }, s, k);
    };
    const TricopterState k1 = f(s);
    const TricopterState k2 = f(stage(k1, h / 2));
    const TricopterState k3 = f(stage(k2, h / 2));
    const TricopterState k4 = f(stage(k3, h));
    TricopterState n = componentwise<A>(
        [h](double y, double a, double b, double c, double d) {
            return y + h / 6 * (a + 2 * (b + c) + d);
        },
        s, k1, k2, k3, k4);
    n.attitude = normalized(n.attitude);
    return n;
}

// One RK4 step of the airframe that `p` names (the geometry given: worked out once per vehicle).
inline TricopterState rk4_step(const TricopterParams& p, const RotorGeometry& geometry,
                               const TricopterState& s, const ActuatorCommand& command,
                               const Environment& env, double h) noexcept {
    switch (p.airframe) {
        case Airframe::quad_x: return airframe_rk4_step<Airframe::quad_x>(p, geometry, s, command, env, h);
        case Airframe::hex_x: return airframe_rk4_step<Airframe::hex_x>(p, geometry, s, command, env, h);
        default: return airframe_rk4_step<Airframe::tricopter>(p, geometry, s, command, env, h);
    }
}

inline TricopterState rk4_step(const TricopterParams& p, const TricopterState& s,
                               const ActuatorCommand& command, const Environment& env,
                               double h) noexcept {
    return rk4_step(p, rotor_geometry(p), s, command, env, h);
}

// ---- Mixer --------------------------------------------------------------------------------
// From a collective thrust T (N, body z) and body torques to rotor speeds and the tilt angle.
// With A = T1 cos(mu), B = T1 sin(mu) and D = T2 - T3 = -tau_x / l2, the wrench equations
//   A + T2 + T3 = T,  l1 A - l3 (T2 + T3) - kappa B = tau_y,  -l1 B - kappa A + kappa D = tau_z
// are linear and solved exactly. Saturation, in PX4's order of priority (roll and pitch before
// thrust): a rotor above its maximum first lowers the collective thrust (bisection) until the
// full roll and pitch torques fit; if they still do not, they are scaled down (bisection)
// keeping thrust and yaw; what still does not fit is clamped.
struct MixerResult {
    ActuatorCommand command;
    double torque_scale = 1.0;  // roll and pitch torques: 1 = demands met
    double yaw_scale = 1.0;     // yaw torque (the fixed-rotor allocation's; the tricopter keeps yaw)
    bool saturated = false;
};

struct MixerSolution {
    double thrust[3];
    double tilt;
};

inline MixerSolution solve_mixer(const TricopterParams& p, double T, const Vec3& tau) noexcept {
    const double l1 = p.arm_rear, l2 = p.arm_lateral, l3 = p.arm_front, k = p.drag_torque_ratio;
    const double D = -tau.x / l2;
    const double A = (tau.y + l3 * T + k * (k * D - tau.z) / l1) / (l1 + l3 + k * k / l1);
    const double B = (k * D - k * A - tau.z) / l1;
    const double S = T - A;
    return {{std::sqrt(A * A + B * B) * (A >= 0 ? 1.0 : -1.0), 0.5 * (S + D), 0.5 * (S - D)},
            std::atan2(B, std::fabs(A))};
}

inline bool mixer_feasible(const TricopterParams& p, const MixerSolution& m, double tmin,
                           double tmax) noexcept {
    for (double t : m.thrust)
        if (t < tmin || t > tmax) return false;
    return std::fabs(m.tilt) <= p.tilt_max;
}

inline bool above_maximum(const MixerSolution& m, double tmax) noexcept {
    return m.thrust[0] > tmax || m.thrust[1] > tmax || m.thrust[2] > tmax;
}

// The largest collective thrust at most `collective` at which no rotor is above its maximum
// under `torque` (each rotor's thrust grows with the collective).
inline double desaturated_collective(const TricopterParams& p, double collective,
                                     const Vec3& torque, double tmax) noexcept {
    double lo = 0.0, hi = collective;
    for (int i = 0; i < 30; ++i) {
        const double mid = 0.5 * (lo + hi);
        (above_maximum(solve_mixer(p, mid, torque), tmax) ? hi : lo) = mid;
    }
    return lo;
}

inline MixerResult mix_tricopter(const TricopterParams& p, double collective,
                                 const Vec3& torque) noexcept {
    const double kf = p.thrust_coefficient;
    const double tmin = kf * p.rotor_speed_min * p.rotor_speed_min;
    const double tmax = kf * p.rotor_speed_max * p.rotor_speed_max;
    MixerResult r;
    MixerSolution m = solve_mixer(p, collective, torque);
    if (!mixer_feasible(p, m, tmin, tmax) && above_maximum(m, tmax)) {
        const MixerSolution lowered =
            solve_mixer(p, desaturated_collective(p, collective, torque, tmax), torque);
        if (mixer_feasible(p, lowered, tmin, tmax)) {
            r.saturated = true;
            m = lowered;
        }
    }
    if (!mixer_feasible(p, m, tmin, tmax)) {
        r.saturated = true;
        double lo = 0.0, hi = 1.0;
        for (int i = 0; i < 20; ++i) {
            const double mid = 0.5 * (lo + hi);
            const MixerSolution trial =
                solve_mixer(p, collective, {torque.x * mid, torque.y * mid, torque.z});
            (mixer_feasible(p, trial, tmin, tmax) ? lo : hi) = mid;
        }
        r.torque_scale = lo;
        m = solve_mixer(p, collective, {torque.x * lo, torque.y * lo, torque.z});
    }
    for (int i = 0; i < 3; ++i) {
        const double t = std::clamp(m.thrust[i], tmin, tmax);
        r.command.rotor_speed[i] = std::sqrt(t / kf);
    }
    r.command.tilt = std::clamp(m.tilt, -p.tilt_max, p.tilt_max);
    return r;
}

// ---- Control allocation of the fixed-rotor airframes -----------------------------------------
// The effectiveness matrix B maps the rotor thrusts to (T, tau_x, tau_y, tau_z): columns
// (1, y_i, -x_i, spin_i kappa), as fixed_rotor_wrench(). The thrusts that meet a wrench are its
// least-norm solution B^+ w with B^+ = B^T (B B^T)^-1 (in the manner of PX4's control allocator,
// ControlAllocationPseudoInverse). Saturation (PX4's priorities for a multirotor, roll/pitch
// before thrust before yaw): a rotor above its maximum first lowers the collective until the
// roll and pitch torques fit (as far as no rotor falls below its minimum); then, when a rotor
// leaves [min, max], the yaw torque is scaled down; if no yaw fits, yaw is dropped and the roll
// and pitch torques are scaled down keeping thrust; what still does not fit is clamped. Thrust is linear in each scale, so the largest scale that
// fits is found exactly, rotor by rotor.
struct Allocation {
    double pinv[max_rotors][4] = {};  // B^+
    int rotors = 0;
};

inline Allocation allocation_of(const TricopterParams& p) noexcept {
    Allocation a;
    a.rotors = rotor_count(p);
    double B[4][max_rotors] = {};
    for (int i = 0; i < a.rotors; ++i) {
        const Vec3 r = rotor_position(p, i);
        B[0][i] = 1.0, B[1][i] = r.y, B[2][i] = -r.x, B[3][i] = rotor_spin(p, i) * p.drag_torque_ratio;
    }
    // M = B B^T (4 x 4, symmetric positive definite for the layouts here), inverted by
    // Gauss-Jordan elimination with partial pivoting
    double M[4][8] = {};
    for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c)
            for (int i = 0; i < a.rotors; ++i) M[r][c] += B[r][i] * B[c][i];
        M[r][4 + r] = 1.0;
    }
    for (int c = 0; c < 4; ++c) {
        int pivot = c;
        for (int r = c + 1; r < 4; ++r)
            if (std::fabs(M[r][c]) > std::fabs(M[pivot][c])) pivot = r;
        for (int k = 0; k < 8; ++k) std::swap(M[c][k], M[pivot][k]);
        const double d = M[c][c];
        if (!(std::fabs(d) > 1e-300)) return a;  // singular: no allocation (all zero)
        for (int k = 0; k < 8; ++k) M[c][k] /= d;
        for (int r = 0; r < 4; ++r) {
            if (r == c) continue;
            const double f = M[r][c];
            for (int k = 0; k < 8; ++k) M[r][k] -= f * M[c][k];
        }
    }
    for (int i = 0; i < a.rotors; ++i)
        for (int c = 0; c < 4; ++c)
            for (int r = 0; r < 4; ++r) a.pinv[i][c] += B[r][i] * M[r][4 + c];
    return a;
}

// The largest s in [0, 1] with min <= base_i + s delta_i <= max for every rotor; -1 when base
// itself does not fit.
inline double largest_fitting_scale(const double base[], const double delta[], int n, double tmin,
                                    double tmax) noexcept {
    double s = 1.0;
    for (int i = 0; i < n; ++i) {
        if (base[i] < tmin - 1e-12 || base[i] > tmax + 1e-12) return -1.0;
        if (delta[i] > 0.0) s = std::min(s, (tmax - base[i]) / delta[i]);
        if (delta[i] < 0.0) s = std::min(s, (tmin - base[i]) / delta[i]);
    }
    return std::max(s, 0.0);
}

inline MixerResult allocate(const TricopterParams& p, double collective, const Vec3& torque) noexcept {
    const Allocation a = allocation_of(p);
    const double kf = p.thrust_coefficient;
    const double tmin = kf * p.rotor_speed_min * p.rotor_speed_min;
    const double tmax = kf * p.rotor_speed_max * p.rotor_speed_max;
    double roll_pitch[max_rotors], yaw[max_rotors];
    for (int i = 0; i < a.rotors; ++i) {
        roll_pitch[i] = a.pinv[i][1] * torque.x + a.pinv[i][2] * torque.y;
        yaw[i] = a.pinv[i][3] * torque.z;
    }
    // roll and pitch before thrust (PX4's priority): a rotor above its maximum lowers the
    // collective, as far as every rotor stays above its minimum, before the torques are scaled
    double lowered = collective;
    for (int i = 0; i < a.rotors; ++i)
        if (a.pinv[i][0] > 0.0 && a.pinv[i][0] * lowered + roll_pitch[i] > tmax)
            lowered = (tmax - roll_pitch[i]) / a.pinv[i][0];
    bool floor_kept = true;
    for (int i = 0; i < a.rotors; ++i) floor_kept = floor_kept && a.pinv[i][0] * lowered + roll_pitch[i] >= tmin;
    if (lowered < collective && lowered > 0.0 && floor_kept) collective = lowered;
    double thrust_part[max_rotors], base[max_rotors];
    for (int i = 0; i < a.rotors; ++i) {
        thrust_part[i] = a.pinv[i][0] * collective;
        base[i] = thrust_part[i] + roll_pitch[i];
    }
    MixerResult r;
    double yaw_scale = largest_fitting_scale(base, yaw, a.rotors, tmin, tmax);
    if (yaw_scale < 0.0) {  // no yaw fits: drop it and scale roll and pitch
        yaw_scale = 0.0;
        r.torque_scale = std::max(0.0, largest_fitting_scale(thrust_part, roll_pitch, a.rotors,
                                                             tmin, tmax));
    }
    r.yaw_scale = yaw_scale;
    r.saturated = r.torque_scale < 1.0 || yaw_scale < 1.0;
    for (int i = 0; i < a.rotors; ++i) {
        const double t = std::clamp(thrust_part[i] + r.torque_scale * roll_pitch[i] + yaw_scale * yaw[i],
                                    tmin, tmax);
        r.command.rotor_speed[i] = std::sqrt(t / kf);
    }
    return r;
}

// The tricopter's exact mixer or the fixed-rotor allocation.
inline MixerResult mix(const TricopterParams& p, double collective, const Vec3& torque) noexcept {
    return p.airframe == Airframe::tricopter ? mix_tricopter(p, collective, torque)
                                             : allocate(p, collective, torque);
}

// Collective thrust of the rotors along body z.
inline double collective_thrust(const TricopterParams& p, const TricopterState& s) noexcept {
    const double ones[max_rotors] = {1.0, 1.0, 1.0, 1.0, 1.0, 1.0};
    if (p.airframe != Airframe::tricopter) return fixed_rotor_wrench(p, s.rotor_speed, ones).force.z;
    return rotor_wrench(p, s.rotor_speed, std::sin(s.tilt), std::cos(s.tilt), ones).force.z;
}

// The state that hovers at `position`: rotor speeds and tilt from the mixer with zero torque
// (the mixer's collective is exactly the body-z thrust, so this is an equilibrium).
inline TricopterState hover_state(const TricopterParams& p, const Vec3& position) noexcept {
    TricopterState s;
    s.position = position;
    const MixerResult m = mix(p, p.mass * standard_gravity, {});
    for (int i = 0, n = rotor_count(p); i < n; ++i) s.rotor_speed[i] = m.command.rotor_speed[i];
    s.tilt = m.command.tilt;
    return s;
}

}  // namespace slflc::sim
