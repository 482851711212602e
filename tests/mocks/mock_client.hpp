#pragma once
/// Test-side helpers for the integration tests: start the real fogrig-mock and wait for its
/// READY line, talk to its control stdin, drive the table over libmodbus (TCP or RTU), and read
/// the FOG pty with the protocols/ parser on a reader thread. Every wait is bounded.
#include <modbus.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "fogrig/protocols/kvh_commands.hpp"
#include "fogrig/protocols/kvh_parser.hpp"
#include "fogrig/protocols/turntable_codec.hpp"
#include "process.hpp"

namespace fogrig::test {

using namespace std::chrono_literals;

/// A running fogrig-mock (killed by pid when this goes out of scope).
class MockProcess {
 public:
  /// Starts `fogrig-mock args...` with stdin piped, stderr to a file in `dir`; waits for READY.
  MockProcess(const std::vector<std::string>& args, const TempDir& dir);
  [[nodiscard]] bool ready() const noexcept { return ready_; }
  [[nodiscard]] const std::string& ready_line() const noexcept { return ready_line_; }
  [[nodiscard]] const std::string& host() const noexcept { return host_; }
  [[nodiscard]] int port() const noexcept { return port_; }
  [[nodiscard]] const std::string& rtu() const noexcept { return rtu_; }
  [[nodiscard]] const std::string& fog() const noexcept { return fog_; }
  /// Sends a control line and returns the answer line ("" on timeout).
  std::string control(const std::string& line, std::chrono::milliseconds timeout = 5s);
  /// "stats", parsed into key -> value.
  std::map<std::string, double> stats();
  /// SIGTERM and wait; the exit code (-1 on timeout).
  int terminate(int sig = 15);
  [[nodiscard]] std::string log() const;
  Child& child() { return child_; }

 private:
  std::string stderr_path_;
  Child child_;
  bool ready_ = false;
  std::string ready_line_;
  std::string host_;
  int port_ = 0;
  std::string rtu_, fog_;
};

/// A libmodbus client (TCP or RTU), throwing on failures it was not asked to expect.
class MbClient {
 public:
  static MbClient tcp(const std::string& host, int port);
  static MbClient rtu(const std::string& path);
  MbClient(MbClient&&) noexcept;
  MbClient& operator=(MbClient&&) noexcept;
  ~MbClient();
  [[nodiscard]] modbus_t* ctx() const noexcept { return ctx_; }
  void set_timeout(std::chrono::milliseconds t);

  /// These return -1 and leave errno on failure.
  int read_input(std::uint16_t addr, std::uint16_t n, std::vector<std::uint16_t>& out);
  int read_holding(std::uint16_t addr, std::uint16_t n, std::vector<std::uint16_t>& out);
  int write(const protocols::turntable::RegisterWrite& w);
  /// Throwing conveniences.
  protocols::turntable::AxisTelemetry axis(int n);
  protocols::turntable::SystemStatus system();
  void must_write(const protocols::turntable::RegisterWrite& w);
  void must_write(const std::optional<protocols::turntable::RegisterWrite>& w) { must_write(*w); }
  /// REMOTE, then ENABLE (edge) on `axis`.
  void remote_enable(int axis);
  /// Raises GO on `axis` (keeping ENABLE), then lowers it.
  void go(int axis);
  /// Polls the axis until pred holds; returns the last telemetry, or nullopt on timeout.
  std::optional<protocols::turntable::AxisTelemetry> wait_axis(
      int axis, const std::function<bool(const protocols::turntable::AxisTelemetry&)>& pred,
      std::chrono::milliseconds timeout);

 private:
  explicit MbClient(modbus_t* ctx) : ctx_(ctx) {}
  modbus_t* ctx_ = nullptr;
};

/// Reads a FOG pty on a thread, through protocols::kvh::FrameParser and ReplyParser.
class FogReader {
 public:
  explicit FogReader(const std::string& path, protocols::kvh::LinkConfig cfg = {});
  ~FogReader();
  [[nodiscard]] bool open() const noexcept { return fd_ >= 0; }
  void send(const std::string& text);
  /// Waits until `n` samples were parsed; false on timeout.
  bool wait_samples(std::size_t n, std::chrono::milliseconds timeout);
  /// Waits until the byte count reaches `n`; false on timeout.
  bool wait_bytes(std::uint64_t n, std::chrono::milliseconds timeout);
  /// Waits for a text reply (echo or ERROR) with this name; returns its value.
  std::optional<std::string> wait_reply(const std::string& name, std::chrono::milliseconds timeout);
  bool wait_bit(std::chrono::milliseconds timeout, protocols::kvh::BitReply* out = nullptr);
  /// Waits until the reader saw EIO or POLLHUP.
  bool wait_hangup(std::chrono::milliseconds timeout);
  std::vector<protocols::kvh::GyroSample> samples();
  std::size_t sample_count();
  protocols::kvh::ParserCounters counters();
  void set_config(const protocols::kvh::LinkConfig& cfg);
  void clear_samples();

 private:
  void loop();
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  template <class Pred>
  bool wait_until(std::chrono::milliseconds timeout, Pred pred);
  bool hangup_ = false;
  std::mutex mu_;
  std::condition_variable cv_;  // notified after every chunk and on hang-up
  protocols::kvh::FrameParser parser_;
  protocols::kvh::ReplyParser replies_;
  std::vector<protocols::kvh::GyroSample> samples_;
  std::vector<protocols::kvh::Reply> reply_list_;
  std::thread thread_;
};

}  // namespace fogrig::test
