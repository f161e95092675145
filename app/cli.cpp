#include "app/cli.h"

#include <array>

namespace rapid::app {

const char* exitCodeHelp() {
  return "Exit codes:\n"
         "  0  success\n"
         "  1  internal error (a bug; please report it)\n"
         "  2  usage error (bad command line)\n"
         "  3  invalid input (unreadable or malformed file)\n"
         "  4  refused: the data cannot support the result (e.g. too little excitation)\n"
         "  5  device fault (the motor was stopped)\n"
         "  6  run aborted (limit or signal); the trial was saved and marked aborted\n"
         "  7  database error\n";
}

std::span<const Command> commands() {
  static const std::array<Command, 4> kCommands{{
      {"identify", "identify motor parameters from a recorded sweep trial", &runIdentify},
      {"batch", "identify and store a lot of motors' trials in parallel; print the lot summary",
       &runBatch},
      {"db", "query the store: motors, trials, results, lots; export a stored trial", &runDb},
      {"export", "export motor parameters as JSON or a C header for firmware", &runExport},
  }};
  return kCommands;
}

}  // namespace rapid::app
