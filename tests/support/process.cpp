#include "process.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

extern char** environ;

namespace fogrig::test {
namespace {

using Clock = std::chrono::steady_clock;

int decode_status(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

std::vector<char*> c_argv(const std::vector<std::string>& argv) {
  std::vector<char*> v;
  for (const auto& a : argv) v.push_back(const_cast<char*>(a.c_str()));
  v.push_back(nullptr);
  return v;
}

[[noreturn]] void sys_fail(const char* what) { throw std::system_error(errno, std::generic_category(), what); }

int remaining_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left < 0 ? 0 : static_cast<int>(left);
}

}  // namespace

std::string bin_dir() {
  if (const char* env = std::getenv("FOGRIG_BIN_DIR")) return env;
  return FOGRIG_BIN_DIR;
}
std::string bin(const std::string& name) { return bin_dir() + "/" + name; }

RunResult run(const std::vector<std::string>& argv, std::chrono::milliseconds timeout,
              const std::string& input) {
  int out_pipe[2], err_pipe[2], in_pipe[2];
  if (pipe2(out_pipe, O_CLOEXEC) != 0 || pipe2(err_pipe, O_CLOEXEC) != 0 || pipe2(in_pipe, O_CLOEXEC) != 0)
    sys_fail("pipe2");
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, in_pipe[0], 0);
  posix_spawn_file_actions_adddup2(&fa, out_pipe[1], 1);
  posix_spawn_file_actions_adddup2(&fa, err_pipe[1], 2);
  pid_t pid = -1;
  auto args = c_argv(argv);
  const int rc = posix_spawn(&pid, args[0], &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  close(in_pipe[0]);
  close(out_pipe[1]);
  close(err_pipe[1]);
  if (rc != 0) {
    close(in_pipe[1]);
    close(out_pipe[0]);
    close(err_pipe[0]);
    errno = rc;
    sys_fail(("posix_spawn " + argv[0]).c_str());
  }
  // Feed stdin without blocking (the child may not read it all).
  fcntl(in_pipe[1], F_SETFL, O_NONBLOCK);
  std::size_t in_off = 0;
  int in_fd = in_pipe[1];
  if (input.empty()) {
    close(in_fd);
    in_fd = -1;
  }
  RunResult r;
  const auto deadline = Clock::now() + timeout;
  int fds[2] = {out_pipe[0], err_pipe[0]};
  std::string* sinks[2] = {&r.out, &r.err};
  bool timed_out = false;
  while (fds[0] >= 0 || fds[1] >= 0) {
    pollfd p[3];
    int n = 0;
    int map[3];
    for (int i = 0; i < 2; ++i)
      if (fds[i] >= 0) { p[n] = {fds[i], POLLIN, 0}; map[n++] = i; }
    if (in_fd >= 0) { p[n] = {in_fd, POLLOUT, 0}; map[n++] = 2; }
    const int pr = poll(p, static_cast<nfds_t>(n), remaining_ms(deadline));
    if (pr < 0 && errno == EINTR) continue;
    if (pr == 0) { timed_out = true; break; }
    for (int k = 0; k < n; ++k) {
      if (p[k].revents == 0) continue;
      if (map[k] == 2) {
        const ssize_t w = write(in_fd, input.data() + in_off, input.size() - in_off);
        if (w > 0) in_off += static_cast<std::size_t>(w);
        if (w < 0 && errno != EAGAIN) in_off = input.size();
        if (in_off >= input.size()) { close(in_fd); in_fd = -1; }
        continue;
      }
      char buf[8192];
      const ssize_t got = read(fds[map[k]], buf, sizeof buf);
      if (got > 0) sinks[map[k]]->append(buf, static_cast<std::size_t>(got));
      else if (got == 0 || (errno != EINTR && errno != EAGAIN)) { close(fds[map[k]]); fds[map[k]] = -1; }
    }
  }
  if (in_fd >= 0) close(in_fd);
  for (int fd : fds) if (fd >= 0) close(fd);
  int status = 0;
  if (timed_out) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    r.exit_code = -1;
    return r;
  }
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
  r.exit_code = decode_status(status);
  return r;
}

