// The recorder's writer thread's transaction: one batch of rows (recorder_batch.hpp) and the
// kept counts of schema 3 (docs/schema.md, "Kept counts"), committed together.
#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Statement.h>
#include <SQLiteCpp/Transaction.h>

#include <algorithm>
#include <span>

#include "bulk_insert.hpp"
#include "fogrig/protocols/turntable_map.hpp"
#include "fogrig/rig/run_recorder.hpp"
#include "recorder_batch.hpp"
#include "store_sql.hpp"

namespace fogrig::rig::store {

using detail::FilteredRow;
using detail::SegmentOp;

void RunRecorder::write_batch(Batch& b, Statements& prepared) {
  namespace tt = protocols::turntable;
  std::lock_guard lk(store_.mutex_);
  SQLite::Database& db = *store_.db_;
  SQLite::Transaction tx(db);
  if (!b.samples.empty()) {
    if (!prepared.samples)
      prepared.samples = std::make_unique<detail::BulkInsert>(db, detail::kSamplesInsert,
                                                              detail::kSamplesColumns, run_);
    detail::BulkInsert& ins = *prepared.samples;
    ins.insert(
        std::span<const Sample>(b.samples),
        [](detail::RowBinder& st, int i, const Sample& s) { detail::bind_sample(st, i, s); });
    // The kept counts (schema 3) of these rows, in their transaction: `fogrig show` reads them
    // instead of counting (docs/schema.md, "Kept counts"); min/max as the rows' would give.
    std::int64_t t0 = b.samples.front().t_ns, t1 = t0;
    std::int64_t d0 = b.samples.front().device_t_ns, d1 = d0;
    std::int64_t invalid = 0, suspect = 0;
    for (const Sample& s : b.samples) {
      t0 = std::min(t0, s.t_ns);
      t1 = std::max(t1, s.t_ns);
      d0 = std::min(d0, s.device_t_ns);
      d1 = std::max(d1, s.device_t_ns);
      invalid += (s.status & kStatusValidBit) == 0 ? 1 : 0;
      suspect += s.suspect ? 1 : 0;
    }
    SQLite::Statement up(db,
                         "UPDATE runs SET sample_count = sample_count + ?1, "
                         "first_t_ns = min(coalesce(first_t_ns, ?2), ?2), "
                         "last_t_ns = max(coalesce(last_t_ns, ?3), ?3), "
                         "first_device_t_ns = min(coalesce(first_device_t_ns, ?4), ?4), "
                         "last_device_t_ns = max(coalesce(last_device_t_ns, ?5), ?5), "
                         "invalid_count = invalid_count + ?6, suspect_count = suspect_count + ?7 "
                         "WHERE run_id = ?8");
    up.bind(1, static_cast<std::int64_t>(b.samples.size()));
    up.bind(2, t0);
    up.bind(3, t1);
    up.bind(4, d0);
    up.bind(5, d1);
    up.bind(6, invalid);
    up.bind(7, suspect);
    up.bind(8, static_cast<std::int64_t>(run_));
    up.exec();
  }
  if (!b.filtered.empty()) {
    // Rows arrive interleaved (f0 f1 f2 f0 f1 f2 ...); the table is keyed (run, filter, sample).
    // Inserting them grouped by filter, in key order, turns every filter's rows into a run of
    // appends at one place in the b-tree instead of a seek per row.
    if (filter_labels_.size() > 1) {
      std::vector<FilteredRow>& grouped = b.scratch;
      grouped.resize(b.filtered.size());
      std::vector<std::size_t> start(filter_labels_.size() + 1, 0);
      for (const auto& r : b.filtered) ++start[filter_rank_[r.filter] + 1];
      for (std::size_t k = 1; k < start.size(); ++k) start[k] += start[k - 1];
      for (const auto& r : b.filtered) grouped[start[filter_rank_[r.filter]]++] = r;
      b.filtered.swap(grouped);
    }
    if (!prepared.filtered)
      prepared.filtered = std::make_unique<detail::BulkInsert>(db, detail::kFilteredInsert,
                                                               detail::kFilteredColumns, run_);
    detail::BulkInsert& ins = *prepared.filtered;
    ins.insert(std::span<const FilteredRow>(b.filtered),
               [this](detail::RowBinder& st, int i, const FilteredRow& r) {
                 detail::bind_filtered(st, i, filter_labels_[r.filter], r.v);
               });
    std::vector<std::int64_t> per_filter(filter_labels_.size(), 0);
    for (const auto& r : b.filtered) ++per_filter[r.filter];
    SQLite::Statement up(db,
                         "UPDATE run_filters SET value_count = value_count + ? "
                         "WHERE run_id = ? AND filter = ?");
    for (std::size_t k = 0; k < per_filter.size(); ++k) {
      if (per_filter[k] == 0) continue;
      up.bind(1, per_filter[k]);
      up.bind(2, static_cast<std::int64_t>(run_));
      up.bind(3, filter_labels_[k]);
      up.exec();
      up.reset();
    }
  }
  if (!b.telemetry.empty()) {
    SQLite::Statement q(
        db,
        "INSERT INTO table_telemetry (run_id, t_ns, sample_index, axis, mode, status, "
        "rate_dps, position_deg, accel_dps2, following_error_deg, fault, reject, "
        "temperature_c, controller_counter, controller_time_us) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    for (const auto& t : b.telemetry) {
      q.bind(1, static_cast<std::int64_t>(run_));
      q.bind(2, static_cast<std::int64_t>(t.t_ns));
      detail::bind_opt(q, 3, t.sample_index);
      q.bind(4, static_cast<std::int64_t>(t.axis));
      q.bind(5, std::string(tt::to_string(static_cast<tt::Mode>(t.mode))));
      q.bind(6, static_cast<std::int64_t>(t.status));
      detail::bind_real(q, 7, t.rate_dps);
      detail::bind_real(q, 8, t.position_deg);
      detail::bind_real(q, 9, t.accel_dps2);
      detail::bind_real(q, 10, t.following_error_deg);
      q.bind(11, std::string(tt::to_string(static_cast<tt::FaultCode>(t.fault_code))));
      q.bind(12, std::string(tt::to_string(static_cast<tt::RejectCode>(t.reject_code))));
      detail::bind_real(q, 13, t.temperature_c);
      q.bind(14, static_cast<std::int64_t>(t.controller_counter));
      q.bind(15, static_cast<std::int64_t>(t.controller_time_us));
      q.exec();
      q.reset();
    }
    SQLite::Statement up(db,
                         "UPDATE runs SET telemetry_count = telemetry_count + ? "
                         "WHERE run_id = ?");
    up.bind(1, static_cast<std::int64_t>(b.telemetry.size()));
    up.bind(2, static_cast<std::int64_t>(run_));
    up.exec();
  }
  if (!b.events.empty() || b.lock_note) {
    SQLite::Statement q(
        db,
        "INSERT INTO events (run_id, t_ns, sample_index, kind, severity, message, details_json) "
        "VALUES (?, ?, ?, ?, ?, ?, ?)");
    std::vector<const Event*> all;
    for (const auto& e : b.events) all.push_back(&e);
    if (b.lock_note) all.push_back(&*b.lock_note);
    for (const Event* ep : all) {
      const Event& e = *ep;
      q.bind(1, static_cast<std::int64_t>(run_));
      q.bind(2, static_cast<std::int64_t>(e.t_ns));
      detail::bind_opt(q, 3, e.sample_index);
      q.bind(4, e.kind);
      q.bind(5, std::string(to_string(e.severity)));
      q.bind(6, e.message);
      detail::bind_text_or_null(q, 7, e.details_json);
      q.exec();
      q.reset();
    }
  }
  if (!b.segment_ops.empty()) {
    SQLite::Statement begin(
        db,
        "INSERT INTO segments (run_id, segment_index, step_index, kind, axis, "
        "commanded_rate_dps, commanded_position_deg, input_axis_rate_dps, label, "
        "description, settle_start_index, settle_start_t_ns) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    SQLite::Statement dwell_start(db,
                                  "UPDATE segments SET dwell_start_index = ?, dwell_start_t_ns = ? "
                                  "WHERE run_id = ? AND segment_index = ?");
    SQLite::Statement dwell_end(db,
                                "UPDATE segments SET dwell_end_index = ?, dwell_end_t_ns = ? "
                                "WHERE run_id = ? AND segment_index = ?");
    SQLite::Statement end(db,
                          "UPDATE segments SET status = ? WHERE run_id = ? AND segment_index = ?");
    for (const auto& op : b.segment_ops) {
      switch (op.kind) {
        case SegmentOp::Kind::begin: {
          const auto& s = op.start;
          begin.bind(1, static_cast<std::int64_t>(run_));
          begin.bind(2, static_cast<std::int64_t>(op.segment));
          begin.bind(3, static_cast<std::int64_t>(s.step_index));
          begin.bind(4, s.kind);
          detail::bind_opt(begin, 5, s.axis);
          detail::bind_opt(begin, 6, s.commanded_rate_dps);
          detail::bind_opt(begin, 7, s.commanded_position_deg);
          detail::bind_opt(begin, 8, s.input_axis_rate_dps);
          detail::bind_text_or_null(begin, 9, s.label);
          detail::bind_text_or_null(begin, 10, s.description);
          begin.bind(11, static_cast<std::int64_t>(s.settle_start_index));
          begin.bind(12, static_cast<std::int64_t>(s.settle_start_t_ns));
          begin.exec();
          begin.reset();
          break;
        }
        case SegmentOp::Kind::dwell_start:
        case SegmentOp::Kind::dwell_end: {
          auto& q = op.kind == SegmentOp::Kind::dwell_start ? dwell_start : dwell_end;
          q.bind(1, static_cast<std::int64_t>(op.sample_index));
          q.bind(2, static_cast<std::int64_t>(op.t_ns));
          q.bind(3, static_cast<std::int64_t>(run_));
          q.bind(4, static_cast<std::int64_t>(op.segment));
          q.exec();
          q.reset();
          break;
        }
        case SegmentOp::Kind::end:
          end.bind(1, std::string(to_string(op.status)));
          end.bind(2, static_cast<std::int64_t>(run_));
          end.bind(3, static_cast<std::int64_t>(op.segment));
          end.exec();
          end.reset();
          break;
      }
    }
  }
  if (!b.gaps.empty()) {
    // After the segment ops: a gap's segment may have begun in this batch.
    SQLite::Statement q(
        db,
        "INSERT INTO gaps (run_id, gap_index, segment_index, sample_index, frames_missed, "
        "device_start_t_ns, device_end_t_ns, t_ns, phase, action) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    SQLite::Statement seg(db,
                          "UPDATE segments SET dwell_gaps = dwell_gaps + 1, "
                          "dwell_gap_frames = dwell_gap_frames + ? "
                          "WHERE run_id = ? AND segment_index = ?");
    for (const auto& g : b.gaps) {
      q.bind(1, static_cast<std::int64_t>(run_));
      q.bind(2, static_cast<std::int64_t>(g.gap_index));
      detail::bind_opt(q, 3, g.segment_index);
      q.bind(4, static_cast<std::int64_t>(g.sample_index));
      q.bind(5, static_cast<std::int64_t>(g.frames_missed));
      q.bind(6, static_cast<std::int64_t>(g.device_start_t_ns));
      q.bind(7, static_cast<std::int64_t>(g.device_end_t_ns));
      q.bind(8, static_cast<std::int64_t>(g.t_ns));
      q.bind(9, g.phase);
      q.bind(10, g.action);
      q.exec();
      q.reset();
      if (g.phase == "dwell" && g.segment_index) {
        seg.bind(1, static_cast<std::int64_t>(g.frames_missed));
        seg.bind(2, static_cast<std::int64_t>(run_));
        seg.bind(3, static_cast<std::int64_t>(*g.segment_index));
        seg.exec();
        seg.reset();
      }
    }
  }
  if (b.finish) {
    detail::finish_run_in(db, run_, b.finish->first, b.finish->second);
    SQLite::Statement up(
        db, "UPDATE runs SET samples_not_stored = ?, rows_not_stored = ? WHERE run_id = ?");
    up.bind(1, static_cast<std::int64_t>(b.samples_not_stored));
    up.bind(2, static_cast<std::int64_t>(b.rows_not_stored));
    up.bind(3, static_cast<std::int64_t>(run_));
    up.exec();
  }
  tx.commit();
}

}  // namespace fogrig::rig::store
