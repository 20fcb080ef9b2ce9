// The whole simulated system of Section V: the tricopter with its low-level controller, motion
// capture, and the position controller of the core at 100 Hz, flying a trajectory through the
// disturbances of a scenario. Returns plain arrays (one column per signal at the position rate)
// and an exit status that says in words why the run ended.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "slflc/position_controller.hpp"
#include "slflc/sim/attitude_controller.hpp"
#include "slflc/sim/controller_settings.hpp"
#include "slflc/sim/disturbances.hpp"
#include "slflc/sim/exit_status.hpp"
#include "slflc/sim/sensors.hpp"
#include "slflc/sim/trajectory.hpp"
#include "slflc/sim/tricopter.hpp"
#include "slflc/sim/unmodelled.hpp"

namespace slflc::sim {

// The flight's clocks: duration and the rates of the physics, the attitude loop (every second
// physics step by default) and the position controller.
#define SLFLC_FLIGHT_PARAMETERS(P)                                                          \
    P(double, duration, 0.0, 36000.0, open_below, "s", "flight time", 60.0)                  \
    P(double, physics_hz, 500.0, 20000.0, closed, "Hz", "RK4 integration rate", 600.0)       \
    P(double, attitude_hz, 50.0, 2000.0, closed, "Hz", "low-level attitude loop rate", 300.0) \
    P(double, position_hz, 10.0, 1000.0, closed, "Hz", "position controller rate", 100.0)

struct FlightConfig {
    SLFLC_FLIGHT_PARAMETERS(SLFLC_PARAMETER_FIELD)
    // The vehicle as its mixer, autopilot and controller believe it to be, and how the real one
    // differs (a smaller true Kf than believed needs more command to hover).
    TricopterParams vehicle{};
    VehicleErrors errors{};
    AttitudeControllerParams attitude{};
    MotionCaptureParams mocap{};
    UnmodelledDynamics unmodelled{};  // all off: the idealised vehicle
    // by default FLC with the scenario's default [controller] settings, as a scenario flies it
    PositionControllerParams position = position_controller_params(ControllerSettings{},
                                                                   TricopterParams{}.mass);
    AxisParams axes[3] = {axis_params(ControllerSettings{}, 0, 0),
                          axis_params(ControllerSettings{}, 0, 1),
                          axis_params(ControllerSettings{}, 0, 2)};
    TrajectoryParams trajectory{};
    ReferenceFilterParams reference{};
    DisturbanceParams disturbances{};
    std::uint64_t seed = 1;
};
SLFLC_DECLARE_PARAMETERS(FlightConfig, "", SLFLC_FLIGHT_PARAMETERS)

// One flight record, declared once: F(name, unit, recorded, description). `recorded` says who
// fills the field: the simulation and the flight runtime (`both`), or only one of them. The
// simulator's columns and the flight log's (`slflc fly`) both come from this list; in a flight,
// positions and velocities are the autopilot's estimate, in simulation the truth (with the
// estimate beside it as *_est).
#define SLFLC_FLIGHT_RECORD(F)                                                              \
    F(time, "s", both, "time since the start of the trajectory")                           \
    F(x, "m", both, "position x (world, z up)")                                            \
    F(y, "m", both, "position y")                                                          \
    F(z, "m", both, "position z")                                                          \
    F(x_ref, "m", both, "reference position x")                                            \
    F(y_ref, "m", both, "reference position y")                                            \
    F(z_ref, "m", both, "reference position z")                                            \
    F(vx, "m/s", both, "velocity x")                                                       \
    F(vy, "m/s", both, "velocity y")                                                       \
    F(vz, "m/s", both, "velocity z")                                                       \
    F(vx_ref, "m/s", both, "reference velocity x")                                         \
    F(vy_ref, "m/s", both, "reference velocity y")                                         \
    F(vz_ref, "m/s", both, "reference velocity z")                                         \
    F(vx_est, "m/s", simulation, "estimated velocity x (motion capture)")                  \
    F(vy_est, "m/s", simulation, "estimated velocity y")                                   \
    F(vz_est, "m/s", simulation, "estimated velocity z")                                   \
    F(roll_cmd, "rad", both, "commanded roll (eq. 40)")                                    \
    F(pitch_cmd, "rad", both, "commanded pitch (eq. 39)")                                  \
    F(yaw_cmd, "rad", both, "commanded yaw")                                               \
    F(thrust_cmd, "N", both, "commanded collective thrust (eq. 41)")                       \
    F(tilt_cmd, "rad", both, "commanded total tilt")                                       \
    F(tilt_limited, "", both, "1 where the total tilt limit was active")                   \
    F(thrust_limited, "", both, "1 where a thrust limit was active")                       \
    F(thrust_normalised, "", flight, "the thrust set-point sent, in [0, 1]")               \
    F(roll, "rad", both, "roll")                                                           \
    F(pitch, "rad", both, "pitch")                                                         \
    F(yaw, "rad", both, "yaw")                                                             \
    F(thrust, "N", simulation, "collective rotor thrust")                                  \
    F(k_x, "1/s^2", both, "position gain k1, x axis")                                      \
    F(k_y, "1/s^2", both, "position gain k1, y axis")                                      \
    F(k_z, "1/s^2", both, "position gain k1, z axis")                                      \
    F(k_u, "1/s", both, "velocity gain k2, x axis")                                        \
    F(k_v, "1/s", both, "velocity gain k2, y axis")                                        \
    F(k_w, "1/s", both, "velocity gain k2, z axis")                                        \
    F(d_hat_u, "m/s^2", both, "disturbance estimate, x axis")                              \
    F(d_hat_v, "m/s^2", both, "disturbance estimate, y axis")                              \
    F(d_hat_w, "m/s^2", both, "disturbance estimate, z axis")                              \
    F(c_x, "m/s^2", both, "SL-FLC's learning signal c of eq. 12, x axis (NaN: other laws)")  \
    F(c_y, "m/s^2", both, "learning signal c, y axis")                                     \
    F(c_z, "m/s^2", both, "learning signal c, z axis")                                     \
    F(a_cmd_x, "m/s^2", simulation, "virtual control (desired acceleration), x")          \
    F(a_cmd_y, "m/s^2", simulation, "virtual control, y")                                  \
    F(a_cmd_z, "m/s^2", simulation, "virtual control, z")                                  \
    F(rotor1, "rev/s", simulation, "rotor 1 speed (tricopter: the rear, tilting rotor)")   \
    F(rotor2, "rev/s", simulation, "rotor 2 speed (tricopter: front right)")               \
    F(rotor3, "rev/s", simulation, "rotor 3 speed (tricopter: front left)")                \
    F(rotor4, "rev/s", simulation, "rotor 4 speed (NaN: the airframe has fewer)")          \
    F(rotor5, "rev/s", simulation, "rotor 5 speed")                                        \
    F(rotor6, "rev/s", simulation, "rotor 6 speed")                                        \
    F(tilt, "rad", simulation, "rear rotor tilt")                                          \
    F(mass, "kg", simulation, "vehicle mass")                                              \
    F(wind_x, "m/s", simulation, "wind x")                                                 \
    F(wind_y, "m/s", simulation, "wind y")                                                 \
    F(wind_z, "m/s", simulation, "wind z")                                                 \
    F(ground_effect, "", simulation, "mean ground-effect thrust factor")                   \
    F(controller_dt, "s", flight, "dt given to the core (NaN: no fresh estimate, held)")   \
    F(estimate_stamp, "s", flight, "the estimate's own timestamp (the core's clock)")      \
    F(loop_period, "s", flight, "wall time since the previous cycle")                      \
    F(loop_jitter, "s", flight, "lateness of the cycle against its deadline")              \
    F(compute_time, "s", flight, "time spent computing the set-point")                     \
    F(overruns, "", flight, "cycles that ran past their period, so far")                   \
    F(skipped, "", flight, "deadlines skipped, so far")                                    \
    F(held, "", flight, "cycles without a fresh estimate, so far")                         \
    F(caught_up, "", flight, "cycles that stepped the core over several estimates, so far") \
    F(estimate_age, "s", flight, "age of the estimate used")                               \
    F(rejected, "", both, "estimates the core rejected, so far")

enum class Recorded : std::uint8_t { both, simulation, flight };

struct RecordField {
    const char* name;
    const char* unit;
    Recorded recorded;
    const char* description;
};

#define SLFLC_RECORD_MEMBER(NAME, UNIT, RECORDED, DESCRIPTION) double NAME = unset;
#define SLFLC_RECORD_INFO(NAME, UNIT, RECORDED, DESCRIPTION) \
    RecordField{#NAME, UNIT, Recorded::RECORDED, DESCRIPTION},
#define SLFLC_RECORD_INDEX(NAME, UNIT, RECORDED, DESCRIPTION) NAME,
// the simulation's fields that the selection keeps, each appended to its own column (the
// runtime's fields, excluded at compile time, cost nothing)
#define SLFLC_RECORD_APPEND(NAME, UNIT, RECORDED, DESCRIPTION)                             \
    if constexpr (Recorded::RECORDED != Recorded::flight)                                 \
        if (selection_.keep[static_cast<int>(RecordIndex::NAME)])                         \
            columns_[static_cast<int>(RecordIndex::NAME)].push_back(s.NAME);

// One sample of the flight record (NaN: not recorded).
struct FlightSample {
    SLFLC_FLIGHT_RECORD(SLFLC_RECORD_MEMBER)
};

inline constexpr RecordField flight_record[] = {SLFLC_FLIGHT_RECORD(SLFLC_RECORD_INFO)};
inline constexpr int flight_record_size = sizeof(flight_record) / sizeof(flight_record[0]);
// Each field's place in flight_record.
enum class RecordIndex : int { SLFLC_FLIGHT_RECORD(SLFLC_RECORD_INDEX) };

// Which of the simulation's fields a flight records (the record written only where a caller
// reads it: a campaign row's metrics need 22 of the 55 fields, and writing all of them is about
// 15 % of a flight's time). every(): all of them; none(): a summary-only flight.
struct RecordSelection {
    bool keep[flight_record_size] = {};

    static RecordSelection every() noexcept {
        RecordSelection r;
        for (int i = 0; i < flight_record_size; ++i) r.keep[i] = flight_record[i].recorded != Recorded::flight;
        return r;
    }
    static RecordSelection none() noexcept { return {}; }
    bool any() const noexcept {
        for (bool k : keep)
            if (k) return true;
        return false;
    }
};

// The index in flight_record of the field called `name`; -1 for an unknown name.
inline int record_field(const char* name) noexcept {
    for (int i = 0; i < flight_record_size; ++i)
        if (std::strcmp(flight_record[i].name, name) == 0) return i;
    return -1;
}

// The index in flight_record of the simulation's field called `name`; -1 for any other name
// (unknown, or a field only the flight runtime fills).
inline int simulated_field(const char* name) noexcept {
    const int i = record_field(name);
    return i >= 0 && flight_record[i].recorded != Recorded::flight ? i : -1;
}

// The record as columns: one vector per field that the simulation fills and the selection
// keeps (others stay empty).
class FlightRecorder {
public:
    void reserve(std::size_t rows, const RecordSelection& selection = RecordSelection::every()) {
        selection_ = selection;
        for (int i = 0; i < flight_record_size; ++i)
            if (selection_.keep[i]) columns_[i].reserve(rows);
    }
    void record(const FlightSample& s) { SLFLC_FLIGHT_RECORD(SLFLC_RECORD_APPEND) }
    bool keeps(RecordIndex field) const noexcept { return selection_.keep[static_cast<int>(field)]; }
    std::vector<double>& column(int i) noexcept { return columns_[i]; }
    const std::vector<double>& column(int i) const noexcept { return columns_[i]; }
    // The column of the field called `name` (an empty one for an unknown name).
    const std::vector<double>& column(const char* name) const noexcept {
        const int i = record_field(name);
        return i >= 0 ? columns_[i] : none_;
    }

private:
    RecordSelection selection_ = RecordSelection::every();
    std::vector<double> columns_[flight_record_size];
    std::vector<double> none_;
};

// The total tilt of a commanded attitude: the angle between the body z axis and the vertical.
inline double total_tilt(double roll, double pitch) noexcept {
    return std::acos(std::clamp(std::cos(roll) * std::cos(pitch), -1.0, 1.0));
}

struct FlightLog {
    FlightRecorder record;
    ExitStatus status = ExitStatus::running;
    std::string exit_status;  // the status in words, with its detail
    std::uint64_t rejected_estimates = 0;
    std::uint64_t sensor_faults = 0;
    std::uint64_t mixer_saturations = 0;
    std::uint64_t physics_steps = 0;
};

// First-order equivalents (s) of the lags between the acceleration the position controller
// commands on x, y and z and its measurement, for the sampled-loop analysis: the sum of the
// chain's time constants. Horizontally the acceleration follows the tilt -- the attitude P loop
// around a faster rate loop, s^2 + Kr s + Kr Ka, whose first-order equivalent (2 zeta / omega_n)
// is 1 / Ka -- then the rotors' lag; vertically the rotors' lag; on every axis the motion
// capture's latency and its velocity filter.
inline Vec3 acceleration_response_time_constants(const FlightConfig& c) noexcept {
    const double common = c.vehicle.rotor_time_constant + c.mocap.latency + c.mocap.velocity_filter_tau;
    return {1.0 / c.attitude.attitude_p.y + common, 1.0 / c.attitude.attitude_p.x + common, common};
}

// Every declared range, then what relates one field to another; messages name scenario keys.
inline ConfigCheck check(const FlightConfig& c) noexcept {
    if (auto r = check_parameters(c); !r) return r;
    if (auto r = check(c.vehicle); !r) return r;
    if (auto r = check_parameters(c.errors); !r) return r;
    if (auto r = check_parameters(c.mocap); !r) return r;
    if (auto r = check_parameters(c.unmodelled); !r) return r;
    if (!((c.unmodelled.setpoint_delay + c.unmodelled.setpoint_jitter) * c.attitude_hz <
          setpoint_capacity - 2))
        return config_error("unmodelled.setpoint_delay",
                            "plus setpoint_jitter times attitude_hz must stay below %d set-points "
                            "in flight (got %g)", setpoint_capacity - 2,
                            (c.unmodelled.setpoint_delay + c.unmodelled.setpoint_jitter) * c.attitude_hz);
    if (!(c.unmodelled.attitude_delay * c.physics_hz < attitude_delay_capacity - 2))
        return config_error("unmodelled.attitude_delay",
                            "times physics_hz must stay below %d samples (got %g)",
                            attitude_delay_capacity - 2, c.unmodelled.attitude_delay * c.physics_hz);
    if (auto r = check_parameters(c.reference); !r) return r;
    if (auto r = check_parameters(c.trajectory); !r) return r;
    if (auto r = check_parameters(c.disturbances.ground_effect); !r) return r;
    if (auto r = check_parameters(c.disturbances.turbulence); !r) return r;
    for (const FanParams& f : c.disturbances.fans)
        if (auto r = check(f); !r) return r;
    // the record holds about 60 doubles a sample: 5e6 samples are 2.4 GB
    if (!(c.duration * c.position_hz <= 5e6))
        return config_error("duration", "times position_hz must not exceed 5e6 samples (got %g)",
                            c.duration * c.position_hz);
    if (!(c.position_hz <= c.physics_hz))
        return config_error("position_hz", "must not exceed physics_hz = %g (got %g)", c.physics_hz,
                            c.position_hz);
    if (!(c.attitude_hz <= c.physics_hz))
        return config_error("attitude_hz", "must not exceed physics_hz = %g (got %g)", c.physics_hz,
                            c.attitude_hz);
    if (!(c.mocap.mocap_rate_hz <= c.physics_hz))
        return config_error("sensors.mocap_rate_hz", "must not exceed physics_hz = %g (got %g)",
                            c.physics_hz, c.mocap.mocap_rate_hz);
    // signed steps: a drop releases mass, a negative one picks it up; at every step the vehicle
    // keeps its empty mass (or, unset, more than the floor) and no more than the heaviest declared
    const double mass_max = declared<TricopterParams>("mass")->hi;
    for (const MassDrop& d : c.disturbances.drops) {
        if (!(std::isfinite(d.time) && d.time >= 0.0))
            return config_error("disturbances.payload_drops.times", "must be finite and >= 0 (got %g)",
                                d.time);
        if (!(std::isfinite(d.mass) && d.mass != 0.0 && std::fabs(d.mass) <= mass_max))
            return config_error("disturbances.payload_drops.masses",
                                "must be finite, non-zero and within +-%g kg (got %g)", mass_max, d.mass);
    }
    const bool empty_known = is_set(c.vehicle.empty_mass);
    for (const MassDrop& d : c.disturbances.drops) {
        const double m = mass_at(c.vehicle.mass, c.disturbances.drops, d.time);
        const bool light = empty_known ? m < c.vehicle.empty_mass - 1e-9 : !(m > empty_mass_min);
        if (light || !(m <= mass_max))
            return config_error("disturbances.payload_drops.masses",
                                "must keep the vehicle's mass in %s%g, %g] kg (%g kg at t = %g s)",
                                empty_known ? "[" : "(", empty_known ? c.vehicle.empty_mass : empty_mass_min,
                                mass_max, m, d.time);
    }
    return {};
}

inline std::vector<FanJet> jets_of(const std::vector<FanParams>& fans) {
    std::vector<FanJet> jets;
    jets.reserve(fans.size());
    for (const FanParams& f : fans) jets.push_back(jet_of(f));
    return jets;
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
          attitude_(cfg.attitude, cfg.vehicle.inertia, cfg.errors.roll_bias, cfg.errors.pitch_bias),
          mocap_(cfg.mocap, cfg.seed * 0x9E3779B97F4A7C15ull + 1),
          turbulence_(cfg.disturbances.turbulence, cfg.seed * 0xBF58476D1CE4E5B9ull + 2),
          jets_(jets_of(cfg.disturbances.fans)),
          vibration_(cfg.unmodelled.gyro_vibration, cfg.seed * 0x94D049BB133111EBull + 3),
          level_wander_(cfg.unmodelled.level_wander, cfg.seed * 0x2545F4914F6CDD1Dull + 5,
                        cfg.unmodelled.level_wander_time),
          unmodelled_rng_(cfg.seed * 0xD6E8FEB86659FD93ull + 4),
          h_(1.0 / cfg.physics_hz),
          attitude_task_{1.0 / cfg.attitude_hz},
          mocap_task_{1.0 / cfg.mocap.mocap_rate_hz},
          accelerometer_(flies_on_accelerometer(cfg)) {
        truth_.thrust_coefficient = cfg.vehicle.thrust_coefficient * (1.0 + cfg.errors.thrust_model_error);
        start_ = evaluate(cfg.trajectory, 0.0).position;
        // start hovering at the trajectory's first point with the mixer's own trim
        state_ = hover_state(belief_, start_);
        mocap_.initialise(start_);
        for (int i = 0; i < max_rotors; ++i) actuators_.rotor_speed[i] = state_.rotor_speed[i];
        actuators_.tilt = state_.tilt;
        reset_unmodelled();
    }

    // The estimate the position controller sees now: the latest delivered motion-capture sample,
    // its filtered velocity and the rate gyro (NaN where a sensor fault was injected).
    VehicleEstimate estimate() noexcept {
        const MocapEstimate& est = mocap_.deliver(t_);
        const Vec3 gyro = mocap_.gyro(state_.rates) + vibration_.value();
        VehicleEstimate ve;
        const Vec3 vn = velocity_noise();
        const double noise[3] = {vn.x, vn.y, vn.z};
        for (int i = 0; i < 3; ++i) {
            ve.position[i] = est.position[i];
            ve.velocity[i] = est.velocity[i] + noise[i];
        }
        ve.roll = est.attitude.roll;
        ve.pitch = est.attitude.pitch;
        ve.yaw = est.attitude.yaw;
        ve.rates[0] = gyro.x;
        ve.rates[1] = gyro.y;
        ve.rates[2] = gyro.z;
        if (accelerometer_) {  // only for laws that fly on it: the others see no change at all
            const Vec3 a = mocap_.accelerometer(acceleration_, state_.attitude);
            ve.acceleration[0] = a.x, ve.acceleration[1] = a.y, ve.acceleration[2] = a.z;
        }
        return ve;
    }

    // The velocity estimate's noise at this read: white (a new draw per read) or, with a
    // bandwidth f, first-order Gauss-Markov, n' = a n + sigma sqrt(1 - a^2) w with
    // a = exp(-2 pi f (t - t_last)), started from its stationary distribution.
    Vec3 velocity_noise() noexcept {
        const double sigma = cfg_.unmodelled.velocity_noise;
        if (!(sigma > 0.0)) return {};
        const double f = cfg_.unmodelled.velocity_noise_bandwidth;
        const double a = f > 0.0 && velocity_noise_t_ == velocity_noise_t_
                             ? std::exp(-2.0 * 3.14159265358979323846 * f * (t_ - velocity_noise_t_))
                             : 0.0;
        const double b = sigma * std::sqrt(1.0 - a * a);
        velocity_noise_t_ = t_;
        const double x = unmodelled_rng_.normal(), y = unmodelled_rng_.normal(), z = unmodelled_rng_.normal();
        velocity_noise_ = {a * velocity_noise_.x + b * x, a * velocity_noise_.y + b * y,
                           a * velocity_noise_.z + b * z};
        return velocity_noise_;
    }

    // Whether any axis of `cfg` flies a law that reads the accelerometer (law_names).
    static bool flies_on_accelerometer(const FlightConfig& cfg) noexcept {
        for (const AxisParams& a : cfg.axes)
            if (law_names[a.index()].accelerometer) return true;
        return false;
    }

    // One physics step under `command`. Returns false once the run must end (exit_status says why).
    bool step(const AttitudeThrustCommand& command) {
        if (!running_) return false;
        truth_.mass = mass_at(cfg_.vehicle.mass, cfg_.disturbances.drops, t_);
        if (mocap_task_.due(t_) && !in_dropout()) mocap_.capture(t_, state_);
        mocap_.deliver(t_);
        const UnmodelledDynamics& u = cfg_.unmodelled;
        if (u.attitude_delay > 0.0) {
            history_[history_head_] = {state_.attitude, state_.rates};
            history_head_ = (history_head_ + 1) % attitude_delay_capacity;
            if (history_count_ < attitude_delay_capacity) ++history_count_;
        }
        if (attitude_task_.due(t_)) {
            const AttitudeThrustCommand c = through_offboard_link(command);
            Quat attitude = state_.attitude;
            Vec3 rates = state_.rates;
            if (u.attitude_delay > 0.0) {
                const int back = std::min(history_count_ - 1,
                                          static_cast<int>(std::lround(u.attitude_delay / h_)));
                const AttitudeSample& old =
                    history_[(history_head_ - 1 - back + 2 * attitude_delay_capacity) % attitude_delay_capacity];
                attitude = old.attitude;
                rates = old.rates;
            }
            const Vec3 vibration = vibration_.update(attitude_task_.period);
            const Vec3 torque = attitude_.update(attitude, mocap_.gyro(rates) + vibration,
                                                 c.roll, c.pitch, c.yaw, attitude_task_.period);
            const MixerResult mixed = mix(belief_, c.thrust, torque);
            if (mixed.saturated) ++mixer_saturations_;
            actuators_ = mixed.command;
        }
        update_environment();
        const Vec3 velocity = state_.velocity;
        state_ = rk4_step(truth_, geometry_, state_, actuators_, env_, h_);
        acceleration_ = (state_.velocity - velocity) * (1.0 / h_);  // over the last physics step
        t_ += h_;
        return check_state();
    }

    // Put the vehicle at rest at `position` (level at its current heading, zero velocity, rotors
    // at the mixer's hover trim), as it stands on its landing gear; the clock runs on. A crash or
    // divergence before it is cleared, and the 50 m guard is measured from `position`.
    void place_at_rest(const Vec3& position) noexcept {
        place_at(position, {}, {0.0, 0.0, to_euler(state_.attitude).yaw});
    }

    // Put the vehicle at `position` moving at `velocity` (world) with `attitude`, body rates zero
    // and rotors at the mixer's hover trim, its attitude set-point already at `attitude` (a
    // replay window starting from a logged state); the clock runs on. Clears a crash or
    // divergence before it, and the 50 m guard is measured from `position`.
    void place_at(const Vec3& position, const Vec3& velocity, const Euler& attitude) noexcept {
        state_ = hover_state(belief_, position);
        state_.velocity = velocity;
        state_.attitude = quaternion_from_euler(attitude.roll, attitude.pitch, attitude.yaw);
        mocap_.initialise(position, velocity, attitude);
        for (int i = 0; i < max_rotors; ++i) actuators_.rotor_speed[i] = state_.rotor_speed[i];
        actuators_.tilt = state_.tilt;
        attitude_.reset();
        reset_unmodelled();
        lagged_roll_ = attitude.roll;
        lagged_pitch_ = attitude.pitch;
        delivered_.roll = attitude.roll;
        delivered_.pitch = attitude.pitch;
        acceleration_ = {};
        start_ = position;
        running_ = true;
        status_ = ExitStatus::running;
        exit_status_ = "running";
    }

    double time() const noexcept { return t_; }
    double step_size() const noexcept { return h_; }
    const TricopterState& state() const noexcept { return state_; }
    const TricopterParams& truth() const noexcept { return truth_; }
    const Environment& environment() const noexcept { return env_; }
    double mass() const noexcept { return truth_.mass; }
    bool running() const noexcept { return running_; }
    const std::string& exit_status() const noexcept { return exit_status_; }
    ExitStatus status() const noexcept { return status_; }
    std::uint64_t sensor_faults() const noexcept { return mocap_.faults(); }
    std::uint64_t mixer_saturations() const noexcept { return mixer_saturations_; }
    std::uint64_t physics_steps() const noexcept { return steps_; }
    std::uint64_t mocap_dropouts() const noexcept { return dropouts_; }

private:
    // The set-point the attitude loop acts on: after the offboard link's delay and jitter, and
    // through the first-order lag of the attitude loop's finite bandwidth.
    AttitudeThrustCommand through_offboard_link(const AttitudeThrustCommand& command) noexcept {
        const UnmodelledDynamics& u = cfg_.unmodelled;
        AttitudeThrustCommand c = command;
        if (u.setpoint_delay > 0.0 || u.setpoint_jitter > 0.0) {
            const double jitter = u.setpoint_jitter > 0.0 ? u.setpoint_jitter * unmodelled_rng_.uniform() : 0.0;
            link_.push(t_ + u.setpoint_delay + jitter, {command.roll, command.pitch, command.yaw, command.thrust});
            link_.pop_due(t_, delivered_);
            c.roll = delivered_.roll, c.pitch = delivered_.pitch, c.yaw = delivered_.yaw;
            c.thrust = delivered_.thrust;
        }
        if (u.level_wander > 0.0) {  // the autopilot levels to a wandering attitude
            const Vec3 w = level_wander_.update(attitude_task_.period);
            c.roll += w.x;
            c.pitch += w.y;
        }
        if (u.attitude_time_constant > 0.0) {
            const double a = 1.0 - std::exp(-attitude_task_.period / u.attitude_time_constant);
            lagged_roll_ += a * (c.roll - lagged_roll_);
            lagged_pitch_ += a * (c.pitch - lagged_pitch_);
            c.roll = lagged_roll_;
            c.pitch = lagged_pitch_;
        }
        return c;
    }

    // Whether motion capture is in a dropout now (a new one starts at a capture instant with
    // probability rate x period).
    bool in_dropout() noexcept {
        const UnmodelledDynamics& u = cfg_.unmodelled;
        if (!(u.dropout_rate > 0.0)) return false;
        if (t_ >= dropout_until_ && unmodelled_rng_.uniform() < u.dropout_rate * mocap_task_.period) {
            dropout_until_ = t_ + u.dropout_duration;
            ++dropouts_;
        }
        return t_ < dropout_until_;
    }

    void reset_unmodelled() noexcept {
        link_.clear();
        // hover until the first set-point comes through
        delivered_ = {0.0, 0.0, to_euler(state_.attitude).yaw, belief_.mass * standard_gravity};
        lagged_roll_ = lagged_pitch_ = 0.0;
        history_count_ = history_head_ = 0;
        dropout_until_ = -1.0;
        velocity_noise_ = {};
        velocity_noise_t_ = std::numeric_limits<double>::quiet_NaN();  // the next read: stationary
    }

    void update_environment() noexcept {
        Vec3 wind_mean{};
        for (const FanJet& jet : jets_) wind_mean += fan_wind(jet, state_.position);
        env_.wind = wind_mean + turbulence_.update(norm(wind_mean), h_);
        env_.external_force = cfg_.disturbances.constant_force;
        const GroundEffectParams& ge = cfg_.disturbances.ground_effect;
        for (int i = 0, n = rotor_count(truth_); i < n; ++i) {
            env_.thrust_factor[i] = 1.0;
            if (ge.enabled) {
                const Vec3 rotor = rotate(state_.attitude, geometry_.position[i]) + state_.position;
                env_.thrust_factor[i] = ground_effect_factor(
                    rotor.z + ge.rotor_plane_offset - ge.ground_height, truth_.rotor_radius,
                    ge.min_height_ratio);
            }
        }
        if (thrust_changes_)
            for (int i = 0, n = rotor_count(truth_); i < n; ++i)
                env_.thrust_factor[i] *= unmodelled_thrust_factor(cfg_.unmodelled, i, t_);
    }

    bool check_state() {
        ++steps_;
        const TricopterState& s = state_;
        if (!std::isfinite(s.position.x + s.position.y + s.position.z + s.velocity.x +
                           s.velocity.y + s.velocity.z))
            return stop(ExitStatus::diverged, "diverged: the state became non-finite");
        if (s.position.z < cfg_.disturbances.ground_effect.ground_height)
            return stop(ExitStatus::crashed, "crashed: hit the ground");
        // |roll| or |pitch| > 80 deg <=> the body z axis is within 10 deg of horizontal or below
        if (rotate(s.attitude, {0.0, 0.0, 1.0}).z < std::cos(1.4))
            return stop(ExitStatus::diverged, "diverged: tilted past 80 deg");
        if (norm(s.position - start_) > 50.0) return stop(ExitStatus::diverged, "diverged: flew 50 m from the start");
        return true;
    }

    bool stop(ExitStatus status, const char* why) {
        running_ = false;
        status_ = status;
        exit_status_ = std::string(why) + " at t = " + std::to_string(t_) + " s";
        return false;
    }

    FlightConfig cfg_;
    TricopterParams truth_, belief_;
    RotorGeometry geometry_ = rotor_geometry(truth_);  // the true airframe's, worked out once
    AttitudeController attitude_;
    MotionCapture mocap_;
    Turbulence turbulence_;
    std::vector<FanJet> jets_;  // the scenario's fans, worked out once
    Vibration vibration_, level_wander_;
    bool thrust_changes_ = changes_thrust(cfg_.unmodelled);  // battery loss or rotor mismatch
    Random unmodelled_rng_;  // jitter, dropouts and velocity noise (drawn only when on)
    Vec3 velocity_noise_{};
    double velocity_noise_t_ = std::numeric_limits<double>::quiet_NaN();
    struct AttitudeSample {
        Quat attitude;
        Vec3 rates;
    };
    AttitudeSample history_[attitude_delay_capacity] = {};  // physics steps, for attitude_delay
    int history_head_ = 0, history_count_ = 0;
    struct SetPoint {
        double roll, pitch, yaw, thrust;
    };
    DelayLine<SetPoint, setpoint_capacity> link_;
    SetPoint delivered_{};
    double lagged_roll_ = 0.0, lagged_pitch_ = 0.0, dropout_until_ = -1.0;
    std::uint64_t dropouts_ = 0;
    double h_;
    Schedule attitude_task_, mocap_task_;
    bool accelerometer_;
    Vec3 acceleration_{};  // the true acceleration over the last physics step (world)
    TricopterState state_{};
    ActuatorCommand actuators_{};
    Environment env_{};
    Vec3 start_{};
    double t_ = 0.0;
    bool running_ = true;
    std::string exit_status_ = "running";
    ExitStatus status_ = ExitStatus::running;
    std::uint64_t mixer_saturations_ = 0, steps_ = 0;
};

// What a law's fault (the core's LawHealth) says, in the words of a flight's exit status after
// "diverged: ", naming the gain as the flight record does: "gain k_x left (0, inf): -0.0012".
inline std::string describe(const LawHealth& h) {
    static const char* const axes[3] = {"x", "y", "z"};
    static const char* const gains[2][3] = {{"k_x", "k_y", "k_z"}, {"k_u", "k_v", "k_w"}};
    if (h.fault == LawFault::none || h.axis < 0 || h.axis > 2) return "no fault";
    char text[128];
    if (h.fault == LawFault::gain_not_positive)
        std::snprintf(text, sizeof text, "gain %s left (0, inf): %g", gains[h.gain == 2][h.axis],
                      h.value);
    else
        std::snprintf(text, sizeof text, "the %s axis' law state left |state| <= %g", axes[h.axis],
                      state_max);
    return text;
}

// One sample of the record at time t, after the position controller's update.
inline void record_sample(FlightRecorder& record, double t, const SimulatedVehicle& vehicle,
                          const PositionController& controller, const PositionReference& ref,
                          const VehicleEstimate& est, const AttitudeThrustCommand& command) {
    const TricopterState& s = vehicle.state();
    const Environment& env = vehicle.environment();
    // the fields with trigonometry of their own, worked out only where the record keeps them
    const bool attitude = record.keeps(RecordIndex::roll) || record.keeps(RecordIndex::pitch) ||
                          record.keeps(RecordIndex::yaw);
    const Euler att = attitude ? to_euler(s.attitude) : Euler{};
    const Vec3 position = s.position, velocity = s.velocity;
    FlightSample r;
    r.time = t;
    r.x = position.x, r.y = position.y, r.z = position.z;
    r.x_ref = ref.position[0], r.y_ref = ref.position[1], r.z_ref = ref.position[2];
    r.vx = velocity.x, r.vy = velocity.y, r.vz = velocity.z;
    r.vx_ref = ref.velocity[0], r.vy_ref = ref.velocity[1], r.vz_ref = ref.velocity[2];
    r.vx_est = est.velocity[0], r.vy_est = est.velocity[1], r.vz_est = est.velocity[2];
    r.roll_cmd = command.roll, r.pitch_cmd = command.pitch, r.yaw_cmd = command.yaw;
    r.thrust_cmd = command.thrust;
    if (record.keeps(RecordIndex::tilt_cmd)) r.tilt_cmd = total_tilt(command.roll, command.pitch);
    r.tilt_limited = command.tilt_limited, r.thrust_limited = command.thrust_limited;
    r.roll = att.roll, r.pitch = att.pitch, r.yaw = att.yaw;
    if (record.keeps(RecordIndex::thrust)) r.thrust = collective_thrust(vehicle.truth(), s);
    r.k_x = controller.axis(0).k1(), r.k_y = controller.axis(1).k1();
    r.k_z = controller.axis(2).k1();
    r.k_u = controller.axis(0).k2(), r.k_v = controller.axis(1).k2();
    r.k_w = controller.axis(2).k2();
    r.d_hat_u = controller.axis(0).disturbance_estimate();
    r.d_hat_v = controller.axis(1).disturbance_estimate();
    r.d_hat_w = controller.axis(2).disturbance_estimate();
    r.c_x = command.axis[0].c, r.c_y = command.axis[1].c, r.c_z = command.axis[2].c;
    r.a_cmd_x = command.axis[0].command, r.a_cmd_y = command.axis[1].command;
    r.a_cmd_z = command.axis[2].command;
    const int rotors = rotor_count(vehicle.truth());
    double* const speeds[max_rotors] = {&r.rotor1, &r.rotor2, &r.rotor3,
                                        &r.rotor4, &r.rotor5, &r.rotor6};
    for (int i = 0; i < max_rotors; ++i)
        *speeds[i] = i < rotors ? s.rotor_speed[i] : std::numeric_limits<double>::quiet_NaN();
    r.tilt = s.tilt;
    r.mass = vehicle.mass();
    r.wind_x = env.wind.x, r.wind_y = env.wind.y, r.wind_z = env.wind.z;
    double factor_sum = 0.0;
    for (int i = 0; i < rotors; ++i) factor_sum += env.thrust_factor[i];
    r.ground_effect = factor_sum / rotors;
    r.rejected = static_cast<double>(controller.rejected());
    record.record(r);
}

// The closed loop of `cfg`, recording the fields `columns` keeps; with none, only the outcome
// and the counters (the record is neither filled nor allocated: a summary-only flight).
inline FlightLog simulate_flight(const FlightConfig& cfg, const RecordSelection& columns) {
    const bool record = columns.any();
    FlightLog log;
    PositionController controller;
    if (auto c = controller.configure(cfg.position, cfg.axes[0], cfg.axes[1], cfg.axes[2]); !c) {
        log.status = ExitStatus::invalid_configuration;
        log.exit_status = c.message;
        return log;
    }
    const long steps = std::lround(cfg.duration * cfg.physics_hz);
    if (record) log.record.reserve(static_cast<std::size_t>(cfg.duration * cfg.position_hz) + 2, columns);

    SimulatedVehicle vehicle(cfg);
    ReferenceGenerator reference(cfg.trajectory, cfg.reference);
    Schedule position_task{1.0 / cfg.position_hz};
    AttitudeThrustCommand command{};
    command.thrust = cfg.position.mass * cfg.position.gravity;
    log.status = ExitStatus::completed;
    log.exit_status = "completed: reached the end time";

    for (long k = 0; k <= steps; ++k) {
        const double t = vehicle.time();
        if (position_task.due(t)) {
            const PositionReference ref = reference.update(t, position_task.period);
            const VehicleEstimate est = vehicle.estimate();
            command = controller.update(est, ref, position_task.period);
            if (record) record_sample(log.record, t, vehicle, controller, ref, est, command);
            if (!controller.health()) {  // a law that can no longer fly ends the flight
                log.status = ExitStatus::diverged;
                log.exit_status = "diverged: " + describe(controller.health()) + " at t = " +
                                  std::to_string(t) + " s";
                break;
            }
        }
        if (k == steps) break;
        if (!vehicle.step(command)) {
            log.status = vehicle.status();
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

// The whole record (`record` true) or a summary-only flight.
inline FlightLog simulate_flight(const FlightConfig& cfg, bool record = true) {
    return simulate_flight(cfg, record ? RecordSelection::every() : RecordSelection::none());
}


}  // namespace slflc::sim
