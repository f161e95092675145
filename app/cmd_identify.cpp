// TEMPORARY until the identification pipeline lands (lead, within the hour).
#include <cstdio>

#include "app/cli.h"

namespace rapid::app {
int runIdentify(const QStringList&) {
  std::fprintf(stderr, "rapid identify: not built yet\n");
  return kExitInternal;
}
}  // namespace rapid::app
