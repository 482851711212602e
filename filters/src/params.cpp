// Key/value form of FilterParams: one table of (key, parse, format), so that every key parses,
// prints and validates the same way and the round trip is exact.
#include <charconv>
#include <cmath>
#include <functional>
#include <limits>
#include <string_view>

#include "fogrig/filters/params.hpp"

namespace fogrig::filters {

ParamError::ParamError(std::string key, const std::string& message)
    : std::invalid_argument("parameter '" + key + "': " + message), key_(std::move(key)) {}

namespace {

template <class E>
struct EnumName {
  E value;
  std::string_view name;
};

constexpr EnumName<ModelKind> kModels[] = {{ModelKind::static_ar2, "static"},
                                           {ModelKind::dynamic_arima, "dynamic"}};
constexpr EnumName<ArMethod> kArMethods[] = {{ArMethod::yule_walker, "yule-walker"},
                                             {ArMethod::least_squares, "least-squares"}};
constexpr EnumName<Mode> kModes[] = {{Mode::offline, "offline"}, {Mode::live, "live"}};
constexpr EnumName<LiveDetector> kDetectors[] = {{LiveDetector::ama_fixed_lag, "ama-fixed-lag"},
                                                 {LiveDetector::chi2, "chi2"}};
constexpr EnumName<DfakfTransitionMode> kTransitions[] = {
    {DfakfTransitionMode::literal, "literal"},
    {DfakfTransitionMode::eq46_eq31_gain, "eq46-eq31-gain"},
    {DfakfTransitionMode::innovation_lifted, "innovation-lifted"}};
constexpr EnumName<LiftKind> kLifts[] = {{LiftKind::plain, "plain"},
                                         {LiftKind::correlation_aware, "correlation-aware"}};
constexpr EnumName<InnovationWindow> kWindows[] = {
    {InnovationWindow::including_current, "including-current"},
    {InnovationWindow::past_only, "past-only"}};
constexpr EnumName<RweCentring> kCentrings[] = {{RweCentring::window_mean, "window-mean"},
                                                {RweCentring::weighted_mean, "weighted-mean"}};
constexpr EnumName<WeightSampler> kSamplers[] = {{WeightSampler::ziggurat, "ziggurat"},
                                                {WeightSampler::inverse_cdf, "inverse-cdf"}};
constexpr EnumName<AmaEdgeRule> kEdgeRules[] = {{AmaEdgeRule::edge_preserving, "edge-preserving"},
                                                {AmaEdgeRule::literal, "literal"}};
constexpr EnumName<AmaLiveThreshold> kLiveThresholds[] = {
    {AmaLiveThreshold::unflagged_mean, "unflagged-mean"},
    {AmaLiveThreshold::median_floor, "median-floor"}};
constexpr EnumName<AmaFirstBlock> kFirstBlocks[] = {{AmaFirstBlock::samples_so_far, "so-far"},
                                                    {AmaFirstBlock::none, "none"}};
constexpr EnumName<InnovationWeightScale> kScales[] = {{InnovationWeightScale::one, "1"},
                                                       {InnovationWeightScale::window, "N"}};

template <class E, std::size_t K>
E parse_enum(const std::string& key, std::string_view v, const EnumName<E> (&names)[K]) {
  std::string valid;
  for (const auto& n : names) {
    if (n.name == v) return n.value;
    if (!valid.empty()) valid += ", ";
    valid += n.name;
  }
  throw ParamError(key, "unknown value '" + std::string(v) + "' (valid: " + valid + ")");
}

template <class E, std::size_t K>
std::string format_enum(E e, const EnumName<E> (&names)[K]) {
  for (const auto& n : names)
    if (n.value == e) return std::string(n.name);
  return "?";
}

double parse_double(const std::string& key, std::string_view v) {
  double x = 0.0;
  const auto* end = v.data() + v.size();
  const auto r = std::from_chars(v.data(), end, x);
  if (v.empty() || r.ec != std::errc() || r.ptr != end || !std::isfinite(x))
    throw ParamError(key, "expected a finite number, got '" + std::string(v) + "'");
  return x;
}

std::uint64_t parse_uint(const std::string& key, std::string_view v) {
  std::uint64_t x = 0;
  const auto* end = v.data() + v.size();
  const auto r = std::from_chars(v.data(), end, x);
  if (v.empty() || r.ec != std::errc() || r.ptr != end)
    throw ParamError(key, "expected a non-negative integer, got '" + std::string(v) + "'");
  return x;
}

std::size_t parse_size(const std::string& key, std::string_view v) {
  const auto x = parse_uint(key, v);
  if (x > std::numeric_limits<std::size_t>::max() / 16)
    throw ParamError(key, "value too large: '" + std::string(v) + "'");
  return static_cast<std::size_t>(x);
}

bool parse_bool(const std::string& key, std::string_view v) {
  if (v == "true" || v == "1") return true;
  if (v == "false" || v == "0") return false;
  throw ParamError(key, "expected true or false, got '" + std::string(v) + "'");
}

std::string format_double(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

struct Field {
  std::string_view key;
  std::function<void(FilterParams&, const std::string& key, std::string_view)> set;
  std::function<std::optional<std::string>(const FilterParams&)> get;
};

#define FOGRIG_DOUBLE(KEY, MEMBER)                                      \
  Field {                                                               \
    KEY,                                                                \
        [](FilterParams& p, const std::string& k, std::string_view v) { \
          p.MEMBER = parse_double(k, v);                                \
        },                                                              \
        [](const FilterParams& p) -> std::optional<std::string> {       \
          return format_double(p.MEMBER);                               \
        }                                                               \
  }
#define FOGRIG_OPT_DOUBLE(KEY, MEMBER)                                  \
  Field {                                                               \
    KEY,                                                                \
        [](FilterParams& p, const std::string& k, std::string_view v) { \
          p.MEMBER = parse_double(k, v);                                \
        },                                                              \
        [](const FilterParams& p) -> std::optional<std::string> {       \
          if (!p.MEMBER) return std::nullopt;                           \
          return format_double(*p.MEMBER);                              \
        }                                                               \
  }
#define FOGRIG_SIZE(KEY, MEMBER)                                        \
  Field {                                                               \
    KEY,                                                                \
        [](FilterParams& p, const std::string& k, std::string_view v) { \
          p.MEMBER = parse_size(k, v);                                  \
        },                                                              \
        [](const FilterParams& p) -> std::optional<std::string> {       \
          return std::to_string(p.MEMBER);                              \
        }                                                               \
  }
#define FOGRIG_BOOL(KEY, MEMBER)                                        \
  Field {                                                               \
    KEY,                                                                \
        [](FilterParams& p, const std::string& k, std::string_view v) { \
          p.MEMBER = parse_bool(k, v);                                  \
        },                                                              \
        [](const FilterParams& p) -> std::optional<std::string> {       \
          return p.MEMBER ? "true" : "false";                           \
        }                                                               \
  }
#define FOGRIG_ENUM(KEY, MEMBER, TABLE)                                 \
  Field {                                                               \
    KEY,                                                                \
        [](FilterParams& p, const std::string& k, std::string_view v) { \
          p.MEMBER = parse_enum(k, v, TABLE);                           \
        },                                                              \
        [](const FilterParams& p) -> std::optional<std::string> {       \
          return format_enum(p.MEMBER, TABLE);                          \
        }                                                               \
  }

const std::vector<Field>& fields() {
  static const std::vector<Field> f = {
      FOGRIG_ENUM("model", model, kModels),
      FOGRIG_DOUBLE("fs_hz", fs_hz),
      FOGRIG_SIZE("ar_fit_samples", ar_fit_samples),
      FOGRIG_ENUM("ar_method", ar_method, kArMethods),
      FOGRIG_OPT_DOUBLE("ar_a1", ar_a1),
      FOGRIG_OPT_DOUBLE("ar_a2", ar_a2),
      FOGRIG_OPT_DOUBLE("ar_mean_dps", ar_mean_dps),
      FOGRIG_DOUBLE("process_noise_dps2", q_process_dps2),
      FOGRIG_DOUBLE("measurement_noise_dps2", r_measurement_dps2),
      FOGRIG_DOUBLE("p0_dps2", p0_dps2),
      FOGRIG_SIZE("window", rwe_window_samples),
      Field{"seed",
            [](FilterParams& p, const std::string& k, std::string_view v) {
              p.seed = parse_uint(k, v);
            },
            [](const FilterParams& p) -> std::optional<std::string> {
              return std::to_string(p.seed);
            }},
      FOGRIG_BOOL("deterministic_weights", deterministic_weights),
      FOGRIG_ENUM("weight_sampler", weight_sampler, kSamplers),
      FOGRIG_ENUM("innovation_weight_scale", innovation_weight_scale, kScales),
      FOGRIG_ENUM("innovation_window", innovation_window, kWindows),
      FOGRIG_ENUM("rwe_centring", rwe_centring, kCentrings),
      FOGRIG_DOUBLE("r_min_fraction", r_min_fraction),
      FOGRIG_DOUBLE("dm_k2", dm_q_over_r_transition),
      FOGRIG_ENUM("transition_mode", transition_mode, kTransitions),
      FOGRIG_ENUM("lift", lift, kLifts),
      FOGRIG_ENUM("mode", mode, kModes),
      FOGRIG_ENUM("live_detector", live_detector, kDetectors),
      FOGRIG_SIZE("q", ama.half_window_samples),
      FOGRIG_SIZE("ama_frame", ama.frame_samples),
      FOGRIG_SIZE("ama_iterations", ama.iterations),
      FOGRIG_ENUM("ama_edge_rule", ama.edge_rule, kEdgeRules),
      FOGRIG_DOUBLE("ama_c_floor", ama.c_floor),
      FOGRIG_BOOL("ama_frame_margin", ama.frame_margin),
      FOGRIG_ENUM("ama_live_threshold", ama.live_threshold, kLiveThresholds),
      FOGRIG_ENUM("ama_first_block", ama.first_block, kFirstBlocks),
      FOGRIG_DOUBLE("ama_threshold_override_dps2", ama.threshold_override_dps2),
      FOGRIG_DOUBLE("ama_normaliser_override_dps", ama.normaliser_override_dps),
      FOGRIG_DOUBLE("chi2_alpha", chi2.alpha),
      FOGRIG_SIZE("chi2_window", chi2.window_samples),
      FOGRIG_SIZE("chi2_hold", chi2.hold_samples),
      FOGRIG_DOUBLE("hint_timing_s", cskf.timing_s),
      FOGRIG_DOUBLE("hint_margin_s", cskf.margin_s),
      FOGRIG_DOUBLE("accel_dps2", cskf.accel_dps2),
      FOGRIG_DOUBLE("cskf_ks", cskf.ks_100hz),
      FOGRIG_DOUBLE("cskf_hint_inflation", cskf.hint_inflation),
      FOGRIG_SIZE("cskf_r_adapt", cskf.r_adapt_samples),
      FOGRIG_SIZE("cskf_startup", cskf.startup_samples),
      FOGRIG_SIZE("cskf_hold", cskf.alarm_hold_samples),
      FOGRIG_BOOL("cskf_fallback", cskf.fallback),
      FOGRIG_DOUBLE("cskf_alarm_alpha", cskf.alarm_alpha),
      FOGRIG_SIZE("cskf_alarm_short", cskf.alarm_short_samples),
      FOGRIG_SIZE("cskf_alarm_long", cskf.alarm_long_samples),
  };
  return f;
}

#undef FOGRIG_DOUBLE
#undef FOGRIG_OPT_DOUBLE
#undef FOGRIG_SIZE
#undef FOGRIG_BOOL
#undef FOGRIG_ENUM

void require(bool ok, const char* key, const std::string& message) {
  if (!ok) throw ParamError(key, message);
}

}  // namespace

FilterParams params_from_map(const std::map<std::string, std::string>& kv, FilterParams base) {
  for (const auto& [key, value] : kv) {
    const Field* field = nullptr;
    for (const auto& f : fields())
      if (f.key == key) field = &f;
    if (!field) {
      std::string valid;
      for (const auto& f : fields()) {
        if (!valid.empty()) valid += ", ";
        valid += f.key;
      }
      throw ParamError(key, "unknown parameter (valid: " + valid + ")");
    }
    field->set(base, key, value);
  }
  validate(base);
  return base;
}

std::vector<std::pair<std::string, std::string>> params_to_map(const FilterParams& p) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& f : fields())
    if (auto v = f.get(p)) out.emplace_back(std::string(f.key), *v);
  return out;
}

