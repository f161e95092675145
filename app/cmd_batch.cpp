// rapid batch: identify a lot of motors' trials in parallel, store everything, print the lot
// summary (section 5.3.3, Table 5.2).
//
// Design: N worker threads each take the next file, read, parse and identify it (pure CPU, no
// database); ONE writer, this thread with the only connection, imports each finished trial and
// its identification in one transaction. SQLite serialises writers anyway; a single writer keeps
// every lock short and lets several `rapid batch` processes share one database through WAL and
// the busy timeout. A bounded queue between them caps the memory in flight.

#include <QCommandLineParser>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <fstream>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/cli.h"
#include "app/identify_report.h"
#include "app/lot_summary.h"
#include "app/rig_file.h"
#include "daq/trial_file.h"
#include "robots/motor_file.h"
#include "store/store.h"

namespace rapid::app {

using store::DatabaseError;
using store::IdentificationRecord;
using store::ImportResult;
using store::RigRecord;
using store::Store;
using store::StoreError;
using store::TrialImport;

namespace {

constexpr const char* kBatchDescription =
    "Identify every trial of a lot of motors in parallel, store trials and results, and print\n"
    "the lot summary (Table 5.2 of the RAPID dissertation).\n\n"
    "Inputs are trial CSV files or directories (every *.csv directly inside). Each trial is\n"
    "stored with its identification in one transaction; a file already stored (same SHA-256)\n"
    "is not stored twice, only added to the lot. Motors are grouped by their motor_serial.\n\n"
    "Summary: per motor, mean +- std over its trials of r, k, J, b, c, MSE and R^2; across the\n"
    "lot, mean, std, min, max over the motor means; motors standing out by the modified z-score\n"
    "|0.6745*(x - median)/max(MAD, 0.5% of median)| > 3.5; with --spec, each motor's deviation "
    "from the spec (%).\n"
    "J and c are J_E and c_M when every result used a rig calibration (--rig), else J_S, c_S.\n\n"
    "A bad file is reported on stderr (file and reason) and skipped; the rest go on.\n"
    "  exit 0  every file stored and identified (duplicates count as success)\n"
    "  exit 3  some file was unreadable or malformed (not stored)\n"
    "  exit 4  no malformed file, but some trial could not be identified (refused, aborted or\n"
    "          spin-down trial): such trials are stored without an identification\n"
    "  exit 7  database error: the batch stopped; what was committed is whole trials only";

struct BatchOptions {
  std::vector<std::string> inputs;
  std::string lot, rig_path, spec_path, db_path;
  unsigned jobs = 0;
  enum class Output { kText, kJson, kCsv } output = Output::kText;
  ident::FitMethod method = ident::FitMethod::kWeighted;
};

enum class Outcome { kStored, kDuplicate, kMalformed, kNotIdentified };

/// What a worker hands the writer.
struct Item {
  std::size_t index = 0;
  std::filesystem::path path;
  std::string bytes;
  std::optional<daq::Trial> trial;  ///< empty: malformed
  std::optional<IdentificationRecord> identification;
  std::string problem;  ///< why the file is malformed or not identified
};

struct FileOutcome {
  std::string file;
  Outcome outcome = Outcome::kStored;
  std::string reason;
  std::optional<std::int64_t> trial_id{}, result_id{};
};

/// Bounded multi-producer, single-consumer queue.
class ItemQueue {
 public:
  explicit ItemQueue(std::size_t capacity) : capacity_(capacity) {}
  /// False when the consumer closed the queue.
  bool push(Item item) {
    std::unique_lock lock(mutex_);
    not_full_.wait(lock, [&] { return closed_ || items_.size() < capacity_; });
    if (closed_) return false;
    items_.push_back(std::move(item));
    not_empty_.notify_one();
    return true;
  }
  Item pop() {
    std::unique_lock lock(mutex_);
    not_empty_.wait(lock, [&] { return !items_.empty(); });
    Item item = std::move(items_.front());
    items_.pop_front();
    not_full_.notify_one();
    return item;
  }
  void close() {
    std::lock_guard lock(mutex_);
    closed_ = true;
    not_full_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable not_full_, not_empty_;
  std::deque<Item> items_;
  std::size_t capacity_;
  bool closed_ = false;
};

std::optional<std::string> readBytes(const std::filesystem::path& path, std::string& error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = "cannot open file";
    return std::nullopt;
  }
  // Size, then one read: istreambuf_iterator trips GCC 12's -Wnull-dereference.
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0, std::ios::beg);
  if (size < 0) {
    error = "cannot determine the file size";
    return std::nullopt;
  }
  std::string bytes(static_cast<std::size_t>(size), '\0');
  if (!in.read(bytes.data(), size)) {
    error = "read error";
    return std::nullopt;
  }
  return bytes;
}

/// Read, parse and identify one file (worker side; never touches the database).
Item process(std::size_t index, const std::filesystem::path& path, const BatchOptions& o,
             const std::optional<ident::RigCalibration>& rig) {
  Item item;
  item.index = index;
  item.path = path;
  std::string error;
  auto bytes = readBytes(path, error);
  if (!bytes) {
    item.problem = error;
    return item;
  }
  item.bytes = std::move(*bytes);
  try {
    item.trial = daq::parseTrial(item.bytes, path.string());
  } catch (const daq::TrialFormatError& e) {
    item.problem = e.message() + " (line " + std::to_string(e.line()) + ", column " +
                   std::to_string(e.column()) + ")";
    return item;
  }
  const daq::Trial& trial = *item.trial;
  try {
    // Metadata that the store needs must parse, else the file is malformed, not refused.
    (void)trial.metadata.sampleRateHz();
    (void)trial.metadata.discBolts();
    (void)trial.metadata.discNuts();
    (void)trial.metadata.supplyNominalV();
    (void)gearRatioOf(trial.metadata);
    if (trial.metadata.trialKind() != daq::TrialKind::kSweep) {
      item.problem = "a spin-down trial (use rapid spindown); stored, not identified";
      return item;
    }
  } catch (const std::invalid_argument& e) {
    item.trial.reset();
    item.problem = std::string("metadata: ") + e.what();
    return item;
  }
  if (const auto reason = trial.metadata.aborted()) {
    item.problem = "the run was aborted (" + *reason + "); stored, not identified";
    return item;
  }
  try {
    ident::FitOptions fit_options;
    fit_options.method = o.method;
    const IdentifyResult r =
        identifyTrial(trial, fitOptionsForTrial(trial, fit_options, false), rig ? &*rig : nullptr);
    IdentificationRecord rec;
    rec.fit = r.fit;
    rec.own = r.own;
    rec.report_json = identifyReportJson(r, path.filename().string()).dump();
    item.identification = std::move(rec);
  } catch (const ident::IdentificationRefused& e) {
    item.problem = std::string("identification refused: ") + e.what() + "; stored, not identified";
  } catch (const std::invalid_argument& e) {
    item.problem = std::string("cannot identify: ") + e.what() + "; stored, not identified";
  }
  return item;
}

std::vector<std::filesystem::path> expandInputs(const std::vector<std::string>& inputs,
                                                std::vector<FileOutcome>& missing) {
  std::vector<std::filesystem::path> files;
  for (const auto& in : inputs) {
    const std::filesystem::path p(in);
    std::error_code ec;
    if (std::filesystem::is_directory(p, ec)) {
      std::vector<std::filesystem::path> dir_files;
      for (const auto& entry : std::filesystem::directory_iterator(p, ec)) {
        if (entry.path().extension() == ".csv" && entry.is_regular_file(ec)) {
          dir_files.push_back(entry.path());
        }
      }
      if (ec) {
        missing.push_back({in, Outcome::kMalformed, "cannot list directory: " + ec.message()});
      }
      std::sort(dir_files.begin(), dir_files.end());
      files.insert(files.end(), dir_files.begin(), dir_files.end());
    } else if (std::filesystem::exists(p, ec)) {
      files.push_back(p);
    } else {
      missing.push_back({in, Outcome::kMalformed, "no such file or directory"});
    }
  }
  return files;
}

class Progress {
 public:
  explicit Progress(std::size_t total) : total_(total), tty_(::isatty(STDERR_FILENO) == 1) {}
  void update(std::size_t done, std::size_t failed, bool force = false) {
    if (!tty_) return;
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    constexpr int kWidth = 30;
    const int filled =
        total_ == 0 ? kWidth : static_cast<int>(kWidth * done / std::max<std::size_t>(total_, 1));
    std::fprintf(stderr, "\r[%s%s] %zu/%zu  %zu failed ", std::string(filled, '#').c_str(),
                 std::string(kWidth - filled, ' ').c_str(), done, total_, failed);
    std::fflush(stderr);
  }
  /// Ends the bar's line before another message is printed.
  void breakLine() {
    if (tty_) std::fprintf(stderr, "\r\033[K");
  }

