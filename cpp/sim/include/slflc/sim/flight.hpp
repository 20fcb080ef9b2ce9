// The whole simulated system of Section V: the tricopter with its low-level controller, motion
// capture, and the position controller of the core at 100 Hz, flying a trajectory through the
// disturbances of a scenario. Returns plain arrays (one column per signal at the position rate)
// and an exit status that says in words why the run ended.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "slflc/position_controller.hpp"
#include "slflc/sim/attitude_controller.hpp"
#include "slflc/sim/disturbances.hpp"
#include "slflc/sim/sensors.hpp"
#include "slflc/sim/trajectory.hpp"
#include "slflc/sim/tricopter.hpp"

namespace slflc::sim {

struct FlightConfig {
    TricopterParams vehicle{};
    // The thrust coefficient the low-level mixer believes in; NaN = the true one. A smaller true
    // Kf than believed is a thrust-model error (the vehicle needs more command to hover).
    double mixer_thrust_coefficient = unset;
    AttitudeControllerParams attitude{};
    MotionCaptureParams mocap{};
    PositionControllerParams position{};
    AxisParams axes[3] = {FlcParams{4.5, 4.0, 0.0, {}}, FlcParams{4.7, 4.1, 0.0, {}},
                          FlcParams{8.0, 3.8, 0.0, {}}};
    TrajectoryParams trajectory{};
    ReferenceFilterParams reference{};
    DisturbanceParams disturbances{};
    double duration = 60.0;      // s
    double physics_hz = 600.0;   // RK4 rate (Hz); the attitude loop runs every second step
    double position_hz = 100.0;  // position controller rate
    std::uint64_t seed = 1;
};

// Column order of FlightLog::columns.
inline const char* const flight_columns[] = {
    "time",   "x",      "y",      "z",      "x_ref",  "y_ref",  "z_ref",  "vx",     "vy",
    "vz",     "vx_ref", "vy_ref", "vz_ref", "vx_est", "vy_est", "vz_est", "roll_cmd",
    "pitch_cmd", "yaw_cmd", "thrust_cmd", "roll", "pitch", "yaw", "thrust", "k_x", "k_y",
    "k_z",    "k_u",    "k_v",    "k_w",    "d_hat_u", "d_hat_v", "d_hat_w", "a_cmd_x", "a_cmd_y",
    "a_cmd_z", "rotor1", "rotor2", "rotor3", "tilt",  "mass",   "wind_x", "wind_y", "wind_z",
    "ground_effect", "rejected"};
inline constexpr int flight_column_count = sizeof(flight_columns) / sizeof(flight_columns[0]);

struct FlightLog {
    std::vector<double> columns[flight_column_count];
    std::string exit_status;
    std::uint64_t rejected_estimates = 0;
    std::uint64_t sensor_faults = 0;
    std::uint64_t mixer_saturations = 0;
    std::uint64_t physics_steps = 0;
};

inline ConfigCheck check(const FlightConfig& c) noexcept {
    if (auto r = require_positive("duration", c.duration); !r) return r;
    if (!(c.physics_hz >= 500.0 && c.physics_hz <= 20000.0))
        return config_error("physics_hz", "must be in [500, 20000] (got %g)", c.physics_hz);
    if (!(c.position_hz > 0.0 && c.position_hz <= c.physics_hz))
        return config_error("position_hz", "must be in (0, physics_hz] (got %g)", c.position_hz);
    if (!(c.attitude.rate_hz > 0.0 && c.attitude.rate_hz <= c.physics_hz))
        return config_error("attitude.rate_hz", "must be in (0, physics_hz] (got %g)",
                            c.attitude.rate_hz);
    if (!(c.mocap.rate_hz > 0.0 && c.mocap.rate_hz <= c.physics_hz))
        return config_error("mocap.rate_hz", "must be in (0, physics_hz] (got %g)", c.mocap.rate_hz);
    if (!(c.mocap.latency >= 0.0 && c.mocap.latency * c.mocap.rate_hz < MotionCapture::capacity - 1))
        return config_error("mocap.latency", "must be >= 0 and below %g s at this rate (got %g)",
                            (MotionCapture::capacity - 1) / c.mocap.rate_hz, c.mocap.latency);
    if (auto r = require_positive("vehicle.mass", c.vehicle.mass); !r) return r;
    if (auto r = require_positive("trajectory.period", c.trajectory.period); !r) return r;
    return {};
}

// A fixed-period task on the physics clock.
struct Schedule {
    double period;
    double next = 0.0;
    bool due(double t) noexcept {
        if (t + 1e-9 < next) return false;
        next += period;
        return true;
    }
};

// The simulated vehicle alone: tricopter, low-level controller, mixer, motion capture and the
// scenario's disturbances, advanced one physics step at a time under an attitude-and-thrust
// command. simulate_flight() closes the loop with the core's PositionController; the MAVLink
// simulator (`slflc sitl`) drives it from set-points received over the network.
class SimulatedVehicle {
public:
    explicit SimulatedVehicle(const FlightConfig& cfg)
        : cfg_(cfg),
          truth_(cfg.vehicle),
          belief_(cfg.vehicle),
          attitude_(cfg.attitude, cfg.vehicle.inertia),
          mocap_(cfg.mocap, cfg.seed * 0x9E3779B97F4A7C15ull + 1),
          turbulence_(cfg.disturbances.turbulence, cfg.seed * 0xBF58476D1CE4E5B9ull + 2),
          h_(1.0 / cfg.physics_hz),
          attitude_task_{1.0 / cfg.attitude.rate_hz},
          mocap_task_{1.0 / cfg.mocap.rate_hz} {
        if (is_set(cfg.mixer_thrust_coefficient))
            belief_.thrust_coefficient = cfg.mixer_thrust_coefficient;
        start_ = evaluate(cfg.trajectory, 0.0).position;
        // start hovering at the trajectory's first point with the mixer's own trim
        state_ = hover_state(belief_, start_);
        mocap_.initialise(start_);
        for (int i = 0; i < 3; ++i) actuators_.rotor_speed[i] = state_.rotor_speed[i];
        actuators_.tilt = state_.tilt;
    }

