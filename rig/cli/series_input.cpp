#include "series_input.hpp"

#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string_view>

#include "cli.hpp"
#include "cli_util.hpp"
#include "fogrig/drivers/input_checks.hpp"

namespace fogrig::cli {
namespace {


[[noreturn]] void fail(const std::string& what) {
  throw Failure(kExitUsage, what);
}

// Data files are regular files (a FIFO would hang the read, a device never end it).
FilePtr open(const std::string& path, std::uint64_t max_bytes) {
  int fd = -1;
  try {
    fd = input::open_regular(path, max_bytes);
  } catch (const input::DocumentError& e) {
    fail(e.what());
  }
  FilePtr f(::fdopen(fd, "rb"));
  if (!f) {
    const int e = errno;
    ::close(fd);
    fail("cannot open '" + path + "': " + std::strerror(e));
  }
  return f;
}

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}


// ---- NPY (numpy.org/doc/stable/reference/generated/numpy.lib.format.html) -----------------

// The value after 'key': in the header dict, up to the next top-level ',' or '}'.
std::optional<std::string_view> dict_value(std::string_view header, std::string_view key) {
  for (const char q : {'\'', '"'}) {
    const std::string quoted = std::string(1, q) + std::string(key) + std::string(1, q);
    const auto at = header.find(quoted);
    if (at == std::string_view::npos) continue;
    auto rest = header.substr(at + quoted.size());
    const auto colon = rest.find(':');
    if (colon == std::string_view::npos) return std::nullopt;
    rest = rest.substr(colon + 1);
    int depth = 0;
    std::size_t end = 0;
    for (; end < rest.size(); ++end) {
      const char c = rest[end];
      if (c == '(') ++depth;
      if (c == ')') --depth;
      if (depth == 0 && (c == ',' || c == '}')) break;
    }
    return trim(rest.substr(0, end));
  }
  return std::nullopt;
}

Series load_npy(const std::string& path) {
  // Mapped, not read: any size the address space takes (the mapping is the memory cost).
  const auto f = open(path, std::numeric_limits<std::uint64_t>::max());
  const auto bad = [&](const std::string& why) { fail(path + ": not a usable .npy file: " + why); };
  unsigned char pre[12] = {};
  if (std::fread(pre, 1, 8, f.get()) != 8 || std::memcmp(pre, "\x93NUMPY", 6) != 0)
    bad("no NPY magic (\\x93NUMPY) at the start");
  const int major = pre[6];
  std::size_t header_len = 0;
  std::size_t header_start = 0;
  if (major == 1) {
    if (std::fread(pre + 8, 1, 2, f.get()) != 2) bad("truncated header length");
    header_len = pre[8] | (std::size_t{pre[9]} << 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (std::fread(pre + 8, 1, 4, f.get()) != 4) bad("truncated header length");
    header_len = pre[8] | (std::size_t{pre[9]} << 8) | (std::size_t{pre[10]} << 16) |
                 (std::size_t{pre[11]} << 24);
    header_start = 12;
  } else {
    bad("format version " + std::to_string(major) + "." + std::to_string(pre[7]) +
        " (only 1.x, 2.x, 3.x exist)");
  }
  std::string header(header_len, '\0');
  if (std::fread(header.data(), 1, header_len, f.get()) != header_len) bad("truncated header");

  const auto descr = dict_value(header, "descr");
  if (!descr) bad("header has no 'descr'");
  const std::string_view d = descr->size() >= 2 ? descr->substr(1, descr->size() - 2) : *descr;
  std::size_t item = 0;
  if (d == "<f8") {
    item = 8;
  } else if (d == "<f4") {
    item = 4;
  } else {
    bad("dtype " + std::string(*descr) +
        " is not supported: need '<f8' (float64) or '<f4' (float32)");
  }
  const auto order = dict_value(header, "fortran_order");
  if (!order) bad("header has no 'fortran_order'");
  if (*order != "False") bad("fortran_order is " + std::string(*order) + ", need False");
  const auto shape = dict_value(header, "shape");
  if (!shape) bad("header has no 'shape'");
  // "(N,)": one dimension.
  std::string_view sh = *shape;
  if (sh.size() < 2 || sh.front() != '(' || sh.back() != ')')
    bad("shape " + std::string(sh) + " unreadable");
  sh = trim(sh.substr(1, sh.size() - 2));
  if (!sh.empty() && sh.back() == ',') sh = trim(sh.substr(0, sh.size() - 1));
  std::uint64_t n = 0;
  const auto [p, ec] = std::from_chars(sh.data(), sh.data() + sh.size(), n);
  if (sh.empty() || ec != std::errc() || p != sh.data() + sh.size())
    bad("shape " + std::string(*shape) + " is not 1-D (need (N,))");

  Series s;
  s.source = path;
  const std::size_t data_at = header_start + header_len;
  struct stat st {};
  if (::fstat(::fileno(f.get()), &st) != 0) bad(std::string("fstat: ") + std::strerror(errno));
  if (static_cast<std::uint64_t>(st.st_size) < data_at + n * item)
    bad("data truncated: the header promises " + std::to_string(n) +
        (item == 8 ? " float64" : " float32") + " values after byte " + std::to_string(data_at) +
        ", the file has " + std::to_string(st.st_size) + " bytes");
  if (item == 8 && data_at % alignof(double) == 0 && n > 0) {
    // float64 in place: map the file instead of copying 8 bytes a sample.
    const std::size_t len = data_at + n * 8;
    void* map = ::mmap(nullptr, len, PROT_READ, MAP_PRIVATE | MAP_POPULATE, ::fileno(f.get()), 0);
    if (map == MAP_FAILED) bad(std::string("mmap: ") + std::strerror(errno));
    s.mapping = std::shared_ptr<const void>(
        map, [len](const void* q) { ::munmap(const_cast<void*>(q), len); });
    s.rate = std::span<const double>(
        reinterpret_cast<const double*>(static_cast<const char*>(map) + data_at), n);
  } else {
    s.storage.resize(n);
    if (std::fseek(f.get(), static_cast<long>(data_at), SEEK_SET) != 0)
      bad("seek to the data failed");
    if (item == 8) {
      if (std::fread(s.storage.data(), 8, n, f.get()) != n) bad("data truncated");
    } else {
      std::vector<float> buf(1 << 16);
      for (std::size_t done = 0; done < n;) {
        const std::size_t want = std::min<std::size_t>(buf.size(), n - done);
        if (std::fread(buf.data(), 4, want, f.get()) != want) bad("data truncated");
        std::copy(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(want),
                  s.storage.begin() + static_cast<std::ptrdiff_t>(done));
        done += want;
      }
    }
    s.rate = s.storage;
  }
  // Non-finite values: the analysis checks them in its first pass (allan_deviation throws).
  return s;
}

// ---- CSV ---------------------------------------------------------------------------------

std::string read_all(const std::string& path) {
  try {
    return input::read_document(path, input::kMaxDataFileBytes);
  } catch (const input::DocumentError& e) {
    fail(e.what());
  }
}

Series load_csv(const std::string& path, const SeriesRequest& req) {
  const std::string text = read_all(path);
  Series s;
  s.source = path;
  std::vector<std::string> names;
  int col_rate = -1, col_t = -1, col_cmd = -1, col_temp = -1;
  std::size_t line_no = 0, pos = 0;
  std::vector<std::string_view> fields;
  while (pos < text.size()) {
    const std::size_t nl = std::min(text.find('\n', pos), text.size());
    const std::string_view line = trim(std::string_view(text).substr(pos, nl - pos));
    pos = nl + 1;
    ++line_no;
    if (line.empty() || line.front() == '#') continue;
    fields.clear();
    for (std::size_t a = 0;;) {
      const std::size_t c = std::min(line.find(',', a), line.size());
      fields.push_back(trim(line.substr(a, c - a)));
      if (c == line.size()) break;
      a = c + 1;
    }
    const std::string where = path + ":" + std::to_string(line_no) + ": ";
    if (names.empty()) {
      for (std::size_t i = 0; i < fields.size(); ++i) {
        std::string_view name = fields[i];
        if (name.size() >= 2 && name.front() == '"' && name.back() == '"')
          name = name.substr(1, name.size() - 2);
        names.emplace_back(name);
        if (name == "rate") col_rate = static_cast<int>(i);
        if (name == "t") col_t = static_cast<int>(i);
        if (name == "commanded") col_cmd = static_cast<int>(i);
        if (name == "temperature_c") col_temp = static_cast<int>(i);
      }
      std::string need;
      if (col_rate < 0) need += " rate";
      if (req.need_time && col_t < 0) need += " t";
      if (req.need_commanded && col_cmd < 0) need += " commanded";
      if (!need.empty())
        fail(where + "header has no column(s)" + need + " (columns: " + std::string(line) + ")");
      continue;
    }
    if (fields.size() != names.size())
      fail(where + "expected " + std::to_string(names.size()) + " fields, found " +
           std::to_string(fields.size()));
    const auto num = [&](int col) {
      const std::string_view f = fields[static_cast<std::size_t>(col)];
      const auto v = input::parse_number(f);
      if (!v.ok())
        fail(where + "field '" + names[static_cast<std::size_t>(col)] + "': '" + std::string(f) +
             "' is " + input::describe(v.error));
      return v.value;
    };
    s.storage.push_back(num(col_rate));
    if (col_t >= 0) {
      const double t = num(col_t);
      if (!s.t.empty() && !(t > s.t.back()))
        fail(where + "t = " + std::string(fields[static_cast<std::size_t>(col_t)]) +
             " does not increase (previous row " + std::to_string(s.t.back()) + ")");
      s.t.push_back(t);
    }
    if (col_cmd >= 0) s.commanded.push_back(num(col_cmd));
    if (col_temp >= 0) s.temperature_c.push_back(num(col_temp));
  }
  if (names.empty()) fail(path + ": empty file (no header row)");
  s.rate = s.storage;
  if (s.t.size() >= 2) {
    // t increases, so only its span can overflow (e.g. -1e308 to 1e308): a record no sample
    // rate describes.
    if (!std::isfinite(s.t.back() - s.t.front()))
      fail(path + ": column t spans " + std::to_string(s.t.front()) + " to " +
           std::to_string(s.t.back()) + " s, beyond the range of a double");
    const double mean = (s.t.back() - s.t.front()) / static_cast<double>(s.t.size() - 1);
    bool even = true;
    for (std::size_t i = 1; i < s.t.size() && even; ++i)
      even = std::abs((s.t[i] - s.t[i - 1]) - mean) <= 0.01 * mean;
    if (even && std::isfinite(1.0 / mean)) s.fs_hz = 1.0 / mean;
  }
  return s;
}

}  // namespace

Series load_series(const std::string& input, const SeriesRequest& request) {
  // Issue 7 adds: an INPUT naming a run of the SQLite store loads that run's samples here.
  if (ends_with(input, ".npy")) {
    if (request.need_time || request.need_commanded)
      fail(input + ": a .npy file holds only the rate; this command needs a CSV with columns" +
           std::string(request.need_time ? " t" : "") +
           (request.need_commanded ? " commanded" : ""));
    return load_npy(input);
  }
  return load_csv(input, request);
}

}  // namespace fogrig::cli
