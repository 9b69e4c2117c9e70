// impedance.cpp: a C++ controller on sead through libseaclient (the C API of sea-client).
//
//   client-c/install --prefix ~/.local
//   export PKG_CONFIG_PATH=~/.local/lib/pkgconfig LD_LIBRARY_PATH=~/.local/lib
//   g++ -std=c++17 -O2 impedance.cpp $(pkg-config --cflags --libs sea-client) -o impedance
//   ./impedance [instance] [actuator] [seconds]      (default: sim 0 2; SEA_IPC_ROOT as for sea)
//
// Claims one actuator, enables its force loop and runs an impedance law every cycle for the
// given time: a virtual spring (2000 N/m, 20 N·s/m) towards a target that moves 10 mm
// sinusoidally at 1 Hz, so the commanded force on sead --sim's fixed load swings ±20 N.
// Then disables and releases it, and prints one JSON line: cycles run, cycles without a new
// frame, the largest |desired − commanded| force seen in telemetry, and the loop's period.
// Exit status 0 on success, 1 with sead's message on stderr otherwise.
//
// A ros2_control SystemInterface maps onto the same calls (README, "Controllers in Python and C/C++"):
// on_activate → claim + enable, read → sea_telemetry, write → sea_stage_* + sea_publish,
// on_deactivate → disable + release.

#include <sea_client.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace {

// A failed call as an exception carrying sead's message.
struct SeaFailure : std::runtime_error {
  SeaStatus status;
  SeaFailure(const char* what, SeaStatus s)
      : std::runtime_error(std::string(what) + ": " + sea_status_name(s) + ": " +
                           sea_last_error_message()),
        status(s) {}
};

void check(const char* what, SeaStatus s) {
  if (s != SEA_OK) throw SeaFailure(what, s);
}

// Owns the connection; freeing it releases what it still holds.
class Connection {
 public:
  explicit Connection(const char* instance) {
    check("connect", sea_connect(instance, 0, &client_));
  }
  ~Connection() { sea_client_free(client_); }
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
  SeaClient* get() const { return client_; }

 private:
  SeaClient* client_ = nullptr;
};

}  // namespace

int main(int argc, char** argv) {
  const char* instance = argc > 1 ? argv[1] : "sim";
  const unsigned actuator = argc > 2 ? static_cast<unsigned>(std::atoi(argv[2])) : 0;
  const double seconds = argc > 3 ? std::atof(argv[3]) : 2.0;
  const double stiffness = 2000.0;  // N/m
  const double damping = 20.0;      // N·s/m
  const double amplitude = 0.010;   // m
  const double pi = 3.14159265358979323846;
  try {
    Connection sea(instance);
    SeaClient* c = sea.get();
    if (actuator >= sea_actuator_count(c)) {
      std::fprintf(stderr, "actuator %u: %s has %u actuators\n", actuator, instance,
                   sea_actuator_count(c));
      return 1;
    }
    const uint64_t mask = uint64_t{1} << actuator;
    check("claim", sea_claim(c, mask));
    check("enable", sea_enable(c, mask));
    const double period_s = static_cast<double>(sea_period_ns(c)) * 1e-9;
    const auto start = std::chrono::steady_clock::now();
    unsigned long cycles = 0, without_frame = 0;
    double worst_gap = 0.0, last_desired = NAN, expected = NAN;
    for (;;) {
      const double t =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (t >= seconds) break;
      bool came = false;
      check("wait", sea_wait_cycle(c, 100000000, &came));  // 100 ms: a silent daemon shows
      const SeaTelemetryFrame* frame = nullptr;
      check("telemetry", sea_telemetry(c, &frame));
      if (frame == nullptr) {
        ++without_frame;
        continue;
      }
      const SeaActuatorTelemetry& a = frame->actuators[actuator];
      // What the daemon computed from our previous setpoint, against what we expect of it.
      last_desired = a.desired_force;
      if (!std::isnan(expected)) {
        const double gap = std::fabs(a.desired_force - expected);
        if (gap > worst_gap) worst_gap = gap;
      }
      const double target = amplitude * std::sin(2.0 * pi * 1.0 * t);
      check("stage", sea_stage_impedance(c, actuator, 0.0, stiffness, damping, target, 0.0));
      check("publish", sea_publish(c));
      expected = stiffness * (target - a.load_position) + damping * (0.0 - a.load_velocity);
      ++cycles;
    }
    check("disable", sea_disable(c, mask));
    check("release", sea_release(c, mask));
    std::printf(
        "{\"cycles\":%lu,\"without_frame\":%lu,\"period_s\":%.6f,\"last_desired_n\":%.6f,"
        "\"worst_gap_n\":%.6f,\"client_id\":%llu}\n",
        cycles, without_frame, period_s, last_desired, worst_gap,
        static_cast<unsigned long long>(sea_client_id(c)));
    return 0;
  } catch (const SeaFailure& e) {
    std::fprintf(stderr, "impedance: %s\n", e.what());
    return 1;
  }
}
