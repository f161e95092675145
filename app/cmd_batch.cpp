// rapid batch: identify a lot of motors' trials in parallel, store everything, print the lot
// summary (section 5.3.3, Table 5.2).
//
// Design: N worker threads each take the next file, read, parse and identify it, and hash and
// compress its bytes for the store (store::prepareTrialBytes; pure CPU, no database); ONE
// writer, this thread with the only connection, imports each finished trial and its
// identification in one transaction. SQLite serialises writers anyway; a single writer keeps
// every lock short and lets several `rapid batch` processes share one database through WAL and
// the busy timeout. Each worker keeps its own daq::TrialFileReader (the file's bytes, its columns
// and its tokens: about 160 bytes a row, 1.4 MB for a trial of 9,000 rows), reused file after
// file, so that memory stays in that core's caches; what it queues for the writer is only what
// the store reads: the prepared bytes (hashes and blob, about a sixth of the file, in buffers
// taken from a pool and given back), the metadata and the identification. A bounded queue of those
// caps the memory in flight, and is deep enough to keep the workers busy while the writer waits on
// a checkpoint's fsync (docs/benchmarks.md, "eleventh session").

#include <QCommandLineParser>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "app/bench_store.h"
#include "app/cli.h"
#include "app/cli_json.h"
#include "app/identify_report.h"
#include "app/lot_summary.h"
#include "app/rig_file.h"
#include "app/store_open.h"
#include "base/file.h"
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
    "stored with its identification in one transaction; a trial already stored (the same\n"
    "samples and metadata, whatever the line endings or a byte-order mark) is not stored twice,\n"
    "only added to the lot (a copy under another name is named on stderr). Motors are grouped\n"
    "by their motor_serial.\n\n"
    "Summary: one motor per row, the mean over its trials of r, k, J, b, c, the two MSEs and\n"
    "R^2 (--json and --csv also give each motor's std); below, the lot's mean, std, min and max\n"
    "over the motor means and the largest within-motor std (% of its mean); then every motor\n"
    "standing out on any of those quantities by the modified z-score\n"
    "|0.6745*(x - median)/max(MAD, 0.5% of median)| > 3.5; with --spec, each motor's\n"
    "deviation from the spec (%).\n"
    "J and c are J_E and c_M when every result used a rig calibration (--rig), else J_S, c_S.\n\n"
    "--validate: each identification is also checked on every other trial of the same motor in\n"
    "the batch (free-run simulation from that trial's voltage, MATLAB-compare fit of speed and\n"
    "current, one-step balance RMS; see rapid identify --validate). Every check is stored beside\n"
    "its identification; a speed fit below 90 %, or far below the identification's own, is\n"
    "flagged POOR in the summary (the exit code does not change).\n\n"
    "A bad file is reported on stderr (file and reason) and skipped; the rest go on.\n"
    "  exit 0  every file stored and identified (duplicates count as success)\n"
    "  exit 3  some file was unreadable or malformed (not stored)\n"
    "  exit 4  no malformed file, but some trial could not be identified (refused, aborted or\n"
    "          spin-down trial): such trials are stored without an identification\n"
    "  exit 7  database error: the batch stopped; what was committed is whole trials only\n"
    "--json prints the outcome per file and the summary (schema rapid-batch, docs/cli-json.md).";

struct BatchOptions {
  std::vector<std::string> inputs;  ///< files and directories
  std::string lot;
  std::string rig_path, spec_path, db_path;  ///< empty: none / the default database
  unsigned jobs = 1;
  enum class Output { kText, kJson, kCsv } output = Output::kText;
  ident::FitMethod method = ident::FitMethod::kWeighted;
  bool validate = false;  ///< check each identification on the motor's other trials
};

