#pragma once
/// Experiment plans: the model a TOML plan (docs/plans.md) is loaded into. Plain data, no TOML
/// types: the loader (plan_loader.hpp) validates a file and fills this; the runner executes
/// `Plan::steps` in order; the store records `Plan::text` verbatim. Units: degrees, deg/s,
/// deg/s^2, seconds (STYLE.md 3.4).
#include <array>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "fogrig/devices/diagnostics.hpp"
#include "fogrig/devices/table_map.hpp"
#include "fogrig/devices/frame_format.hpp"
#include "fogrig/drivers/units.hpp"
#include "fogrig/filters/analysis/earth_rate.hpp"
#include "fogrig/protocols/kvh_frame.hpp"
#include "fogrig/protocols/turntable_map.hpp"

namespace fogrig::rig::plan {

/// A place in a plan (or profile) file. Line and column are 1-based; 0 means unknown.
using SourceRef = devices::SourceRef;

// ---- devices -------------------------------------------------------------------------------

enum class TableTransport : std::uint8_t { tcp, rtu };

/// How to reach the turntable and how to configure its link. Either TCP (host, port) or RTU
/// (device and serial parameters).
struct TableLink {
  TableTransport transport = TableTransport::tcp;
  std::string host = "127.0.0.1";                              ///< TCP
  std::uint16_t port = protocols::turntable::kDefaultTcpPort;  ///< TCP
  std::string device;                                     ///< RTU serial device, e.g. /dev/ttyUSB0
  unsigned baud = protocols::turntable::kDefaultRtuBaud;  ///< RTU
  char parity = 'E';                                      ///< RTU: 'N', 'E' or 'O'
  int data_bits = 8;                                      ///< RTU
  int stop_bits = 1;                                      ///< RTU: 1 or 2
  int unit_id = protocols::turntable::kUnitId;
  protocols::turntable::WordOrder word_order = protocols::turntable::WordOrder::abcd;
  std::chrono::milliseconds response_timeout{500};
  double poll_hz = 50.0;                       ///< telemetry polling rate [Hz]
  std::chrono::milliseconds watchdog{1000};    ///< WATCHDOG_MS written at enable; 0 = off
  double at_rate_tolerance_dps = 0.05;         ///< AT_RATE_TOL written to every axis used [deg/s]
  double in_position_tolerance_deg = 0.001;    ///< IN_POS_TOL [deg]
  std::chrono::milliseconds settle_time{500};  ///< SETTLE_MS: how long AT_RATE must hold
  /// `device`: the table map description as written (a shipped name or a path relative to the
  /// plan or profile that gives it); "" = the shipped fogrig-v1 (docs/devices.md).
  std::string description;
  std::shared_ptr<const devices::TableMap> map;  ///< loaded from `description` (null: fogrig-v1)
  SourceRef description_where;                   ///< where `device` was given
  /// Which RTU settings the plan or its profile gave (docs/devices.md "Choosing a description":
  /// a description's RTU settings apply unless they are given), and where `unit_id` was given
  /// (ignored with a note when a description fixes it).
  bool baud_given = false, parity_given = false, stop_bits_given = false;
  std::optional<SourceRef> unit_id_where;
};

/// The gyro's serial link and the device configuration to expect (or send, with `configure`).
struct GyroLink {
  std::string port = "/dev/ttyUSB0";
  unsigned baud = protocols::kvh::kDefaultBaud;
  protocols::kvh::LinkConfig link;  ///< rotfmt, data rate [Hz], temperature units
  bool configure = true;            ///< send =rotfmt/=dr/=tempunits at connect, each echo-checked
  std::chrono::milliseconds stall_timeout{250};  ///< no frame for this long = a stall
  /// `device`: the frame description (a shipped name, or a path relative to the plan or profile
  /// that names it); "" = the shipped kvh-format-a with the keys above. A description fixes
  /// the frame and the line: rotfmt, temp_units, baud and configure are then ignored with a
  /// note (its settings at their defaults, its baud, configure when it has commands).
  std::string device;
  std::string device_file;  ///< as resolved: a shipped name or an absolute path ("" = none)
  std::shared_ptr<const devices::FrameFormat> format;  ///< loaded; null = kvh-format-a
  SourceRef device_where;
  /// Which of rotfmt, temp_units, baud, configure the plan or profile wrote (for the note).
  std::vector<std::string> link_keys;
};

struct Devices {
  TableLink table;
  GyroLink gyro;
  std::string profile_path;  ///< device profile the values came from ("" = none), as resolved
  std::string profile_text;  ///< its text verbatim (stored with the run)
};

// ---- the unit under test -------------------------------------------------------------------

/// Direction of the gyro's input axis in the lab frame with the table at its start position.
enum class Direction : std::uint8_t { up, down, north, south, east, west };

struct Mounting {
  int input_axis = 1;  ///< table axis (1 inner, 2 middle, 3 outer) the input axis is aligned with
  int polarity = 1;    ///< +1: a positive table rate is a positive gyro rate; -1: reversed
  Direction orientation = Direction::up;
  double latitude_deg = 0.0;  ///< site latitude [deg], north positive
  /// A multi-channel gyro: the channel recorded as the rate ("" = the first, or the only one).
  std::string channel;
  SourceRef channel_where;
  std::size_t channel_index = 0;  ///< resolved against the gyro's description
};

/// Earth's rotation rate [deg/s]: the rig's one constant (filters/analysis/earth_rate.hpp).
inline constexpr double kEarthRateDps = filters::analysis::kEarthRateDps;
/// The mounting as the analyses' Earth-rate geometry (orientation and latitude).
[[nodiscard]] filters::analysis::EarthRateSetup earth_rate_setup(const Mounting& m) noexcept;
/// Earth's rate along the input axis [deg/s] for the mounting at rest (docs/protocols.md §3):
/// up +sin(lat), down -sin(lat), north +cos(lat), south -cos(lat), east/west 0
/// (filters::analysis::earth_rate_along_axis_deg_h(), the one rule).
[[nodiscard]] double earth_rate_along_input_dps(const Mounting& m) noexcept;

// ---- limits and interlocks -----------------------------------------------------------------

/// Limits the plan is checked against (and the runner writes to the table) for one axis.
struct AxisLimits {
  bool configured = false;  ///< [limits.axisN] present; a step on an unconfigured axis is an error
  double max_rate_dps = 0.0;
  double max_accel_dps2 = 0.0;
  /// Cable-wrap range [deg] of an axis without a slip ring; nullopt = continuous rotation.
  std::optional<std::pair<double, double>> cable_wrap_deg;
  double start_position_deg = 0.0;  ///< position assumed at the start of the run
};

/// What an interlock does when it trips. Both stop table motion (ramp to 0 deg/s); `pause`
/// waits for the condition to clear (or the operator) and repeats the step, `abort` ends the run.
enum class Reaction : std::uint8_t { pause, abort };

/// What a gap (gyro frames lost, shorter than Interlocks::gap_max) does to a dwell it falls in:
/// `continue` keeps the dwell's planned device-time length (the missing frames count as time
/// passed; the segment records the gap), `extend` lengthens the dwell by the gap (the dwell holds
/// its planned number of samples), `repeat` repeats the step. The table keeps running in all three.
enum class GapPolicy : std::uint8_t { continue_, extend, repeat };

struct Interlocks {
  Reaction table_fault = Reaction::abort;
  Reaction link_loss = Reaction::abort;   ///< Modbus link to the table lost
  /// No frame for gap_max of device time (or a gap of that length): a stall shorter than that
  /// is a gap (frames lost: on_gap decides) or, with no frame lost, only an event.
  Reaction gyro_stall = Reaction::pause;
  Reaction gyro_unplug = Reaction::pause;
  Reaction temperature = Reaction::pause;
  /// Allowed gyro temperature [degC]; nullopt = no temperature interlock.
  std::optional<std::pair<double, double>> temperature_range_c;
  /// A paused run that has not resumed after this long is aborted.
  Seconds pause_timeout{600.0};
  /// The longest gap (device time) that is not an interruption: longer ones are gyro_stall's.
  std::chrono::milliseconds gap_max{2000};
  GapPolicy on_gap = GapPolicy::continue_;
};

// ---- filters -------------------------------------------------------------------------------

/// One live filter: a registry type and its parameters as text (the filter registry builds a
/// filter from a string map). `label` names its values in the store (filtered_samples.filter).
struct FilterSpec {
  std::string label;                          ///< unique in the plan; defaults to `type`
  std::string type;                           ///< registry name: ckf, rwe-akfg, dmkf, dmakf, dfakf, cskf
  std::map<std::string, std::string> params;  ///< key = value, values as text
  std::map<std::string, SourceRef> param_where;  ///< where each parameter was written
  SourceRef where;
};

/// When the live filters get their first sample. Their AR models are fitted on the first
/// samples they see (docs/algorithms.md §1.3), which must be at a constant rate: `first_dwell`
/// skips the ramp to the first segment.
enum class FilterStart : std::uint8_t {
  run,          ///< the run's first sample
  first_dwell,  ///< the first sample of the first recorded dwell (the default)
};

// ---- steps ---------------------------------------------------------------------------------

enum class StepKind : std::uint8_t { rate, position, sine, rest, dwell, wait };

/// When the dwell (the recorded part of a step) starts.
enum class SettleCriterion : std::uint8_t {
  at_rate,      ///< the table reports AT_RATE on the axis (rate steps)
  in_position,  ///< the table reports IN_POSITION (position steps)
  time,         ///< a fixed time after the command
  none,         ///< at once
};

struct Settle {
  SettleCriterion criterion = SettleCriterion::at_rate;
  Seconds hold{0.0};      ///< after the criterion holds, wait this long before the dwell
  Seconds timeout{60.0};  ///< at_rate / in_position not reached within this: the step fails
};

enum class WaitUntil : std::uint8_t { at_rate, time, temperature };

struct WaitSpec {
  WaitUntil until = WaitUntil::time;
  Seconds duration{0.0};             ///< time
  double temperature_c = 0.0;        ///< temperature: target [degC]
  double tolerance_c = 0.5;          ///< temperature: |T - target| <= tolerance ...
  Seconds hold{0.0};                 ///< ... for this long
  Seconds timeout{600.0};            ///< at_rate, temperature
  bool continue_on_timeout = false;  ///< false: a timeout aborts the run
};

struct SineSpec {
  double amplitude_deg = 0.0;
  double frequency_hz = 0.0;
  double phase_deg = 0.0;
  unsigned cycles = 0;         ///< recorded cycles
  unsigned settle_cycles = 0;  ///< cycles run before the dwell starts
};

/// One step of the expanded plan (generators already unrolled). Which fields apply depends on
/// `kind`; docs/plans.md lists them.
struct Step {
  StepKind kind = StepKind::rest;
  int axis = 0;           ///< 1..3; 0 for rest (every axis) and for time/temperature waits
  DegPerSec rate{};       ///< rate: target; position: slew rate
  DegPerSec2 accel{};     ///< rate, position, rest: ramp acceleration (> 0)
  Deg position{};         ///< position: target (absolute) or move (relative)
  bool relative = false;  ///< position
  SineSpec sine;
  Settle settle;
  Seconds dwell{0.0};  ///< recorded time once settled (rate, position, rest, dwell)
  WaitSpec wait;
  std::string label;  ///< optional user label
  /// Commanded rate of the table axis carrying the gyro's input axis during the dwell (what
  /// the gyro should sense, before polarity and Earth's rate).
  DegPerSec input_axis_rate{};
  SourceRef where;     ///< the plan step (the generator, for generated steps)
  std::string origin;  ///< e.g. "steps[3] ladder rung 2/14, repeat 1/3"
};

[[nodiscard]] const char* to_string(StepKind k) noexcept;
[[nodiscard]] const char* to_string(SettleCriterion c) noexcept;
[[nodiscard]] const char* to_string(WaitUntil u) noexcept;
[[nodiscard]] const char* to_string(Reaction r) noexcept;
[[nodiscard]] const char* to_string(GapPolicy g) noexcept;
[[nodiscard]] const char* to_string(Direction d) noexcept;

/// A validated plan.
struct Plan {
  std::string name;      ///< `name`, or the file stem
  std::string campaign;  ///< `campaign`, or the name
  std::string description;
  std::string path;  ///< the file as given
  std::string text;  ///< the file's text verbatim
  Devices devices;
  Mounting mounting;
  std::array<AxisLimits, protocols::turntable::kAxisCount> limits{};  ///< [0] is axis 1
  Interlocks interlocks;
  std::vector<FilterSpec> filters;
  FilterStart filters_start = FilterStart::first_dwell;
  std::vector<Step> steps;  ///< in execution order

  [[nodiscard]] const AxisLimits& axis_limits(int axis) const { return limits.at(axis - 1); }
};

/// A filter's parameters as a JSON object of strings (run_filters.params_json).
[[nodiscard]] std::string params_json(const FilterSpec& f);

/// The devices as resolved (profile, plan, overrides), the mounting, limits and interlocks, as a
/// JSON object: what the run store keeps in runs.devices_json.
[[nodiscard]] std::string devices_json(const Plan& p);

}  // namespace fogrig::rig::plan
