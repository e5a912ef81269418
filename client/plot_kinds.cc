#include "client/plot_kinds.h"

#include <algorithm>
#include <cmath>

#include "client/plot_job.h"

namespace granlab::plot {

const std::vector<KindInfo>& plot_kinds() {
  static const std::vector<KindInfo> k = {
      {"packing", false, "grains coloured by size or coordination, pistons grey, optional force chains"},
      {"loops", false, "sigma_yy against eps_yy, every cycle, colour-graded"},
      {"bulk", false, "K against sigma_yy per cycle with the limit cycle's power-law fit"},
      {"mohr", false, "Mohr circles of the first, a middle and the last cycle with their envelopes"},
      {"angles", false, "contact-angle histogram at chosen states"},
      {"rose", false, "contact-normal rose diagram at chosen states"},
      {"entropy", false, "contact-angle entropy against the state index"},
      {"anisotropy", false, "fabric and force anisotropies a_c, a_n, a_t, a_l, and the stress-force-fabric q/p check"},
      {"sweep-mu-m", true, "mu_M against mu with the Eq. 9 theory (fitted phi_min)"},
      {"sweep-bulk", true, "K_final against mu"},
      {"sweep-coordination", true, "Z against mu"},
      {"sweep-porosity", true, "porosity against mu"},
      {"sweep-mu-m-delta", true, "mu_M against delta"},
      {"sweep-mu-m-angularity", true, "mu_M against mu, one series per angularity"},
      {"sweep-anisotropy", true, "a_c, a_n, a_t and the stress-force-fabric estimate of q/p against mu"},
  };
  return k;
}

const KindInfo* find_kind(const std::string& name) {
  for (const auto& k : plot_kinds())
    if (name == k.name) return &k;
  return nullptr;
}

std::string kind_list() {
  std::string s;
  for (const auto& k : plot_kinds()) s += (s.empty() ? "" : ", ") + std::string(k.name);
  return s;
}

Result<const SnapshotRecord*> pick_snapshot(const std::vector<SnapshotRecord>& snaps, std::optional<long long> state) {
  if (snaps.empty())
    return Status::FailedPrecondition(
        "no snapshot stored (the worker stores one at the deposit, at each final loading state and at each cycle's "
        "end; runs made with --no-snapshots or by an older worker have none)");
  if (state) {
    for (const auto& s : snaps)
      if (s.index == *state) return &s;
    std::string have;
    for (const auto& s : snaps) have += (have.empty() ? "" : ", ") + std::to_string(s.index) + " (" + s.label + ")";
    return Status::InvalidArgument("--state " + std::to_string(*state) + ": no snapshot there; snapshots exist at " +
                                   have);
  }
  const SnapshotRecord* best = &snaps.back();
  for (const auto& s : snaps)
    if (s.label == "final_load") best = &s;
  return best;
}

namespace {

Result<std::vector<std::string>> render_figure(Figure f, const PlotRequest& req, const std::string& base) {
  if (req.size) {
    f.width = req.size->first;
    f.height = req.size->second;
  }
  if (Status st = render(f, base, req.formats); !st.ok()) return st;
  std::vector<std::string> out = {base + ".gp"};
  for (Format fm : req.formats) out.push_back(base + (fm == Format::kPng ? ".png" : ".svg"));
  return out;
}

}  // namespace

Result<std::vector<std::string>> render_job_plot(const PlotRequest& req, const JobRows& rows, const std::string& base) {
  const std::string& k = req.kind;
  Result<Figure> f = Status::InvalidArgument("kind '" + k + "': must be one of " + kind_list());
  if (k == "packing") {
    auto s = pick_snapshot(rows.snapshots, req.state);
    if (!s.ok()) return s.status();
    PackingOptions po = req.packing;
    {
      const int w = req.size ? req.size->first : 560;
      po.px_per_rmax = (w - 160) / (1.12 * (*s)->width / (*s)->r_max);
    }
    f = packing_figure(**s, po);
    if (f.ok()) {
      // The picture follows the box: ~400 px for the cell's width and its
      // margins, as many per R_max upwards, plus the title, key and labels.
      const auto& sn = **s;
      double lo = 1e300, hi = -1e300;
      for (std::size_t i = 0; i < sn.y.size(); ++i) {
        lo = std::min(lo, sn.y[i] - sn.r[i]);
        hi = std::max(hi, sn.y[i] + sn.r[i]);
      }
      const double aspect = (hi - lo) / (1.12 * sn.width);
      f->width = 560;
      f->height = std::clamp(static_cast<int>(std::lround(170 + 400 * aspect)), 300, 2000);
    }
  } else if (k == "loops") {
    f = loops_figure(rows);
  } else if (k == "bulk") {
    f = bulk_figure(rows);
  } else if (k == "mohr") {
    f = mohr_figure(rows);
  } else if (k == "angles") {
    f = angle_histogram_figure(rows, req.states);
  } else if (k == "rose") {
    f = angle_rose_figure(rows, req.states);
    if (f.ok()) f->width = f->height = 650;
  } else if (k == "entropy") {
    f = entropy_figure(rows);
  } else if (k == "anisotropy") {
    f = anisotropy_figure(rows);
  } else if (const KindInfo* ki = find_kind(k); ki && ki->sweep) {
    return Status::InvalidArgument("kind '" + k + "' pictures a sweep: give --sweep ID");
  }
  if (!f.ok()) return f.status();
  return render_figure(std::move(f).value(), req, base);
}

Result<std::vector<std::string>> render_sweep_plot(const PlotRequest& req, const std::vector<SweepJob>& jobs,
                                                   const std::string& base) {
  const std::string& k = req.kind;
  SweepPlot p;
  if (k == "sweep-mu-m") p.theory = true;
  else if (k == "sweep-bulk") p.y = SweepQuantity::kBulk;
  else if (k == "sweep-coordination") p.y = SweepQuantity::kCoordination;
  else if (k == "sweep-porosity") p.y = SweepQuantity::kPorosity;
  else if (k == "sweep-mu-m-delta") p.x = SweepAxis::kDelta;
  else if (k == "sweep-mu-m-angularity") p.angularity_first = true;
  else if (k == "sweep-anisotropy") p.anisotropies = true;
  else return Status::InvalidArgument("kind '" + k + "': not a sweep picture; sweep kinds start with sweep-");
  auto f = sweep_figure(jobs, p);
  if (!f.ok()) return f.status();
  return render_figure(std::move(f).value(), req, base);
}

}  // namespace granlab::plot
