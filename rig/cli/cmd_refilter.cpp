// `fogrig refilter RUN --filters SPEC...`: the registry's filters run offline over a stored
// run's raw rate, stored as new filtered columns (source "refilter").
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli.hpp"
#include "run_analysis_cli.hpp"
#include "store_options.hpp"

namespace fogrig::cli {
namespace {

namespace ra = rig::analysis;

struct RefilterCmdOptions {
  std::string db;
  std::string run;
  std::vector<std::string> filters;
  std::string start = "first_dwell";
  bool json = false;
};

void run_refilter(const RefilterCmdOptions& o) {
  const auto run = require_run_ref(o.run);
  auto store = open_store(o.db, /*write=*/true);
  ra::RefilterResult res;
  with_analysis_errors([&] {
    std::vector<ra::FilterSpec> specs;
    for (const auto& s : o.filters) specs.push_back(ra::parse_filter_spec(s));
    ra::RefilterOptions ro;
    ro.start = o.start == "run" ? ra::RefilterStart::run : ra::RefilterStart::first_dwell;
    res = ra::refilter(*store, run, specs, ro);
  });
  if (o.json) {
    nlohmann::ordered_json a = nlohmann::ordered_json::array();
    for (const auto& f : res.added) {
      a.push_back({{"label", f.label},
                   {"type", f.type},
                   {"params", nlohmann::ordered_json::parse(f.params_json)},
                   {"rows", f.rows},
                   {"first_sample_index", f.first_sample_index},
                   {"flagged", f.flagged}});
      if (f.hints) {
        a.back()["hints"] = *f.hints;
        a.back()["hint_source"] = f.hint_source;
      }
    }
    std::printf("%s\n", nlohmann::ordered_json{{"run_id", run}, {"added", a}}.dump().c_str());
    return;
  }
  for (const auto& f : res.added) {
    std::printf("run %lld: added filter '%s' (%s %s): %lld values from sample %lld, %lld flagged",
                static_cast<long long>(run), f.label.c_str(), f.type.c_str(), f.params_json.c_str(),
                static_cast<long long>(f.rows), static_cast<long long>(f.first_sample_index),
                static_cast<long long>(f.flagged));
    if (f.hints)
      std::printf(", %lld command hints (from %s)", static_cast<long long>(*f.hints),
                  f.hint_source.c_str());
    std::printf("\n");
  }
}

}  // namespace

void add_refilter_command(CLI::App& app, Context&) {
  auto o = std::make_shared<RefilterCmdOptions>();
  auto* sub = app.add_subcommand(
      "refilter", "Run filters offline over a stored run's raw rate into new filtered columns");
  sub->add_option("RUN", o->run, "Run id (N or run:N, see `fogrig runs`)")->required();
  sub->add_option("--filters", o->filters,
                  "Filter specs TYPE[:KEY=VALUE,...], e.g. ckf or "
                  "dfakf:model=dynamic,ar_fit_samples=1000; label=NAME names the column "
                  "(default: TYPE; must be new in the run)")
      ->required();
  add_db_option(*sub, o->db);
  sub->add_option("--start", o->start,
                  "First sample the filters see: first_dwell (default, as plans do) or run")
      ->check(CLI::IsMember({"first_dwell", "run"}));
  sub->add_flag("--json", o->json, "Print what was added as JSON");
  sub->footer(
      "Parameters are the filter registry's (as in plans' [[filters]] params); fs_hz is the\n"
      "run's gyro rate. cskf gets the run's command hints (the runner's hint events, else the\n"
      "segments' commands). Every spec is checked before anything is written.\n"
      "Exit status: 0 ok, 1 run without samples, 2 missing database, unknown run, unknown\n"
      "filter type or parameter, a label the run already has.");
  sub->callback([o] { run_refilter(*o); });
}

}  // namespace fogrig::cli
