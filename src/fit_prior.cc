#include "fit_prior.h"

#include <fmt/core.h>

#include <stdexcept>

#include "chamber/input_error.h"
#include "prior_io.h"
#include "sensor_identity.h"

namespace thermocal::cli {

void UsePrior(const std::string& path, const FitPriorConflicts& conflicts, FitPipelineOptions* o) {
  if (conflicts.terms)
    throw std::invalid_argument(
        "--prior fixes the terms (the prior's polynomial and dT/dt orders, no RBF, no drift): "
        "leave --order, --dtdt-order, --rbf and --drift at auto");
  if (conflicts.structure_lag)
    throw std::invalid_argument(
        "--prior fits without a structure lag (the prior's dT/dt term carries it): leave "
        "--structure-lag-s at auto or off");
  if (conflicts.robust_loss)
    throw std::invalid_argument("--prior fits by weighted least squares: --loss must be none");
  if (o->temperature && *o->temperature == TemperatureSource::kLag)
    throw std::invalid_argument("--prior is not combined with --temperature lag");
  PriorFile prior = ReadPriorFile(path);
  if (o->channels.empty())
    for (const PriorChannel& c : prior.channels) o->channels.push_back(c.channel);
  if (!o->temperature) o->temperature = prior.channels.front().temperature_source;
  o->structure_tau_s = 0.0;
  o->prior = std::move(prior);
}

void CheckLogsAgainstPrior(const std::vector<const chamber::ChamberLog*>& logs,
                           const FitPipelineOptions& o) {
  if (!o.prior) return;
  ModelFile probe;
  const SensorIdentity id = CombineIdentities(logs);
  if (!id.Empty()) probe.sensor = id;
  CheckPriorMatches(*o.prior, o.prior->source_path, o.channels, *o.temperature,
                    SensorTypeOf(probe));
}

void PrintPriorContribution(const ModelFile& m, FILE* out) {
  if (!m.prior) return;
  fmt::print(out,
             "population prior {} ({} units): effective prior weight per parameter "
             "(posterior / prior variance: 0 = the data alone, 1 = the prior alone)\n",
             m.prior->path, m.prior->units);
  for (const PriorChannelRecord& c : m.prior->channels) {
    std::string line;
    for (std::size_t k = 0; k < c.names.size(); ++k)
      line += fmt::format(" {} {:.3f}", c.names[k], c.prior_weight[k]);
    fmt::print(out, "  {}:{}\n", chamber::ColumnName(c.channel), line);
  }
}

}  // namespace thermocal::cli
