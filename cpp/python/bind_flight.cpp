// Bindings of the tricopter simulation: its parameter structs (field by field, so that Python
// fills them from validated configuration) and the closed loop, returned as numpy columns.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/variant.h>
#include <nanobind/stl/vector.h>

#include <array>
#include <cmath>
#include <iterator>
#include <type_traits>

#include "bind_common.hpp"
#include "slflc/sim/batch.hpp"
#include "slflc/sim/flight.hpp"
#include "slflc/sim/second_order.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace slflc::sim;
using slflc::ParameterInfo, slflc::Parameters, slflc::may_be_unset, slflc::open_above, slflc::open_below;

namespace slflc_bindings {

namespace {



// The declaration of T's parameters, with the defaults of a default-constructed T.
template <class T>
void describe(nb::dict& tables, const char* name) {
    static const T defaults{};
    nb::list parameters;
    Parameters<T>::visit(defaults, [&](const ParameterInfo& info, const auto& value) {
        using Value = std::decay_t<decltype(value)>;
        nb::dict p;
        p["name"] = info.name;
        p["lo"] = info.lo;
        p["hi"] = info.hi;
        p["lo_open"] = open_below(info.bounds);
        p["hi_open"] = open_above(info.bounds);
        p["optional"] = may_be_unset(info.bounds);
        p["unit"] = info.unit;
        p["description"] = info.description;
        p["required"] = info.required;
        if constexpr (std::is_same_v<Value, Vec3>) {
            p["kind"] = "vector";
            if (std::isnan(value.x))
                p["default"] = nb::none();
            else
                p["default"] = nb::make_tuple(value.x, value.y, value.z);
        } else if constexpr (std::is_same_v<Value, bool>) {
            p["kind"] = "flag";
            p["default"] = value;
        } else if constexpr (std::is_same_v<Value, int>) {
            p["kind"] = "integer";
            p["default"] = value;
        } else {
            p["kind"] = "real";
            if (std::isnan(value))
                p["default"] = nb::none();
            else
                p["default"] = value;
        }
        parameters.append(p);
    });
    nb::dict table;
    table["section"] = Parameters<T>::section;
    table["parameters"] = parameters;
    tables[name] = table;
}

Triple triple(const double v[3]) { return {v[0], v[1], v[2]}; }
void set_triple(double v[3], const Triple& t) {
    v[0] = std::get<0>(t);
    v[1] = std::get<1>(t);
    v[2] = std::get<2>(t);
}

// What the position controller reads and commands.
void bind_controller_signals(nb::module_& m) {
    using slflc::AttitudeThrustCommand, slflc::PositionController, slflc::PositionReference,
        slflc::VehicleEstimate;

    nb::class_<VehicleEstimate>(m, "VehicleEstimate", "What the position controller sees (z up, FLU body)")
        .def(nb::init<>())
        .def_prop_rw("position", [](const VehicleEstimate& e) { return triple(e.position); },
                     [](VehicleEstimate& e, const Triple& t) { set_triple(e.position, t); })
        .def_prop_rw("velocity", [](const VehicleEstimate& e) { return triple(e.velocity); },
                     [](VehicleEstimate& e, const Triple& t) { set_triple(e.velocity, t); })
        .def_prop_rw("rates", [](const VehicleEstimate& e) { return triple(e.rates); },
                     [](VehicleEstimate& e, const Triple& t) { set_triple(e.rates, t); })
        .def_prop_rw("acceleration", [](const VehicleEstimate& e) { return triple(e.acceleration); },
                     [](VehicleEstimate& e, const Triple& t) { set_triple(e.acceleration, t); },
                     "Measured acceleration (world, m/s^2); NaN: not measured.")
        .def_rw("roll", &VehicleEstimate::roll)
        .def_rw("pitch", &VehicleEstimate::pitch)
        .def_rw("yaw", &VehicleEstimate::yaw);

    nb::class_<PositionReference>(m, "PositionReference")
        .def(nb::init<>())
        .def_prop_rw("position", [](const PositionReference& r) { return triple(r.position); },
                     [](PositionReference& r, const Triple& t) { set_triple(r.position, t); })
        .def_prop_rw("velocity", [](const PositionReference& r) { return triple(r.velocity); },
                     [](PositionReference& r, const Triple& t) { set_triple(r.velocity, t); })
        .def_prop_rw("acceleration", [](const PositionReference& r) { return triple(r.acceleration); },
                     [](PositionReference& r, const Triple& t) { set_triple(r.acceleration, t); })
        .def_rw("yaw", &PositionReference::yaw);

    nb::class_<AttitudeThrustCommand>(m, "AttitudeThrustCommand")
        .def(nb::init<>())
        .def("__init__",
             [](AttitudeThrustCommand* c, double roll, double pitch, double yaw, double thrust) {
                 new (c) AttitudeThrustCommand();
                 c->roll = roll;
                 c->pitch = pitch;
                 c->yaw = yaw;
                 c->thrust = thrust;
             },
             "roll"_a, "pitch"_a, "yaw"_a, "thrust"_a)
        .def_rw("roll", &AttitudeThrustCommand::roll)
        .def_rw("pitch", &AttitudeThrustCommand::pitch)
        .def_rw("yaw", &AttitudeThrustCommand::yaw)
        .def_rw("thrust", &AttitudeThrustCommand::thrust)
        .def_ro("tilt_limited", &AttitudeThrustCommand::tilt_limited)
        .def_ro("thrust_limited", &AttitudeThrustCommand::thrust_limited)
        .def_ro("status", &AttitudeThrustCommand::status)
        .def_prop_ro("axis_commands", [](const AttitudeThrustCommand& c) {
            return std::make_tuple(c.axis[0].command, c.axis[1].command, c.axis[2].command);
        })
        .def_prop_ro("learning_signals", [](const AttitudeThrustCommand& c) {
            return std::make_tuple(c.axis[0].c, c.axis[1].c, c.axis[2].c);
        }, "SL-FLC's c of eq. 12 on x, y, z (NaN for the other laws).");
}

// The core's velocity filter and position controller, as a flight runtime steps them.
void bind_position_controller(nb::module_& m) {
    using slflc::PositionController;
    using Filter3 = slflc::FilteredDifference<Vec3>;
    nb::class_<Filter3>(m, "FilteredDifference3",
                        "The core's low-passed backward difference of a 3-vector")
        .def(nb::init<>())
        .def("seed", [](Filter3& f, const Triple& v) { f.seed(as_vec3(v)); }, "value"_a)
        .def("hold", [](Filter3& f, const Triple& x) { f.hold(as_vec3(x)); }, "x"_a)
        .def("update", [](Filter3& f, const Triple& x, double dt, double blend) {
            return f.update(as_vec3(x), dt, blend);
        }, "x"_a, "dt"_a, "blend"_a)
        .def_prop_ro("value", [](const Filter3& f) { return as_triple(f.value()); })
        .def_prop_ro("valid", &Filter3::valid);
    m.def("low_pass_blend", &slflc::low_pass_blend, "dt"_a, "tau"_a,
          "The gain 1 - exp(-dt / tau) of one low-pass step (1 for tau = 0).");

    nb::class_<PositionController>(m, "PositionController",
                                   "Three axes combined by eqs. 39-41 (the core's outer loop)")
        .def("__init__",
             [](PositionController* self, const slflc::PositionControllerParams& params,
                const slflc::AxisParams& x, const slflc::AxisParams& y, const slflc::AxisParams& z) {
                 new (self) PositionController();
                 raise_if_failed(self->configure(params, x, y, z));
             },
             "params"_a, "x"_a, "y"_a, "z"_a)
        .def("update", &PositionController::update, "estimate"_a, "reference"_a, "dt"_a)
        .def("reset", &PositionController::reset)
        .def_prop_ro("rejected", &PositionController::rejected)
        .def_prop_ro("fault", [](const PositionController& c) -> std::optional<std::string> {
            if (c.health()) return std::nullopt;
            return slflc::sim::describe(c.health());
        }, "Why the laws can no longer fly (a gain left (0, inf), a state its range), or None.")
        .def_prop_ro("gains", [](const PositionController& c) {
            return std::make_tuple(c.axis(0).k1(), c.axis(1).k1(), c.axis(2).k1(), c.axis(0).k2(),
                                   c.axis(1).k2(), c.axis(2).k2());
        })
        .def_prop_ro("disturbance_estimates", [](const PositionController& c) {
            return std::make_tuple(c.axis(0).disturbance_estimate(), c.axis(1).disturbance_estimate(),
                                   c.axis(2).disturbance_estimate());
        });
}

// The reference generator and the simulated autopilot's way to a target.
void bind_reference(nb::module_& m) {
    nb::class_<ReferenceGenerator>(m, "ReferenceGenerator")
        .def(nb::init<const TrajectoryParams&, const ReferenceFilterParams&>(), "trajectory"_a,
             "filter"_a)
        .def("update", &ReferenceGenerator::update, "t"_a, "dt"_a);

    nb::class_<TargetApproachParams>(m, "TargetApproachParams")
        .def(nb::init<>())
        .def_rw("horizontal_speed", &TargetApproachParams::horizontal_speed)
        .def_rw("horizontal_acceleration", &TargetApproachParams::horizontal_acceleration)
        .def_rw("vertical_speed", &TargetApproachParams::vertical_speed)
        .def_rw("vertical_acceleration", &TargetApproachParams::vertical_acceleration);

    nb::class_<TargetApproach>(m, "TargetApproach",
                               "The simulated autopilot's speed- and acceleration-limited way to a target")
        .def(nb::init<const TargetApproachParams&>(), "params"_a)
        .def(
            "reset",
            [](TargetApproach& a, const Triple& position, const Triple& velocity) {
                a.reset(as_vec3(position), as_vec3(velocity));
            },
            "position"_a, "velocity"_a)
        .def(
            "update",
            [](TargetApproach& a, const Triple& target, double dt) { return a.update(as_vec3(target), dt); },
            "target"_a, "dt"_a)
        .def_prop_ro("position", [](const TargetApproach& a) { return as_triple(a.position()); })
        .def_prop_ro("velocity", [](const TargetApproach& a) { return as_triple(a.velocity()); });
}

// The simulated vehicle under attitude-and-thrust commands (`slflc sitl`, `slflc identify`).
void bind_simulated_vehicle(nb::module_& m) {
    using slflc::AttitudeThrustCommand;
    nb::class_<SimulatedVehicle>(m, "SimulatedVehicle",
                                 "The simulated tricopter under attitude-and-thrust commands")
        .def("__init__",
             [](SimulatedVehicle* self, const FlightConfig& config) {
                 raise_if_failed(check(config));
                 new (self) SimulatedVehicle(config);
             },
             "config"_a)
        .def("estimate", &SimulatedVehicle::estimate)
        .def(
            "advance",
            [](SimulatedVehicle& v, const AttitudeThrustCommand& command, double duration) {
                nb::gil_scoped_release release;
                const double end = v.time() + duration - 0.5 * v.step_size();
                while (v.time() < end)
                    if (!v.step(command)) return false;
                return v.running();
            },
            "command"_a, "duration"_a, "Step the physics for `duration` s under a held command.")
        .def(
            "place_at_rest",
            [](SimulatedVehicle& v, double x, double y, double z) { v.place_at_rest({x, y, z}); },
            "x"_a, "y"_a, "z"_a,
            "Stand the vehicle still at (x, y, z), level, rotors at hover trim (clears a crash).")
        .def(
            "place_at",
            [](SimulatedVehicle& v, std::array<double, 3> p, std::array<double, 3> vel, double roll,
               double pitch, double yaw) {
                v.place_at({p[0], p[1], p[2]}, {vel[0], vel[1], vel[2]}, {roll, pitch, yaw});
            },
            "position"_a, "velocity"_a, "roll"_a, "pitch"_a, "yaw"_a,
            "Start the vehicle at a logged state (position, velocity, attitude; clears a crash).")
        .def_prop_ro("time", &SimulatedVehicle::time)
        .def_prop_ro("mass", &SimulatedVehicle::mass)
        .def_prop_ro("running", &SimulatedVehicle::running)
        .def_prop_ro("exit_status", &SimulatedVehicle::exit_status)
        .def_prop_ro("status", &SimulatedVehicle::status)
        .def_prop_ro("position", [](const SimulatedVehicle& v) {
            const Vec3 p = v.state().position;
            return std::make_tuple(p.x, p.y, p.z);
        })
        .def_prop_ro("velocity", [](const SimulatedVehicle& v) {
            const Vec3 p = v.state().velocity;
            return std::make_tuple(p.x, p.y, p.z);
        })
        .def_prop_ro("attitude", [](const SimulatedVehicle& v) {
            const Euler e = to_euler(v.state().attitude);
            return std::make_tuple(e.roll, e.pitch, e.yaw);
        })
        .def_prop_ro("rates", [](const SimulatedVehicle& v) {
            const Vec3 r = v.state().rates;
            return std::make_tuple(r.x, r.y, r.z);
        });
}

// Every struct whose parameters are declared once (SLFLC_*_PARAMETERS): bound field by field
// and described by parameter_tables(), from this one list.
#define SLFLC_DECLARED_STRUCTS(X)                                                           \
    X(ControllerSettings) X(TricopterParams) X(VehicleErrors) X(MotionCaptureParams)        \
    X(ReferenceFilterParams) X(TrajectoryParams) X(GroundEffectParams) X(FanParams)         \
    X(TurbulenceParams) X(FlightConfig) X(SecondOrderStudy) X(UnmodelledDynamics)

// What a declared struct has besides its declared parameters.
template <class T>
void bind_extra(nb::class_<T>&) {}
void bind_extra(nb::class_<TrajectoryParams>& cls) { cls.def_rw("kind", &TrajectoryParams::kind); }
void bind_extra(nb::class_<TricopterParams>& cls) {
    cls.def_rw("airframe", &TricopterParams::airframe);
}
void bind_extra(nb::class_<FlightConfig>& cls) {
    cls.def_rw("vehicle", &FlightConfig::vehicle)
        .def_rw("errors", &FlightConfig::errors)
        .def_rw("attitude", &FlightConfig::attitude)
        .def_rw("mocap", &FlightConfig::mocap)
        .def_rw("unmodelled", &FlightConfig::unmodelled)
        .def_rw("position", &FlightConfig::position)
        .def_rw("trajectory", &FlightConfig::trajectory)
        .def_rw("reference", &FlightConfig::reference)
        .def_rw("disturbances", &FlightConfig::disturbances)
        .def_rw("seed", &FlightConfig::seed)
        .def("set_axis",
             [](FlightConfig& c, int i, const slflc::AxisParams& p) {
                 if (i < 0 || i > 2) throw nb::index_error("axis: must be 0 (x), 1 (y) or 2 (z)");
                 c.axes[i] = p;
             },
             "axis"_a, "params"_a)
        .def("get_axis",
             [](const FlightConfig& c, int i) {
                 if (i < 0 || i > 2) throw nb::index_error("axis: must be 0 (x), 1 (y) or 2 (z)");
                 return c.axes[i];
             },
             "axis"_a);
}

void bind_declared_structs(nb::module_& m) {
#define SLFLC_BIND(T)                               \
    {                                               \
        nb::class_<T> cls = bind_parameters<T>(m, #T); \
        bind_extra(cls);                            \
    }
    SLFLC_DECLARED_STRUCTS(SLFLC_BIND)
#undef SLFLC_BIND
    m.def("parameter_tables", [] {
        nb::dict tables;
#define SLFLC_DESCRIBE(T) describe<T>(tables, #T);
        SLFLC_DECLARED_STRUCTS(SLFLC_DESCRIBE)
#undef SLFLC_DESCRIBE
        return tables;
    }, "Every declared parameter: {struct: {'section', 'parameters': [{name, kind, lo, hi, ...}]}}.");
}

// The plain value types the parameter structs and the runs are made of.
void bind_value_types(nb::module_& m) {
    nb::class_<Vec3>(m, "Vec3")
        .def(nb::init<>())
        .def("__init__", [](Vec3* v, double x, double y, double z) { new (v) Vec3{x, y, z}; },
             "x"_a, "y"_a, "z"_a)
        .def_rw("x", &Vec3::x)
        .def_rw("y", &Vec3::y)
        .def_rw("z", &Vec3::z)
        .def("__iter__", [](const Vec3& v) { return nb::iter(nb::make_tuple(v.x, v.y, v.z)); })
        .def("__repr__", [](const Vec3& v) {
            return "Vec3(" + std::to_string(v.x) + ", " + std::to_string(v.y) + ", " +
                   std::to_string(v.z) + ")";
        });

    nb::enum_<ExitStatus>(m, "ExitStatus", "Why a simulated run ended.")
        .value("running", ExitStatus::running)
        .value("completed", ExitStatus::completed)
        .value("crashed", ExitStatus::crashed)
        .value("diverged", ExitStatus::diverged)
        .value("invalid_configuration", ExitStatus::invalid_configuration);

    // the airframes' names from their one declaration (tricopter.hpp)
    nb::enum_<Airframe> airframe(m, "Airframe", "The simulated vehicle's geometry.");
    nb::dict airframe_table;
    for (int i = 0; i < airframe_count; ++i) {
        airframe.value(airframes[i].key, static_cast<Airframe>(i));
        nb::dict info;
        info["label"] = airframes[i].label;
        info["rotors"] = airframes[i].rotors;
        info["mav_type"] = airframes[i].mav_type;
        airframe_table[airframes[i].key] = info;
    }
    m.attr("airframes") = airframe_table;
    m.def("airframe_preset", &airframe_preset, "airframe"_a,
          "The vehicle parameters of an airframe's preset (tricopter: Table 1's).");
}

// The trajectories, payload steps, position-controller and disturbance settings of a scenario.
void bind_scenario_types(nb::module_& m) {
    nb::enum_<TrajectoryKind>(m, "TrajectoryKind")
        .value("hover", TrajectoryKind::hover)
        .value("figure_eight", TrajectoryKind::figure_eight)
        .value("circle_ground", TrajectoryKind::circle_ground)
        .value("vertical_sine", TrajectoryKind::vertical_sine);

    nb::class_<MassDrop>(m, "MassDrop")
        .def("__init__", [](MassDrop* d, double time, double mass) { new (d) MassDrop{time, mass}; },
             "time"_a, "mass"_a)
        .def_rw("time", &MassDrop::time)
        .def_rw("mass", &MassDrop::mass);

    nb::class_<slflc::PositionControllerParams>(m, "PositionControllerParams")
        .def(nb::init<>())
        .def_rw("mass", &slflc::PositionControllerParams::mass)
        .def_rw("gravity", &slflc::PositionControllerParams::gravity)
        .def_rw("tilt_max", &slflc::PositionControllerParams::tilt_max)
        .def_rw("thrust_min", &slflc::PositionControllerParams::thrust_min)
        .def_rw("thrust_max", &slflc::PositionControllerParams::thrust_max)
        .def_rw("body_rate_terms", &slflc::PositionControllerParams::body_rate_terms);

    nb::class_<AttitudeControllerParams>(m, "AttitudeControllerParams").def(nb::init<>());

    nb::class_<DisturbanceParams>(m, "DisturbanceParams")
        .def(nb::init<>())
        .def_rw("drops", &DisturbanceParams::drops)
        .def_rw("ground_effect", &DisturbanceParams::ground_effect)
        .def_rw("fans", &DisturbanceParams::fans)
        .def_rw("turbulence", &DisturbanceParams::turbulence)
        .def_rw("constant_force", &DisturbanceParams::constant_force);
}

// From a scenario's settings to the core's structs, and the core's checks of them.
void bind_configuration(nb::module_& m) {
    m.attr("standard_gravity") = slflc::standard_gravity;
    const auto law_index = [](const std::string& law) {
        const int i = slflc::law_index(law.c_str());
        if (i < 0) throw nb::value_error(("controller: unknown law " + law).c_str());
        return i;
    };
    m.def("axis_params",
          [law_index](const ControllerSettings& s, const std::string& law, int axis) {
              if (axis < 0 || axis > 2) throw nb::index_error("axis: must be 0 (x), 1 (y) or 2 (z)");
              return axis_params(s, law_index(law), axis);
          },
          "settings"_a, "law"_a, "axis"_a, "The core's parameters of `law` on `axis` from [controller].");
    m.def("acceleration_response_time_constants",
          [](const FlightConfig& c) { return as_triple(acceleration_response_time_constants(c)); },
          "config"_a, "First-order time constants (s) of the vehicle's response on x, y, z.");
    m.def("second_order_slflc_params", &slflc_params, "study"_a, "The Section IV study's SL-FLC.");
    m.def("position_controller_params", &position_controller_params, "settings"_a, "vehicle_mass"_a,
          "Eqs. 39-41's parameters from [controller] (model mass: the vehicle's unless set).");
    m.def("check_controller",
          [law_index](const ControllerSettings& s, const std::string& law) -> nb::object {
              const slflc::ConfigCheck c = check_controller(s, law_index(law));
              if (c.ok) return nb::none();
              return nb::str(c.message);
          },
          "settings"_a, "law"_a, "None if the core accepts [controller] for `law`, else why not.");
    m.def("check_flight_config",
          [](const FlightConfig& config) -> nb::object {
              const slflc::ConfigCheck c = check(config);
              if (c.ok) return nb::none();
              return nb::str(c.message);
          },
          "config"_a, "None if the core accepts `config`, else its one-line reason.");
}

// The fields a caller asks for: True (all of the simulation's), False (none: summary-only) or
// a sequence of field names (each one of the simulation's, else a ValueError naming it).
RecordSelection record_selection(const nb::object& columns) {
    if (nb::isinstance<nb::bool_>(columns))
        return nb::cast<bool>(columns) ? RecordSelection::every() : RecordSelection::none();
    if (nb::isinstance<nb::str>(columns) || !nb::isinstance<nb::sequence>(columns))
        throw nb::value_error("columns: must be True, False or a sequence of field names");
    RecordSelection selection;
    for (nb::handle name : columns) {
        if (!nb::isinstance<nb::str>(name))
            throw nb::value_error("columns: must be True, False or a sequence of field names");
        const std::string text = nb::cast<std::string>(name);
        const int i = simulated_field(text.c_str());
        if (i < 0)
            throw nb::value_error(("columns: " + text +
                                   (record_field(text.c_str()) >= 0
                                        ? " is recorded only by the flight runtime (slflc fly), "
                                          "not in simulation"
                                        : " is not a field of the flight record "
                                          "(flight_record() lists them)")).c_str());
        selection.keep[i] = true;
    }
    return selection;
}

// A flight's log as Python sees it: {'columns': {name: array} (the fields `columns` keeps),
// 'exit', 'exit_status' and the counters}.
nb::dict flight_dict(FlightLog&& log, const RecordSelection& columns) {
    nb::dict record;
    for (int i = 0; i < flight_record_size; ++i)
        if (columns.keep[i]) record[flight_record[i].name] = to_numpy(std::move(log.record.column(i)));
    nb::dict d;
    d["columns"] = record;
    d["exit"] = log.status;
    d["exit_status"] = log.exit_status;
    d["rejected_estimates"] = log.rejected_estimates;
    d["sensor_faults"] = log.sensor_faults;
    d["mixer_saturations"] = log.mixer_saturations;
    d["physics_steps"] = log.physics_steps;
    return d;
}

// The flight record and the closed loop that fills it.
void bind_simulation(nb::module_& m) {
    m.def("flight_record", [] {
        nb::list fields;
        const char* who[] = {"both", "simulation", "flight"};
        for (const RecordField& f : flight_record) {
            nb::dict d;
            d["name"] = f.name;
            d["unit"] = f.unit;
            d["recorded"] = who[static_cast<int>(f.recorded)];
            d["description"] = f.description;
            fields.append(d);
        }
        return fields;
    }, "The flight record's fields: [{name, unit, recorded ('both', 'simulation', 'flight'), description}].");
    m.def("ground_effect_factor", &ground_effect_factor, "rotor_height"_a, "rotor_radius"_a,
          "min_height_ratio"_a = 0.5, "Cheeseman-Bennett T_IGE / T_OGE.");
    m.def("total_tilt", &total_tilt, "roll"_a, "pitch"_a, "Angle (rad) of the body z axis from the vertical.");

    m.def(
        "simulate_flight",
        [](const FlightConfig& config) {
            raise_if_failed(check(config));
            FlightLog log;
            {
                nb::gil_scoped_release release;
                log = simulate_flight(config);
            }
            if (log.status == ExitStatus::invalid_configuration)
                throw nb::value_error(log.exit_status.c_str());
            return flight_dict(std::move(log), RecordSelection::every());
        },
        "config"_a, "Fly the closed loop; returns {'columns': {name: array}, 'exit_status': ...}.");
    m.def(
        "simulate_many",
        [](const std::vector<FlightConfig>& configs, int threads, const nb::object& columns) {
            if (threads < 0 || threads > 1024)
                throw nb::value_error("threads: must be in [0, 1024] (0: every core)");
            const RecordSelection selection = record_selection(columns);
            std::vector<BatchFlight> flights;
            {
                nb::gil_scoped_release release;
                flights = simulate_many(configs, threads, selection);
            }
            nb::list runs;
            for (BatchFlight& f : flights) {
                nb::dict d = flight_dict(std::move(f.log), selection);
                d["wall_s"] = f.wall_s;
                runs.append(d);
            }
            return runs;
        },
        "configs"_a, "threads"_a = 0, "columns"_a = true,
        "Fly each config on `threads` threads (0: every core) without the GIL; a list of "
        "simulate_flight()'s dicts in order, with each flight's 'wall_s'. `columns`: the fields "
        "recorded and returned, True (all), False (summary-only flights, the record neither "
        "filled nor returned) or a sequence of names. A config the core refuses is a run whose "
        "'exit' is invalid_configuration and whose 'exit_status' says why.");
}

}  // namespace

void bind_flight(nb::module_& m) {
    bind_value_types(m);
    bind_scenario_types(m);
    bind_declared_structs(m);
    bind_configuration(m);
    bind_simulation(m);
    bind_controller_signals(m);
    bind_position_controller(m);
    bind_reference(m);
    bind_simulated_vehicle(m);
}

}  // namespace slflc_bindings
