// The density channel in SUMO (density_channel.h).
#include "src/closed_loop/density_channel.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "src/closed_loop/microsim_loop.h"
#include "src/control/fusion.h"
#include "src/microsim/microsim.h"

namespace vsl::closed_loop {
namespace {

struct Pairs {
  std::vector<double> est, ref;
  void Add(double e, double r) {
    est.push_back(e);
    ref.push_back(r);
  }
  EstimatorError Error() const {
    EstimatorError o;
    const std::size_t n = est.size();
    o.cells = static_cast<int>(n);
    if (n == 0) return o;
    double se = 0.0, sr = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      se += est[i];
      sr += ref[i];
      o.bias += est[i] - ref[i];
      o.mae += std::abs(est[i] - ref[i]);
    }
    const double me = se / n, mr = sr / n;
    double cov = 0.0, ve = 0.0, vr = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      cov += (est[i] - me) * (ref[i] - mr);
      ve += (est[i] - me) * (est[i] - me);
      vr += (ref[i] - mr) * (ref[i] - mr);
    }
    o.mean_edie = mr;
    o.bias /= n;
    o.mae /= n;
    o.correlation = ve > 0.0 && vr > 0.0 ? cov / std::sqrt(ve * vr) : 0.0;
    return o;
  }
};

}  // namespace

DensityChannelReport MeasureDensityChannel(const LoopSetup& s, int64_t seed,
                                           const std::string& work_dir,
                                           double free_speed_fraction) {
  control::ControlOptions opts = s.plan;
  opts.density_channel = true;
  opts.lanes_per_profile = static_cast<double>(s.sim.lanes);
  opts.vehicle_length_m = s.sim.human.length_m;
  control::ControlOptions count_opts = opts;
  count_opts.count_penetration = s.sim.demand.av_share;
  microsim::Microsim sim(s.sim, seed, work_dir);
  const double interval = s.sim.observation.interval_s;
  // One update per interval: the gap densities of its fusion window, per fusion cell.
  std::vector<double> update_t;
  std::vector<std::vector<double>> cell_density, count_density;
  std::vector<std::vector<double>> seg_x, seg_v;
  double next = interval;
  std::vector<control::Ping> pings;
  control::VehicleKeyRegistry av_keys;
  std::vector<control::FusedLane> lanes;
  while (!sim.done()) {
    sim.Step();
    if (sim.time_s() < next - 1e-9) continue;
    const double now = next;
    next += interval;
    std::vector<double> x, v;
    sim.SegmentSpeeds(now, &x, &v);
    pings.clear();
    AppendPings(sim.Pings(now - opts.fusion_window_s, now), opts.lane_nums[0], &av_keys, &pings);
    control::FuseLanes(opts, design::SpeedProfile(x, v), pings, now, &lanes);
    update_t.push_back(now);
    cell_density.push_back(lanes[0].cell_density);
    for (control::Ping& p : pings) p.gap_m = std::numeric_limits<double>::quiet_NaN();
    control::FuseLanes(count_opts, design::SpeedProfile(x, v), pings, now, &lanes);
    count_density.push_back(lanes[0].cell_density);
    seg_x.push_back(std::move(x));
    seg_v.push_back(std::move(v));
  }
  const microsim::EdieGrid& g = sim.edie();
  const std::vector<double> k = g.Density(), speed = g.Speed(), xc = g.XCentres(),
                            tc = g.TCentres();
  const double dt = s.sim.output.edie_dt_s, dx = s.sim.output.edie_dx_m;
  Pairs gf, ff, ga, fa, cf, ca;
  // The mean of the finite fusion-cell densities of row d inside [lo, hi]; n: how many.
  auto cell_mean = [&](const std::vector<double>& d, double lo, double hi, int* n) {
    double sum = 0.0;
    *n = 0;
    for (std::size_t c = control::FusionCellOf(opts, lo + 1e-6);
         c < d.size() && opts.start_m + opts.fusion_cell_m * c < hi - 1e-6; ++c)
      if (std::isfinite(d[c])) {
        sum += d[c];
        ++*n;
      }
    return *n > 0 ? sum / *n : 0.0;
  };
  DensityChannelReport r;
  r.updates = static_cast<int>(update_t.size());
  for (std::size_t u = 0; u < update_t.size(); ++u) {
    // The Edie row whose interval ends at this update.
    const double t_mid = update_t[u] - 0.5 * dt;
    std::size_t it = 0;
    while (it + 1 < tc.size() && std::abs(tc[it] - t_mid) > 0.5 * dt) ++it;
    if (std::abs(tc[it] - t_mid) > 1e-6 + 0.25 * dt) continue;
    const design::SpeedProfile seg(seg_x[u], seg_v[u]);
    for (std::size_t ix = 0; ix < xc.size(); ++ix) {
      const double lo = xc[ix] - 0.5 * dx, hi = xc[ix] + 0.5 * dx;
      if (lo < opts.start_m || hi > opts.end_m) continue;
      int n = 0, nc = 0;
      const double gaps = cell_mean(cell_density[u], lo, hi, &n);
      const double counts = cell_mean(count_density[u], lo, hi, &nc);
      const double ke = k[it * xc.size() + ix];
      const double ve = speed[it * xc.size() + ix];
      if (n == 0 || !std::isfinite(ve)) continue;
      const double fd = opts.design.fd.Density(seg(xc[ix]));
      const bool free = ve >= free_speed_fraction * s.sim.speed_limit_mps;
      ga.Add(gaps, ke);
      fa.Add(fd, ke);
      if (nc > 0) ca.Add(counts, ke);
      if (free) {
        gf.Add(gaps, ke);
        ff.Add(fd, ke);
        if (nc > 0) cf.Add(counts, ke);
      }
    }
  }
  r.gaps_free = gf.Error();
  r.fd_free = ff.Error();
  r.gaps_all = ga.Error();
  r.fd_all = fa.Error();
  r.counts_free = cf.Error();
  r.counts_all = ca.Error();
  return r;
}

std::string FormatDensityChannelReport(const DensityChannelReport& r) {
  std::string out;
  char buf[256];
  auto line = [&](const char* name, const char* cells, const EstimatorError& e) {
    std::snprintf(buf, sizeof(buf),
                  "estimator=%s cells=%s n=%d mean_edie_veh_per_m=%.5f bias_veh_per_m=%+.5f "
                  "mae_veh_per_m=%.5f r=%.3f\n",
                  name, cells, e.cells, e.mean_edie, e.bias, e.mae, e.correlation);
    out += buf;
  };
  line("gaps", "free", r.gaps_free);
  line("fd", "free", r.fd_free);
  line("gaps", "all", r.gaps_all);
  line("fd", "all", r.fd_all);
  line("counts", "free", r.counts_free);
  line("counts", "all", r.counts_all);
  return out;
}

}  // namespace vsl::closed_loop
