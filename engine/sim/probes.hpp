#pragma once
// The probe registry: every probe of a run, in the order of their keys in the summary. A new
// probe is one file (sim/probe_NAME.hpp) and one line here (docs/developer/run-driver.md).
#include "sim/probe.hpp"
#include "sim/probe_conservation.hpp"
#include "sim/probe_energies.hpp"
#include "sim/probe_flow_planes.hpp"
#include "sim/probe_front.hpp"
#include "sim/probe_gauges.hpp"
#include "sim/probe_model.hpp"
#include "sim/probe_rest.hpp"
#include "sim/probe_sleep.hpp"
#include "sim/probe_structures.hpp"

namespace sph {

// Returns the rest detector, which the time loop asks whether the flow has come to rest.
// `walls` are the structure pieces' walls by key (structure_walls()).
template <int D, class Solver>
const RestProbe<D, Solver>& register_probes(ProbeList& probes, const RunContext<D, Solver>& run, KeyGroups walls) {
  probes.add<ConservationProbe<D, Solver>>(run);
  probes.add<FrontProbe<D, Solver>>(run);
  probes.add<GaugeProbe<D, Solver>>(run);
  probes.add<ModelProbe<D, Solver>>(run);
  if (run.flume) probes.add<StructureProbe<D, Solver>>(run, std::move(walls));
  if (run.flume) probes.add<FlowPlaneProbe<D, Solver>>(run);
  const auto& energy = probes.add<EnergyProbe<D, Solver>>(run);
  if (run.params.sleep) probes.add<SleepProbe<D, Solver>>(run);
  return probes.add<RestProbe<D, Solver>>(run, energy);
}

}  // namespace sph
