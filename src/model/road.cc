// RoadSpec validation, RoadModel construction and RoadData initialisation
// (DESIGN.md sections 3 and 5; keys as in the TOML schema of section 5).
#include "src/model/road.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "src/util/input_error.h"

namespace vsl::model {
namespace {

[[noreturn]] void Fail(const std::string& key, double value, const std::string& what) {
  throw KeyError(key, "value " + FormatValue(value) + " " + what);
}

void RequireFinite(const std::string& key, double v) {
  if (!std::isfinite(v)) Fail(key, v, "must be finite");
}

void RequirePositive(const std::string& key, double v) {
  RequireFinite(key, v);
  if (!(v > 0.0)) Fail(key, v, "must be > 0");
}

std::string ZoneKey(size_t i, const char* key) {
  return "road.zone[" + std::to_string(i) + "]." + key;
}

}  // namespace

void RoadSpec::Validate() const {
  RequirePositive("road.length_m", length_m);
  if (cells < 2) Fail("road.cells", cells, "must be >= 2");
  RequirePositive("road.rho_max_veh_per_m", rho_max_veh_per_m);
  RequirePositive("road.speed_limit_mps", speed_limit_mps);
  RequireFinite("sim.cfl", cfl);
  if (!(cfl > 0.0 && cfl <= 1.0)) Fail("sim.cfl", cfl, "must be in (0, 1]");
  RequireFinite("boundary.inflow_veh_per_s", inflow_veh_per_s);
  if (inflow_veh_per_s < 0.0) Fail("boundary.inflow_veh_per_s", inflow_veh_per_s, "must be >= 0");
  for (size_t i = 0; i < zones.size(); ++i) {
    const ZoneSpec& z = zones[i];
    RequireFinite(ZoneKey(i, "start_m"), z.start_m);
    RequireFinite(ZoneKey(i, "end_m"), z.end_m);
    if (z.start_m < 0.0 || z.start_m > length_m) {
      Fail(ZoneKey(i, "start_m"), z.start_m,
           "must be inside the road [0, " + FormatValue(length_m) + "]");
    }
    if (z.end_m < 0.0 || z.end_m > length_m) {
      Fail(ZoneKey(i, "end_m"), z.end_m,
           "must be inside the road [0, " + FormatValue(length_m) + "]");
    }
    if (!(z.end_m > z.start_m)) {
      Fail(ZoneKey(i, "end_m"), z.end_m, "must be > start_m = " + FormatValue(z.start_m));
    }
    RequirePositive(ZoneKey(i, "speed_limit_mps"), z.speed_limit_mps);
    if (z.dynamic && z.law.tabulated()) {
      const DynamicZoneLaw& l = z.law;
      const std::vector<double>& k = l.table_density_veh_per_m;
      const std::vector<double>& v = l.table_speed_mps;
      if (k.size() < 2) Fail(ZoneKey(i, "table_density_veh_per_m"), k.size(), "points: need >= 2");
      if (v.size() != k.size())
        Fail(ZoneKey(i, "table_speed_mps"), v.size(),
             "points: must be as many as table_density_veh_per_m (" + std::to_string(k.size()) +
                 ")");
      for (size_t p = 0; p < k.size(); ++p) {
        const std::string kk =
            ZoneKey(i, "table_density_veh_per_m") + "[" + std::to_string(p) + "]";
        const std::string vk = ZoneKey(i, "table_speed_mps") + "[" + std::to_string(p) + "]";
        RequireFinite(kk, k[p]);
        if (k[p] < 0.0 || k[p] > rho_max_veh_per_m)
          Fail(kk, k[p],
               "must be in [0, road.rho_max_veh_per_m = " + FormatValue(rho_max_veh_per_m) + "]");
        if (p > 0 && !(k[p] > k[p - 1])) Fail(kk, k[p], "must be > the point before it");
        RequirePositive(vk, v[p]);
        // The CFL bound (MaxSpeedBound) takes the zone's speed limit as the zone's top speed.
        if (v[p] > z.speed_limit_mps)
          Fail(vk, v[p], "must be <= speed_limit_mps = " + FormatValue(z.speed_limit_mps));
      }
    } else if (z.dynamic) {
      const DynamicZoneLaw& l = z.law;
      RequireFinite(ZoneKey(i, "onset_density_veh_per_m"), l.onset_density_veh_per_m);
      RequireFinite(ZoneKey(i, "full_density_veh_per_m"), l.full_density_veh_per_m);
      if (l.onset_density_veh_per_m < 0.0) {
        Fail(ZoneKey(i, "onset_density_veh_per_m"), l.onset_density_veh_per_m, "must be >= 0");
      }
      if (!(l.full_density_veh_per_m > l.onset_density_veh_per_m)) {
        Fail(ZoneKey(i, "full_density_veh_per_m"), l.full_density_veh_per_m,
             "must be > onset_density_veh_per_m = " + FormatValue(l.onset_density_veh_per_m));
      }
      if (l.full_density_veh_per_m > rho_max_veh_per_m) {
        Fail(ZoneKey(i, "full_density_veh_per_m"), l.full_density_veh_per_m,
             "must be <= road.rho_max_veh_per_m = " + FormatValue(rho_max_veh_per_m));
      }
      RequirePositive(ZoneKey(i, "congested_speed_limit_mps"), l.congested_speed_limit_mps);
      if (l.congested_speed_limit_mps > z.speed_limit_mps) {
        Fail(ZoneKey(i, "congested_speed_limit_mps"), l.congested_speed_limit_mps,
             "must be <= speed_limit_mps = " + FormatValue(z.speed_limit_mps));
      }
    }
  }
  for (size_t i = 0; i < probes_m.size(); ++i) {
    const std::string key = "road.probes_m[" + std::to_string(i) + "]";
    RequireFinite(key, probes_m[i]);
    if (probes_m[i] < 0.0 || probes_m[i] > length_m) {
      Fail(key, probes_m[i], "must be inside the road [0, " + FormatValue(length_m) + "]");
    }
  }
}

RoadModel BuildRoadModel(const RoadSpec& spec) {
  spec.Validate();
  RoadModel m;
  m.cells = spec.cells;
  m.length_m = spec.length_m;
  m.dx = spec.length_m / spec.cells;
  m.rho_max = spec.rho_max_veh_per_m;
  m.cfl = spec.cfl;
  m.upstream = spec.upstream;
  m.downstream = spec.downstream;
  m.gamma.assign(spec.cells, spec.speed_limit_mps);
  // A cell belongs to a zone when its centre lies in [start, end); later zones override.
  std::vector<int> owner(spec.cells, -1);
  for (size_t z = 0; z < spec.zones.size(); ++z) {
    const ZoneSpec& zs = spec.zones[z];
    for (int j = 0; j < spec.cells; ++j) {
      const double c = m.CellCentre(j);
      if (c >= zs.start_m && c < zs.end_m) {
        m.gamma[j] = zs.speed_limit_mps;
        owner[j] = static_cast<int>(z);
      }
    }
  }
  // Dynamic zones: maximal runs of cells still owned by a dynamic zone after overrides.
  for (int j = 0; j < spec.cells;) {
    const int z = owner[j];
    if (z < 0 || !spec.zones[z].dynamic) {
      ++j;
      continue;
    }
    int k = j;
    while (k < spec.cells && owner[k] == z) ++k;
    RoadModel::DynamicZone dz;
    dz.first_cell = j;
    dz.last_cell = k;
    dz.speed_limit_mps = spec.zones[z].speed_limit_mps;
    dz.law = spec.zones[z].law;
    m.dynamic_zones.push_back(dz);
    j = k;
  }
  for (double p : spec.probes_m) {
    const int face = static_cast<int>(std::lround(p / m.dx));
    m.probe_faces.push_back(std::clamp(face, 0, m.cells));
  }
  return m;
}

double RoadData::Mass(double dx) const {
  double s = 0.0;
  for (double r : rho) s += r;
  return s * dx;
}

RoadData InitRoadData(const RoadModel& m, const std::vector<double>& initial_rho) {
  if (static_cast<int>(initial_rho.size()) != m.cells) {
    throw InputError("initial: density profile has " + std::to_string(initial_rho.size()) +
                     " cells, road.cells = " + std::to_string(m.cells));
  }
  for (size_t j = 0; j < initial_rho.size(); ++j) {
    const double r = initial_rho[j];
    if (!(r >= 0.0 && r <= m.rho_max)) {
      throw InputError("initial.density_veh_per_m: value " + FormatValue(r) + " at cell " +
                       std::to_string(j) +
                       " must be in [0, road.rho_max_veh_per_m = " + FormatValue(m.rho_max) + "]");
    }
  }
  RoadData d;
  d.rho = initial_rho;
  d.gamma = m.gamma;
  d.cum_probe_veh.assign(m.probe_faces.size(), 0.0);
  return d;
}

}  // namespace vsl::model
