// The contact loops of 2D with no dashpot: every normal and friction law of the registry.
#include "force_loop_impl.hpp"

namespace granula::contact::detail {
template std::unique_ptr<ForceKernel<2>> make_loop_for<2, NoDashpot>(const ContactOptions&);
}  // namespace granula::contact::detail
