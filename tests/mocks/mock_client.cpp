#include "mock_client.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace fogrig::test {
namespace tt = protocols::turntable;
namespace kvh = protocols::kvh;
using Clock = std::chrono::steady_clock;

// ---- MockProcess -------------------------------------------------------------------------------

MockProcess::MockProcess(const std::vector<std::string>& args, const TempDir& dir)
    : stderr_path_(dir.file("mock.log")), child_([&] {
        std::vector<std::string> argv{bin("fogrig-mock")};
        argv.insert(argv.end(), args.begin(), args.end());
        return Child::spawn(argv, dir.file("mock.log"), true);
      }()) {
  const auto line = child_.wait_for_line("READY", 15s);
  if (!line) return;
  ready_ = true;
  ready_line_ = *line;
  std::istringstream in(*line);
  for (std::string w; in >> w;) {
    if (w.rfind("tcp=", 0) == 0) {
      const auto colon = w.rfind(':');
      host_ = w.substr(4, colon - 4);
      port_ = std::stoi(w.substr(colon + 1));
    } else if (w.rfind("rtu=", 0) == 0) {
      rtu_ = w.substr(4);
    } else if (w.rfind("fog=", 0) == 0) {
      fog_ = w.substr(4);
    }
  }
}

std::string MockProcess::control(const std::string& line, std::chrono::milliseconds timeout) {
  if (!child_.write_stdin(line + "\n")) return "";
  return child_.wait_for_line("", timeout).value_or("");
}

std::map<std::string, double> MockProcess::stats() {
  const std::string line = control("stats");
  if (line.rfind("STATS", 0) != 0) return {};
  return parse_kv(line);
}

int MockProcess::terminate(int sig) {
  child_.signal(sig);
  return child_.wait(10s).value_or(-1);
}

std::string MockProcess::log() const {
  try {
    return read_file(stderr_path_);
  } catch (const std::exception&) {
    return "";
  }
}

// ---- MbClient
// ------------------------------------------------------------------------------------

MbClient MbClient::tcp(const std::string& host, int port) {
  modbus_t* ctx = modbus_new_tcp(host.c_str(), port);
  if (!ctx || modbus_connect(ctx) != 0) {
    if (ctx) modbus_free(ctx);
    throw std::runtime_error("modbus tcp connect: " + std::string(modbus_strerror(errno)));
  }
  modbus_set_slave(ctx, tt::kUnitId);
  MbClient c(ctx);
  c.set_timeout(2s);
  return c;
}

MbClient MbClient::rtu(const std::string& path) {
  modbus_t* ctx = modbus_new_rtu(path.c_str(), tt::kDefaultRtuBaud, 'E', 8, 1);
  if (!ctx || modbus_connect(ctx) != 0) {
    if (ctx) modbus_free(ctx);
    throw std::runtime_error("modbus rtu connect " + path + ": " +
                             std::string(modbus_strerror(errno)));
  }
  modbus_set_slave(ctx, tt::kUnitId);
  MbClient c(ctx);
  c.set_timeout(2s);
  return c;
}

MbClient::MbClient(MbClient&& o) noexcept : ctx_(o.ctx_) {
  o.ctx_ = nullptr;
}

MbClient& MbClient::operator=(MbClient&& o) noexcept {
  if (this != &o) {
    if (ctx_) {
      modbus_close(ctx_);
      modbus_free(ctx_);
    }
    ctx_ = o.ctx_;
    o.ctx_ = nullptr;
  }
  return *this;
}

MbClient::~MbClient() {
  if (ctx_) {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
}

void MbClient::set_timeout(std::chrono::milliseconds t) {
  modbus_set_response_timeout(ctx_, static_cast<std::uint32_t>(t.count() / 1000),
                              static_cast<std::uint32_t>((t.count() % 1000) * 1000));
}

int MbClient::read_input(std::uint16_t addr, std::uint16_t n, std::vector<std::uint16_t>& out) {
  out.assign(n, 0);
  return modbus_read_input_registers(ctx_, addr, n, out.data());
}

int MbClient::read_holding(std::uint16_t addr, std::uint16_t n, std::vector<std::uint16_t>& out) {
  out.assign(n, 0);
  return modbus_read_registers(ctx_, addr, n, out.data());
}

int MbClient::write(const tt::RegisterWrite& w) {
  if (w.values.size() == 1) return modbus_write_register(ctx_, w.address, w.values[0]);
  return modbus_write_registers(ctx_, w.address, static_cast<int>(w.values.size()),
                                w.values.data());
}

void MbClient::must_write(const tt::RegisterWrite& w) {
  if (write(w) < 0)
    throw std::runtime_error("modbus write: " + std::string(modbus_strerror(errno)));
}

tt::AxisTelemetry MbClient::axis(int n) {
  std::vector<std::uint16_t> r;
  if (read_input(tt::axis_base(n), tt::input::kAxisCount, r) < 0)
    throw std::runtime_error("modbus read axis: " + std::string(modbus_strerror(errno)));
  return tt::decode_axis_telemetry(
      std::span<const std::uint16_t, tt::input::kAxisCount>(r.data(), r.size()),
      tt::WordOrder::abcd);
}

tt::SystemStatus MbClient::system() {
  std::vector<std::uint16_t> r;
  if (read_input(0, tt::input::kGlobalCount, r) < 0)
    throw std::runtime_error("modbus read system: " + std::string(modbus_strerror(errno)));
  return tt::decode_system_status(
      std::span<const std::uint16_t, tt::input::kGlobalCount>(r.data(), r.size()),
      tt::WordOrder::abcd);
}

void MbClient::remote_enable(int axis) {
  must_write(tt::sys_control_write(tt::sys_control::REQUEST_REMOTE));
  must_write(tt::axis_control_write(axis, 0));
  must_write(tt::axis_control_write(axis, tt::axis_control::ENABLE));
}

void MbClient::go(int axis) {
  must_write(tt::axis_control_write(axis, tt::axis_control::ENABLE | tt::axis_control::GO));
  must_write(tt::axis_control_write(axis, tt::axis_control::ENABLE));
}

std::optional<tt::AxisTelemetry> MbClient::wait_axis(
    int n, const std::function<bool(const tt::AxisTelemetry&)>& pred,
    std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    const auto t = axis(n);
    if (pred(t)) return t;
  }
  return std::nullopt;
}

