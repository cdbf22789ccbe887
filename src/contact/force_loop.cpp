// The contact loop's factory: the laws a case names, looked up in the registry
// (contact/law_registry.hpp); the loops themselves are built in force_loop_<D>d_<dashpot>.cpp.
#include "granula/contact/force_loop.hpp"

#include "granula/contact/law_registry.hpp"
#include "granula/core/error.hpp"

namespace granula::contact {
namespace detail {
template <int D, class Dp>
std::unique_ptr<ForceKernel<D>> make_loop_for(const ContactOptions& o);
}  // namespace detail

template <int D>
std::unique_ptr<ForceKernel<D>> make_force_kernel(const ContactOptions& o) {
  normal_law(o.normal);  // (throws for a name the registry does not have)
  friction_law(o.friction);
  return o.dashpot ? detail::make_loop_for<D, LinearDashpot>(o) : detail::make_loop_for<D, NoDashpot>(o);
}

template std::unique_ptr<ForceKernel<2>> make_force_kernel<2>(const ContactOptions&);
template std::unique_ptr<ForceKernel<3>> make_force_kernel<3>(const ContactOptions&);

}  // namespace granula::contact
