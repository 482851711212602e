// `fogrig filter`: the seed paper's filters over a recorded rate CSV, offline (the paper's frame
// detector) or live (the causal detector the rig runs). Thin: parse the CSV, run the registry's
// filters, write the columns.
#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "cli_util.hpp"
#include "cli.hpp"
#include "fogrig/filters/registry.hpp"
#include "gyro_options.hpp"

namespace fogrig::cli {
namespace {

namespace fl = fogrig::filters;

struct FilterOptions {
  std::string input;
  std::vector<std::string> filters;
  std::string model = "dynamic";
  double fs_hz = 0.0;  // 0: derived from t
  std::string mode = "offline";
  std::optional<std::uint64_t> seed;
  std::string out;
  std::vector<std::string> set;  // KEY=VALUE filter parameters
};

/// The input record: t and rate as numbers, and as written (echoed to the output unchanged);
/// the optional `commanded` column (the commanded input-axis rate, cskf's hints).
struct RateCsv {
  std::vector<double> t_s, rate_dps, commanded_dps;
  std::vector<std::string> t_text, rate_text;
};


std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> f;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i)
    if (i == line.size() || line[i] == ',') {
      f.push_back(trim(line.substr(start, i - start)));
      start = i + 1;
    }
  return f;
}

RateCsv read_rate_csv(const std::string& path) {
  std::string text;
  try {
    text = input::read_document(path, input::kMaxDataFileBytes);  // regular files only
  } catch (const input::DocumentError& e) {
    throw Failure(kExitUsage, e.what());
  }
  RateCsv csv;
  std::size_t lineno = 0, t_col = 0, rate_col = 0, cmd_col = 0, ncols = 0;
  bool header = false, has_cmd = false;
  auto where = [&](std::size_t n) { return path + ":" + std::to_string(n) + ": "; };
  for (std::size_t pos = 0; pos < text.size();) {
    const std::size_t nl = std::min(text.find('\n', pos), text.size());
    const std::string_view line = std::string_view(text).substr(pos, nl - pos);
    pos = nl + 1;
    ++lineno;
    const auto fields = split(line);
    if (!header) {
      bool has_t = false, has_rate = false;
      for (std::size_t i = 0; i < fields.size(); ++i) {
        if (fields[i] == "t" && !has_t) has_t = true, t_col = i;
        if (fields[i] == "rate" && !has_rate) has_rate = true, rate_col = i;
        if (fields[i] == "commanded" && !has_cmd) has_cmd = true, cmd_col = i;
      }
      if (!has_t || !has_rate)
        throw Failure(kExitUsage, where(lineno) + "missing column '" + (has_t ? "rate" : "t") +
                                      "' in the header (need columns t and rate)");
      ncols = fields.size();
      header = true;
      continue;
    }
    if (trim(line).empty()) continue;
    if (fields.size() < ncols)
      throw Failure(kExitUsage, where(lineno) + "expected " + std::to_string(ncols) +
                                    " fields, got " + std::to_string(fields.size()));
    auto number = [&](std::size_t col, const char* name) {
      const std::string_view s = fields[col];
      const auto v = input::parse_number(s);
      if (!v.ok())
        throw Failure(kExitUsage, where(lineno) + "column '" + name + "': " +
                                      input::describe(v.error) + ": '" + std::string(s) + "'");
      return v.value;
    };
    const double t = number(t_col, "t");
    const double rate = number(rate_col, "rate");
    if (has_cmd) csv.commanded_dps.push_back(number(cmd_col, "commanded"));
    if (!csv.t_s.empty() && !(t > csv.t_s.back()))
      throw Failure(kExitUsage, where(lineno) + "t = " + std::string(fields[t_col]) +
                                    " is not after the previous t = " + csv.t_text.back() +
                                    " (t must increase)");
    csv.t_s.push_back(t);
    csv.rate_dps.push_back(rate);
    csv.t_text.emplace_back(fields[t_col]);
    csv.rate_text.emplace_back(fields[rate_col]);
  }
  if (!header) throw Failure(kExitUsage, path + ": empty file (need a header with t and rate)");
  if (csv.t_s.empty()) throw Failure(kExitUsage, path + ": no data rows");
  return csv;
}

/// The detector-based filters (and cskf: hint windows, fallback alarms) get a flag_<name>
/// column.
bool has_flag(fl::FilterKind k) {
  return k != fl::FilterKind::ckf && k != fl::FilterKind::rwe_akfg;
}