    // The estimate the position controller sees now: the latest delivered motion-capture sample,
    // its filtered velocity and the rate gyro (NaN where a sensor fault was injected).
    VehicleEstimate estimate() noexcept {
        const MocapEstimate& est = mocap_.deliver(t_);
        const Vec3 gyro = mocap_.gyro(state_.rates);
        VehicleEstimate ve;
        for (int i = 0; i < 3; ++i) {
            ve.position[i] = est.position[i];
            ve.velocity[i] = est.velocity[i];
        }
        ve.roll = est.attitude.roll;
        ve.pitch = est.attitude.pitch;
        ve.yaw = est.attitude.yaw;
        ve.rates[0] = gyro.x;
        ve.rates[1] = gyro.y;
        ve.rates[2] = gyro.z;
        return ve;
    }

    // One physics step under `command`. Returns false once the run must end (exit_status says why).
    bool step(const AttitudeThrustCommand& command) {
        if (!running_) return false;
        truth_.mass = mass_at(cfg_.vehicle.mass, cfg_.disturbances.drops, t_);
        if (mocap_task_.due(t_)) mocap_.capture(t_, state_);
        mocap_.deliver(t_);
        if (attitude_task_.due(t_)) {
            const Vec3 torque = attitude_.update(state_.attitude, mocap_.gyro(state_.rates),
                                                 command.roll, command.pitch, command.yaw,
                                                 attitude_task_.period);
            const MixerResult mixed = mix(belief_, command.thrust, torque);
            if (mixed.saturated) ++mixer_saturations_;
            actuators_ = mixed.command;
        }
        update_environment();
        state_ = rk4_step(truth_, state_, actuators_, env_, h_);
        t_ += h_;
        return check_state();
    }

    // Put the vehicle at rest at `position` (level at its current heading, zero velocity, rotors
    // at the mixer's hover trim), as it stands on its landing gear; the clock runs on.
    void place_at_rest(const Vec3& position) noexcept {
        const double yaw = to_euler(state_.attitude).yaw;
        state_ = hover_state(belief_, position);
        state_.attitude = quaternion_from_euler(0.0, 0.0, yaw);
        mocap_.initialise(position);
        for (int i = 0; i < 3; ++i) actuators_.rotor_speed[i] = state_.rotor_speed[i];
        actuators_.tilt = state_.tilt;
        attitude_.reset();
    }

    double time() const noexcept { return t_; }
    double step_size() const noexcept { return h_; }
    const TricopterState& state() const noexcept { return state_; }
    const TricopterParams& truth() const noexcept { return truth_; }
    const Environment& environment() const noexcept { return env_; }
    double mass() const noexcept { return truth_.mass; }
    bool running() const noexcept { return running_; }
    const std::string& exit_status() const noexcept { return exit_status_; }
    std::uint64_t sensor_faults() const noexcept { return mocap_.faults(); }
    std::uint64_t mixer_saturations() const noexcept { return mixer_saturations_; }
    std::uint64_t physics_steps() const noexcept { return steps_; }

private:
    void update_environment() noexcept {
        const Vec3 wind_mean = mean_wind(cfg_.disturbances, state_.position);
        env_.wind = wind_mean + turbulence_.update(norm(wind_mean), h_);
        env_.external_force = cfg_.disturbances.constant_force;
        const GroundEffectParams& ge = cfg_.disturbances.ground_effect;
        for (int i = 0; i < 3; ++i) {
            env_.thrust_factor[i] = 1.0;
            if (ge.enabled) {
                const Vec3 rotor = rotate(state_.attitude, rotor_position(truth_, i)) + state_.position;
                env_.thrust_factor[i] = ground_effect_factor(
                    rotor.z + ge.rotor_plane_offset - ge.ground_height, truth_.rotor_radius,
                    ge.min_height_ratio);
            }
        }
    }

