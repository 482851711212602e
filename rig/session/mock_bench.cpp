#include "mock_bench.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <vector>

#include "fogrig/rig/session.hpp"

namespace fogrig::rig {

std::string executable_dir() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

MockBench::MockBench(const Options& o) {
  const std::string exe = o.executable.empty() ? executable_dir() + "/fogrig-mock" : o.executable;
  if (::access(exe.c_str(), X_OK) != 0)
    throw SessionError(SessionError::Kind::bench,
                       "--mock: cannot run " + exe + ": " + std::strerror(errno));
  char tmpl[] = "/tmp/fogrig-mock-XXXXXX";
  if (::mkdtemp(tmpl) == nullptr)
    throw SessionError(
        SessionError::Kind::bench,
        std::string("--mock: cannot create a temporary directory: ") + std::strerror(errno));
  dir_ = tmpl;
  fog_ = dir_ + "/fog";
  char speed[32];
  std::snprintf(speed, sizeof speed, "%.17g", o.speed);
  std::vector<std::string> args{exe,       "--tcp", "127.0.0.1:0", "--fog-pty", fog_,
                                "--speed", speed,   "--log-level", o.log_level};
  if (!o.config.empty()) args.insert(args.end(), {"--config", o.config});
  if (!o.truth.empty()) args.insert(args.end(), {"--truth", o.truth});
  if (!o.table_device.empty()) args.insert(args.end(), {"--table-device", o.table_device});
  if (!o.gyro_device.empty()) {
    // A described gyro streams at the plan's rate from the start (one without commands is
    // never told it).
    args.insert(args.end(), {"--gyro-device", o.gyro_device});
    if (o.gyro_rate_hz > 0.0) {
      char rate[32];
      std::snprintf(rate, sizeof rate, "%.17g", o.gyro_rate_hz);
      args.insert(args.end(), {"--gyro-rate", rate});
    }
  }

  int out[2];
  if (::pipe2(out, O_CLOEXEC) != 0)
    throw SessionError(SessionError::Kind::bench,
                       std::string("--mock: pipe: ") + std::strerror(errno));
  const pid_t parent = ::getpid();
  pid_ = ::fork();
  if (pid_ < 0) {
    ::close(out[0]);
    ::close(out[1]);
    throw SessionError(SessionError::Kind::bench,
                       std::string("--mock: fork: ") + std::strerror(errno));
  }
  if (pid_ == 0) {
    // The mock must not outlive fogrig, even a SIGKILLed one.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    // Its own process group: a Ctrl-C at the terminal reaches fogrig, which stops the table
    // cleanly and then the mock, instead of killing the bench under the running plan.
    ::setpgid(0, 0);
    if (::getppid() != parent) ::_exit(127);
    ::dup2(out[1], STDOUT_FILENO);
    const int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0) ::dup2(devnull, STDIN_FILENO);
    // fogrig's own SIGINT handling must not be inherited as "ignored".
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(out[1]);
  out_fd_ = out[0];

  // Wait for "READY tcp=HOST:PORT fog=PATH", bounded.
  std::string buf;
  const auto deadline = std::chrono::steady_clock::now() + o.ready_timeout;
  while (buf.find('\n') == std::string::npos) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd p{out_fd_, POLLIN, 0};
    const int rc = ::poll(&p, 1, static_cast<int>(left.count()));
    if (rc < 0 && errno == EINTR) continue;
    if (rc <= 0) break;
    char chunk[512];
    const ssize_t n = ::read(out_fd_, chunk, sizeof chunk);
    if (n <= 0) break;
    buf.append(chunk, static_cast<std::size_t>(n));
  }
  const auto line = buf.substr(0, buf.find('\n'));
  std::istringstream in(line);
  std::string word;
  in >> word;
  if (word == "READY")
    for (std::string f; in >> f;)
      if (f.rfind("tcp=", 0) == 0) tcp_ = f.substr(4);
  if (word != "READY" || tcp_.empty()) {
    stop();
    throw SessionError(
        SessionError::Kind::bench,
        "--mock: " + exe + " did not report READY (exit status " + std::to_string(status_) + ")");
  }
}

int MockBench::stop() noexcept {
  if (pid_ > 0) {
    ::kill(pid_, SIGTERM);
    int st = 0;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    pid_t r = 0;
    while ((r = ::waitpid(pid_, &st, WNOHANG)) == 0 &&
           std::chrono::steady_clock::now() < deadline) {
      pollfd none{-1, 0, 0};
      ::poll(&none, 0, 10);  // bounded wait for the child's exit
    }
    if (r == 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &st, 0);
    }
    status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
    pid_ = -1;
  }
  if (out_fd_ >= 0) {
    ::close(out_fd_);
    out_fd_ = -1;
  }
  if (!dir_.empty()) {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
    dir_.clear();
  }
  return status_;
}

MockBench::~MockBench() {
  stop();
}

}  // namespace fogrig::rig
