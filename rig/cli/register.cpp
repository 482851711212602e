#include "cli.hpp"

namespace fogrig::cli {

void register_commands(CLI::App& app, Context& ctx) {
  add_ports_command(app, ctx);
  add_decode_command(app, ctx);
  add_selfcheck_command(app, ctx);
  add_filter_command(app, ctx);
  add_allan_command(app, ctx);
  add_calibrate_command(app, ctx);
  add_replicate_command(app, ctx);
  add_table_command(app, ctx);
  add_gyro_command(app, ctx);
  add_plan_command(app, ctx);
  add_runs_command(app, ctx);
  add_show_command(app, ctx);
  add_export_command(app, ctx);
  add_recover_command(app, ctx);
  add_migrate_command(app, ctx);
  add_segments_command(app, ctx);
  add_refilter_command(app, ctx);
  add_run_command(app, ctx);
  add_serve_command(app, ctx);
  add_report_command(app, ctx);
  add_devices_command(app, ctx);
}

}  // namespace fogrig::cli
