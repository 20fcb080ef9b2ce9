// Many flights in one call (simulate_many): each flight's log is the one simulate_flight() gives
// for its config, on one thread or several, and a refused config is a log that says why.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "slflc/sim/batch.hpp"

namespace {

using namespace slflc::sim;

std::vector<FlightConfig> seeded_flights(int n) {
    std::vector<FlightConfig> configs;
    for (int i = 0; i < n; ++i) {
        FlightConfig c;
        c.duration = 2.0;
        c.seed = 100 + static_cast<std::uint64_t>(i);
        c.mocap.position_noise = 0.002;  // the seed changes the flight
        c.vehicle = airframe_preset(static_cast<Airframe>(i % airframe_count));
        c.position.mass = c.vehicle.mass;
        configs.push_back(c);
    }
    return configs;
}

void expect_same_log(const FlightLog& a, const FlightLog& b) {
    EXPECT_EQ(a.status, b.status);
    EXPECT_EQ(a.exit_status, b.exit_status);
    EXPECT_EQ(a.physics_steps, b.physics_steps);
    EXPECT_EQ(a.mixer_saturations, b.mixer_saturations);
    for (int f = 0; f < flight_record_size; ++f) {
        const std::vector<double>& x = a.record.column(f);
        const std::vector<double>& y = b.record.column(f);
        ASSERT_EQ(x.size(), y.size()) << flight_record[f].name;
        for (std::size_t i = 0; i < x.size(); ++i)
            if (!(std::isnan(x[i]) && std::isnan(y[i]))) {
                ASSERT_EQ(x[i], y[i]) << flight_record[f].name << " at sample " << i;
            }
    }
}

TEST(SimulateMany, SameLogsAsTheSerialLoopOnOneAndTwoThreads) {
    const std::vector<FlightConfig> configs = seeded_flights(5);
    std::vector<FlightLog> serial;
    for (const FlightConfig& c : configs) serial.push_back(simulate_flight(c));
    EXPECT_NE(serial[0].record.column("x"), serial[3].record.column("x"));  // the seeds matter
    for (int threads : {1, 2}) {
        const std::vector<BatchFlight> batch = simulate_many(configs, threads);
        ASSERT_EQ(batch.size(), configs.size());
        for (std::size_t i = 0; i < configs.size(); ++i) {
            SCOPED_TRACE(testing::Message() << "threads " << threads << ", flight " << i);
            expect_same_log(batch[i].log, serial[i]);
            EXPECT_EQ(batch[i].log.status, ExitStatus::completed);
            EXPECT_GT(batch[i].wall_s, 0.0);
        }
    }
}

TEST(SimulateMany, RefusedConfigsSayWhyAndTheOthersFly) {
    std::vector<FlightConfig> configs = seeded_flights(3);
    configs[1].physics_hz = -1.0;               // outside its declared range
    configs[2].position_hz = 2.0 * configs[2].physics_hz;  // a relation check() refuses
    const std::vector<BatchFlight> batch = simulate_many(configs, 2);
    EXPECT_EQ(batch[0].log.status, ExitStatus::completed);
    EXPECT_EQ(batch[1].log.status, ExitStatus::invalid_configuration);
    EXPECT_NE(batch[1].log.exit_status.find("physics_hz"), std::string::npos) << batch[1].log.exit_status;
    EXPECT_EQ(batch[2].log.status, ExitStatus::invalid_configuration);
    EXPECT_NE(batch[2].log.exit_status.find("position_hz"), std::string::npos) << batch[2].log.exit_status;
    EXPECT_TRUE(batch[1].log.record.column("x").empty());
}

TEST(SimulateMany, ASummaryOnlyFlightHasTheSameOutcomeAndNoRecord) {
    const std::vector<FlightConfig> configs = seeded_flights(3);
    const std::vector<BatchFlight> full = simulate_many(configs, 2);
    const std::vector<BatchFlight> summary = simulate_many(configs, 2, false);
    for (std::size_t i = 0; i < configs.size(); ++i) {
        EXPECT_EQ(summary[i].log.status, full[i].log.status);
        EXPECT_EQ(summary[i].log.physics_steps, full[i].log.physics_steps);
        EXPECT_EQ(summary[i].log.mixer_saturations, full[i].log.mixer_saturations);
        EXPECT_EQ(summary[i].log.sensor_faults, full[i].log.sensor_faults);
        EXPECT_TRUE(summary[i].log.record.column("x").empty());
        EXPECT_FALSE(full[i].log.record.column("x").empty());
    }
}

TEST(SimulateMany, ASelectionRecordsOnlyItsFieldsAndTheSameValues) {
    std::vector<FlightConfig> configs = seeded_flights(2);
    configs[1].unmodelled.velocity_noise = 0.02;  // noise drawn in flight: the streams must agree
    RecordSelection some;
    for (const char* name : {"time", "x", "roll", "tilt_cmd", "thrust"}) some.keep[simulated_field(name)] = true;
    const std::vector<BatchFlight> full = simulate_many(configs, 2);
    const std::vector<BatchFlight> part = simulate_many(configs, 2, some);
    for (std::size_t f = 0; f < configs.size(); ++f) {
        EXPECT_EQ(part[f].log.status, full[f].log.status);
        EXPECT_EQ(part[f].log.physics_steps, full[f].log.physics_steps);
        for (int i = 0; i < flight_record_size; ++i) {
            if (some.keep[i])
                EXPECT_EQ(part[f].log.record.column(i), full[f].log.record.column(i)) << flight_record[i].name;
            else
                EXPECT_TRUE(part[f].log.record.column(i).empty()) << flight_record[i].name;
        }
    }
    EXPECT_LT(simulated_field("loop_jitter"), 0);  // the runtime's own field
    EXPECT_LT(simulated_field("no_such_field"), 0);
    EXPECT_FALSE(RecordSelection::none().any());
    EXPECT_TRUE(RecordSelection::every().keep[simulated_field("rotor6")]);
}

TEST(SimulateMany, AnEmptyBatchAndMoreThreadsThanFlights) {
    EXPECT_TRUE(simulate_many({}, 4).empty());
    EXPECT_EQ(batch_threads(8, 3), 3);
    EXPECT_EQ(batch_threads(1, 0), 1);
    EXPECT_GE(batch_threads(0, 100), 1);
    const std::vector<BatchFlight> batch = simulate_many(seeded_flights(1), 8);
    ASSERT_EQ(batch.size(), 1u);
    EXPECT_EQ(batch[0].log.status, ExitStatus::completed);
}

}  // namespace
