#pragma once
/// \file fleet_html.h
/// \brief DIR/fleet.html of `thermocal batch`: a self-contained page (plots inline as the
/// report's, gnuplot.h) with the yield against the spec, one row per unit (verdict, out of family
/// and why, key metrics, a link to its report), per channel the fleet median curve with its 50 %
/// and 95 % envelopes and every unit's curve, and histograms of the units' coefficients and
/// metrics (docs/batch.md).

#include <nlohmann/json.hpp>

#include <string>

#include "fleet_family.h"

namespace thermocal::cli {

/// The page from fleet.json's document (FleetJson) and the family it was assessed with. Runs
/// gnuplot (PATH or THERMOCAL_GNUPLOT); throws std::runtime_error when it cannot.
std::string RenderFleetHtml(const nlohmann::json& fleet, const FleetFamily& family);

}  // namespace thermocal::cli
