// The contact loops of 3D with the linear dashpot: every normal and friction law of the registry.
#include "force_loop_impl.hpp"

namespace granula::contact::detail {
template std::unique_ptr<ForceKernel<3>> make_loop_for<3, LinearDashpot>(const ContactOptions&);
}  // namespace granula::contact::detail