Child Child::spawn(const std::vector<std::string>& argv, const std::string& stderr_path, bool pipe_stdin) {
  int out_pipe[2];
  int in_pipe[2] = {-1, -1};
  if (pipe2(out_pipe, O_CLOEXEC) != 0) sys_fail("pipe2");
  if (pipe_stdin && pipe2(in_pipe, O_CLOEXEC) != 0) sys_fail("pipe2");
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, out_pipe[1], 1);
  if (pipe_stdin) posix_spawn_file_actions_adddup2(&fa, in_pipe[0], 0);
  else posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  if (!stderr_path.empty())
    posix_spawn_file_actions_addopen(&fa, 2, stderr_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  Child c;
  auto args = c_argv(argv);
  const int rc = posix_spawn(&c.pid_, args[0], &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  close(out_pipe[1]);
  if (pipe_stdin) close(in_pipe[0]);
  if (rc != 0) {
    close(out_pipe[0]);
    if (pipe_stdin) close(in_pipe[1]);
    c.pid_ = -1;
    errno = rc;
    sys_fail(("posix_spawn " + argv[0]).c_str());
  }
  c.out_fd_ = out_pipe[0];
  c.in_fd_ = pipe_stdin ? in_pipe[1] : -1;
  return c;
}

Child::Child(Child&& o) noexcept
    : pid_(o.pid_), out_fd_(o.out_fd_), in_fd_(o.in_fd_), out_(std::move(o.out_)),
      consumed_(o.consumed_), status_(o.status_) {
  o.pid_ = -1;
  o.out_fd_ = -1;
  o.in_fd_ = -1;
}

Child& Child::operator=(Child&& o) noexcept {
  if (this != &o) {
    reap_blocking_kill();
    pid_ = o.pid_;
    out_fd_ = o.out_fd_;
    in_fd_ = o.in_fd_;
    out_ = std::move(o.out_);
    consumed_ = o.consumed_;
    status_ = o.status_;
    o.pid_ = -1;
    o.out_fd_ = -1;
    o.in_fd_ = -1;
  }
  return *this;
}

Child::~Child() { reap_blocking_kill(); }

void Child::reap_blocking_kill() noexcept {
  if (pid_ > 0 && !status_) {
    kill(pid_, SIGKILL);
    int st = 0;
    while (waitpid(pid_, &st, 0) < 0 && errno == EINTR) {}
  }
  if (out_fd_ >= 0) close(out_fd_);
  if (in_fd_ >= 0) close(in_fd_);
  pid_ = -1;
  out_fd_ = -1;
  in_fd_ = -1;
}

std::optional<std::string> Child::wait_for_line(const std::string& prefix, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    // Complete lines not yet consumed.
    for (;;) {
      const auto nl = out_.find('\n', consumed_);
      if (nl == std::string::npos) break;
      std::string line = out_.substr(consumed_, nl - consumed_);
      consumed_ = nl + 1;
      if (line.rfind(prefix, 0) == 0) return line;
    }
    if (out_fd_ < 0) return std::nullopt;
    pollfd p{out_fd_, POLLIN, 0};
    const int pr = poll(&p, 1, remaining_ms(deadline));
    if (pr < 0 && errno == EINTR) continue;
    if (pr <= 0) return std::nullopt;
    char buf[4096];
    const ssize_t got = read(out_fd_, buf, sizeof buf);
    if (got > 0) out_.append(buf, static_cast<std::size_t>(got));
    else if (got == 0 || errno != EINTR) { close(out_fd_); out_fd_ = -1; }
  }
}

bool Child::write_stdin(const std::string& text) {
  if (in_fd_ < 0) return false;
  std::size_t off = 0;
  while (off < text.size()) {
    const ssize_t w = write(in_fd_, text.data() + off, text.size() - off);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    off += static_cast<std::size_t>(w);
  }
  return true;
}

void Child::close_stdin() {
  if (in_fd_ >= 0) close(in_fd_);
  in_fd_ = -1;
}

void Child::signal(int sig) const {
  if (pid_ > 0 && !status_) kill(pid_, sig);
}

std::optional<int> Child::wait(std::chrono::milliseconds timeout) {
  if (status_) return status_;
  if (pid_ <= 0) return std::nullopt;
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    int st = 0;
    const pid_t r = waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      status_ = decode_status(st);
      return status_;
    }
    if (r < 0 && errno != EINTR) return std::nullopt;
    if (Clock::now() >= deadline) return std::nullopt;
    // Drain stdout meanwhile so a chatty child cannot block on a full pipe.
    if (out_fd_ >= 0) {
      pollfd p{out_fd_, POLLIN, 0};
      if (poll(&p, 1, 10) > 0) {
        char buf[4096];
        const ssize_t got = read(out_fd_, buf, sizeof buf);
        if (got > 0) out_.append(buf, static_cast<std::size_t>(got));
        else if (got == 0) { close(out_fd_); out_fd_ = -1; }
      }
    } else {
      pollfd none{};
      poll(&none, 0, 10);  // a bounded wait for the child's exit, not a sleep for readiness
    }
  }
}

bool Child::running() {
  if (status_ || pid_ <= 0) return false;
  int st = 0;
  const pid_t r = waitpid(pid_, &st, WNOHANG);
  if (r == pid_) {
    status_ = decode_status(st);
    return false;
  }
  return true;
}

TempDir::TempDir() {
  std::string tmpl = (std::filesystem::temp_directory_path() / "fogrig-test-XXXXXX").string();
  if (mkdtemp(tmpl.data()) == nullptr) sys_fail("mkdtemp");
  path_ = tmpl;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot open " + path);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void write_file(const std::string& path, const std::string& data) {
  std::ofstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot create " + path);
  f << data;
}

std::map<std::string, double> parse_kv(const std::string& line) {
  std::map<std::string, double> m;
  std::istringstream in(line);
  for (std::string w; in >> w;) {
    const auto eq = w.find('=');
    if (eq == std::string::npos) continue;
    m[w.substr(0, eq)] = std::stod(w.substr(eq + 1));
  }
  return m;
}

}  // namespace fogrig::test
