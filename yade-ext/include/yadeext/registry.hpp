// Every model family the Python side names, in one place: the contact families (contact/registry.hpp)
// and the engine's integrators. The integrators are listed here, not in contact/, because their enum
// belongs to the engine and the contact headers must not depend on it.
#pragma once
#include "contact/registry.hpp"
#include "engine/engine.hpp"

namespace yadeext::registry {

using IntegratorEntry = contact::registry::Entry<engine::Integrator>;

inline constexpr IntegratorEntry kIntegrators[] = {
    {"leapfrog", engine::Integrator::Leapfrog, {}, "as YADE's NewtonIntegrator: v at mid-step"},
    {"velocity_verlet", engine::Integrator::VelocityVerlet, {}, "half kick, drift, forces, half kick"},
};

}  // namespace yadeext::registry