/// nullopt after --help. @throws UsageError.
std::optional<BatchOptions> parseBatch(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kBatchDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("inputs", "trial CSV files or directories", "FILES...|DIR");
  const QCommandLineOption lot_opt("lot", "lot name (required)", "NAME");
  const QCommandLineOption rig_opt("rig", "rig calibration (rapid spindown) for J_E, c_M",
                                   "RIG.json");
  const QCommandLineOption jobs_opt("jobs", "identification threads (default: all cores)", "N");
  const QCommandLineOption json_opt("json", "outcomes and summary as JSON");
  const QCommandLineOption csv_opt("csv", "summary as CSV");
  const QCommandLineOption db_opt("db", "database file", "PATH");
  const QCommandLineOption spec_opt("spec", "motor parameter file to compare against",
                                    "motor.json");
  const QCommandLineOption method_opt("method", "weighted (default) or paper", "METHOD");
  const QCommandLineOption validate_opt(
      "validate",
      "check each identification on every other trial of the same motor in the batch (stored; "
      "poor ones flagged in the summary)");
  parser.addOptions(
      {lot_opt, rig_opt, jobs_opt, json_opt, csv_opt, db_opt, spec_opt, method_opt, validate_opt});
  if (!parseOrHelp(parser, args, "batch")) return std::nullopt;
  BatchOptions o;
  for (const auto& a : parser.positionalArguments()) o.inputs.push_back(a.toStdString());
  if (o.inputs.empty()) throw UsageError("no input files or directories");
  o.lot = nameValue(parser, lot_opt);
  if (o.lot.empty()) throw UsageError("--lot NAME is required");
  o.rig_path = textValue(parser, rig_opt);
  o.spec_path = textValue(parser, spec_opt);
  o.db_path = textValue(parser, db_opt);
  o.validate = parser.isSet(validate_opt);
  requireExclusive(parser, json_opt, csv_opt);
  if (parser.isSet(json_opt)) o.output = BatchOptions::Output::kJson;
  if (parser.isSet(csv_opt)) o.output = BatchOptions::Output::kCsv;
  o.jobs = parser.isSet(jobs_opt) ? static_cast<unsigned>(integerValue(
                                        parser, jobs_opt, base::Range::closed(1, 256).integer()))
                                  : std::max(1u, std::thread::hardware_concurrency());
  if (parser.isSet(method_opt)) {
    static constexpr std::string_view kMethods[] = {"weighted", "paper"};
    o.method = ident::fitMethodFromString(choiceValue(parser, method_opt, kMethods));
  }
  return o;
}

/// The options every trial of the batch is identified with (completed by its metadata).
ident::FitOptions batchFitOptions(const BatchOptions& o, const daq::Trial& trial) {
  ident::FitOptions fit_options;
  fit_options.method = o.method;
  return fitOptionsForTrial(trial, fit_options, false);
}

/// What the whole batch shares, each read once: the rig calibration (with the exact bytes the
/// store keeps) and the specification.
struct BatchInputs {
  std::optional<ident::RigCalibration> rig;
  std::optional<RigRecord> rig_record;
  std::optional<robots::MotorParameters> spec;
};

BatchInputs readBatchInputs(const BatchOptions& o) {
  BatchInputs in;
  if (!o.rig_path.empty()) {
    in.rig_record = readRigRecord(o.rig_path);
    in.rig = in.rig_record->calibration;
  }
  if (!o.spec_path.empty()) {
    in.spec = robots::readMotorFile(o.spec_path);
  }
  return in;
}

enum class Outcome { kStored, kDuplicate, kMalformed, kNotIdentified };

/// Prepared bytes (hashes and blob) shared by the workers and the writer: a worker takes one per
/// file, the writer gives it back once the file is stored, so once each has held the largest
/// blob a lot costs no fresh memory per file. At most queue capacity + workers exist at a time.
class PreparedPool {
 public:
  std::unique_ptr<store::PreparedTrialBytes> take() {
    std::lock_guard lock(mutex_);
    if (free_.empty()) return std::make_unique<store::PreparedTrialBytes>();
    auto prepared = std::move(free_.back());
    free_.pop_back();
    return prepared;
  }
  void giveBack(std::unique_ptr<store::PreparedTrialBytes> prepared) {
    if (!prepared) return;
    std::lock_guard lock(mutex_);
    free_.push_back(std::move(prepared));
  }

