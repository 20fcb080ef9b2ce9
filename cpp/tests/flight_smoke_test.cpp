#include <gtest/gtest.h>
#include <cstdio>
#include <chrono>
#include "slflc/sim/flight.hpp"
TEST(FlightSmoke, Hover) {
    slflc::sim::FlightConfig c;
    c.duration = getenv("DUR") ? atof(getenv("DUR")) : 60; if (getenv("HZ")) c.physics_hz = atof(getenv("HZ"));
    c.trajectory.kind = slflc::sim::TrajectoryKind::figure_eight;
    auto t0 = std::chrono::steady_clock::now();
    auto log = slflc::sim::simulate_flight(c);
    double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%s rows=%zu wall=%g rtf=%g\n", log.exit_status.c_str(), log.columns[0].size(), wall, 60/wall);
    double se = 0; for (size_t i=0;i<log.columns[0].size();++i){ double dx=log.columns[1][i]-log.columns[4][i], dy=log.columns[2][i]-log.columns[5][i], dz=log.columns[3][i]-log.columns[6][i]; se += std::sqrt(dx*dx+dy*dy+dz*dz);} 
    std::printf("mean eucl %g  final z %g\n", se/log.columns[0].size(), log.columns[3].back());
}
