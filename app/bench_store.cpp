#include "app/bench_store.h"

#include <cstdio>
#include <string>
#include <utility>

#include "app/cli.h"
#include "app/rig_file.h"
#include "app/store_open.h"
#include "base/file.h"

namespace rapid::app {

StoreSelection storeSelection(const QCommandLineParser& parser, const StoreOptionSet& options) {
  requireExclusive(parser, options.db, options.no_store);
  return {textValue(parser, options.db), !parser.isSet(options.no_store)};
}

std::optional<BenchStore> openBenchStore(const StoreSelection& selection) {
  if (!selection.enabled) return std::nullopt;
  BenchStore bench;
  try {
    bench.path = selection.db_path.empty() ? store::defaultDatabasePath()
                                           : std::filesystem::path(selection.db_path);
    bench.store = openStoreForCommand(bench.path);
    bench.store->checkWritable();
  } catch (const store::StoreError& e) {
    throw StoreFailure(std::string(e.what()) +
                       " (nothing was started; give --db PATH, or --no-store)");
  } catch (const std::filesystem::filesystem_error& e) {
    throw StoreFailure("cannot open the store '" + bench.path.string() + "': " + e.what() +
                       " (nothing was started; give --db PATH, or --no-store)");
  }
  return bench;
}

store::RigRecord readRigRecord(const std::filesystem::path& path) {
  const std::string bytes = base::readFile(path);
  const RigFile rf = parseRigFile(bytes, path.string());
  std::string date;
  if (const auto it = rf.provenance.find("date"); it != rf.provenance.end() && it->is_string()) {
    date = it->get<std::string>();
  }
  return {rf.rig, path.filename().string(), bytes, date};
}

store::IdentificationRecord identificationRecord(const IdentifyResult& result,
                                                 const std::string& source) {
  return {result.fit, result.own, identifyReportJson(result, source).dump()};
}

StoredTrial storeTrial(BenchStore& bench, const std::string& source_name,
                       const std::string& source_bytes, const daq::Trial& trial,
                       const IdentifyResult* result, const RigUse& rig) {
  return storing(bench, "store " + source_name, [&] {
    store::TrialImport in;
    in.source_name = source_name;
    in.source_bytes = source_bytes;
    in.metadata = &trial.metadata;
    in.samples = trial.size();
    // A calibration already stored is referred to by id, which importTrial cannot: the trial
    // goes first, its identification after (each whole).
    const bool by_id = rig.stored_id.has_value();
    if (result != nullptr && !by_id) {
      in.identification = identificationRecord(*result, source_name);
      in.rig = rig.record;
    }
    const store::ImportResult imported = bench.store->importTrial(in);
    StoredTrial out{imported.trial_id, imported.identification_id, std::nullopt,
                    imported.duplicate};
    if (result != nullptr && !out.identification_id) {
      // Stored before (and identified then): this identification is one more of that trial.
      out.identification_id = bench.store->addIdentification(
          {out.trial_id, identificationRecord(*result, source_name), rig.record, rig.stored_id});
    }
    if (out.identification_id) {
      if (const auto row = bench.store->result(*out.identification_id)) out.rig_id = row->rig_id;
    }
    return out;
  });
}

Json storedJson(const BenchStore& bench, const StoredTrial& stored) {
  return {{"db", bench.path.string()},
          {"trial_id", stored.trial_id},
          {"identification_id",
           stored.identification_id ? Json(*stored.identification_id) : Json(nullptr)},
          {"rig_calibration_id", stored.rig_id ? Json(*stored.rig_id) : Json(nullptr)},
          {"duplicate", stored.duplicate}};
}

std::string storedLine(const BenchStore& bench, const StoredTrial& stored) {
  std::string s = "stored in " + bench.path.string() + ": trial " +
                  std::to_string(stored.trial_id) + (stored.duplicate ? " (already stored)" : "");
  if (stored.identification_id) {
    s += ", identification " + std::to_string(*stored.identification_id);
    if (stored.rig_id) s += " (rig calibration " + std::to_string(*stored.rig_id) + ")";
  } else {
    s += ", no identification";
  }
  return s + "\n";
}

}  // namespace rapid::app
