#pragma once
// A tier-3 loopback (STYLE.md §3.9): a libmodbus TCP slave on 127.0.0.1, port 0, serving the
// register map v1 from its own thread, with a minimal controller behind it (GO applies the demand
// at once, STOP stops, e-stop latches...) and named fault knobs. Listening when the constructor
// returns; no sleeps anywhere. Every request is logged for the tests to compare with docs/protocols.md.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "fogrig/protocols/turntable_codec.hpp"

struct _modbus;
struct _modbus_mapping_t;

namespace fogrig::test {

namespace tt = protocols::turntable;

/// One request as received.
struct Request {
  std::uint8_t function = 0;
  std::uint16_t address = 0;
  std::uint16_t count = 0;
  std::vector<std::uint16_t> values;  ///< FC06 (one value) / FC16
  friend bool operator==(const Request&, const Request&) = default;
};

class TestTable {
 public:
  enum class Transport : std::uint8_t { tcp, rtu };
  /// TCP: listens on 127.0.0.1, port(). RTU: serves slave 1 on the master side of a pty whose
  /// slave end is rtu_device() (libmodbus's RTU engine on the pty fd).
  explicit TestTable(tt::WordOrder order = tt::WordOrder::abcd,
                     Transport transport = Transport::tcp);
  ~TestTable();
  TestTable(const TestTable&) = delete;
  TestTable& operator=(const TestTable&) = delete;

  [[nodiscard]] std::uint16_t port() const noexcept { return port_; }
  [[nodiscard]] const std::string& rtu_device() const noexcept { return rtu_device_; }

  // ---- controller state (thread-safe) --------------------------------------------------------
  [[nodiscard]] tt::AxisTelemetry axis(int n);
  [[nodiscard]] tt::AxisHolding holding(int n);
  [[nodiscard]] std::uint16_t sys_status();
  [[nodiscard]] std::uint16_t sys_control();
  [[nodiscard]] std::uint16_t heartbeat();
  /// Edits an axis's telemetry (e.g. a fault, a preset rate) before it is served.
  void edit_axis(int n, const std::function<void(tt::AxisTelemetry&)>& f);
  void edit_sys_status(std::uint16_t set, std::uint16_t clear);

  // ---- the request log ----------------------------------------------------------------------
  [[nodiscard]] std::vector<Request> requests();
  /// Writes only (FC06/FC16), in order.
  [[nodiscard]] std::vector<Request> writes();
  void clear_log();
  /// Stopped all axes via SYS_CONTROL STOP_ALL at least once.
  [[nodiscard]] bool saw_stop_all();
  [[nodiscard]] bool saw_estop();

  // ---- fault knobs --------------------------------------------------------------------------
  /// Receive requests but never answer them (the client times out).
  void set_silent(bool on) { silent_ = on; }
  /// Receive but do not answer the next `n` requests with function code `fc` (0: any).
  void ignore_next(int n, std::uint8_t fc = 0) {
    ignore_fc_ = fc;
    ignore_left_ = n;
  }
  /// Answer FC04 reads with this Modbus exception (0 = off).
  void set_read_exception(std::uint8_t code) { read_exception_ = code; }
  /// Answer the next `n` FC04 reads with exception `code`.
  void fail_next_reads(std::uint8_t code, int n) {
    failing_code_ = code;
    failing_reads_ = n;
  }
  /// Close the current client connection (the client sees a reset / EOF).
  void drop_client();
  /// While set, new connections are accepted and closed at once.
  void set_refuse(bool on) { refuse_ = on; }
  [[nodiscard]] int connections() const noexcept { return connections_; }

 private:
  void serve();
  void handle(const std::uint8_t* req, int len, int header);
  void after_write(std::uint16_t addr, std::uint16_t old_value, std::uint16_t value);
  void go(int axis);
  void stop_axis(int axis);
  void tick();
  void store_axis(int n, const tt::AxisTelemetry& t);
  tt::AxisTelemetry load_axis(int n);

  tt::WordOrder order_;
  _modbus* ctx_ = nullptr;
  _modbus_mapping_t* map_ = nullptr;
  int listen_fd_ = -1;
  int client_fd_ = -1;
  int wake_[2] = {-1, -1};
  std::uint16_t port_ = 0;
  Transport transport_;
  std::string rtu_device_;
  int pty_slave_ = -1;
  std::mutex mu_;
  std::vector<Request> log_;
  std::atomic<bool> silent_{false};
  std::atomic<std::uint8_t> ignore_fc_{0};
  std::atomic<int> ignore_left_{0};
  std::atomic<std::uint8_t> read_exception_{0};
  std::atomic<std::uint8_t> failing_code_{0};
  std::atomic<int> failing_reads_{0};
  std::atomic<bool> refuse_{false};
  std::atomic<bool> drop_{false};
  std::atomic<bool> quit_{false};
  std::atomic<int> connections_{0};
  std::thread thread_;
};

}  // namespace fogrig::test