 private:
  std::size_t total_;
  bool tty_;
  std::chrono::steady_clock::time_point last_{};
};

const char* outcomeName(Outcome o) {
  switch (o) {
    case Outcome::kStored:
      return "stored";
    case Outcome::kDuplicate:
      return "duplicate";
    case Outcome::kMalformed:
      return "malformed";
    case Outcome::kNotIdentified:
      return "not_identified";
  }
  return "?";
}

}  // namespace

int runBatch(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kBatchDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("inputs", "trial CSV files or directories", "FILES...|DIR");
  const QCommandLineOption lot_opt("lot", "lot name (required)", "NAME");
  const QCommandLineOption rig_opt("rig", "rig calibration (rapid spindown) for J_E, c_M",
                                   "RIG.json");
  const QCommandLineOption jobs_opt("jobs", "identification threads (default: all cores)", "N");
  const QCommandLineOption json_opt("json", "summary as JSON");
  const QCommandLineOption csv_opt("csv", "summary as CSV");
  const QCommandLineOption db_opt("db", "database file", "PATH");
  const QCommandLineOption spec_opt("spec", "motor parameter file to compare against",
                                    "motor.json");
  const QCommandLineOption method_opt("method", "weighted (default) or paper", "METHOD");
  parser.addOptions({lot_opt, rig_opt, jobs_opt, json_opt, csv_opt, db_opt, spec_opt, method_opt});
  if (const auto done = parseArguments(parser, args, "batch")) return *done;
  BatchOptions o;
  for (const auto& a : parser.positionalArguments()) o.inputs.push_back(a.toStdString());
  o.lot = parser.value(lot_opt).toStdString();
  o.rig_path = parser.value(rig_opt).toStdString();
  o.spec_path = parser.value(spec_opt).toStdString();
  o.db_path = parser.value(db_opt).toStdString();
  if (o.inputs.empty()) {
    std::fprintf(stderr, "rapid batch: no input files or directories\n");
    return kExitUsage;
  }
  if (o.lot.empty()) {
    std::fprintf(stderr, "rapid batch: --lot NAME is required\n");
    return kExitUsage;
  }
  if (parser.isSet(json_opt) && parser.isSet(csv_opt)) {
    std::fprintf(stderr, "rapid batch: --json and --csv exclude each other\n");
    return kExitUsage;
  }
  if (parser.isSet(json_opt)) o.output = BatchOptions::Output::kJson;
  if (parser.isSet(csv_opt)) o.output = BatchOptions::Output::kCsv;
  if (parser.isSet(jobs_opt)) {
    bool ok = false;
    const int n = parser.value(jobs_opt).toInt(&ok);
    if (!ok || n < 1 || n > 256) {
      std::fprintf(stderr, "rapid batch: --jobs '%s': expected an integer from 1 to 256\n",
                   qPrintable(parser.value(jobs_opt)));
      return kExitUsage;
    }
    o.jobs = static_cast<unsigned>(n);
  } else {
    o.jobs = std::max(1u, std::thread::hardware_concurrency());
  }
  if (parser.isSet(method_opt)) {
    try {
      o.method = ident::fitMethodFromString(parser.value(method_opt).toStdString());
    } catch (const std::invalid_argument&) {
      std::fprintf(stderr, "rapid batch: --method '%s': expected weighted or paper\n",
                   qPrintable(parser.value(method_opt)));
      return kExitUsage;
    }
  }

  std::optional<ident::RigCalibration> rig;
  std::optional<RigRecord> rig_record;
  if (!o.rig_path.empty()) {
    try {
      const RigFile rf = readRigFileWithProvenance(o.rig_path);
      std::string error;
      const auto bytes = readBytes(o.rig_path, error);
      if (!bytes) throw std::runtime_error(o.rig_path + ": " + error);
      rig = rf.rig;
      std::string date;
      if (const auto it = rf.provenance.find("date");
          it != rf.provenance.end() && it->is_string()) {
        date = it->get<std::string>();
      }
      rig_record =
          RigRecord{rf.rig, std::filesystem::path(o.rig_path).filename().string(), *bytes, date};
    } catch (const std::runtime_error& e) {
      std::fprintf(stderr, "rapid batch: --rig: %s\n", e.what());
      return kExitInvalidInput;
    }
  }
  std::optional<robots::MotorParameters> spec;
  if (!o.spec_path.empty()) {
    try {
      spec = robots::readMotorFile(o.spec_path);
    } catch (const std::runtime_error& e) {
      std::fprintf(stderr, "rapid batch: --spec: %s\n", e.what());
      return kExitInvalidInput;
    }
  }

  std::vector<FileOutcome> outcomes;
  const auto files = expandInputs(o.inputs, outcomes);
  for (const auto& m : outcomes)
    std::fprintf(stderr, "rapid batch: %s: %s\n", m.file.c_str(), m.reason.c_str());

  const auto start = std::chrono::steady_clock::now();
  std::size_t samples = 0;
  try {
    const std::unique_ptr<Store> opened = store::openStore(
        o.db_path.empty() ? store::defaultDatabasePath() : std::filesystem::path(o.db_path));
    Store& store = *opened;
    store.ensureLot(o.lot);  // an empty or all-bad batch still leaves its lot

    ItemQueue queue(2 * std::size_t{o.jobs});
    std::atomic<std::size_t> next{0};
    std::vector<std::thread> workers;
    const unsigned n_workers = static_cast<unsigned>(
        std::min<std::size_t>(o.jobs, std::max<std::size_t>(files.size(), 1)));
    for (unsigned w = 0; w < n_workers; ++w) {
      workers.emplace_back([&] {
        for (;;) {
          const std::size_t i = next.fetch_add(1);
          if (i >= files.size()) return;
          Item item;
          try {
            item = process(i, files[i], o, rig);
          } catch (const std::exception& e) {
            item = Item{};
            item.index = i;
            item.path = files[i];
            item.problem = std::string("internal error: ") + e.what();
          }
          if (!queue.push(std::move(item))) return;
        }
      });
    }
    // Joins the workers on every exit path, including a database error below.
    struct Joiner {
      ItemQueue& q;
      std::vector<std::thread>& threads;
      ~Joiner() {
        q.close();
        for (auto& t : threads) t.join();
      }
    } joiner{queue, workers};

    Progress progress(files.size());
    std::size_t failed = 0;
    for (std::size_t done = 0; done < files.size(); ++done) {
      Item item = queue.pop();
      FileOutcome out;
      out.file = item.path.string();
      if (!item.trial) {
        out.outcome = Outcome::kMalformed;
        out.reason = item.problem;
      } else {
        TrialImport in;
        in.source_name = item.path.filename().string();
        in.source_bytes = std::move(item.bytes);
        in.trial = &*item.trial;
        in.lot = o.lot;
        in.identification = std::move(item.identification);
        if (in.identification && rig_record && in.identification->own) in.rig = rig_record;
        const ImportResult r = store.importTrial(in);
        out.trial_id = r.trial_id;
        out.result_id = r.identification_id;
        samples += item.trial->size();
        if (!item.problem.empty()) {
          out.outcome = Outcome::kNotIdentified;
          out.reason = item.problem;
        } else {
          out.outcome = r.duplicate ? Outcome::kDuplicate : Outcome::kStored;
        }
      }
      if (out.outcome == Outcome::kMalformed || out.outcome == Outcome::kNotIdentified) {
        ++failed;
        progress.breakLine();
        std::fprintf(stderr, "rapid batch: %s: %s\n", out.file.c_str(), out.reason.c_str());
      }
      outcomes.push_back(std::move(out));
      progress.update(done + 1, failed, done + 1 == files.size());
    }
    progress.breakLine();

    const double elapsed_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::size_t n_stored = 0, n_dup = 0, n_bad = 0, n_unident = 0;
    for (const auto& f : outcomes) {
      n_stored += f.outcome == Outcome::kStored;
      n_dup += f.outcome == Outcome::kDuplicate;
      n_bad += f.outcome == Outcome::kMalformed;
      n_unident += f.outcome == Outcome::kNotIdentified;
    }
    std::fprintf(stderr,
                 "rapid batch: %zu file(s) in %.2f s (%.1f trials/s, %.3g samples/s, %u jobs): "
                 "%zu stored, %zu already stored, %zu not identified, %zu malformed\n",
                 files.size(), elapsed_s, static_cast<double>(files.size()) / elapsed_s,
                 static_cast<double>(samples) / elapsed_s, n_workers, n_stored, n_dup, n_unident,
                 n_bad);

    const auto results = store.results({.lot = o.lot});
    std::optional<LotSummary> summary;
    if (!results.empty()) {
      summary = summarizeLot(o.lot, results, spec ? &*spec : nullptr, o.spec_path);
    }
    if (o.output == BatchOptions::Output::kJson) {
      nlohmann::json j;
      nlohmann::json jf = nlohmann::json::array();
      for (const auto& f : outcomes) {
        nlohmann::json e{{"file", f.file}, {"outcome", outcomeName(f.outcome)}};
        if (!f.reason.empty()) e["reason"] = f.reason;
        if (f.trial_id) e["trial_id"] = *f.trial_id;
        if (f.result_id) e["result_id"] = *f.result_id;
        jf.push_back(e);
      }
      j["files"] = jf;
      j["elapsed_s"] = elapsed_s;
      j["samples"] = samples;
      j["summary"] = summary ? lotSummaryJson(*summary) : nlohmann::json(nullptr);
      std::printf("%s\n", j.dump(2).c_str());
    } else if (summary) {
      std::printf("%s", o.output == BatchOptions::Output::kCsv
                            ? formatLotSummaryCsv(*summary).c_str()
                            : formatLotSummaryText(*summary).c_str());
    } else {
      std::fprintf(stderr, "rapid batch: lot '%s' has no identified trial; no summary\n",
                   o.lot.c_str());
    }
    if (n_bad > 0) return kExitInvalidInput;
    if (n_unident > 0) return kExitRefused;
    return kExitOk;
  } catch (const DatabaseError& e) {
    std::fprintf(stderr, "\nrapid batch: database error (batch stopped): %s\n", e.what());
    return kExitStore;
  } catch (const StoreError& e) {
    std::fprintf(stderr, "\nrapid batch: %s\n", e.what());
    return kExitStore;
  } catch (const std::filesystem::filesystem_error& e) {
    std::fprintf(stderr, "\nrapid batch: %s\n", e.what());
    return kExitStore;
  }
}

}  // namespace rapid::app
