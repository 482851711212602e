#pragma once
/// Configuration of the mock bench (`fogrig-mock --config FILE.toml`): the table's axes and
/// physics, the FOG's link settings and IEEE Std 952 error model, Modbus settings, and the faults
/// present at start. Every field has a default, so an empty file (or no file) is a working bench.
/// The TOML layout and every key are documented in docs/mock.md.
#include <array>
#include <memory>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "fogrig/devices/frame_format.hpp"
#include "fogrig/protocols/kvh_frame.hpp"
#include "fogrig/protocols/turntable_map.hpp"

namespace fogrig::mocks {

/// One axis of the table (1 inner, 2 middle, 3 outer). Units in the names.
struct AxisConfig {
  double factory_rate_max_dps = 1000.0;    ///< FACTORY_RATE_MAX
  double factory_accel_max_dps2 = 1000.0;  ///< FACTORY_ACCEL_MAX
  bool continuous = true;  ///< slip ring: POSITION 0..360 deg plus REVOLUTIONS; else signed angle
  double initial_position_deg = 0.0;
  // Values the user registers hold at start (a client may overwrite them).
  double limit_rate_dps = 0.0;    ///< LIMIT_RATE; 0 = the factory limit applies
  double limit_accel_dps2 = 0.0;  ///< LIMIT_ACCEL; 0 = the factory limit applies
  double limit_pos_low_deg = -170.0;
  double limit_pos_high_deg = 170.0;
  bool position_limits_active = false;  ///< LIMIT_FLAGS bit 0
  double at_rate_tol_dps = 0.01;
  double in_pos_tol_deg = 0.001;
  std::uint16_t settle_ms = 200;
  // Physics.
  double lag_s = 0.02;      ///< first-order lag of the rate loop
  double ripple_ppm = 3.0;  ///< once-per-revolution rate ripple amplitude
  double ripple_phase_deg = 0.0;
  double position_gain_per_s = 10.0;   ///< position loop gain in the position modes
  double home_rate_dps = 20.0;         ///< slew of HOME
  bool homed = true;                   ///< HOMED at start (absolute encoders)
  double current_per_accel_a = 0.002;  ///< MOTOR_CURRENT per deg/s^2
  double friction_current_a = 0.2;     ///< MOTOR_CURRENT while turning at constant rate
  double ambient_c = 25.0;             ///< TEMPERATURE register
};

/// One segment of the built-in PROFILE: ramp to the rate (at DEMAND_ACCEL), hold until the
/// segment's duration (ramp included) has passed.
struct ProfileSegment {
  double rate_dps = 0.0;
  double duration_s = 0.0;
};

struct TableConfig {
  /// Inner, middle, outer: the outer axes carry more mass, so they are slower.
  std::array<AxisConfig, 3> axes{
      AxisConfig{}, AxisConfig{.factory_rate_max_dps = 500.0, .factory_accel_max_dps2 = 500.0},
      AxisConfig{.factory_rate_max_dps = 300.0, .factory_accel_max_dps2 = 300.0}};
  double update_hz = 1000.0;  ///< controller update rate in simulated time (SAMPLE_COUNTER)
  protocols::turntable::WordOrder word_order = protocols::turntable::WordOrder::abcd;
  bool remote_at_start = false;  ///< remote granted without SYS_CONTROL bit 0 (still needs it kept)
  double overspeed_margin = 1.05;  ///< OVERSPEED trips above margin x FACTORY_RATE_MAX
  std::vector<ProfileSegment> profile{{10.0, 5.0}, {-10.0, 5.0}};
};

/// The gyro error model, IEEE Std 952-1997 form, in datasheet units.
struct FogErrorParams {
  double scale_factor_ppm = 0.0;               ///< scale factor error (SF = 1 + 1e-6 * this)
  double scale_factor_nonlinearity_ppm = 0.0;  ///< extra SF error at full scale, linear in |rate|
  double scale_factor_asymmetry_ppm = 0.0;     ///< SF(+) - SF(-), split +/- half
  double full_scale_dps = 500.0;
  double bias_deg_per_h = 0.0;
  double bias_tc_deg_per_h_per_c = 0.0;     ///< bias temperature coefficient
  double temp_ref_c = 25.0;                 ///< temperature at which the bias is bias_deg_per_h
  double arw_deg_per_sqrt_h = 0.0;          ///< N, angle random walk
  double bias_instability_deg_per_h = 0.0;  ///< B, flicker floor: ADEV minimum 0.664 B
  double rrw_deg_per_h_per_sqrt_h = 0.0;    ///< K, rate random walk
  double rate_ramp_deg_per_h2 = 0.0;        ///< R, rate ramp
  double quantization_urad = 0.0;           ///< Q, angle quantization coefficient (step sqrt(12) Q)
  double flicker_tau_min_s = 0.01;  ///< band of the Gauss-Markov sum that approximates flicker
  double flicker_tau_max_s = 1e5;
  double flicker_per_decade = 2.0;
  double gm_sigma_deg_per_h = 0.0;  ///< an extra first-order Gauss-Markov drift (paper presets)
  double gm_tau_s = 100.0;
  double ambient_c = 25.0;  ///< temperature model: ambient + rise * (1 - exp(-t / tau))
  double warmup_rise_c = 0.0;
  double warmup_tau_s = 900.0;
};

/// Names of the presets: "ideal", "paper-100hz", "paper-200hz", "tactical", "navigation".
[[nodiscard]] const std::vector<std::string>& fog_preset_names();

struct FogConfig {
  /// The frame format served (--gyro-device); null: the shipped kvh-format-a. rotfmt and
  /// temp_units set the description's settings of those names when it has them.
  std::shared_ptr<const devices::FrameFormat> format;
  std::string preset = "tactical";
  FogErrorParams model{};
  double data_rate_hz = 1000.0;
  unsigned baud = protocols::kvh::kDefaultBaud;
  protocols::kvh::RotFmt rotfmt = protocols::kvh::RotFmt::delta;
  protocols::kvh::TempUnits temp_units = protocols::kvh::TempUnits::C_100;
  std::array<double, 3> input_axis{0.0, 0.0, 1.0};  ///< in the inner-axis frame
  double latitude_deg = 45.0;
  bool earth_rate = true;
  /// Output the pty cannot take yet is kept for this long (of stream, in real time at --speed)
  /// before frames are lost as overrun, as a UART driver's buffer would (64 KiB .. 256 MiB).
  double output_buffer_s = 2.0;
};

/// Applies a preset's model parameters and data rate to `fog` (other fields untouched).
/// Throws std::invalid_argument for an unknown name.
void apply_fog_preset(FogConfig& fog, std::string_view name);

struct ModbusConfig {
  unsigned max_connections = 8;  ///< TCP clients served at once; more are refused
  /// A TCP connection with no request for this long is closed (0 = never), so that idle clients
  /// cannot hold every one of the max_connections slots.
  double idle_timeout_s = 60.0;
  unsigned rtu_baud = protocols::turntable::kDefaultRtuBaud;  ///< pty settings only (no pacing)
  char rtu_parity = 'E';
  unsigned rtu_stop_bits = 1;
};

/// Faults present from the start (the same names as the run-time control commands).
struct FaultConfig {
  std::vector<int> drive;      ///< axes with a drive fault
  std::vector<int> overspeed;  ///< axes with an overspeed fault
  bool estop = false;          ///< hardware e-stop circuit open
  bool guard = false;          ///< guard interlock open
  bool local = false;          ///< table switched to local: remote refused
  unsigned reply_delay_ms = 0;
  std::uint64_t drop_replies = 0;     ///< the first N replies are not sent
  std::uint64_t drop_every = 0;       ///< every Nth reply is not sent
  unsigned exception = 0;             ///< answer with this exception code (0 = off)
  std::uint64_t exception_count = 0;  ///< ... for this many requests (0 = all)
  double fog_ber = 0.0;
  double fog_drop_byte_rate = 0.0;
  double fog_invalid_rate = 0.0;
  double fog_seq_jump_rate = 0.0;
  bool fog_bit_fail = false;
};

struct MockConfig {
  std::uint64_t seed = 1;
  double speed = 1.0;
  TableConfig table{};
  FogConfig fog{};
  ModbusConfig modbus{};
  FaultConfig faults{};
  MockConfig();  ///< applies the default FOG preset
};

/// A configuration file error; what() is "FILE:LINE:COL: KEY: message".
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Loads and validates a TOML file over the defaults. Throws ConfigError (unknown keys, wrong
/// types and out-of-range values included) naming the file, line, column and key.
[[nodiscard]] MockConfig load_config(const std::string& path);
/// Same, from text (`source_name` is used in messages).
[[nodiscard]] MockConfig parse_config(std::string_view toml_text, const std::string& source_name);
/// Checks cross-field constraints (e.g. data rate against baud); throws ConfigError.
void validate(const MockConfig& cfg, const std::string& source_name);

}  // namespace fogrig::mocks
