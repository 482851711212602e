// `fogrig report RUN [--db PATH] [--out report.html]`: the run's report as one self-contained
// HTML file (the monitor's page with the data inlined), for the calibration record.
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include "cli.hpp"
#include "fogrig/rig/monitor.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

struct ReportOptions {
  std::string db;
  rig::store::RunId run = 0;
  std::string out;
};

void run_report(const ReportOptions& o) {
  {
    auto s = open_store(o.db);  // user-facing errors for a missing db or an unknown run
    require_run(*s, o.run);
  }
  const std::string out = o.out.empty() ? "report-run-" + std::to_string(o.run) + ".html" : o.out;
  const std::string html = rig::report_html(o.db, o.run);
  const std::string tmp = out + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw Failure(kExitUsage, "cannot write " + tmp);
    f << html;
    if (!f.flush()) throw Failure(kExitFailure, "writing " + tmp + " failed");
  }
  if (std::rename(tmp.c_str(), out.c_str()) != 0)
    throw Failure(kExitFailure, "cannot rename " + tmp + " to " + out);
  std::printf("%s\n", out.c_str());
}

}  // namespace

void add_report_command(CLI::App& app, Context&) {
  auto o = std::make_shared<ReportOptions>();
  auto* sub = app.add_subcommand(
      "report", "Write a run's report (plots, Allan, segments, calibration) as one HTML file");
  add_run_option(*sub, "RUN", o->run, "Run id: N or run:N (see `fogrig runs`)")->required();
  add_db_option(*sub, o->db);
  sub->add_option("--out", o->out, "Output file (default report-run-RUN.html)");
  sub->footer(
      "The file is self-contained (scripts, styles and data inlined): it opens in a browser\n"
      "without fogrig or a network. Prints the file written. Exit status: 0, 2 for a missing\n"
      "database, an unknown run or an unwritable file, 1 otherwise.");
  sub->callback([o] { run_report(*o); });
}

}  // namespace fogrig::cli