/// cskf's hints from the `commanded` column: a change between rows i-1 and i is a command given
/// right after sample i-1 (input position i - 1), its acceleration the accel_dps2 parameter.
std::vector<fl::CommandHint> commanded_hints(const RateCsv& csv) {
  std::vector<fl::CommandHint> hints;
  for (std::size_t i = 1; i < csv.commanded_dps.size(); ++i) {
    const double dw = csv.commanded_dps[i] - csv.commanded_dps[i - 1];
    if (dw == 0.0) continue;
    fl::CommandHint h;
    h.sample = static_cast<double>(i) - 1.0;
    h.delta_dps = dw;
    hints.push_back(h);
  }
  return hints;
}

std::string shortest(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string describe_model(const fl::Ar2Model& m, bool dynamic) {
  std::string s = std::string("model=") + (dynamic ? "dynamic" : "static") +
                  " a1=" + shortest(m.a1) + " a2=" + shortest(m.a2) +
                  " mean_dps=" + shortest(m.mean_dps);
  if (m.supplied)
    s += " (supplied)";
  else
    s += " fit_values=" + std::to_string(m.fit_values) +
         (m.method == fl::ArMethod::yule_walker ? " method=yule-walker" : " method=least-squares");
  return s;
}

void run_filter(const FilterOptions& o) {
  // Filters and parameters first: a typo should not wait for a large file to be read.
  std::vector<fl::FilterKind> kinds;
  std::set<std::string> seen;
  for (const auto& n : o.filters) {
    const auto k = fl::parse_filter_name(n);
    if (!k)
      throw Failure(kExitUsage,
                    "unknown filter '" + n + "' (valid: " + fl::filter_names_list() + ")");
    if (!seen.insert(n).second) throw Failure(kExitUsage, "filter '" + n + "' given twice");
    kinds.push_back(*k);
  }
  if (kinds.empty())
    throw Failure(kExitUsage,
                  "--filters: no filter given (valid: " + fl::filter_names_list() + ")");
  std::map<std::string, std::string> kv;
  for (const auto& s : o.set) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0)
      throw Failure(kExitUsage, "--set '" + s + "': expected KEY=VALUE");
    kv[s.substr(0, eq)] = s.substr(eq + 1);
  }
  kv["model"] = o.model;
  kv["mode"] = o.mode;
  if (o.seed) kv["seed"] = std::to_string(*o.seed);

  const RateCsv csv = read_rate_csv(o.input);
  const std::size_t n = csv.t_s.size();
  double fs = o.fs_hz;
  const bool derived = fs <= 0.0;
  if (derived) {
    if (n < 2) throw Failure(kExitUsage, o.input + ": one sample: give --fs");
    fs = static_cast<double>(n - 1) / (csv.t_s.back() - csv.t_s.front());
    if (!std::isfinite(fs) || !(fs > 0.0))  // t spanning beyond a double, or a few 1e-310 s
      throw Failure(kExitUsage, o.input + ": no usable sample rate from column t (" +
                                    std::to_string(n) + " samples from t = " +
                                    shortest(csv.t_s.front()) + " to " +
                                    shortest(csv.t_s.back()) + " s): give --fs");
  }
  kv["fs_hz"] = shortest(fs);
  std::fprintf(stderr, "fogrig filter: %s: %zu samples, fs = %s Hz%s, mode %s\n", o.input.c_str(),
               n, shortest(fs).c_str(), derived ? " (from t)" : "", o.mode.c_str());

  fl::FilterParams params;
  try {
    params = fl::params_from_map(kv);
    for (auto k : kinds) (void)fl::make_filter(fl::filter_name(k), params);  // e.g. cskf: dynamic
  } catch (const fl::ParamError& e) {
    throw Failure(kExitUsage, e.what());
  }

  // One column of values (and flags) per filter, indexed by input sample.
  std::vector<std::vector<double>> value(kinds.size(), std::vector<double>(n, NAN));
  std::vector<std::vector<std::uint8_t>> flag(kinds.size(), std::vector<std::uint8_t>(n, 0));
  const auto hints = commanded_hints(csv);
  for (std::size_t j = 0; j < kinds.size(); ++j) {
    auto f = fl::make_filter(fl::filter_name(kinds[j]), params);
    for (const auto& h : hints) f->hint(h);  // ignored by the filters that take no hints
    auto take = [&](std::span<const fl::FilterOutput> out) {
      for (const auto& r : out) {
        value[j][r.sample_index] = r.value_dps;
        flag[j][r.sample_index] = r.flag ? 1 : 0;
      }
    };
    for (std::size_t i = 0; i < n; ++i) {
      const fl::Seconds dt(i == 0 ? 1.0 / fs : csv.t_s[i] - csv.t_s[i - 1]);
      take(f->push(csv.rate_dps[i], dt));
    }
    take(f->finish());
    const auto st = f->stats();
    std::fprintf(stderr,
                 "fogrig filter: %s (%s): %s latency_samples=%zu startup_samples=%zu flagged=%llu "
                 "irregular_dt=%llu numerical_failures=%llu",
                 std::string(f->name()).c_str(), std::string(fl::paper_name(kinds[j])).c_str(),
                 describe_model(*f->model(), params.model == fl::ModelKind::dynamic_arima).c_str(),
                 f->latency_samples(), f->startup_samples(),
                 static_cast<unsigned long long>(st.flagged),
                 static_cast<unsigned long long>(st.irregular_dt),
                 static_cast<unsigned long long>(st.numerical_failures));
    if (f->accepts_hints())
      std::fprintf(stderr, " hints=%zu%s", hints.size(),
                   csv.commanded_dps.empty() ? " (no commanded column)" : "");
    std::fprintf(stderr, "\n");
  }
  std::string plist;
  for (const auto& [k, v] : fl::params_to_map(params)) plist += " " + k + "=" + v;
  std::fprintf(stderr, "fogrig filter: parameters:%s (AMA q in use: %zu)\n", plist.c_str(),
               fl::resolved_ama_q(params));

  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(nullptr, &std::fclose);
  std::FILE* out = stdout;
  if (!o.out.empty()) {
    file.reset(std::fopen(o.out.c_str(), "wb"));
    if (!file) throw Failure(kExitUsage, "cannot create '" + o.out + "': " + std::strerror(errno));
    out = file.get();
  }
  CsvOut w(out);
  w.text("t,raw");
  for (auto k : kinds) {
    w.comma();
    w.text(fl::filter_name(k));
  }
  for (auto k : kinds)
    if (has_flag(k)) {
      w.text(",flag_");
      w.text(fl::filter_name(k));
    }
  w.end_row();
  for (std::size_t i = 0; i < n; ++i) {
    w.text(csv.t_text[i]);
    w.comma();
    w.text(csv.rate_text[i]);
    for (std::size_t j = 0; j < kinds.size(); ++j) {
      w.comma();
      w.text(shortest(value[j][i]));
    }
    for (std::size_t j = 0; j < kinds.size(); ++j)
      if (has_flag(kinds[j])) w.text(flag[j][i] ? ",1" : ",0");
    w.end_row();
  }
  if (!w.flush())
    throw Failure(kExitFailure, "error writing '" +
                                    (o.out.empty() ? std::string("stdout") : o.out) +
                                    "': " + std::strerror(errno));
}

}  // namespace