    bool check_state() {
        ++steps_;
        const TricopterState& s = state_;
        if (!std::isfinite(s.position.x + s.position.y + s.position.z + s.velocity.x +
                           s.velocity.y + s.velocity.z))
            return stop("diverged: the state became non-finite");
        if (s.position.z < cfg_.disturbances.ground_effect.ground_height)
            return stop("crashed: hit the ground");
        // |roll| or |pitch| > 80 deg <=> the body z axis is within 10 deg of horizontal or below
        if (rotate(s.attitude, {0.0, 0.0, 1.0}).z < std::cos(1.4))
            return stop("diverged: tilted past 80 deg");
        if (norm(s.position - start_) > 50.0) return stop("diverged: flew 50 m from the start");
        return true;
    }

    bool stop(const char* why) {
        running_ = false;
        exit_status_ = std::string(why) + " at t = " + std::to_string(t_) + " s";
        return false;
    }

    FlightConfig cfg_;
    TricopterParams truth_, belief_;
    AttitudeController attitude_;
    MotionCapture mocap_;
    Turbulence turbulence_;
    double h_;
    Schedule attitude_task_, mocap_task_;
    TricopterState state_{};
    ActuatorCommand actuators_{};
    Environment env_{};
    Vec3 start_{};
    double t_ = 0.0;
    bool running_ = true;
    std::string exit_status_ = "running";
    std::uint64_t mixer_saturations_ = 0, steps_ = 0;
};

inline FlightLog simulate_flight(const FlightConfig& cfg) {
    FlightLog log;
    PositionController controller;
    if (auto c = controller.configure(cfg.position, cfg.axes[0], cfg.axes[1], cfg.axes[2]); !c) {
        log.exit_status = std::string("invalid configuration: ") + c.message;
        return log;
    }
    const long steps = std::lround(cfg.duration * cfg.physics_hz);
    const auto rows = static_cast<std::size_t>(cfg.duration * cfg.position_hz) + 2;
    for (auto& col : log.columns) col.reserve(rows);

    SimulatedVehicle vehicle(cfg);
    ReferenceGenerator reference(cfg.trajectory, cfg.reference);
    Schedule position_task{1.0 / cfg.position_hz};
    AttitudeThrustCommand command{};
    command.thrust = cfg.position.mass * cfg.position.gravity;
    log.exit_status = "completed: reached the end time";

    for (long k = 0; k <= steps; ++k) {
        const double t = vehicle.time();
        if (position_task.due(t)) {
            const PositionReference ref = reference.update(t, position_task.period);
            const VehicleEstimate est = vehicle.estimate();
            command = controller.update(est, ref, position_task.period);

            const TricopterState& s = vehicle.state();
            const Environment& env = vehicle.environment();
            const Euler att = to_euler(s.attitude);
            const double values[flight_column_count] = {
                t, s.position.x, s.position.y, s.position.z, ref.position[0], ref.position[1],
                ref.position[2], s.velocity.x, s.velocity.y, s.velocity.z, ref.velocity[0],
                ref.velocity[1], ref.velocity[2], est.velocity[0], est.velocity[1], est.velocity[2],
                command.roll, command.pitch, command.yaw, command.thrust, att.roll, att.pitch,
                att.yaw, collective_thrust(vehicle.truth(), s), controller.axis(0).k1(),
                controller.axis(1).k1(), controller.axis(2).k1(), controller.axis(0).k2(),
                controller.axis(1).k2(), controller.axis(2).k2(),
                controller.axis(0).disturbance_estimate(), controller.axis(1).disturbance_estimate(),
                controller.axis(2).disturbance_estimate(), command.axis[0].command,
                command.axis[1].command, command.axis[2].command, s.rotor_speed[0],
                s.rotor_speed[1], s.rotor_speed[2], s.tilt, vehicle.mass(), env.wind.x, env.wind.y,
                env.wind.z, (env.thrust_factor[0] + env.thrust_factor[1] + env.thrust_factor[2]) / 3,
                static_cast<double>(controller.rejected())};
            for (int i = 0; i < flight_column_count; ++i) log.columns[i].push_back(values[i]);
        }
        if (k == steps) break;
        if (!vehicle.step(command)) {
            log.exit_status = vehicle.exit_status();
            break;
        }
    }
    log.rejected_estimates = controller.rejected();
    log.sensor_faults = vehicle.sensor_faults();
    log.mixer_saturations = vehicle.mixer_saturations();
    log.physics_steps = vehicle.physics_steps();
    return log;
}

}  // namespace slflc::sim