std::size_t resolved_ama_q(const FilterParams& p) {
  if (p.ama.half_window_samples != 0) return p.ama.half_window_samples;
  if (!(p.fs_hz > 0.0) || !std::isfinite(p.fs_hz)) return 0;
  return static_cast<std::size_t>(std::lround(0.1 * p.fs_hz));
}

void validate(const FilterParams& p) {
  auto finite_pos = [](double x) { return std::isfinite(x) && x > 0.0; };
  require(finite_pos(p.fs_hz), "fs_hz", "must be > 0");
  require(p.ar_fit_samples >= 3, "ar_fit_samples", "must be >= 3");
  require(p.ar_a1.has_value() == p.ar_a2.has_value(), p.ar_a1 ? "ar_a2" : "ar_a1",
          "ar_a1 and ar_a2 must be given together");
  require(finite_pos(p.q_process_dps2), "process_noise_dps2", "must be > 0");
  require(finite_pos(p.r_measurement_dps2), "measurement_noise_dps2", "must be > 0");
  require(finite_pos(p.p0_dps2), "p0_dps2", "must be > 0");
  require(p.rwe_window_samples >= 2 && p.rwe_window_samples <= 100000, "window",
          "must be in [2, 100000]");
  require(finite_pos(p.r_min_fraction), "r_min_fraction", "must be > 0");
  require(finite_pos(p.dm_q_over_r_transition), "dm_k2", "must be > 0");
  const std::size_t q = resolved_ama_q(p);
  require(q >= 2 && q <= 100000, "q",
          "the AMA half-window must be in [2, 100000] samples (0 = round(0.1 s * fs_hz) = " +
              std::to_string(q) + ")");
  require(p.ama.frame_samples >= 2 * q + 2, "ama_frame",
          "must be >= 2q + 2 = " + std::to_string(2 * q + 2));
  require(p.ama.iterations >= 1 && p.ama.iterations <= 20, "ama_iterations", "must be in [1, 20]");
  require(std::isfinite(p.ama.c_floor) && p.ama.c_floor >= 0.0, "ama_c_floor", "must be >= 0");
  require(p.ama.live_threshold != AmaLiveThreshold::median_floor || p.ama.c_floor > 0.0,
          "ama_live_threshold", "median-floor needs ama_c_floor > 0");
  require(p.ama.threshold_override_dps2 >= 0.0, "ama_threshold_override_dps2", "must be >= 0");
  require(p.ama.normaliser_override_dps >= 0.0, "ama_normaliser_override_dps", "must be >= 0");
  require(p.chi2.alpha > 0.0 && p.chi2.alpha < 1.0, "chi2_alpha", "must be in (0, 1)");
  require(p.chi2.window_samples >= 1 && p.chi2.window_samples <= 1000, "chi2_window",
          "must be in [1, 1000]");
  const auto& c = p.cskf;
  require(std::isfinite(c.timing_s) && c.timing_s >= 0.0, "hint_timing_s", "must be >= 0");
  require(std::isfinite(c.margin_s) && c.margin_s >= 0.0, "hint_margin_s", "must be >= 0");
  require(finite_pos(c.accel_dps2), "accel_dps2", "must be > 0");
  require(finite_pos(c.ks_100hz), "cskf_ks", "must be > 0");
  require(std::isfinite(c.hint_inflation) && c.hint_inflation >= 0.0, "cskf_hint_inflation",
          "must be >= 0");
  require(c.r_adapt_samples >= 1, "cskf_r_adapt", "must be >= 1");
  require(c.startup_samples <= 1000000, "cskf_startup", "must be <= 1000000");
  require(c.alarm_hold_samples <= 1000000, "cskf_hold", "must be <= 1000000");
  require(c.alarm_alpha > 0.0 && c.alarm_alpha < 1.0, "cskf_alarm_alpha", "must be in (0, 1)");
  require(c.alarm_short_samples >= 1 && c.alarm_short_samples <= 100000, "cskf_alarm_short",
          "must be in [1, 100000]");
  require(c.alarm_long_samples >= 1 && c.alarm_long_samples <= 100000, "cskf_alarm_long",
          "must be in [1, 100000]");
}

}  // namespace fogrig::filters