// ---- FogReader
// -----------------------------------------------------------------------------------

FogReader::FogReader(const std::string& path, kvh::LinkConfig cfg) : parser_(cfg) {
  fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) return;
  termios tio{};
  if (tcgetattr(fd_, &tio) == 0) {
    cfmakeraw(&tio);
    tcsetattr(fd_, TCSANOW, &tio);
  }
  thread_ = std::thread([this] { loop(); });
}

FogReader::~FogReader() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (fd_ >= 0) close(fd_);
}

template <class Pred>
bool FogReader::wait_until(std::chrono::milliseconds timeout, Pred pred) {
  std::unique_lock lock(mu_);
  return cv_.wait_for(lock, timeout, pred);
}

void FogReader::loop() {
  std::vector<std::uint8_t> buf(1 << 16);
  const auto hang_up = [&] {
    std::lock_guard lock(mu_);
    hangup_ = true;
    cv_.notify_all();
  };
  while (!stop_) {
    pollfd p{fd_, POLLIN, 0};
    const int pr = poll(&p, 1, 20);
    if (pr <= 0) continue;
    if (p.revents & POLLIN) {
      const ssize_t n = read(fd_, buf.data(), buf.size());
      if (n > 0) {
        const std::span<const std::uint8_t> chunk(buf.data(), static_cast<std::size_t>(n));
        std::lock_guard lock(mu_);
        parser_.feed(chunk, Clock::now(), samples_);
        replies_.feed(chunk, [&](const kvh::Reply& r) { reply_list_.push_back(r); });
        cv_.notify_all();
        continue;
      }
      if (n < 0 && errno == EAGAIN) continue;
      return hang_up();  // EIO: the master went away
    }
    if (p.revents & (POLLHUP | POLLERR)) return hang_up();
  }
}

void FogReader::send(const std::string& text) {
  [[maybe_unused]] const ssize_t n = ::write(fd_, text.data(), text.size());
}

bool FogReader::wait_samples(std::size_t n, std::chrono::milliseconds timeout) {
  bool ok = false;
  wait_until(timeout, [&] {
    ok = samples_.size() >= n;
    return ok || hangup_;
  });
  return ok;
}

bool FogReader::wait_bytes(std::uint64_t n, std::chrono::milliseconds timeout) {
  return wait_until(timeout, [&] { return parser_.counters().bytes >= n; });
}

std::optional<std::string> FogReader::wait_reply(const std::string& name,
                                                 std::chrono::milliseconds timeout) {
  std::optional<std::string> value;
  wait_until(timeout, [&] {
    for (auto it = reply_list_.begin(); it != reply_list_.end(); ++it) {
      if (const auto* e = std::get_if<kvh::EchoReply>(&*it); e && e->name == name) value = e->value;
      if (const auto* e = std::get_if<kvh::ErrorReply>(&*it); e && name == "ERROR") value = e->what;
      if (value) {
        reply_list_.erase(it);
        return true;
      }
    }
    return false;
  });
  return value;
}

bool FogReader::wait_bit(std::chrono::milliseconds timeout, kvh::BitReply* out) {
  return wait_until(timeout, [&] {
    for (auto it = reply_list_.begin(); it != reply_list_.end(); ++it) {
      if (const auto* b = std::get_if<kvh::BitReply>(&*it)) {
        if (out) *out = *b;
        reply_list_.erase(it);
        return true;
      }
    }
    return false;
  });
}

bool FogReader::wait_hangup(std::chrono::milliseconds timeout) {
  return wait_until(timeout, [&] { return hangup_; });
}

std::vector<kvh::GyroSample> FogReader::samples() {
  std::lock_guard lock(mu_);
  return samples_;
}

std::size_t FogReader::sample_count() {
  std::lock_guard lock(mu_);
  return samples_.size();
}

kvh::ParserCounters FogReader::counters() {
  std::lock_guard lock(mu_);
  return parser_.counters();
}

void FogReader::set_config(const kvh::LinkConfig& cfg) {
  std::lock_guard lock(mu_);
  parser_.set_config(cfg);
}

void FogReader::clear_samples() {
  std::lock_guard lock(mu_);
  samples_.clear();
}

}  // namespace fogrig::test
