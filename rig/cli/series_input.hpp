#pragma once
/// Loading a rate record for the analysis commands (`fogrig allan`, `fogrig calibrate`): one
/// entry point, load_series(), that turns an INPUT argument into sample arrays. Today INPUT is
/// a CSV file or a NumPy .npy file; a run id of the SQLite store (issue 7) is meant to be one
/// more branch of load_series().
///
/// Errors throw cli::Failure(kExitUsage, "<file>:<line>: ...") naming the file, the line (CSV)
/// or header field (NPY) and what is wrong.
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace fogrig::cli {

/// Which columns a command needs.
struct SeriesRequest {
  bool need_time = false;       ///< column `t` [s] required
  bool need_commanded = false;  ///< column `commanded` [deg/s] required
};

/// A loaded record. `rate` always; `t`, `commanded` and `temperature_c` when present in the CSV
/// (or requested).
/// Move-only: `rate` views either `storage` or a read-only memory map of a .npy file.
struct Series {
  std::string source;                   ///< the INPUT as given (for messages)
  std::span<const double> rate;         ///< column `rate` (or the .npy array), in the file's unit
  std::vector<double> t;                ///< column `t` [s], if any
  std::vector<double> commanded;        ///< column `commanded` [deg/s], if any
  std::vector<double> temperature_c;    ///< column `temperature_c` [degC], if any
  std::optional<double> fs_hz;          ///< derived from `t` (evenly sampled), if there is one
  std::vector<double> storage;          ///< owns `rate` unless mapped
  std::shared_ptr<const void> mapping;  ///< owns `rate` when the file is memory-mapped

  Series() = default;
  Series(Series&&) noexcept = default;  // a moved vector keeps its buffer: `rate` stays valid
  Series& operator=(Series&&) noexcept = default;
  Series(const Series&) = delete;
  Series& operator=(const Series&) = delete;
};

/// Loads INPUT: a `.npy` file (1-D little-endian float64 or float32, C order; NPY versions
/// 1-3) or a CSV file (header row with column names; `rate` required, other columns ignored
/// unless requested; blank lines and lines starting with '#' skipped). When a `t` column is
/// present its samples must increase, and fs is derived from it if they are evenly spaced
/// (every interval within 1 % of the mean); otherwise fs_hz stays empty.
[[nodiscard]] Series load_series(const std::string& input, const SeriesRequest& request = {});

}  // namespace fogrig::cli
