#include "src/planner/service.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "src/planner/one_shot.h"
#include "src/planner/plan_output.h"
#include "src/planner/tse_io.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

bool Candidate(const fs::directory_entry& e) {
  std::error_code ec;
  if (!e.is_regular_file(ec)) return false;
  const std::string name = e.path().filename().string();
  if (name.empty() || name[0] == '.') return false;
  if (name.find(".tmp") != std::string::npos) return false;
  return name.size() > 4 && name.compare(name.size() - 4, 4, ".csv") == 0;
}

struct Pending {
  fs::file_time_type mtime;
  std::string name;
  fs::path path;
};

}  // namespace

double UnixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

ServiceStats RunPlannerService(control::ControlPipeline& planner, control::BufferPolicy* policy,
                               const ServiceOptions& o, const volatile std::sig_atomic_t* stop,
                               std::FILE* log) {
  ServiceStats st;
  std::set<std::string> done;
  const control::ControlOptions& popts = planner.options();
  std::fprintf(log, "vsl plan: watching %s (poll %.3g s)\n", o.watch_dir.c_str(), o.poll_s);
  std::fflush(log);
  LoadPolicyMemory(policy, o.memory_state);
  auto stopped = [&] { return stop != nullptr && *stop != 0; };
  while (!stopped()) {
    // A directory read that races with renames into DIR may miss an entry and still return
    // a later one (readdir(3) leaves entries added during the scan unspecified); the missed
    // older file would then look stale next time and its plan be lost (found by
    // scripts/soak_planner.py). So DIR is re-read until a read finds nothing new.
    std::vector<Pending> pending;
    std::set<std::string> seen;
    for (int pass = 0; pass < 100; ++pass) {
      std::error_code ec;
      fs::directory_iterator it(o.watch_dir, ec);
      if (ec) throw InputError("--watch " + o.watch_dir + ": " + ec.message());
      bool found = false;
      for (const auto& e : it) {
        if (!Candidate(e)) continue;
        const std::string name = e.path().filename().string();
        if (done.count(name) || seen.count(name)) continue;
        std::error_code ec2;
        const auto mt = e.last_write_time(ec2);
        if (ec2) continue;  // vanished meanwhile
        pending.push_back({mt, name, e.path()});
        seen.insert(name);
        found = true;
      }
      if (!found) break;
    }
    std::sort(pending.begin(), pending.end(), [](const Pending& a, const Pending& b) {
      return a.mtime != b.mtime ? a.mtime < b.mtime : a.name < b.name;
    });
    for (const Pending& p : pending) {
      if (stopped()) break;
      done.insert(p.name);
      const auto t0 = Clock::now();
      try {
        TseReadResult tse = ReadTseCsv(p.path.string(), popts);
        if (tse.ignored_outside > 0)
          std::fprintf(log, "vsl plan: %s: ignored %zu rows outside the corridor [%g, %g]\n",
                       p.name.c_str(), tse.ignored_outside, popts.start_m, popts.end_m);
        std::vector<TseSnapshot>& snaps = tse.snapshots;
        if (planner.last_time_s()) {
          const double last = *planner.last_time_s();
          const auto keep = std::remove_if(
              snaps.begin(), snaps.end(), [&](const TseSnapshot& s) { return !(s.time_s > last); });
          const std::size_t dropped = static_cast<std::size_t>(snaps.end() - keep);
          snaps.erase(keep, snaps.end());
          if (dropped > 0)
            std::fprintf(log,
                         "vsl plan: %s: dropped %zu snapshots not after the last update "
                         "(time_s %.1f)\n",
                         p.name.c_str(), dropped, last);
          if (snaps.empty())
            throw InputError(p.path.string() + ": no snapshot after the last update");
        }
        const double now = o.fixed_now ? *o.fixed_now : UnixNow();
        control::CheckFresh(snaps.back(), now, popts.max_snapshot_age_s);
        std::vector<Ping> pings;
        if (!o.pings_path.empty()) {
          if (!fs::exists(o.pings_path)) {
            std::fprintf(log, "vsl plan: pings %s missing: planning without fusion\n",
                         o.pings_path.c_str());
          } else {
            try {
              pings = ReadPingsCsv(o.pings_path, popts);
            } catch (const InputError& e) {
              std::fprintf(log, "vsl plan: bad pings, planning without fusion: %s\n", e.what());
              pings.clear();
            }
          }
        }
        for (std::size_t i = 0; i + 1 < snaps.size(); ++i) planner.AddHistory(snaps[i]);
        const auto t1 = Clock::now();
        const control::Plan plan = planner.Update(snaps.back(), pings, now, policy);
        const auto t2 = Clock::now();
        WritePlanOutputs(plan, o.out_json, o.out_profile, o.config_toml);
        SavePolicyMemory(policy, o.memory_state);
        const auto t3 = Clock::now();
        if (!plan.policy_note.empty())
          std::fprintf(log, "vsl plan: %s: warning: %s\n", p.name.c_str(),
                       plan.policy_note.c_str());
        if (!plan.zone_note.empty())  // planner.zone_inputs: the running estimate restarted
          std::fprintf(log, "vsl plan: %s: warning: %s\n", p.name.c_str(), plan.zone_note.c_str());
        ++st.plans;
        std::size_t standing = 0, sites = 0;
        std::string mpc;    // mpc controller: each lane's status, e.g. " mpc=solved,solved,..."
        std::string guard;  // the guard (issue 26), only where it is on: " guard_open=1,0,..."
        for (const auto& l : plan.lanes) {
          standing += l.bottleneck.standing_bottleneck_m ? 1 : 0;
          sites += l.sites.size();
          if (l.mpc)
            mpc += std::string(mpc.empty() ? " mpc=" : ",") + control::MpcStatusName(l.mpc->status);
          if (plan.guard)
            guard += std::string(guard.empty() ? " guard_open=" : ",") + (l.guard_open ? "1" : "0");
        }
        mpc += guard;
        std::fprintf(log,
                     "vsl plan: %s: planned tse_time_s=%.1f lanes=%zu standing=%zu sites=%zu "
                     "pings=%zu%s latency_ms=%.3f total_ms=%.3f\n",
                     p.name.c_str(), plan.tse_time_s, plan.lanes.size(), standing, sites,
                     plan.fusion.pings_used, mpc.c_str(), Ms(t1, t2), Ms(t0, t3));
        for (const auto& l : plan.lanes)
          if (l.mpc && !l.mpc->used() && l.mpc_reused_from_lane < 0)
            std::fprintf(log, "vsl plan: %s: lane %d: mpc %s\n", p.name.c_str(), l.lane_num,
                         l.mpc->message.c_str());
      } catch (const InputError& e) {
        ++st.skipped_files;
        std::fprintf(log, "vsl plan: skipped %s (last good plan kept): %s\n", p.name.c_str(),
                     e.what());
      } catch (const std::runtime_error& e) {
        // Output failures (disk full, permissions): keep serving.
        ++st.skipped_files;
        std::fprintf(log, "vsl plan: failed on %s (last good plan kept): %s\n", p.name.c_str(),
                     e.what());
      }
      std::fflush(log);
      if (o.max_plans > 0 && st.plans >= o.max_plans) break;
    }
    if (o.once || (o.max_plans > 0 && st.plans >= o.max_plans)) break;
    const Clock::time_point until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                       std::chrono::duration<double>(o.poll_s));
    // Sleep in steps of at most 20 ms (so a signal stops the loop promptly), and no longer
    // than poll_s asks for.
    for (auto now = Clock::now(); !stopped() && now < until; now = Clock::now())
      std::this_thread::sleep_for(
          std::min<Clock::duration>(until - now, std::chrono::milliseconds(20)));
  }
  std::fprintf(log, "vsl plan: stopped after %ld plans (%ld files skipped)\n", st.plans,
               st.skipped_files);
  std::fflush(log);
  return st;
}

}  // namespace vsl::planner
