#pragma once
/// `fogrig run --mock` (session.hpp): starts fogrig-mock (found next to the fogrig executable)
/// with its table on 127.0.0.1 (a free port) and its FOG on a pty in a private temporary
/// directory, reads its READY line, and stops it (SIGTERM, then SIGKILL) when destroyed, whatever
/// happened. The child gets PR_SET_PDEATHSIG, so it also ends when fogrig itself is killed.
#include <sys/types.h>

#include <chrono>
#include <memory>
#include <string>

namespace fogrig::rig {

class MockBench {
 public:
  struct Options {
    std::string executable;  ///< "" = fogrig-mock next to this executable
    double speed = 1.0;
    std::string config;  ///< --config FILE ("" = defaults)
    std::string truth;   ///< --truth FILE ("" = none)
    std::string table_device;  ///< --table-device SPEC ("" = map v1)
    std::string log_level = "warn";
    std::string gyro_device;   ///< --gyro-device (shipped name or absolute path; "" = default)
    double gyro_rate_hz = 0.0;  ///< --gyro-rate (0 = the mock's default)
    std::chrono::milliseconds ready_timeout{20000};
  };
  /// Starts the mock and waits for READY; throws SessionError (bench) naming what went wrong.
  explicit MockBench(const Options& o);
  ~MockBench();
  MockBench(const MockBench&) = delete;
  MockBench& operator=(const MockBench&) = delete;

  [[nodiscard]] const std::string& table_tcp() const noexcept { return tcp_; }  ///< HOST:PORT
  [[nodiscard]] const std::string& fog_pty() const noexcept { return fog_; }
  [[nodiscard]] pid_t pid() const noexcept { return pid_; }
  /// SIGTERM and wait (SIGKILL after 10 s); the exit status (128 + signal if killed).
  int stop() noexcept;

 private:
  pid_t pid_ = -1;
  int out_fd_ = -1;
  std::string dir_, tcp_, fog_;
  int status_ = -1;
};

/// The directory of the running executable (/proc/self/exe).
std::string executable_dir();

}  // namespace fogrig::rig