 private:
  std::mutex mutex_;
  std::vector<std::unique_ptr<store::PreparedTrialBytes>> free_;
};

/// What a worker hands the writer: what the store reads of a file, not the file.
struct Item {
  std::size_t index = 0;
  std::filesystem::path path;
  std::optional<daq::TrialMetadata> metadata;  ///< empty: malformed (nothing to store)
  std::size_t samples = 0;
  std::unique_ptr<store::PreparedTrialBytes> prepared;  ///< the file's hashes and blob
  std::optional<IdentificationRecord> identification;
  std::string problem;  ///< why the file is malformed or not identified
};

struct FileOutcome {
  std::string file;
  Outcome outcome = Outcome::kStored;
  std::string reason;
  std::optional<std::int64_t> trial_id{}, result_id{};
  std::string motor_serial{};  ///< of a stored trial
  /// The identification this batch stored, kept for --validate only (behind a pointer, so
  /// that a lot's outcomes hold no fit otherwise: docs/benchmarks.md, "sixteenth session").
  std::unique_ptr<const ident::FitReport> fit{};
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

/// Read, parse and identify one file with `reader` into `item` (worker side; never touches the
/// database). Returns the trial, in `reader`, or null when the file is malformed.
const daq::Trial* identifyFile(Item& item, daq::TrialFileReader& reader, const BatchOptions& o,
                               const std::optional<ident::RigCalibration>& rig) {
  const daq::Trial* read = nullptr;
  try {
    read = &reader.read(item.path);
  } catch (const daq::TrialFormatError& e) {
    item.problem = e.message();
    if (e.line() > 0) {
      item.problem +=
          " (line " + std::to_string(e.line()) + ", column " + std::to_string(e.column()) + ")";
    }
    return nullptr;
  }
  const daq::Trial& trial = *read;
  try {
    // Metadata that the store needs must parse, else the file is malformed, not refused.
    (void)trial.metadata.sampleRateHz();
    (void)trial.metadata.discBolts();
    (void)trial.metadata.discNuts();
    (void)trial.metadata.supplyNominalV();
    (void)daq::gearRatioOf(trial.metadata);
    if (trial.metadata.trialKind() != daq::TrialKind::kSweep) {
      item.problem = "a spin-down trial (use rapid spindown); stored, not identified";
      return read;
    }
  } catch (const std::invalid_argument& e) {
    item.problem = std::string("metadata: ") + e.what();
    return nullptr;
  }
  if (const auto reason = trial.metadata.aborted()) {
    item.problem = "the run was aborted (" + *reason + "); stored, not identified";
    return read;
  }
  try {
    const IdentifyResult r = identifyTrial(trial, batchFitOptions(o, trial), rig ? &*rig : nullptr);
    IdentificationRecord rec;
    rec.fit = r.fit;
    rec.own = r.own;
    rec.report_json = identifyReportJson(r, item.path.filename().string()).dump();
    item.identification = std::move(rec);
  } catch (const ident::IdentificationRefused& e) {
    item.problem = std::string("identification refused: ") + e.what() + "; stored, not identified";
  } catch (const std::invalid_argument& e) {
    item.problem = std::string("cannot identify: ") + e.what() + "; stored, not identified";
  }
  return read;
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

/// Progress on stderr: a bar redrawn in place on a terminal; otherwise (a log, a pipe) one line
/// every kLogEvery files, for batches that long only.
class Progress {
 public:
  static constexpr std::size_t kLogEvery = 1000;
  explicit Progress(std::size_t total)
      : total_(total),
        tty_(::isatty(STDERR_FILENO) == 1),
        start_(std::chrono::steady_clock::now()) {}
  void update(std::size_t done, std::size_t failed, bool force = false) {
    const auto now = std::chrono::steady_clock::now();
    if (!tty_) {
      if (total_ >= kLogEvery && done % kLogEvery == 0 && done < total_) {
        std::fprintf(stderr, "rapid batch: %zu/%zu files, %zu failed, %.1f s\n", done, total_,
                     failed, std::chrono::duration<double>(now - start_).count());
      }
      return;
    }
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
  std::chrono::steady_clock::time_point start_, last_{};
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

struct ValidationCounts {
  std::size_t run = 0, poor = 0, failed = 0;
};

/// What the batch did, file by file.
struct BatchResult {
  std::vector<FileOutcome> outcomes;  ///< missing inputs first, then the files in input order
  std::size_t files = 0;    ///< trial files found (inputs that were not found are outcomes too)
  std::size_t samples = 0;  ///< rows of every stored trial
  unsigned workers = 0;
  double elapsed_s = 0.0;
  std::optional<ValidationCounts> validations;  ///< with --validate
  [[nodiscard]] std::size_t count(Outcome o) const {
    return static_cast<std::size_t>(std::count_if(
        outcomes.begin(), outcomes.end(), [o](const FileOutcome& f) { return f.outcome == o; }));
  }
};

/// The workers: each takes the next file, reads, parses and identifies it and prepares its
/// bytes for the store, and queues it for the writer. They start before the database is
/// opened (its creation and migration are ~50 ms of fsyncs that need not delay the first file);
/// the destructor closes the queue and joins them on every exit path, including a database
/// error.
class Workers {
 public:
  Workers(const std::vector<std::filesystem::path>& files, const BatchOptions& o,
          const BatchInputs& inputs)
      : queue_(kQueuedPerWorker * std::size_t{o.jobs}),
        count_(static_cast<unsigned>(
            std::min<std::size_t>(o.jobs, std::max<std::size_t>(files.size(), 1)))) {
    const std::size_t ahead = kPrefetchedPerWorker * count_;
    for (std::size_t i = 0; i < std::min(ahead, files.size()); ++i) base::prefetchFile(files[i]);
    for (unsigned w = 0; w < count_; ++w) {
      threads_.emplace_back([this, &files, &o, &inputs, ahead] {
        daq::TrialFileReader reader;  // this worker's, file after file
        for (;;) {
          const std::size_t i = next_.fetch_add(1);
          if (i >= files.size()) return;
          if (i + ahead < files.size()) base::prefetchFile(files[i + ahead]);
          Item item;
          item.index = i;
          item.path = files[i];
          try {
            if (const daq::Trial* trial = identifyFile(item, reader, o, inputs.rig)) {
              item.prepared = prepared_.take();
              store::prepareTrialBytes(reader.bytes(), reader.tokens(), *item.prepared);
              item.metadata = trial->metadata;
              item.samples = trial->size();
            }
          } catch (const std::exception& e) {
            item.metadata.reset();
            item.identification.reset();
            item.problem = std::string("internal error: ") + e.what();
          }
          if (!queue_.push(std::move(item))) return;
        }
      });
    }
  }
  ~Workers() {
    queue_.close();
    for (auto& t : threads_) t.join();
  }
  Workers(const Workers&) = delete;
  Workers& operator=(const Workers&) = delete;

  [[nodiscard]] unsigned count() const { return count_; }
  /// The next finished file (in completion order).
  Item pop() { return queue_.pop(); }
  /// Once the writer is done with a file's prepared bytes.
  void giveBack(std::unique_ptr<store::PreparedTrialBytes> prepared) {
    prepared_.giveBack(std::move(prepared));
  }

 private:
  /// Files finished ahead of the writer, per worker. The writer's own checkpoint (the copy that
  /// lets the log restart) waits for two fsyncs, 20-40 ms here, and runs about every 125 files
  /// since the log restarts at 32 MiB (store/sqlite_store.h): with 8 queued per worker
  /// (about 8 ms of both workers' output) both cores went idle for 30 ms at a time; with 32 they
  /// go on (wall -6 %, 4 alternated rounds of 8/32/64, docs/benchmarks.md "twelfth session"; 64
  /// no better, "thirteenth session"). An item is mostly its blob, ~90 kB here: 64 are about
  /// 6 MB.
  static constexpr std::size_t kQueuedPerWorker = 32;
  /// Files whose reading is started ahead of the workers, per worker (base::prefetchFile): a
  /// file not in the page cache then arrives while the workers parse the ones before it instead
  /// of stopping a worker in read(2). A file takes a worker about 1.5 ms here, a wait for the
  /// disk 3-5 ms (docs/benchmarks.md, "thirteenth session").
  static constexpr std::size_t kPrefetchedPerWorker = 8;
  PreparedPool prepared_;  // declared before the threads, which use it until joined
  ItemQueue queue_;
  std::atomic<std::size_t> next_{0};
  unsigned count_;
  std::vector<std::thread> threads_;
};

/// Stores each file the workers finish on this thread, one transaction per file. Bad files
/// become outcomes; a database failure stops the batch (whole trials stay stored).
void importFiles(Store& store, Workers& workers, const std::vector<std::filesystem::path>& files,
                 const BatchOptions& o, const BatchInputs& inputs, BatchResult& result) {
  result.workers = workers.count();
  Progress progress(files.size());
  std::size_t failed = 0;
  TrialImport in;  // the lot and rig are the same for every file
  in.lot = o.lot;
  // Outcomes in input order, not completion, after those of the missing inputs.
  const std::size_t first = result.outcomes.size();
  result.outcomes.resize(first + files.size());
  for (std::size_t done = 0; done < files.size(); ++done) {
    Item item = workers.pop();
    FileOutcome out;
    out.file = item.path.string();
    if (!item.metadata) {
      out.outcome = Outcome::kMalformed;
      out.reason = item.problem;
    } else {
      in.source_name = item.path.filename().string();
      in.prepared = std::move(*item.prepared);  // moved back after the import
      in.metadata = &*item.metadata;
      in.samples = item.samples;
      out.motor_serial = item.metadata->motorSerial();
      if (item.identification && o.validate) {
        out.fit = std::make_unique<const ident::FitReport>(item.identification->fit);
      }
      in.identification = std::move(item.identification);
      in.rig.reset();
      if (in.identification && inputs.rig_record && in.identification->own) {
        in.rig = inputs.rig_record;
      }
      ImportResult r;
      try {
        r = store.importTrial(in);
      } catch (...) {
        progress.breakLine();
        throw;
      }
      *item.prepared = std::move(*in.prepared);
      out.trial_id = r.trial_id;
      out.result_id = r.identification_id;
      result.samples += item.samples;
      if (!item.problem.empty()) {
        out.outcome = Outcome::kNotIdentified;
        out.reason = item.problem;
      } else {
        out.outcome = r.duplicate ? Outcome::kDuplicate : Outcome::kStored;
      }
      if (r.duplicate && r.duplicate_of != in.source_name) {
        // A copy under another name (or with other line endings): say which trial it is.
        progress.breakLine();
        std::fprintf(stderr,
                     "rapid batch: %s: the same trial (samples and metadata) as stored trial "
                     "%lld, '%s'; not stored again\n",
                     out.file.c_str(), static_cast<long long>(r.trial_id), r.duplicate_of.c_str());
      }
    }
    workers.giveBack(std::move(item.prepared));
    if (out.outcome == Outcome::kMalformed || out.outcome == Outcome::kNotIdentified) {
      ++failed;
      progress.breakLine();
      std::fprintf(stderr, "rapid batch: %s: %s\n", out.file.c_str(), out.reason.c_str());
    }
    result.outcomes[first + item.index] = std::move(out);
    progress.update(done + 1, failed, done + 1 == files.size());
  }
  progress.breakLine();
}

/// rapid batch --validate: every identification this batch stored is checked on every other
/// trial of the same motor (motor_serial) in the batch, and each check is stored beside it.
/// The trials are read again one motor at a time, so a lot never sits in memory whole.
ValidationCounts validateLot(Store& store, const std::vector<FileOutcome>& outcomes,
                             const BatchOptions& o) {
  std::map<std::string, std::vector<std::size_t>> by_serial;
  for (std::size_t i = 0; i < outcomes.size(); ++i) {
    if (outcomes[i].trial_id && outcomes[i].outcome != Outcome::kMalformed) {
      by_serial[outcomes[i].motor_serial].push_back(i);
    }
  }
  ValidationCounts counts;
  for (const auto& [serial, members] : by_serial) {
    const bool any_fit = std::any_of(members.begin(), members.end(),
                                     [&](std::size_t i) { return outcomes[i].fit != nullptr; });
    if (members.size() < 2 || !any_fit) continue;
    std::vector<std::optional<daq::Trial>> trials(members.size());
    for (std::size_t a = 0; a < members.size(); ++a) {
      try {
        trials[a] = daq::readTrialFile(outcomes[members[a]].file);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "rapid batch: %s: cannot read it again to validate: %s\n",
                     outcomes[members[a]].file.c_str(), e.what());
      }
    }
    for (std::size_t a = 0; a < members.size(); ++a) {
      const FileOutcome& est = outcomes[members[a]];
      if (!est.fit || !est.result_id || !trials[a]) continue;
      const ident::FitOptions options = batchFitOptions(o, *trials[a]);
      for (std::size_t b = 0; b < members.size(); ++b) {
        const FileOutcome& val = outcomes[members[b]];
        if (b == a || !trials[b] || trials[b]->metadata.trialKind() != daq::TrialKind::kSweep ||
            trials[b]->metadata.aborted()) {
          continue;
        }
        store::ValidationRecord rec;
        rec.identification_id = *est.result_id;
        rec.trial_id = val.trial_id;
        rec.source_name = std::filesystem::path(val.file).filename().string();
        try {
          rec.report = ident::validateMotor(*est.fit, options, fitInputOf(*trials[a]),
                                            fitInputOf(*trials[b]));
        } catch (const std::exception& e) {
          ++counts.failed;
          std::fprintf(stderr, "rapid batch: validation of %s on %s not possible: %s\n",
                       est.file.c_str(), val.file.c_str(), e.what());
          continue;
        }
        store.addValidation(rec);
        ++counts.run;
        counts.poor += rec.report.poor;
      }
    }
  }
  return counts;
}

void printBatchResult(const BatchOptions& o, const BatchResult& r,
                      const std::optional<LotSummary>& summary) {
  if (o.output == BatchOptions::Output::kJson) {
    Json doc = jsonDocument("batch");
    doc["lot"] = o.lot;
    Json files = Json::array();
    for (const auto& f : r.outcomes) {
      files.push_back({{"file", f.file},
                       {"outcome", outcomeName(f.outcome)},
                       {"reason", f.reason.empty() ? Json(nullptr) : Json(f.reason)},
                       {"trial_id", f.trial_id ? Json(*f.trial_id) : Json(nullptr)},
                       {"result_id", f.result_id ? Json(*f.result_id) : Json(nullptr)}});
    }
    doc["files"] = files;
    doc["counts"] = {{"stored", r.count(Outcome::kStored)},
                     {"duplicate", r.count(Outcome::kDuplicate)},
                     {"not_identified", r.count(Outcome::kNotIdentified)},
                     {"malformed", r.count(Outcome::kMalformed)}};
    doc["elapsed_s"] = r.elapsed_s;
    doc["samples"] = r.samples;
    doc["jobs"] = r.workers;
    doc["validations"] = r.validations ? Json{{"run", r.validations->run},
                                              {"poor", r.validations->poor},
                                              {"not_possible", r.validations->failed}}
                                       : Json(nullptr);
    doc["summary"] = summary ? lotSummaryJson(*summary) : Json(nullptr);
    printJson(doc);
  } else if (summary) {
    std::printf("%s", o.output == BatchOptions::Output::kCsv
                          ? formatLotSummaryCsv(*summary).c_str()
                          : formatLotSummaryText(*summary).c_str());
  } else {
    std::fprintf(stderr, "rapid batch: lot '%s' has no identified trial; no summary\n",
                 o.lot.c_str());
  }
}

void batch(const BatchOptions& o) {
  const BatchInputs inputs = readBatchInputs(o);
  BatchResult result;
  const auto files = expandInputs(o.inputs, result.outcomes);
  result.files = files.size();
  for (const auto& m : result.outcomes) {
    std::fprintf(stderr, "rapid batch: %s: %s\n", m.file.c_str(), m.reason.c_str());
  }

  const auto start = std::chrono::steady_clock::now();
  std::optional<LotSummary> summary;
  try {
    Workers workers(files, o, inputs);
    const std::unique_ptr<Store> opened = openStoreForCommand(
        o.db_path.empty() ? store::defaultDatabasePath() : std::filesystem::path(o.db_path));
    Store& store = *opened;
    store.ensureLot(o.lot);          // an empty or all-bad batch still leaves its lot
    store.checkpointInBackground();  // the writer waits for the disk only to restart the log
    importFiles(store, workers, files, o, inputs, result);
    result.elapsed_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (o.validate) result.validations = validateLot(store, result.outcomes, o);
    // The newest identification of each trial, as `rapid db lot` prints the lot, streamed:
    // the summary keeps the values of each, not the rows.
    const LotSummarizer lot_results = storedLotSummarizer(store, o.lot);
    if (!lot_results.empty()) {
      summary = lot_results.finish(o.lot, inputs.spec ? &*inputs.spec : nullptr, o.spec_path);
    }
  } catch (const DatabaseError& e) {
    throw StoreFailure(std::string("database error (batch stopped): ") + e.what());
  } catch (const StoreError& e) {
    throw StoreFailure(e.what());
  } catch (const std::filesystem::filesystem_error& e) {
    throw StoreFailure(e.what());
  }
  std::fprintf(stderr,
               "rapid batch: %zu file(s) in %.2f s (%.1f trials/s, %.3g samples/s, %u jobs): "
               "%zu stored, %zu already stored, %zu not identified, %zu malformed\n",
               result.files, result.elapsed_s, static_cast<double>(result.files) / result.elapsed_s,
               static_cast<double>(result.samples) / result.elapsed_s, result.workers,
               result.count(Outcome::kStored), result.count(Outcome::kDuplicate),
               result.count(Outcome::kNotIdentified), result.count(Outcome::kMalformed));
  if (const auto& v = result.validations) {
    std::fprintf(stderr,
                 "rapid batch: %zu validation(s) on other trials of the same motor: %zu poor, "
                 "%zu not possible\n",
                 v->run, v->poor, v->failed);
  }
  printBatchResult(o, result, summary);
  if (const std::size_t bad = result.count(Outcome::kMalformed)) {
    throw InvalidInput(std::to_string(bad) + " input(s) malformed or missing, not stored");
  }
  if (const std::size_t unidentified = result.count(Outcome::kNotIdentified)) {
    throw Refused(std::to_string(unidentified) +
                  " trial(s) stored without an identification (refused, aborted or spin-down)");
  }
}

}  // namespace

void runBatch(const QStringList& args) {
  if (const auto options = parseBatch(args)) batch(*options);
}

}  // namespace rapid::app