void add_filter_command(CLI::App& app, Context&) {
  auto o = std::make_shared<FilterOptions>();
  auto* sub =
      app.add_subcommand("filter",
                         "Run the seed paper's filters (CKF, RWE-AKFG, AMA-DMKF, AMA-RWE-DMAKF, "
                         "AMA-RWE-DFAKF) and the command-scheduled cskf over a rate CSV");
  sub->add_option("INPUT", o->input,
                  "CSV with a header and columns t [s] and rate [deg/s]; an optional column "
                  "commanded [deg/s] gives cskf its command hints")
      ->required();
  sub->add_option("--filters", o->filters,
                  "Comma-separated filter names: " + fl::filter_names_list())
      ->required()
      ->delimiter(',');
  sub->add_option("--model", o->model, "AR model: static (AR(2)) or dynamic (ARIMA(2,1,0))")
      ->check(CLI::IsMember({"static", "dynamic"}))
      ->capture_default_str();
  sub->add_option("--fs", o->fs_hz, "Sample rate [Hz] (default: derived from t)")
      ->check(positive_number());
  sub->add_option("--mode", o->mode,
                  "offline: the paper's 4096-sample frame detector; live: the causal detector")
      ->check(CLI::IsMember({"offline", "live"}))
      ->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed of the random weights (default 1)");
  sub->add_option("--out", o->out, "Write the CSV here instead of stdout");
  sub->add_option("--set", o->set,
                  "Filter parameter KEY=VALUE (repeatable), e.g. --set transition_mode=literal "
                  "--set ar_fit_samples=1000 --set live_detector=chi2");
  sub->footer(
      "Output columns: t,raw,<one per filter, named as given>, then flag_<name> for the\n"
      "detector-based filters (dmkf, dmakf, dfakf, cskf); one row per input row, t and raw as\n"
      "read. cskf: each change of the commanded column is a command hint (the ramp at the\n"
      "accel_dps2 parameter, --set accel_dps2=A, default 100 deg/s^2).\n"
      "Fitted AR coefficients, latency and parameters go to stderr.\n"
      "Exit status: 0 ok, 2 bad arguments or bad input (the message names the line), 1 write "
      "error.");
  sub->callback([o] { run_filter(*o); });
}

}  // namespace fogrig::cli
